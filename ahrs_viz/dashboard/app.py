"""The viser dashboard: 3D scene, instruments, plots, controls and the theory panel.

The browser is fed at fixed rates from what the dashboard's *feed* provides, whatever the sample
rate: the 3D pose up to :data:`~.pose.POSE_HZ` times a second as samples arrive (:mod:`.pose`),
instruments and status at :data:`REFRESH_HZ`, plots at :data:`PLOT_HZ`. The feed is a :class:`~ahrs_viz.pipeline.
Pipeline` (live, demo, replay); anything with the same few members can drive it (a replay
timeline): ``latest() -> Snapshot``, ``history`` (a RingBuffer with the pipeline's columns),
``filter_state()``, ``compare_names`` and the controls ``set_filter``, ``set_params``,
``set_compare`` and ``reset``.

Everything shown is computed by plain functions (:mod:`.view`, :mod:`.instruments`,
:mod:`.plots`, :mod:`.theory`) that the tests call without a browser. Display settings are shared
by every browser; each browser has its own camera (the presets apply to the one that clicked).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from pathlib import Path
from typing import cast

from .. import fusion
from ..errors import UserError
from ..pipeline import MAX_COMPARE
from . import calibration_mode, calibration_panel, plots, security, theory, track_panel
from .feed import Feed
from .panels import InstrumentsPanel, PlotPanel
from .pose import POSE_HZ, PoseFeed
from .scene import CAMERA_PRESETS, INITIAL_CAMERA, MODELS, Scene, camera_pose  # noqa: F401 (re-exported)
from .view import Display, ViewModel, legend_html, render_instruments, view_model

log = logging.getLogger(__name__)

REFRESH_HZ = 30.0  # instruments and status (the 3D pose: pose.POSE_HZ, as samples arrive)
PLOT_HZ = 10.0  # plots and the theory panel
MAX_ALIGN_WAIT = 0.02  # s: the refresh waits at most this long for a sample to follow (a slow source)
CONTROLS_WIDTH = 400  # px, the right panel

__all__ = ["Dashboard", "ViewModel", "camera_pose", "view_model"]


class Dashboard:
    """A viser server showing one feed (a :class:`~.feed.Feed`: a Pipeline, a replay's Player), with
    its controls; with ``audience=(host, port)`` a second, watch-only server mirrors it
    (:mod:`.audience`)."""

    def __init__(
        self,
        pipeline: Feed,
        host: str = "127.0.0.1",
        port: int = 8080,
        refresh_hz: float = REFRESH_HZ,
        plot_hz: float = PLOT_HZ,
        *,
        model: str = "aircraft",
        declination_deg: float | None = None,
        plot_window_s: float = 20.0,
        folders=(),
        location=None,
        profile_path: str | None = None,
        profile_folders=(),
        pose_hz: float = POSE_HZ,
        audience: tuple[str, int] | None = None,
        allow_hosts=(),
    ) -> None:
        import viser

        self.pipeline = pipeline
        self.requested_port = port
        self.server = viser.ViserServer(host=host, port=port, label="ahrs-viz", verbose=False)
        # other sites' pages and rebound names are refused before they reach viser (security.py)
        self.handshake = security.guard_handshake(self.server, host, allow_hosts)
        self.host = host
        self.port = self.server.get_port()
        self.refresh_hz = float(refresh_hz)
        self.plot_hz = float(plot_hz)
        self.updates = 0  # refreshes pushed (3D pose + instruments)
        self.plot_updates = 0
        self.location = location  # ahrs_viz.earth.Location, when configured (--location)
        self.display = Display(
            declination_deg=declination_deg, expected_field=None if location is None else location.magnetic_field()
        )
        self.model = model if model in MODELS else MODELS[0]
        self.plot_window_s = float(plot_window_s)
        self.last_vm: ViewModel | None = None
        self.last_snapshot = None  # the snapshot the last refresh showed (latency measurements)
        self.last_html: dict[str, str] = {}
        self._lock = threading.RLock()  # display settings and GUI rebuilds (callbacks run in viser's threads)
        self._cameras: dict[int, str] = {}  # client id -> camera preset
        self._chase_heading: dict[int, float] = {}
        self._param_handles: list = []
        self._stop = threading.Event()
        self.audience = None  # the watch-only page (audience.py), made after this page
        # the calibration tab saves into profiles only inside these folders (calibration_mode.py)
        self._profile_folders = calibration_mode.profile_folders(
            tuple(profile_folders) + (() if profile_path is None else (str(Path(profile_path).parent),))
        )
        self._profile_path = profile_path or "my-board.yaml"
        self._build()
        self.pose = PoseFeed(self.server, self.body, self.display, pose_hz)
        if audience is not None:
            from .audience import Audience

            self.audience = Audience(
                audience[0],
                audience[1],
                model=self.model,
                seekable=bool(getattr(pipeline, "seekable", False)),
                allow_hosts=allow_hosts,
            )
            self.audience_pose = PoseFeed(self.audience.server, self.audience.scene.body, self.display, pose_hz)
            self._update_rig()
        self.timeline = None
        # Further panels (a GPS track panel...): objects with refresh() (with the instruments) and/or
        # refresh_slow() (with the plots); given this dashboard, they use only server, pipeline, model.
        self.panels: list = []
        if getattr(pipeline, "seekable", False):  # a replay: the timeline panel and the recordings browser
            from ..replay.player import Player
            from .timeline import Timeline

            # (cast: the one seekable feed is a replay's Player)
            self.timeline = Timeline(self, cast(Player, pipeline), folders)
        self._thread = threading.Thread(target=self._refresh_loop, name="ahrs-viz-dashboard", daemon=True)

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        if ":" in host:
            host = f"[{host}]"
        return f"http://{host}:{self.port}/"

    # ------------------------------------------------------------------ building

    def _build(self) -> None:
        server = self.server
        server.gui.configure_theme(
            show_share_button=False, control_width="large", dark_mode=False, brand_color=(40, 90, 200)
        )
        server.gui.set_panel_label("ahrs-viz")
        self.scene = Scene(server, self.model)
        self._build_instruments()
        self._build_main_panel()
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)
        self.guard = security.lock_down(server)  # browsers: watch and use the controls, nothing else

    def _build_instruments(self) -> None:
        self.instruments = InstrumentsPanel(self.server)
        self.left = self.instruments.panel
        self.instruments_html = self.instruments.instruments_html
        self.flags_html = self.instruments.flags_html
        self.legend_html = self.instruments.legend_html
        self.status_md = self.instruments.status_md

    # the scene's nodes, under the names the tests and panels know
    body = property(lambda self: self.scene.body)
    models = property(lambda self: self.scene.models)
    _ghosts = property(lambda self: self.scene.ghosts)

    def _build_main_panel(self) -> None:
        gui = self.server.gui
        gui.main_panel.dock_right()
        gui.main_panel.set_width(CONTROLS_WIDTH)
        tabs = gui.add_tab_group()
        self.plot_container = tabs.add_tab("Plots")
        with self.plot_container:
            self.window_slider = gui.add_slider(
                "window (s)",
                2,
                max(5, int(self._history_seconds())),
                1,
                int(min(self.plot_window_s, self._history_seconds())),
                hint="how far back the plots reach",
            )
            self.window_slider.on_update(lambda _: setattr(self, "plot_window_s", float(self.window_slider.value)))
        self.plots = PlotPanel(gui, self.plot_container)
        self.plot_handles = self.plots.handles
        with tabs.add_tab("Controls"):
            self._build_controls()
        with tabs.add_tab("Theory"):
            self._build_theory()
        with tabs.add_tab("Calibrate"):
            self.calib = calibration_panel.CalibrationPanel(self, self._profile_folders, self._profile_path)

    def _history_seconds(self) -> float:
        h = self.pipeline.history
        return max(2.0, h.capacity / 300.0)

    # ------------------------------------------------------------------ controls

    def _build_controls(self) -> None:
        gui = self.server.gui
        with gui.add_folder("Filter"):
            names = list(fusion.FILTERS)
            self.filter_dd = gui.add_dropdown(
                "filter",
                names,
                initial_value=self.pipeline.filter_name,
                hint="switch the fusion filter live; it starts from the current attitude",
            )
            self.filter_dd.on_update(self._on_filter)
            self.filter_desc = gui.add_markdown("")
            self.use_mag = gui.add_checkbox(
                "9-axis (magnetometer)", True, hint="off: 6-axis, gyro and accelerometer only; the heading drifts"
            )
            self.use_mag.on_update(self._on_use_mag)
            self.reset_btn = gui.add_button("reset filter", hint="forget the state; start from the next sample")
            self.reset_btn.on_click(lambda _: self.pipeline.reset())
            self.params_folder = gui.add_folder("parameters")
        with gui.add_folder("Compare (ghosts)"):
            gui.add_markdown(
                f"Run other filters beside the main one (up to {MAX_COMPARE}); each is a "
                "translucent ghost in its own colour. The truth and the device's own "
                "attitude are ghosts whenever the source has them."
            )
            self.compare_boxes = {}
            for name in fusion.FILTERS:
                cb = gui.add_checkbox(name, name in self.pipeline.compare_names)
                cb.on_update(self._on_compare)
                self.compare_boxes[name] = cb
            self.show_ghosts = gui.add_checkbox("show ghosts", True)
        with gui.add_folder("Display"):
            self.camera_bg = gui.add_button_group(
                "camera", CAMERA_PRESETS, hint="for this browser only: chase follows the heading"
            )
            self.camera_bg.on_click(self._on_camera)
            self.model_dd = gui.add_dropdown("model", MODELS, initial_value=self.model)
            self.model_dd.on_update(lambda _: self._set_model(self.model_dd.value))
            self.units_dd = gui.add_dropdown("angles", ("degrees", "radians"), initial_value="degrees")
            self.units_dd.on_update(
                lambda _: self._set_display(units="rad" if self.units_dd.value == "radians" else "deg")
            )
            self.frame_dd = gui.add_dropdown(
                "frame",
                ("NED", "ENU"),
                initial_value="NED",
                hint="NED earth with FRD body axes, or ENU earth with FLU body axes",
            )
            self.frame_dd.on_update(lambda _: self._set_display(frame=self.frame_dd.value))
            self.tare_bg = gui.add_button_group(
                "tare",
                ("level", "zero heading", "clear"),
                hint="display only: level takes the current tilt as level; zero "
                "heading makes the current heading read 0",
            )
            self.tare_bg.on_click(lambda e: self._tare(e.target.value))
            decl = self.display.declination_deg
            self.decl_known = gui.add_checkbox(
                "declination known", decl is not None, hint="show the true heading beside the magnetic one"
            )
            self.decl = gui.add_number(
                "declination (° east)", 0.0 if decl is None else float(decl), min=-180.0, max=180.0, step=0.1
            )
            self.decl_known.on_update(self._on_declination)
            self.decl.on_update(self._on_declination)
            loc = self.location
            self.lat = gui.add_number(
                "latitude (°)", 0.0 if loc is None else loc.lat_deg, min=-90.0, max=90.0, step=0.01
            )
            self.lon = gui.add_number(
                "longitude (° east)", 0.0 if loc is None else loc.lon_deg, min=-180.0, max=360.0, step=0.01
            )
            self.wmm_btn = gui.add_button(
                "declination from the World Magnetic Model", hint="the WMM's declination at that place today"
            )
            self.wmm_btn.on_click(self._on_wmm)
        self._rebuild_params()

    def _on_filter(self, event) -> None:
        name = self.filter_dd.value
        if name == (getattr(self.pipeline, "switching", None) or self.pipeline.filter_name):
            return
        self.pipeline.set_filter(name)  # a replay's returns at once: its timeline rebuilds the sliders later
        if getattr(self.pipeline, "switching", None) is None:
            self._rebuild_params()

    def _rebuild_params(self) -> None:
        """Sliders for the selected filter's parameters, from its metadata (any registered filter)."""
        with self._lock:
            for h in self._param_handles:
                h.remove()
            self._param_handles = []
            cls = fusion.filter_class(self.pipeline.filter_name)
            current = self.pipeline.filter_state()["params"]
            self.filter_desc.content = f"*{cls.description}*"
            has_mag = any(p["name"] == "use_mag" for p in fusion.describe_params(cls.Params))
            self.use_mag.disabled = not has_mag
            self.use_mag.value = bool(getattr(current, "use_mag", False))  # type: ignore[misc]  # viser 1.1: the setter is apart from the getter, so mypy sees it read-only
            for name, cb in self.compare_boxes.items():
                cb.disabled = name == self.pipeline.filter_name
            gui = self.server.gui
            with self.params_folder:
                for p in fusion.describe_params(cls.Params):
                    if p["name"] == "use_mag":
                        continue
                    self._param_handles.append(self._param_widget(gui, p, getattr(current, p["name"])))
                reset = gui.add_button("defaults", hint="this filter's default parameters")

                def defaults(_) -> None:
                    self.pipeline.set_filter(self.pipeline.filter_name)
                    self._rebuild_params()

                reset.on_click(defaults)
                self._param_handles.append(reset)

    def _param_widget(self, gui, p: dict, value):
        label = f"{p['name']} ({p['unit']})" if p["unit"] else p["name"]
        hint = p["doc"] or None
        name = p["name"]
        if isinstance(value, bool):
            h = gui.add_checkbox(label, value, hint=hint)
        else:
            lo, hi = p["range"] or (None, None)
            if lo is not None and hi is not None and hi > lo:
                step = _nice_step((hi - lo) / 200.0)
                h = gui.add_slider(label, lo, hi, step, min(max(float(value), lo), hi), hint=hint)
            else:
                h = gui.add_number(label, float(value), hint=hint)

        def changed(_event, h=h, name=name):
            try:
                self.pipeline.set_params(**{name: type(value)(h.value)})
            except (TypeError, ValueError, UserError) as e:
                log.warning("parameter %s: %s", name, e)

        h.on_update(changed)
        return h

    def _on_use_mag(self, _event) -> None:
        if not self.use_mag.disabled:
            self.pipeline.set_params(use_mag=bool(self.use_mag.value))

    def _on_compare(self, event) -> None:
        if event.client is None:  # set by the server to show the feed's state (a replay's --compare)
            return
        names = [n for n, cb in self.compare_boxes.items() if cb.value and n != self.pipeline.filter_name]
        try:
            self.pipeline.set_compare(names)
        except UserError as e:
            event.target.value = False
            if event.client is not None:
                event.client.add_notification("compare mode", str(e), color="red")

    def _on_camera(self, event) -> None:
        client = event.client
        if client is None:
            return
        preset = event.target.value
        self._cameras[client.client_id] = preset
        self._chase_heading.pop(client.client_id, None)
        if preset != "free":
            heading = self.last_vm.heading_deg if self.last_vm else 0.0
            self._apply_camera(client, preset, heading)

    def _apply_camera(self, client, preset: str, heading: float) -> None:
        pos, look, up = camera_pose(preset, heading)
        with client.atomic():
            client.camera.up_direction = up
            client.camera.position = pos
            client.camera.look_at = look

    def _set_model(self, name: str) -> None:
        with self._lock:
            self.model = name
            for sc in self._scenes():
                sc.set_model(name)

    def _scenes(self) -> list[Scene]:
        return [self.scene] + ([] if self.audience is None else [self.audience.scene])

    def _set_display(self, **changes) -> None:
        with self._lock:
            for k, v in changes.items():
                setattr(self.display, k, v)
            for sc in self._scenes():
                sc.set_frame(self.display.frame)
            self.plots.forget()  # series labels change with the frame and the unit
            if self.audience is not None:
                self.audience.plots.forget()
        self._update_rig()  # its text follows the unit

    def _tare(self, what: str) -> None:
        s = self.pipeline.latest()
        q = s.q
        with self._lock:
            if what == "level":
                self.display.level(q)
            elif what == "zero heading":
                self.display.zero_heading(q)
            else:
                self.display.clear_tare()
            self.pose.refresh(q, s.samples, force=True)
            if self.audience is not None:
                self.audience_pose.refresh(q, s.samples, force=True)

    def _on_declination(self, _event) -> None:
        with self._lock:
            self.display.declination_deg = float(self.decl.value) if self.decl_known.value else None

    def _on_wmm(self, event) -> None:
        from ..earth import magnetic_field

        try:
            loc = self.location
            field = magnetic_field(
                float(self.lat.value),
                float(self.lon.value),
                0.0 if loc is None else loc.alt_m,
                None if loc is None else loc.date,
            )
        except UserError as e:
            if event.client is not None:
                event.client.add_notification("declination", str(e), color="red")
            return
        self.decl.value = round(field.declination_deg, 2)  # type: ignore[misc]  # viser 1.1: the setter is apart from the getter, so mypy sees it read-only
        self.decl_known.value = True  # type: ignore[misc]  # viser 1.1: the setter is apart from the getter, so mypy sees it read-only
        self._on_declination(None)
        if event.client is not None and not field.declination_reliable:
            event.client.add_notification(
                "declination",
                "near a magnetic pole: the compass and the declination cannot be trusted here",
                color="yellow",
            )

    # ------------------------------------------------------------------ theory

    def _build_theory(self) -> None:
        gui = self.server.gui
        gui.add_markdown(
            "The estimate three ways: the **DCM**, the **quaternion** and the **Euler angles** "
            "(seed §2.4, eq. 3.26–3.28), live."
        )
        self.repr_html = gui.add_html("")
        with gui.add_folder("Drift correction (the main filter)"):
            self.drift_html = gui.add_html("")
        with gui.add_folder("GPS track: position Kalman filter"):
            self.track_panel = track_panel.TrackPanel(gui)
        with gui.add_folder("Gimbal lock"):
            gui.add_markdown(
                "Euler angles as three nested rings (shown in the model's place): yaw turns the "
                "blue ring about *down*, pitch the green ring, roll the red ring. At pitch ±90° the "
                "red and blue axes line up: gimbal lock."
            )
            self.rig_show = gui.add_checkbox("show the rig", False)
            self.rig_roll_s = gui.add_slider("rig roll φ (°)", -180, 180, 1, 30)
            self.rig_pitch_s = gui.add_slider("rig pitch θ (°)", -90, 90, 1, 60)
            self.rig_yaw_s = gui.add_slider("rig yaw ψ (°)", -180, 180, 1, 20)
            self.rig_follow = gui.add_checkbox("follow the estimate", False)
            self.rig_html = gui.add_html("")
            for h in (self.rig_show, self.rig_roll_s, self.rig_pitch_s, self.rig_yaw_s):
                h.on_update(lambda _: self._update_rig())
        self._update_rig()

    def _update_rig(self, euler_deg=None) -> None:
        if euler_deg is None:
            euler_deg = (self.rig_roll_s.value, self.rig_pitch_s.value, self.rig_yaw_s.value)
        r, p, y = (math.radians(float(a)) for a in euler_deg)
        show = bool(self.rig_show.value)
        html = theory.gimbal_html(r, p, y, self.display.units)
        with self.server.atomic():
            self.scene.show_rig(show, r, p, y)
            if self.rig_html.content != html:
                self.rig_html.content = html
        if self.audience is not None:
            self.audience.show_rig(show, r, p, y, html)

    # ------------------------------------------------------------------ clients

    def _on_connect(self, client) -> None:
        self._cameras[client.client_id] = "free"

    def _on_disconnect(self, client) -> None:
        self._cameras.pop(client.client_id, None)
        self._chase_heading.pop(client.client_id, None)

    # ------------------------------------------------------------------ running

    def start(self) -> Dashboard:
        if hasattr(self.pipeline, "add_listener"):  # a live feed: the pose follows each sample
            for pose in self._poses():
                self.pipeline.add_listener(pose)
                pose.attached = True
        self._thread.start()
        return self

    def _poses(self) -> list[PoseFeed]:
        return [self.pose] + ([] if self.audience is None else [self.audience_pose])

    def stop(self) -> None:
        if hasattr(self.pipeline, "remove_listener"):
            for pose in self._poses():
                self.pipeline.remove_listener(pose)
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self.server.stop()
        if self.audience is not None:
            self.audience.stop()

    def refresh(self) -> ViewModel:
        """Push the newest snapshot to every browser: 3D pose, ghosts, instruments, status."""
        s = self.pipeline.latest()
        with self._lock:
            vm = view_model(s, self.display)
            html = render_instruments(vm)
            legend = self._legend(vm)
            show_ghosts = bool(self.show_ghosts.value)
            names = self.pipeline.compare_names
            for pose in self._poses():
                pose.refresh(s.q, s.samples)  # when the feed is idle; else it is on screen already
            with self.server.atomic():
                self.scene.update_ghosts(vm, names, show_ghosts)
                self.instruments.show(html, legend, vm.status_md)
                if self.rig_follow.value:
                    self._update_rig((vm.roll_deg, vm.pitch_deg, vm.yaw_deg))
            if self.audience is not None:
                self.audience.show(vm, html, legend, names, show_ghosts)
            self._update_cameras(vm)
        if self.timeline is not None:
            self.timeline.refresh()
            if self.audience is not None:
                tl = self.timeline
                self.audience.show_timeline(
                    tl.status_html.content, tl.player.position(), tl.player.session.duration, tl.strip_html.content
                )
        for panel in self.panels:
            if hasattr(panel, "refresh"):
                panel.refresh()
        self.last_vm, self.last_html, self.last_snapshot = vm, html, s
        self.updates += 1
        return vm

    def _legend(self, vm: ViewModel) -> str:
        names = self.pipeline.compare_names
        colors = {n: plots.hex_color(plots.ghost_color(n, names)) for n in vm.ghosts}
        if not self.show_ghosts.value:
            vm = dataclasses.replace(vm, ghosts={})
        return legend_html(vm, colors)

    def _update_cameras(self, vm: ViewModel) -> None:
        clients = self.server.get_clients()
        for cid, preset in list(self._cameras.items()):
            if preset != "chase" or cid not in clients:
                continue
            last = self._chase_heading.get(cid)
            if last is not None and abs((vm.heading_deg - last + 180) % 360 - 180) < 0.5:
                continue
            self._chase_heading[cid] = vm.heading_deg
            self._apply_camera(clients[cid], "chase", vm.heading_deg)

    def refresh_plots(self) -> dict:
        """Push the plots and the theory panel (the slower refresh)."""
        p = self.pipeline
        with self._lock:
            display = Display(
                units=self.display.units,
                frame=self.display.frame,
                tare_body=self.display.tare_body.copy(),
                tare_earth=self.display.tare_earth.copy(),
            )
        s = p.latest()
        h = plots.window_rows(p.history, self.plot_window_s, s.rate_hz or 100.0)
        names = p.compare_names
        data = plots.plot_data(h, display, names)
        q = display.in_frame(display.apply(s.q))
        gyr = None if s.gyr is None else display.vector_in_frame(s.gyr)
        rep = theory.representations_html(q, gyr, display.units, display.frame)
        drift = theory.drift_html(p.filter_state(), display.units)
        with self.server.atomic():
            self.plots.push(data, display, s.filter_name, names, self.plot_window_s)
            if rep != self.repr_html.content:
                self.repr_html.content = rep
            if drift != self.drift_html.content:
                self.drift_html.content = drift
            self.track_panel.refresh(getattr(p, "source", p), s.t)  # a live pipeline or a replay player
        if self.audience is not None:
            self.audience.show_plots(data, display, s.filter_name, names, self.plot_window_s, rep, drift)
        self.calib.refresh(time.monotonic())
        if self.timeline is not None:
            self.timeline.refresh_slow()
        for panel in self.panels:
            if hasattr(panel, "refresh_slow"):
                panel.refresh_slow()
        self.plot_updates += 1
        return data

    def _refresh_loop(self) -> None:
        period = 1.0 / self.refresh_hz
        plot_every = max(1, round(self.refresh_hz / self.plot_hz))
        tick = 0
        next_t = time.monotonic()
        while not self._stop.is_set():
            # Work just after a sample, in the quiet time before the next one: the refresh holds the
            # GIL for a few ms, which would otherwise delay the next line's pose (pose.py).
            self.pose.wait_after_sample(min(period, MAX_ALIGN_WAIT))
            try:
                self.refresh()
                if tick % plot_every == 0:
                    self.refresh_plots()
            except Exception:  # a view must never take the server down
                log.exception("dashboard refresh failed")
            tick += 1
            next_t += period
            delay = next_t - time.monotonic()
            if delay < 0:
                next_t = time.monotonic()
                delay = 0
            self._stop.wait(delay)


def _nice_step(x: float) -> float:
    """1, 2 or 5 times a power of ten, at most ``x``."""
    if not x > 0:
        return 0.01
    e = math.floor(math.log10(x))
    for m in (5, 2, 1):
        if m * 10**e <= x:
            return m * 10**e
    return 10**e
