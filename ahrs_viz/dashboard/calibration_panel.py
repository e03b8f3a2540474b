"""The dashboard's Calibrate tab on viser: the mode buttons, the status, capture and save, and the 3D
nodes (the raw cloud and the fitted ellipsoid on the left, the corrected samples on the unit sphere
on the right, a ghost of the model in the accelerometer's next pose).

What it shows and does is computed by the plain Python of :mod:`.calibration_mode`
(:class:`~.calibration_mode.CalibrationModel`); this module only moves it to the browsers.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .. import rotation as rot
from ..errors import UserError
from ..sensors import calibration as cal
from .calibration_mode import (
    MODES,
    CalibrationModel,
    MagScene,
    accel_status_html,
    feed_stage,
    mag_scene,
    mag_status_html,
    pose_attitude,
)
from .scene import model_mesh
from .view import md_cell

if TYPE_CHECKING:
    import viser  # (the handles' types; the module itself is imported by the server)

RAW_ANCHOR = (-2.1, 0.0, 0.0)  # world positions (x east) of the raw cloud and the corrected sphere
CORRECTED_ANCHOR = (2.1, 0.0, 0.0)
RAW_COLOR = (40, 90, 200)
MISSING_COLOR = (150, 150, 150)
FIT_COLOR = (235, 140, 20)
CORRECTED_COLOR = (30, 160, 80)
WIRE_COLOR = (185, 190, 198)
POSE_GHOST_COLOR = (255, 120, 0)


class CalibrationPanel:
    """The Calibrate tab and its 3D nodes, on a :class:`~ahrs_viz.dashboard.app.Dashboard`."""

    def __init__(self, dash, folders=(".",), default_path: str = "my-board.yaml") -> None:
        self.dash = dash
        feed = dash.pipeline
        self.model = CalibrationModel(lambda: feed_stage(feed)[0], folders, default_path, live=feed_stage(feed)[1])
        gui, scene = dash.server.gui, dash.server.scene
        gui.add_markdown(
            "Calibrate the magnetometer (hard and soft iron) or the accelerometer (six still poses) "
            "from the live samples, then save into a device profile (docs/calibration.md)."
        )
        self.mode_bg = gui.add_button_group("mode", MODES, hint="off: the normal view")
        self.mode_bg.on_click(lambda e: self._set_mode(e.target.value, e.client))
        self.mode_md = gui.add_markdown("**off**")
        self.status_html = gui.add_html("")
        # Both hands are on the device: each new pose is taken once it has been still for a second.
        self.model.accel.auto = True
        self.auto_cb = gui.add_checkbox(
            "capture each pose when still",
            True,
            visible=False,
            hint="take each new pose as soon as it has been still for a second; off: press capture",
        )
        self.auto_cb.on_update(lambda _: setattr(self.model.accel, "auto", bool(self.auto_cb.value)))
        self.capture_btn = gui.add_button("capture this pose", visible=False, disabled=True)
        self.capture_btn.on_click(self._on_capture)
        self.restart_btn = gui.add_button("start again", visible=False)
        self.restart_btn.on_click(lambda _: self.model.restart())
        with gui.add_folder("save to a profile"):
            self.path_txt = gui.add_text(
                "profile file",
                default_path,
                hint="a .yaml file in the current folder (or a configured one); other keys in it are kept",
            )
            self.save_mag_btn = gui.add_button("save magnetometer calibration", disabled=True)
            self.save_mag_btn.on_click(lambda e: self._save("mag", e.client))
            self.save_acc_btn = gui.add_button("save accelerometer calibration", disabled=True)
            self.save_acc_btn.on_click(lambda e: self._save("accel", e.client))
            self.save_gyro_btn = gui.add_button("save gyro bias learnt at rest", disabled=True)
            self.save_gyro_btn.on_click(lambda e: self._save("gyro", e.client))
            self.save_md = gui.add_markdown("")
        root = scene.add_frame("/calib", show_axes=False, visible=False)
        self.root = root
        for name, anchor, label in (("raw", RAW_ANCHOR, "raw samples"), ("corrected", CORRECTED_ANCHOR, "corrected")):
            scene.add_frame(
                f"/calib/{name}",
                show_axes=True,
                axes_length=0.25,
                axes_radius=0.006,
                position=anchor,
                wxyz=tuple(rot.ENU_TO_NED),
            )
            scene.add_label(f"/calib/{name}/label", label, position=(0, 0, -1.5), anchor="center-center")
        self._nodes: dict[str, viser.SceneNodeHandle] = {}
        self._keys: dict[str, tuple] = {}
        self.pose_ghost: viser.MeshHandle | None = None

    # -- events

    def _set_mode(self, mode: str, client=None) -> None:
        dash = self.dash
        self.model.set_mode(mode, dash.pipeline.history)
        mag, acc = mode == "magnetometer", mode == "accelerometer"
        self.root.visible = mag
        self.auto_cb.visible = acc
        self.capture_btn.visible = acc
        self.restart_btn.visible = mode != "off"
        self.mode_md.content = {
            "off": "**off**",
            "magnetometer": "**magnetometer**: turn the device through every orientation",
            "accelerometer": "**accelerometer**: six still poses, one after the other",
        }[mode]
        if self.pose_ghost is not None:
            self.pose_ghost.visible = acc
        if mag:  # a camera that sees both spheres and the model between them
            for c in dash.server.get_clients().values():
                with c.atomic():
                    c.camera.up_direction = (0.0, 0.0, 1.0)
                    c.camera.position = (0.0, -6.6, 2.6)
                    c.camera.look_at = (0.0, 0.0, 0.0)

    def _on_capture(self, event) -> None:
        try:
            msg = self.model.accel.capture()
        except cal.CalibrationError as e:
            msg = str(e)
        if event.client is not None:
            event.client.add_notification("accelerometer", msg, color="blue", auto_close_seconds=4.0)

    def _save(self, kind: str, client=None) -> str:
        try:
            msg = self.model.save(kind, str(self.path_txt.value))
            color = "green"
        except UserError as e:
            msg, color = str(e), "red"
        self.save_md.content = md_cell(msg)  # it quotes what a browser typed: shown as text to every viewer
        if client is not None:
            client.add_notification("calibration", msg, color=color, auto_close_seconds=6.0)
        return msg

    # -- refresh (the dashboard's plot rate)

    def refresh(self, now: float | None = None) -> None:
        m = self.model
        m.feed_history(self.dash.pipeline.history, now)
        self.save_mag_btn.disabled = m.mag.fit is None
        self.save_acc_btn.disabled = m.accel.result is None
        st = m.stage()
        self.save_gyro_btn.disabled = st is None or st.learnt_gyro_bias is None
        if m.mode == "magnetometer":
            html_ = mag_status_html(m.mag)
            self._draw_mag(mag_scene(m.mag))
        elif m.mode == "accelerometer":
            html_ = accel_status_html(m.accel)
            self.capture_btn.disabled = not m.accel.session.status.ready
            self._draw_pose()
        else:
            html_ = ""
        if self.status_html.content != html_:
            self.status_html.content = html_

    def _put(self, name: str, key: tuple, make) -> None:
        """(Re)create a scene node when what it shows changed."""
        if self._keys.get(name) == key:
            return
        old = self._nodes.pop(name, None)
        if old is not None:
            old.remove()
        node = make()
        if node is not None:
            self._nodes[name] = node
        self._keys[name] = key

    def _draw_mag(self, s: MagScene) -> None:
        scene = self.dash.server.scene
        fit = self.model.mag.fit
        fit_key = None if fit is None else (fit.hard_iron, fit.soft_iron)
        with self.dash.server.atomic():
            self._put(
                "raw",
                (len(s.raw), fit_key),
                lambda: (
                    scene.add_point_cloud(
                        "/calib/raw/points", s.raw.astype(np.float32), RAW_COLOR, point_size=0.025, point_shape="circle"
                    )
                    if len(s.raw)
                    else None
                ),
            )
            self._put(
                "missing",
                (len(s.missing), len(s.raw) // 50, fit_key),
                lambda: (
                    scene.add_point_cloud(
                        "/calib/raw/missing",
                        s.missing.astype(np.float32),
                        MISSING_COLOR,
                        point_size=0.06,
                        point_shape="circle",
                    )
                    if len(s.missing)
                    else None
                ),
            )
            self._put(
                "sphere",
                (len(s.raw) // 50, fit_key),
                lambda: (
                    scene.add_line_segments(
                        "/calib/raw/sphere", s.sphere, WIRE_COLOR, thickness=1.0, thickness_units="screen"
                    )
                    if fit is None and len(s.raw)
                    else None
                ),
            )
            self._put(
                "ellipsoid",
                (fit_key,),
                lambda: (
                    None
                    if s.ellipsoid is None
                    else scene.add_line_segments(
                        "/calib/raw/ellipsoid", s.ellipsoid, FIT_COLOR, thickness=1.5, thickness_units="screen"
                    )
                ),
            )
            self._put(
                "unit",
                (),
                lambda: scene.add_line_segments(
                    "/calib/corrected/unit", s.unit, WIRE_COLOR, thickness=1.0, thickness_units="screen"
                ),
            )
            self._put(
                "corrected",
                (len(s.raw), fit_key),
                lambda: (
                    None
                    if s.corrected is None
                    else scene.add_point_cloud(
                        "/calib/corrected/points",
                        s.corrected.astype(np.float32),
                        CORRECTED_COLOR,
                        point_size=0.025,
                        point_shape="circle",
                    )
                ),
            )

    def _draw_pose(self) -> None:
        nxt = self.model.accel.session.status.next
        if nxt is None:
            if self.pose_ghost is not None:
                self.pose_ghost.visible = False
            return
        dash = self.dash
        if self.pose_ghost is None:
            v, f = model_mesh(dash.model)
            self.pose_ghost = dash.server.scene.add_mesh_simple(
                "/ned/calib_pose",
                v,
                f,
                color=POSE_GHOST_COLOR,
                opacity=0.35,
                scale=1.04,
                cast_shadow=False,
                receive_shadow=False,
            )
        yaw = float(rot.quat_to_euler(dash.pipeline.latest().q)[2])
        self.pose_ghost.wxyz = tuple(float(x) for x in pose_attitude(nxt, yaw))
        self.pose_ghost.visible = True
