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

import numpy as np

from .. import fusion
from .. import rotation as rot
from ..errors import UserError
from ..pipeline import MAX_COMPARE, Pipeline
from ..resources import data_file
from . import calibration_mode, plots, security, theory, track_panel
from .pose import POSE_HZ, PoseFeed
from .view import FRD_TO_FLU, Display, ViewModel, legend_html, render_instruments, view_model

log = logging.getLogger(__name__)

REFRESH_HZ = 30.0  # instruments and status (the 3D pose: pose.POSE_HZ, as samples arrive)
PLOT_HZ = 10.0  # plots and the theory panel
MAX_ALIGN_WAIT = 0.02  # s: the refresh waits at most this long for a sample to follow (a slow source)
MODELS = ("aircraft", "board")
CAMERA_PRESETS = ("chase", "top", "side", "free")
GHOST_OPACITY = 0.3
# Ghosts are drawn a little larger than the model, so one that agrees with the estimate still
# shows as a coloured skin around it instead of vanishing inside it.
GHOST_SCALE = 1.04
INSTRUMENTS_WIDTH = 420  # px, the left panel
CONTROLS_WIDTH = 420  # px, the right panel
# viser's world is z-up; our earth frame is NED. The /ned scene node turns NED into an
# east-north-up world (the same 180° rotation maps either way).
NED_IN_WORLD = tuple(rot.ENU_TO_NED)
GROUND_Z = -0.9  # the grid, below the model (world z is up)
INITIAL_CAMERA = ((-1.6, -2.2, 1.2), (0.0, 0.0, -0.15))  # position, look-at (world)

__all__ = ["Dashboard", "ViewModel", "camera_pose", "view_model"]


def camera_pose(preset: str, heading_deg: float = 0.0):
    """(position, look_at, up) in viser's world (x east, y north, z up) for a camera preset.

    chase: behind and above the model along its heading; top: from above, north up; side: from
    the east, looking west (north to the right, so a north-flying model has its nose on the right).
    """
    if preset == "top":
        return (0.0, 0.0, 4.6), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)
    if preset == "side":
        return (4.2, 0.0, 0.25), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    if preset == "chase":
        h = math.radians(heading_deg)
        fwd = np.array([math.sin(h), math.cos(h), 0.0])
        pos = -3.0 * fwd + np.array([0.0, 0.0, 1.1])
        return tuple(float(x) for x in pos), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    raise ValueError(f"unknown camera preset {preset!r}")


def _model_mesh(name: str):
    import trimesh

    m = trimesh.load(data_file("static", "models", f"{name}.glb"), force="mesh")
    return np.asarray(m.vertices, dtype=np.float32), np.asarray(m.faces, dtype=np.uint32)


def _circle(radius: float, normal: str, n: int = 64) -> np.ndarray:
    """Line segments (n, 2, 3) of a circle about the given axis."""
    a = np.linspace(0, 2 * np.pi, n + 1)
    c, s = radius * np.cos(a), radius * np.sin(a)
    z = np.zeros_like(a)
    pts = {"x": np.stack([z, c, s], 1), "y": np.stack([c, z, s], 1), "z": np.stack([c, s, z], 1)}[normal]
    return np.stack([pts[:-1], pts[1:]], axis=1)


