"""The dashboard's 3D scene on any viser server: earth and body axes, the model, the ghosts and the
gimbal rig.

One :class:`Scene` per server: the presenter's dashboard, the audience's page (:mod:`.audience`)
and the private server a scene export records (:mod:`.scene_export`) each build their own, and are
told what to show (a :class:`~.view.ViewModel`, the frame, the rig's angles). Nothing here reads a
feed or a control.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, cast

import numpy as np

from .. import rotation as rot
from ..resources import data_file
from . import plots
from .view import FRD_TO_FLU, ViewModel

if TYPE_CHECKING:
    import viser  # (the handles' types; the module itself is imported by the server)

MODELS = ("aircraft", "board")
CAMERA_PRESETS = ("chase", "top", "side", "free")
GHOST_OPACITY = 0.3
# Ghosts are drawn a little larger than the model, so one that agrees with the estimate still
# shows as a coloured skin around it instead of vanishing inside it.
GHOST_SCALE = 1.04
# viser's world is z-up; our earth frame is NED. The /ned scene node turns NED into an
# east-north-up world (the same 180° rotation maps either way).
NED_IN_WORLD = tuple(rot.ENU_TO_NED)
GROUND_Z = -0.9  # the grid, below the model (world z is up)
INITIAL_CAMERA = ((-1.6, -2.2, 1.2), (0.0, 0.0, -0.15))  # position, look-at (world)
# viser's phone layout (narrower than its "xs" breakpoint, 36em): the controls are a sheet over the
# lower 60 % of the screen, so a phone's camera looks at a point below the model, which then shows
# in the upper part, above the sheet.
PHONE_WIDTH = 576
PHONE_DROP = 1.3
# The gimbal rig's rings: (node, radius, the axle it pivots about, the normal of its plane at zero
# angle, colour). Each ring contains its own axle, like the metal thing: the yaw ring stands upright
# about the vertical axle, the pitch ring lies level about the yaw ring's y axle, the roll ring
# stands upright along the pitch ring's x axle. At pitch ±90° the pitch ring swings into the yaw
# ring's plane: two rings coplanar, the gimbal lock.
RIG_RINGS = (
    ("/gimbal/yaw", 0.95, "z", "x", (40, 80, 230)),
    ("/gimbal/yaw/pitch", 0.8, "y", "z", (30, 170, 60)),
    ("/gimbal/yaw/pitch/roll", 0.65, "x", "y", (220, 40, 40)),
)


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


_MESHES: dict[str, tuple] = {}


def model_mesh(name: str):
    """(vertices, faces) of a shipped model (loaded once per process)."""
    if name not in _MESHES:
        import trimesh

        # (cast: force="mesh" makes the file one Trimesh; the stubs give the general Geometry)
        m = cast("trimesh.Trimesh", trimesh.load(data_file("static", "models", f"{name}.glb"), force="mesh"))
        _MESHES[name] = (np.asarray(m.vertices, dtype=np.float32), np.asarray(m.faces, dtype=np.uint32))
    return _MESHES[name]


def circle(radius: float, normal: str, n: int = 64) -> np.ndarray:
    """Line segments (n, 2, 3) of a circle about the given axis."""
    a = np.linspace(0, 2 * np.pi, n + 1)
    c, s = radius * np.cos(a), radius * np.sin(a)
    z = np.zeros_like(a)
    pts = {"x": np.stack([z, c, s], 1), "y": np.stack([c, z, s], 1), "z": np.stack([c, s, z], 1)}[normal]
    return np.stack([pts[:-1], pts[1:]], axis=1)


def rig_quats(roll: float, pitch: float, yaw: float) -> tuple[tuple, tuple, tuple]:
    """The three ring frames' orientations (each relative to its parent), radians: ZYX nesting."""
    return (
        tuple(rot.euler_to_quat(0.0, 0.0, yaw)),
        tuple(rot.euler_to_quat(0.0, pitch, 0.0)),
        tuple(rot.euler_to_quat(roll, 0.0, 0.0)),
    )


