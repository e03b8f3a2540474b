"""The panels both pages show, the presenter's dashboard and the audience's (:mod:`.audience`): the
instruments and the plots, built on any viser server and told what to show. They read no feed and
hold no control; what they show is computed by :mod:`.view` and :mod:`.plots`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from . import plots
from .scene import PHONE_WIDTH
from .view import Display

if TYPE_CHECKING:
    import viser  # (the handles' types; the module itself is imported by the server)

INSTRUMENTS_WIDTH = 400  # px, the left panel
# viser's phone layout: one bottom sheet holding the main panel's content first and the other panels
# after it, collapsed. A phone gets the instruments at the top of that sheet instead (its own copy,
# in that client's GUI), right under the 3D view.
PLOT_HEIGHT = 150
PLOT_TITLES = {
    "attitude": "attitude",
    "gyro": "gyroscope",
    "accel": "accelerometer (specific force)",
    "mag": "magnetometer",
    "error": "error against the reference (°)",
}
# Sizes for a projector: read from the back of a room at 1280×720 (the browser tests check them)
PLOT_CSS = (
    "<style>.uplot .u-legend{font-size:14px!important}.uplot .u-title{font-size:15px!important}"
    ".uplot .u-legend th{font-weight:600}</style>"
)


def instruments_page(html: dict) -> str:
    """The instruments' grid: the attitude indicator and the compass, then the three dials."""
    if not html:
        return '<div style="height:360px"></div>'
    return (
        '<div style="display:grid;grid-template-columns:1fr 1fr;gap:6px">'
        f"<div>{html['adi']}</div><div>{html['compass']}</div></div>"
        '<div style="display:grid;grid-template-columns:1fr 1fr 1fr;gap:6px;margin-top:6px">'
        f"<div>{html['roll']}</div><div>{html['pitch']}</div><div>{html['yaw']}</div></div>"
    )


def _put(handle, content: str) -> None:
    if handle.content != content:  # viser would send it again otherwise
        handle.content = content


class InstrumentsPanel:
    """The left panel: instruments, lamps, the ghosts' legend and the status table; on a phone, also
    the instruments at the top of viser's bottom sheet (:data:`PHONE_WIDTH`)."""

    def __init__(self, server, width: float = INSTRUMENTS_WIDTH, order: float = 0.0) -> None:
        gui = server.gui
        self._phones: dict[int, object] = {}  # client id -> that phone's own instruments html
        self._page = instruments_page({})
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(lambda client: self._phones.pop(client.client_id, None))
        self.panel = gui.add_panel(order=order)
        with self.panel.add_tab("Instruments"):
            self.instruments_html = gui.add_html(instruments_page({}))
            self.flags_html = gui.add_html("")
            self.legend_html = gui.add_html("")
            self.status_md = gui.add_markdown("starting…")
        self.panel.dock_left()
        self.panel.set_width(width)

    def _on_connect(self, client) -> None:
        if 0 < client.camera.image_width < PHONE_WIDTH:
            self._phones[client.client_id] = client.gui.add_html(self._page, order=-1000.0)

    def show(self, html: dict, legend: str, status_md: str) -> None:
        self._page = instruments_page(html)
        _put(self.instruments_html, self._page)
        for h in list(self._phones.values()):
            _put(h, self._page)
        _put(self.flags_html, html["flags"])
        _put(self.legend_html, legend)
        _put(self.status_md, status_md)


class PlotPanel:
    """The plots, one uPlot per kind, in ``container`` (a tab). A plot is remade only when its series'
    labels, the window or the fixed y range change (the unit, the frame); else only its data moves."""

    def __init__(self, gui, container) -> None:
        self.gui = gui
        self.container = container
        self.handles: dict[str, viser.GuiUplotHandle] = {}
        self.keys: dict[str, tuple] = {}
        with container:
            gui.add_html(PLOT_CSS)

    def forget(self) -> None:
        """The labels change (a unit or frame): remake every plot on the next push."""
        self.keys.clear()

    def push(self, data: dict, display: Display, filter_name: str, names, window_s: float) -> None:
        import viser.uplot as up

        labels = plots.axis_labels(display)
        if "error" in data:
            has_dev = len(data["error"]) - 1 > 3 + len(names)
            labels["error"] = plots.error_series_labels(filter_name, names, has_dev)
        for order, key in enumerate(("attitude", "error", "gyro", "accel", "mag")):
            handle = self.handles.get(key)
            if key not in data:
                if handle is not None:
                    handle.visible = False
                continue
            y_range = plots.y_range(key, display)
            series_key = (tuple(labels[key]), window_s, y_range)
            if handle is not None and self.keys.get(key) != series_key:
                handle.remove()
                handle = None
            if handle is None:
                series = (
                    up.Series(label="t (s)"),
                    *[up.Series(label=lab, stroke=col, width=1.5) for lab, col in labels[key]],
                )
                with self.container:
                    handle = self.gui.add_uplot(
                        data[key],
                        series,
                        title=PLOT_TITLES[key],
                        height=PLOT_HEIGHT,
                        order=1e6 + order,
                        # A fixed x range: the window slides under it (the client's own x auto-scaling
                        # is meant for zooming into growing data, not for a rolling window).
                        scales={
                            "x": up.Scale(time=False, auto=False, range=(-window_s, 0.0)),
                            **({} if y_range is None else {"y": up.Scale(auto=False, range=y_range)}),
                        },
                        axes=plots.uplot_axes(y_range, display),
                        padding=(10, 24, 0, 0) if y_range is not None else None,
                        # the legend names the series; with the cursor off its values would read "--"
                        legend=up.Legend(show=True, live=False),
                        cursor=up.Cursor(show=False),
                    )
                self.handles[key] = handle
                self.keys[key] = series_key
            else:
                handle.data = data[key]
                handle.visible = True