class Dashboard:
    """A viser server showing one feed (normally a :class:`Pipeline`)."""

    def __init__(self, pipeline: Pipeline, host: str = "127.0.0.1", port: int = 8080,
                 refresh_hz: float = REFRESH_HZ, plot_hz: float = PLOT_HZ, *, model: str = "aircraft",
                 declination_deg: float | None = None, plot_window_s: float = 20.0, folders=(), location=None,
                 profile_path: str | None = None, profile_folders=(), pose_hz: float = POSE_HZ,
                 allow_hosts=()) -> None:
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
        self.display = Display(declination_deg=declination_deg,
                               expected_field=None if location is None else location.magnetic_field())
        self.model = model if model in MODELS else MODELS[0]
        self.plot_window_s = float(plot_window_s)
        self.last_vm: ViewModel | None = None
        self.last_snapshot = None  # the snapshot the last refresh showed (latency measurements)
        self.last_html: dict[str, str] = {}
        self._lock = threading.RLock()  # display settings and GUI rebuilds (callbacks run in viser's threads)
        self._cameras: dict[int, str] = {}  # client id -> camera preset
        self._chase_heading: dict[int, float] = {}
        self._ghosts: dict[str, object] = {}
        self._ghost_mesh = {}
        self._plot_keys: dict[str, tuple] = {}
        self._param_handles: list = []
        self._stop = threading.Event()
        # the calibration tab saves into profiles only inside these folders (calibration_mode.py)
        self._profile_folders = calibration_mode.profile_folders(
            tuple(profile_folders) + (() if profile_path is None else (str(Path(profile_path).parent),)))
        self._profile_path = profile_path or "my-board.yaml"
        self._build()
        self.pose = PoseFeed(self.server, self.body, self.display, pose_hz)
        self.timeline = None
        if getattr(pipeline, "seekable", False):  # a replay: the timeline panel and the recordings browser
            from .timeline import Timeline

            self.timeline = Timeline(self, pipeline, folders)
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
        server.gui.configure_theme(show_share_button=False, control_width="large", dark_mode=False,
                                   brand_color=(40, 90, 200))
        server.gui.set_panel_label("ahrs-viz")
        self._build_scene()
        self._build_instruments()
        self._build_main_panel()
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)
        self.guard = security.lock_down(server)  # browsers: watch and use the controls, nothing else

    def _build_scene(self) -> None:
        scene = self.server.scene
        scene.set_up_direction("+z")
        scene.configure_environment_map(None)  # plain lighting: nothing to load, nothing to distract
        scene.add_grid("/grid", width=8.0, height=8.0, cell_size=0.25, section_size=1.0, position=(0, 0, GROUND_Z))
        # Earth axes: NED (x north red, y east green, z down blue) or, in the ENU display, E/N/U.
        self.ned = scene.add_frame("/ned", show_axes=True, axes_length=1.6, axes_radius=0.008, wxyz=NED_IN_WORLD)
        self.earth_labels = {
            "NED": [scene.add_label(f"/ned/label_{t}", t, position=p, anchor="center-center")
                    for t, p in (("N", (1.72, 0, 0)), ("E", (0, 1.72, 0)), ("D", (0, 0, 1.72)))],
        }
        self.enu = scene.add_frame("/enu", show_axes=True, axes_length=1.6, axes_radius=0.008, visible=False)
        self.earth_labels["ENU"] = [scene.add_label(f"/enu/label_{t}", t, position=p, anchor="center-center")
                                    for t, p in (("E", (1.72, 0, 0)), ("N", (0, 1.72, 0)), ("U", (0, 0, 1.72)))]
        # The body: FRD axes (x red, y green, z blue), or FLU in the ENU display; the two models.
        self.body = scene.add_frame("/ned/body", show_axes=True, axes_length=1.0, axes_radius=0.018)
        self.body_labels = {"NED": [scene.add_label(f"/ned/body/label_{t.split()[0]}", t, position=p,
                                                    anchor="center-left")
                                    for t, p in (("x fwd", (1.05, 0, 0)), ("y right", (0, 1.05, 0)),
                                                 ("z down", (0, 0, 1.05)))]}
        self.flu = scene.add_frame("/ned/body/flu", show_axes=True, axes_length=1.0, axes_radius=0.018,
                                   wxyz=tuple(FRD_TO_FLU), visible=False)
        self.body_labels["ENU"] = [scene.add_label(f"/ned/body/flu/label_{t.split()[0]}", t, position=p,
                                                   anchor="center-left")
                                   for t, p in (("x fwd", (1.05, 0, 0)), ("y left", (0, 1.05, 0)),
                                                ("z up", (0, 0, 1.05)))]
        for lab in self.body_labels["ENU"] + self.earth_labels["ENU"]:
            lab.visible = False
        self.models = {}
        for name in MODELS:
            data = data_file("static", "models", f"{name}.glb").read_bytes()
            self.models[name] = scene.add_glb(f"/ned/body/{name}", data, visible=name == self.model)
        self._build_gimbal_rig()
        cam = self.server.initial_camera
        cam.position, cam.look_at = INITIAL_CAMERA
        cam.up = (0.0, 0.0, 1.0)

    def _build_gimbal_rig(self) -> None:
        """Three nested rings, the ZYX Euler angles made of metal: yaw (blue) about the earth's
        down axis, pitch (green) about the yaw ring's y, roll (red) about the pitch ring's x."""
        scene = self.server.scene
        self.rig = scene.add_frame("/gimbal", show_axes=False, wxyz=NED_IN_WORLD, visible=False)
        self.rig_yaw = scene.add_frame("/gimbal/yaw", show_axes=False)
        self.rig_pitch = scene.add_frame("/gimbal/yaw/pitch", show_axes=False)
        self.rig_roll = scene.add_frame("/gimbal/yaw/pitch/roll", show_axes=False)
        for node, radius, axis, color in (("/gimbal/yaw", 0.95, "z", (40, 80, 230)),
                                          ("/gimbal/yaw/pitch", 0.8, "y", (30, 170, 60)),
                                          ("/gimbal/yaw/pitch/roll", 0.65, "x", (220, 40, 40))):
            scene.add_line_segments(f"{node}/ring", _circle(radius, axis), color, thickness=4.0,
                                    thickness_units="screen")
            i = "xyz".index(axis)
            ax = np.zeros((1, 2, 3))
            ax[0, 0, i], ax[0, 1, i] = -radius - 0.25, radius + 0.25
            scene.add_line_segments(f"{node}/axle", ax, color, thickness=2.0, thickness_units="screen")
        scene.add_label("/gimbal/yaw/label", "yaw axis", position=(0, 0, -1.3), anchor="center-center")
        scene.add_label("/gimbal/yaw/pitch/roll/label", "roll axis", position=(1.0, 0, 0), anchor="center-left")
        scene.add_label("/gimbal/title", "gimbal rig (Euler ZYX)", position=(0, 0, 1.35), anchor="center-center")
        v, f = _model_mesh("aircraft")
        scene.add_mesh_simple("/gimbal/yaw/pitch/roll/aircraft", v * 0.45, f, color=(255, 176, 0))

    def _build_instruments(self) -> None:
        gui = self.server.gui
        self.left = gui.add_panel()
        with self.left.add_tab("Instruments"):
            self.instruments_html = gui.add_html(self._instruments_page({}))
            self.flags_html = gui.add_html("")
            self.legend_html = gui.add_html("")
            self.status_md = gui.add_markdown("starting…")
        self.left.dock_left()
        self.left.set_width(INSTRUMENTS_WIDTH)

    def _build_main_panel(self) -> None:
        gui = self.server.gui
        gui.main_panel.dock_right()
        gui.main_panel.set_width(CONTROLS_WIDTH)
        tabs = gui.add_tab_group()
        self.plot_container = tabs.add_tab("Plots")
        with self.plot_container:
            self.window_slider = gui.add_slider("window (s)", 2, max(5, int(self._history_seconds())), 1,
                                                int(min(self.plot_window_s, self._history_seconds())),
                                                hint="how far back the plots reach")
            self.window_slider.on_update(lambda _: setattr(self, "plot_window_s", float(self.window_slider.value)))
            self.plot_handles: dict[str, object] = {}
            self.plot_order: dict[str, float] = {}
        with tabs.add_tab("Controls"):
            self._build_controls()
        with tabs.add_tab("Theory"):
            self._build_theory()
        with tabs.add_tab("Calibrate"):
            self.calib = calibration_mode.CalibrationPanel(self, self._profile_folders, self._profile_path)

    def _history_seconds(self) -> float:
        h = self.pipeline.history
        return max(2.0, h.capacity / 300.0)

    # ------------------------------------------------------------------ controls

    def _build_controls(self) -> None:
        gui = self.server.gui
        with gui.add_folder("Filter"):
            names = list(fusion.FILTERS)
            self.filter_dd = gui.add_dropdown("filter", names, initial_value=self.pipeline.filter_name,
                                              hint="switch the fusion filter live; it starts from the current attitude")
            self.filter_dd.on_update(self._on_filter)
            self.filter_desc = gui.add_markdown("")
            self.use_mag = gui.add_checkbox("9-axis (magnetometer)", True,
                                            hint="off: 6-axis, gyro and accelerometer only; the heading drifts")
            self.use_mag.on_update(self._on_use_mag)
            self.reset_btn = gui.add_button("reset filter", hint="forget the state; start from the next sample")
            self.reset_btn.on_click(lambda _: self.pipeline.reset())
            self.params_folder = gui.add_folder("parameters")
        with gui.add_folder("Compare (ghosts)"):
            gui.add_markdown(f"Run other filters beside the main one (up to {MAX_COMPARE}); each is a "
                             "translucent ghost in its own colour. The truth and the device's own "
                             "attitude are ghosts whenever the source has them.")
            self.compare_boxes = {}
            for name in fusion.FILTERS:
                cb = gui.add_checkbox(name, name in self.pipeline.compare_names)
                cb.on_update(self._on_compare)
                self.compare_boxes[name] = cb
            self.show_ghosts = gui.add_checkbox("show ghosts", True)
        with gui.add_folder("Display"):
            self.camera_bg = gui.add_button_group("camera", CAMERA_PRESETS,
                                                  hint="for this browser only: chase follows the heading")
            self.camera_bg.on_click(self._on_camera)
            self.model_dd = gui.add_dropdown("model", MODELS, initial_value=self.model)
            self.model_dd.on_update(lambda _: self._set_model(self.model_dd.value))
            self.units_dd = gui.add_dropdown("angles", ("degrees", "radians"), initial_value="degrees")
            self.units_dd.on_update(lambda _: self._set_display(units="rad" if self.units_dd.value == "radians"
                                                                else "deg"))
            self.frame_dd = gui.add_dropdown("frame", ("NED", "ENU"), initial_value="NED",
                                             hint="NED earth with FRD body axes, or ENU earth with FLU body axes")
            self.frame_dd.on_update(lambda _: self._set_display(frame=self.frame_dd.value))
            self.tare_bg = gui.add_button_group("tare", ("level", "zero heading", "clear"),
                                                hint="display only: level takes the current tilt as level; zero "
                                                     "heading makes the current heading read 0")
            self.tare_bg.on_click(lambda e: self._tare(e.target.value))
            decl = self.display.declination_deg
            self.decl_known = gui.add_checkbox("declination known", decl is not None,
                                               hint="show the true heading beside the magnetic one")
            self.decl = gui.add_number("declination (° east)", 0.0 if decl is None else float(decl), min=-180.0,
                                       max=180.0, step=0.1)
            self.decl_known.on_update(self._on_declination)
            self.decl.on_update(self._on_declination)
            loc = self.location
            self.lat = gui.add_number("latitude (°)", 0.0 if loc is None else loc.lat_deg, min=-90.0, max=90.0,
                                      step=0.01)
            self.lon = gui.add_number("longitude (° east)", 0.0 if loc is None else loc.lon_deg, min=-180.0,
                                      max=360.0, step=0.01)
            self.wmm_btn = gui.add_button("declination from the World Magnetic Model",
                                          hint="the WMM's declination at that place today")
            self.wmm_btn.on_click(self._on_wmm)
        self._rebuild_params()

    def _on_filter(self, event) -> None:
        name = self.filter_dd.value
        if name == self.pipeline.filter_name:
            return
        self.pipeline.set_filter(name)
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
            self.use_mag.value = bool(getattr(current, "use_mag", False))
            for name, cb in self.compare_boxes.items():
                cb.disabled = name == self.pipeline.filter_name
            gui = self.server.gui
            with self.params_folder:
                for p in fusion.describe_params(cls.Params):
                    if p["name"] == "use_mag":
                        continue
                    self._param_handles.append(self._param_widget(gui, p, getattr(current, p["name"])))
                reset = gui.add_button("defaults", hint="this filter's default parameters")
                reset.on_click(lambda _: (self.pipeline.set_filter(self.pipeline.filter_name), self._rebuild_params()))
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
            for n, h in self.models.items():
                h.visible = n == name
            for g in list(self._ghosts):
                self._ghosts.pop(g).remove()

    def _set_display(self, **changes) -> None:
        with self._lock:
            for k, v in changes.items():
                setattr(self.display, k, v)
            enu = self.display.frame == "ENU"
            self.ned.show_axes = not enu
            self.enu.visible = enu
            self.body.show_axes = not enu
            self.flu.visible = enu
            for lab in self.earth_labels["NED"] + self.body_labels["NED"]:
                lab.visible = not enu
            for lab in self.earth_labels["ENU"] + self.body_labels["ENU"]:
                lab.visible = enu
            self._plot_keys.clear()  # series labels change with the frame and the unit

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

    def _on_declination(self, _event) -> None:
        with self._lock:
            self.display.declination_deg = float(self.decl.value) if self.decl_known.value else None

    def _on_wmm(self, event) -> None:
        from ..earth import magnetic_field

        try:
            loc = self.location
            field = magnetic_field(float(self.lat.value), float(self.lon.value), 0.0 if loc is None else loc.alt_m,
                                   None if loc is None else loc.date)
        except UserError as e:
            if event.client is not None:
                event.client.add_notification("declination", str(e), color="red")
            return
        self.decl.value = round(field.declination_deg, 2)
        self.decl_known.value = True
        self._on_declination(None)
        if event.client is not None and not field.declination_reliable:
            event.client.add_notification("declination", "near a magnetic pole: the compass and the "
                                          "declination cannot be trusted here", color="yellow")

    # ------------------------------------------------------------------ theory

    def _build_theory(self) -> None:
        gui = self.server.gui
        gui.add_markdown("The estimate three ways: the **DCM**, the **quaternion** and the **Euler angles** "
                         "(seed §2.4, eq. 3.26–3.28), live.")
        self.repr_html = gui.add_html("")
        with gui.add_folder("DCM filter: drift correction"):
            self.drift_html = gui.add_html("")
        with gui.add_folder("GPS track: position Kalman filter"):
            self.track_panel = track_panel.TrackPanel(gui)
        with gui.add_folder("Gimbal lock"):
            gui.add_markdown("Euler angles as three nested rings (shown in the model's place): yaw turns the "
                             "blue ring about *down*, pitch the green ring, roll the red ring. At pitch ±90° the "
                             "red and blue axes line up: gimbal lock.")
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
        with self.server.atomic():
            show = bool(self.rig_show.value)
            self.rig.visible = show
            self.body.visible = not show  # the rig takes the model's place while it is shown
            self.rig_yaw.wxyz = tuple(rot.euler_to_quat(0.0, 0.0, y))
            self.rig_pitch.wxyz = tuple(rot.euler_to_quat(0.0, p, 0.0))
            self.rig_roll.wxyz = tuple(rot.euler_to_quat(r, 0.0, 0.0))
            html = theory.gimbal_html(r, p, y)
            if self.rig_html.content != html:
                self.rig_html.content = html

    # ------------------------------------------------------------------ clients

    def _on_connect(self, client) -> None:
        self._cameras[client.client_id] = "free"

    def _on_disconnect(self, client) -> None:
        self._cameras.pop(client.client_id, None)
        self._chase_heading.pop(client.client_id, None)

    # ------------------------------------------------------------------ running

    def start(self) -> "Dashboard":
        if hasattr(self.pipeline, "add_listener"):  # a live feed: the pose follows each sample
            self.pipeline.add_listener(self.pose)
            self.pose.attached = True
        self._thread.start()
        return self

    def stop(self) -> None:
        if hasattr(self.pipeline, "remove_listener"):
            self.pipeline.remove_listener(self.pose)
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        self.server.stop()

    @staticmethod
    def _instruments_page(html: dict) -> str:
        if not html:
            return '<div style="height:360px"></div>'
        return ('<div style="display:grid;grid-template-columns:1fr 1fr;gap:6px">'
                f'<div>{html["adi"]}</div><div>{html["compass"]}</div></div>'
                '<div style="display:grid;grid-template-columns:1fr 1fr 1fr;gap:6px;margin-top:6px">'
                f'<div>{html["roll"]}</div><div>{html["pitch"]}</div><div>{html["yaw"]}</div></div>')

    def refresh(self) -> ViewModel:
        """Push the newest snapshot to every browser: 3D pose, ghosts, instruments, status."""
        s = self.pipeline.latest()
        with self._lock:
            vm = view_model(s, self.display)
            self.pose.refresh(s.q, s.samples)  # when the feed is idle; else it is on screen already
            html = render_instruments(vm)
            page = self._instruments_page(html)
            with self.server.atomic():
                self._update_ghosts(vm)
                if page != self.instruments_html.content:
                    self.instruments_html.content = page
                if html["flags"] != self.flags_html.content:
                    self.flags_html.content = html["flags"]
                legend = self._legend(vm)
                if legend != self.legend_html.content:
                    self.legend_html.content = legend
                if self.status_md.content != vm.status_md:
                    self.status_md.content = vm.status_md
                if self.rig_follow.value:
                    self._update_rig((vm.roll_deg, vm.pitch_deg, vm.yaw_deg))
            self._update_cameras(vm)
        if self.timeline is not None:
            self.timeline.refresh()
        self.last_vm, self.last_html, self.last_snapshot = vm, html, s
        self.updates += 1
        return vm

    def _legend(self, vm: ViewModel) -> str:
        names = self.pipeline.compare_names
        colors = {n: plots.hex_color(plots.ghost_color(n, names)) for n in vm.ghosts}
        if not self.show_ghosts.value:
            vm = dataclasses.replace(vm, ghosts={})
        return legend_html(vm, colors)

    def _update_ghosts(self, vm: ViewModel) -> None:
        show = bool(self.show_ghosts.value) and not self.rig_show.value
        names = self.pipeline.compare_names
        for name in list(self._ghosts):
            if name not in vm.ghosts:
                self._ghosts.pop(name).remove()
        for name, q in vm.ghosts.items():
            h = self._ghosts.get(name)
            if h is None:
                if self.model not in self._ghost_mesh:
                    self._ghost_mesh[self.model] = _model_mesh(self.model)
                v, f = self._ghost_mesh[self.model]
                h = self.server.scene.add_mesh_simple(f"/ned/ghost_{name}", v, f,
                                                      color=plots.ghost_color(name, names),
                                                      opacity=GHOST_OPACITY, scale=GHOST_SCALE, cast_shadow=False,
                                                      receive_shadow=False)
                self._ghosts[name] = h
            h.wxyz = tuple(float(x) for x in q)
            h.visible = show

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
            display = Display(units=self.display.units, frame=self.display.frame,
                              tare_body=self.display.tare_body.copy(), tare_earth=self.display.tare_earth.copy())
        s = p.latest()
        h = plots.window_rows(p.history, self.plot_window_s, s.rate_hz or 100.0)
        names = p.compare_names
        data = plots.plot_data(h, display, names)
        with self.server.atomic():
            self._push_plots(data, display, s.filter_name, names, h)
            q = display.in_frame(display.apply(s.q))
            gyr = None if s.gyr is None else display.vector_in_frame(s.gyr)
            rep = theory.representations_html(q, gyr, display.units, display.frame)
            if rep != self.repr_html.content:
                self.repr_html.content = rep
            drift = theory.drift_html(p.filter_state())
            if drift != self.drift_html.content:
                self.drift_html.content = drift
            self.track_panel.refresh(getattr(p, "source", p), s.t)  # a live pipeline or a replay player
        self.calib.refresh(time.monotonic())
        if self.timeline is not None:
            self.timeline.refresh_slow()
        self.plot_updates += 1
        return data

    def _push_plots(self, data: dict, display: Display, filter_name: str, names, h) -> None:
        import viser.uplot as up

        labels = plots.axis_labels(display)
        if "error" in data:
            has_dev = len(data["error"]) - 1 > 3 + len(names)
            labels["error"] = plots.error_series_labels(filter_name, names, has_dev)
        titles = {"attitude": "attitude", "gyro": "gyroscope", "accel": "accelerometer (specific force)",
                  "mag": "magnetometer", "error": "error against the reference (°)"}
        for order, key in enumerate(("attitude", "error", "gyro", "accel", "mag")):
            handle = self.plot_handles.get(key)
            if key not in data:
                if handle is not None:
                    handle.visible = False
                continue
            y_range = plots.y_range(key, display)
            series_key = (tuple(labels[key]), self.plot_window_s, y_range)
            if handle is not None and self._plot_keys.get(key) != series_key:
                handle.remove()
                handle = None
            series = (up.Series(label="t (s)"),
                      *[up.Series(label=lab, stroke=col, width=1.5) for lab, col in labels[key]])
            if handle is None:
                with self.plot_container:
                    handle = self.server.gui.add_uplot(
                        data[key], series, title=titles[key], height=150, order=1e6 + order,
                        # A fixed x range: the window slides under it (the client's own x auto-scaling
                        # is meant for zooming into growing data, not for a rolling window).
                        scales={"x": up.Scale(time=False, auto=False, range=(-self.plot_window_s, 0.0)),
                                **({} if y_range is None else {"y": up.Scale(auto=False, range=y_range)})},
                        # ticks every quarter turn; uPlot drops ticks closer than `space` px
                        axes=None if y_range is None else (
                            up.Axis(), up.Axis(incrs=(y_range[1] / 2, y_range[1]), space=16)),
                        padding=(10, 24, 0, 0) if y_range is not None else None,
                        legend=up.Legend(show=True),
                        cursor=up.Cursor(show=False))
                self.plot_handles[key] = handle
                self._plot_keys[key] = series_key
            else:
                handle.data = data[key]
                handle.visible = True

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
        if m * 10 ** e <= x:
            return m * 10 ** e
    return 10 ** e