class Scene:
    """The scene nodes on one viser server, and what changes them."""

    def __init__(self, server, model: str = "aircraft") -> None:
        self.server = server
        self.model = model if model in MODELS else MODELS[0]
        self.frame = "NED"
        self.ghosts: dict[str, viser.MeshHandle] = {}
        self.rig_shown = False
        self._build()

    def _build(self) -> None:
        scene = self.server.scene
        scene.set_up_direction("+z")
        scene.configure_environment_map(None)  # plain lighting: nothing to load, nothing to distract
        scene.add_grid("/grid", width=8.0, height=8.0, cell_size=0.25, section_size=1.0, position=(0, 0, GROUND_Z))
        # Earth axes: NED (x north red, y east green, z down blue) or, in the ENU display, E/N/U.
        self.ned = scene.add_frame("/ned", show_axes=True, axes_length=1.6, axes_radius=0.008, wxyz=NED_IN_WORLD)
        self.earth_labels = {
            "NED": [
                scene.add_label(f"/ned/label_{t}", t, position=p, anchor="center-center")
                for t, p in (("N", (1.72, 0, 0)), ("E", (0, 1.72, 0)), ("D", (0, 0, 1.72)))
            ],
        }
        self.enu = scene.add_frame("/enu", show_axes=True, axes_length=1.6, axes_radius=0.008, visible=False)
        self.earth_labels["ENU"] = [
            scene.add_label(f"/enu/label_{t}", t, position=p, anchor="center-center")
            for t, p in (("E", (1.72, 0, 0)), ("N", (0, 1.72, 0)), ("U", (0, 0, 1.72)))
        ]
        # The body: FRD axes (x red, y green, z blue), or FLU in the ENU display; the two models.
        self.body = scene.add_frame("/ned/body", show_axes=True, axes_length=1.0, axes_radius=0.018)
        self.body_labels = {
            "NED": [
                scene.add_label(f"/ned/body/label_{t.split()[0]}", t, position=p, anchor="center-left")
                for t, p in (("x fwd", (1.05, 0, 0)), ("y right", (0, 1.05, 0)), ("z down", (0, 0, 1.05)))
            ]
        }
        self.flu = scene.add_frame(
            "/ned/body/flu", show_axes=True, axes_length=1.0, axes_radius=0.018, wxyz=tuple(FRD_TO_FLU), visible=False
        )
        self.body_labels["ENU"] = [
            scene.add_label(f"/ned/body/flu/label_{t.split()[0]}", t, position=p, anchor="center-left")
            for t, p in (("x fwd", (1.05, 0, 0)), ("y left", (0, 1.05, 0)), ("z up", (0, 0, 1.05)))
        ]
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
        self.server.on_client_connect(self._on_connect)

    def _on_connect(self, client) -> None:
        if 0 < client.camera.image_width < PHONE_WIDTH:
            (px, py, pz), (lx, ly, lz) = INITIAL_CAMERA
            with client.atomic():
                client.camera.position = (px * 1.3, py * 1.3, pz * 1.3 - PHONE_DROP)
                client.camera.look_at = (lx, ly, lz - PHONE_DROP)

    def _build_gimbal_rig(self) -> None:
        """Three nested rings, the ZYX Euler angles made of metal (:data:`RIG_RINGS`): each pivots
        about an axle lying in its own plane, held by the ring outside it."""
        scene = self.server.scene
        self.rig = scene.add_frame("/gimbal", show_axes=False, wxyz=NED_IN_WORLD, visible=False)
        self.rig_yaw = scene.add_frame("/gimbal/yaw", show_axes=False)
        self.rig_pitch = scene.add_frame("/gimbal/yaw/pitch", show_axes=False)
        self.rig_roll = scene.add_frame("/gimbal/yaw/pitch/roll", show_axes=False)
        for node, radius, axle, normal, color in RIG_RINGS:
            scene.add_line_segments(
                f"{node}/ring", circle(radius, normal), color, thickness=5.0, thickness_units="screen"
            )
            i = "xyz".index(axle)
            ax = np.zeros((1, 2, 3))
            ax[0, 0, i], ax[0, 1, i] = -radius - 0.12, radius + 0.12
            scene.add_line_segments(f"{node}/axle", ax, color, thickness=2.5, thickness_units="screen")
        scene.add_label("/gimbal/yaw/label", "yaw axle", position=(0, 0, -1.2), anchor="center-center")
        scene.add_label("/gimbal/yaw/pitch/label", "pitch axle", position=(0, 0.95, 0), anchor="center-left")
        scene.add_label("/gimbal/yaw/pitch/roll/label", "roll axle", position=(0.8, 0, 0), anchor="center-left")
        scene.add_label("/gimbal/title", "gimbal rig (Euler ZYX)", position=(0, 0, 1.35), anchor="center-center")
        v, f = model_mesh("aircraft")
        scene.add_mesh_simple("/gimbal/yaw/pitch/roll/aircraft", v * 0.45, f, color=(255, 176, 0))

    # ------------------------------------------------------------------ changes

    def set_frame(self, frame: str) -> None:
        enu = frame == "ENU"
        self.frame = frame
        self.ned.show_axes = not enu
        self.enu.visible = enu
        self.body.show_axes = not enu
        self.flu.visible = enu
        for lab in self.earth_labels["NED"] + self.body_labels["NED"]:
            lab.visible = not enu
        for lab in self.earth_labels["ENU"] + self.body_labels["ENU"]:
            lab.visible = enu

    def set_model(self, name: str) -> None:
        if name not in MODELS or name == self.model:
            return
        self.model = name
        for n, h in self.models.items():
            h.visible = n == name
        for g in list(self.ghosts):
            self.ghosts.pop(g).remove()

    def show_rig(self, show: bool, roll: float, pitch: float, yaw: float) -> None:
        """The rig in the model's place (``show``), at these Euler angles (radians)."""
        self.rig_shown = bool(show)
        self.rig.visible = self.rig_shown
        self.body.visible = not self.rig_shown
        self.rig_yaw.wxyz, self.rig_pitch.wxyz, self.rig_roll.wxyz = rig_quats(roll, pitch, yaw)

    def update_ghosts(self, vm: ViewModel, names, show: bool = True) -> None:
        """One translucent model per ghost of ``vm`` (compared filters, truth, the device's own)."""
        show = show and not self.rig_shown
        for name in list(self.ghosts):
            if name not in vm.ghosts:
                self.ghosts.pop(name).remove()
        for name, q in vm.ghosts.items():
            h = self.ghosts.get(name)
            if h is None:
                v, f = model_mesh(self.model)
                h = self.server.scene.add_mesh_simple(
                    f"/ned/ghost_{name}",
                    v,
                    f,
                    color=plots.ghost_color(name, names),
                    opacity=GHOST_OPACITY,
                    scale=GHOST_SCALE,
                    cast_shadow=False,
                    receive_shadow=False,
                )
                self.ghosts[name] = h
            h.wxyz = tuple(float(x) for x in q)
            h.visible = show
