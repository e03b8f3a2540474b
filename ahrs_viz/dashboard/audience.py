"""The audience's page: a second viser server, watch-only, that mirrors the presenter's dashboard.

A class watches the teacher's screen on their own phones and laptops. The presenter's page keeps
every control (and may stay on 127.0.0.1); this page, which may be bound to the network
(``--audience HOST:PORT``), shows what the presenter shows: the 3D scene (model, ghosts, frame,
the gimbal rig), the instruments, the plots, the theory panel and, in a replay, where the timeline
is. It has no control: a student can turn their own camera (the mouse, a finger) and nothing else.

The presenter's :class:`~.app.Dashboard` computes everything once and hands it here
(:meth:`Audience.show`, :meth:`Audience.show_plots`, ...); this module reads no feed. The server
gets the same guards as the presenter's: :func:`~.security.guard_handshake` (pages only for the
host names it answers on, websockets only from its own page) and :func:`~.security.lock_down`
(with no control on the page, no control update can reach anything).
"""

from __future__ import annotations

import contextlib
import io

from . import security
from .panels import InstrumentsPanel, PlotPanel, _put
from .scene import Scene
from .timeline_view import fmt_time
from .view import Display, ViewModel

AUDIENCE_WIDTH = 400  # px, the right panel


def parse_host_port(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::]:8081`` for IPv6, ``:8081`` for every interface) -> (host, port)."""
    from ..errors import UserError

    text = (text or "").strip()
    host, sep, port = text.rpartition(":")
    if not sep:
        raise UserError(f"--audience {text!r}: give HOST:PORT (e.g. 0.0.0.0:8081)")
    host = host.strip("[]") or "0.0.0.0"
    try:
        n = int(port)
    except ValueError:
        raise UserError(f"--audience {text!r}: {port!r} is not a port number") from None
    if not 0 <= n <= 65535:
        raise UserError(f"--audience {text!r}: not a port number (0 to 65535)")
    return host, n


def progress_html(t: float, duration: float) -> str:
    """Where the replay is: a bar and the time (read-only; the presenter moves it)."""
    frac = 0.0 if not duration > 0 else min(max(t / duration, 0.0), 1.0)
    return (
        f'<div id="audience-timeline" style="font:15px system-ui,sans-serif;'
        f'font-variant-numeric:tabular-nums">'
        f'<div style="height:12px;background:#e3e6ea;border-radius:6px;overflow:hidden;margin:4px 0">'
        f'<div style="height:100%;width:{frac * 100:.2f}%;background:#2855c8"></div></div>'
        f"<b>{fmt_time(t)}</b> / {fmt_time(duration)}</div>"
    )


class Audience:
    """The watch-only page on its own server."""

    def __init__(
        self, host: str, port: int, *, model: str = "aircraft", seekable: bool = False, allow_hosts=()
    ) -> None:
        import viser

        with contextlib.redirect_stdout(io.StringIO()):  # the dashboard prints both addresses itself
            self.server = viser.ViserServer(host=host, port=port, label="ahrs-viz (audience)", verbose=False)
        # the presenter's rules for who may load the page: the Host and Origin checks (security.py)
        self.handshake = security.guard_handshake(self.server, host, allow_hosts)
        self.host = host
        self.port = self.server.get_port()
        server = self.server
        gui = server.gui
        gui.configure_theme(show_share_button=False, control_width="large", dark_mode=False, brand_color=(40, 90, 200))
        gui.set_panel_label("ahrs-viz: watching")
        self.scene = Scene(server, model)
        self.instruments = InstrumentsPanel(server)
        gui.main_panel.dock_right()
        gui.main_panel.set_width(AUDIENCE_WIDTH)
        self.timeline_html = None
        if seekable:
            with gui.add_folder("Timeline", order=0):
                self.timeline_html = gui.add_html(progress_html(0.0, 0.0))
        tabs = gui.add_tab_group(order=1)
        self.plot_container = tabs.add_tab("Plots")
        self.plots = PlotPanel(gui, self.plot_container)
        with tabs.add_tab("Theory"):
            gui.add_markdown("The estimate three ways: the **DCM**, the **quaternion** and the **Euler angles**.")
            self.repr_html = gui.add_html("")
            with gui.add_folder("Drift correction"):
                self.drift_html = gui.add_html("")
            with gui.add_folder("Gimbal lock"):
                self.rig_html = gui.add_html("")
        self.guard = security.lock_down(server)

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "", "::") else self.host
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}/"

    def show(self, vm: ViewModel, html: dict, legend: str, names, show_ghosts: bool) -> None:
        with self.server.atomic():
            self.scene.update_ghosts(vm, names, show_ghosts)
            self.instruments.show(html, legend, vm.status_md)

    def show_plots(
        self, data: dict, display: Display, filter_name: str, names, window_s: float, representations: str, drift: str
    ) -> None:
        with self.server.atomic():
            self.plots.push(data, display, filter_name, names, window_s)
            _put(self.repr_html, representations)
            _put(self.drift_html, drift)

    def show_rig(self, show: bool, roll: float, pitch: float, yaw: float, html: str) -> None:
        with self.server.atomic():
            self.scene.show_rig(show, roll, pitch, yaw)
            _put(self.rig_html, html)

    def show_timeline(self, status_html: str, t: float, duration: float, strip_html: str = "") -> None:
        """The replay's time, a progress bar and the markers' strip (with the instant on it)."""
        if self.timeline_html is not None:
            _put(self.timeline_html, status_html + progress_html(t, duration) + strip_html)

    def stop(self) -> None:
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()
