"""Build the dashboard's 3D models into static/models/ (run by developers; the output is committed).

Models are in the body frame FRD (x forward, y right, z down), one scene unit ≈ the board's length,
built from primitives with trimesh (viser's own dependency) and saved as plain GLB: no Draco, no
textures, nothing fetched at run time. Colours are per-vertex.

- ``aircraft.glb``: a light aircraft with the aviation navigation lights (red on the left
  wingtip, green on the right, white at the tail), so left and right read at a glance;
- ``board.glb``: a MinIMU-9-like carrier board as in the seed's VPython viewer.

    python tools/make_models.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

OUT = Path(__file__).resolve().parent.parent / "static" / "models"

WHITE = (236, 238, 240, 255)
GREY = (150, 156, 164, 255)
DARK = (40, 44, 52, 255)
BLUE = (30, 70, 200, 255)
YELLOW = (240, 200, 30, 255)
RED = (230, 30, 30, 255)
GREEN = (20, 200, 60, 255)
GLASS = (60, 110, 160, 255)


def _paint(m: trimesh.Trimesh, rgba) -> trimesh.Trimesh:
    m.visual.vertex_colors = np.tile(np.array(rgba, dtype=np.uint8), (len(m.vertices), 1))
    return m


def box(extents, center, rgba) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=extents)
    m.apply_translation(center)
    return _paint(m, rgba)


def _along_x(m: trimesh.Trimesh) -> trimesh.Trimesh:
    """Turn a primitive built along z so that it lies along x (forward)."""
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    return m


def sphere(radius, center, rgba, scale=(1.0, 1.0, 1.0)) -> trimesh.Trimesh:
    m = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    m.apply_scale(scale)
    m.apply_translation(center)
    return _paint(m, rgba)


def board() -> trimesh.Scene:
    """A MinIMU-9-like carrier: blue PCB with the seed viewer's yellow stripe along x, two chips on
    top (−z in FRD), a row of header pins along the back edge, a white nose marking forward."""
    parts = [
        box((1.0, 0.65, 0.05), (0, 0, 0), BLUE),
        box((1.0, 0.08, 0.054), (0, 0, 0), YELLOW),  # the seed viewer's p_line
        box((0.22, 0.22, 0.05), (0.18, -0.15, -0.05), (25, 25, 25, 255)),  # LSM303 (accel + mag)
        box((0.18, 0.18, 0.05), (0.18, 0.15, -0.05), (25, 25, 25, 255)),  # L3GD20 (gyro)
        box((0.30, 0.10, 0.12), (0.32, 0.0, -0.085), (220, 220, 220, 255)),  # forward marker: white nose
    ]
    for y in np.linspace(-0.25, 0.25, 5):
        parts.append(box((0.05, 0.05, 0.22), (-0.44, y, -0.12), (212, 175, 55, 255)))
    return trimesh.Scene(trimesh.util.concatenate(parts))


def aircraft() -> trimesh.Scene:
    """A high-wing light aircraft, 1.1 long and 1.4 in span, centred near its centre of gravity."""
    fuselage = _along_x(trimesh.creation.cylinder(radius=0.075, height=0.8, sections=24))
    fuselage.apply_translation((0.0, 0.0, 0.0))
    nose = _along_x(trimesh.creation.cone(radius=0.075, height=0.22, sections=24))
    nose.apply_translation((0.4, 0.0, 0.0))
    tail = trimesh.creation.cone(radius=0.075, height=0.32, sections=24)
    tail.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [0, 1, 0]))
    tail.apply_translation((-0.4, 0.0, 0.0))
    spinner = sphere(0.03, (0.62, 0, 0), DARK)
    parts = [
        _paint(fuselage, WHITE),
        _paint(nose, WHITE),
        _paint(tail, WHITE),
        spinner,
        box((0.012, 0.36, 0.04), (0.64, 0.0, 0.0), DARK),  # propeller blade
        sphere(0.08, (0.16, 0, -0.07), GLASS, scale=(1.8, 0.9, 0.6)),  # canopy on top (−z)
        box((0.26, 1.40, 0.03), (0.08, 0.0, -0.08), WHITE),  # wing on top of the fuselage
        box((0.05, 1.40, 0.032), (0.19, 0.0, -0.08), BLUE),  # leading-edge stripe
        box((0.13, 0.50, 0.02), (-0.62, 0.0, 0.0), WHITE),  # horizontal tail
        box((0.16, 0.02, 0.22), (-0.62, 0.0, -0.11), BLUE),  # fin, up (−z)
        box((0.02, 0.03, 0.16), (0.10, -0.12, 0.07), GREY),  # landing-gear legs (down, +z)
        box((0.02, 0.03, 0.16), (0.10, 0.12, 0.07), GREY),
        sphere(0.035, (0.10, -0.14, 0.15), DARK, scale=(1.0, 0.5, 1.0)),
        sphere(0.035, (0.10, 0.14, 0.15), DARK, scale=(1.0, 0.5, 1.0)),
        sphere(0.035, (0.08, -0.71, -0.08), RED),  # navigation lights: left red, right green
        sphere(0.035, (0.08, 0.71, -0.08), GREEN),
        sphere(0.025, (-0.72, 0.0, -0.02), WHITE),
    ]
    return trimesh.Scene(trimesh.util.concatenate(parts))


MODELS = {"aircraft": aircraft, "board": board}


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for name, build in MODELS.items():
        path = OUT / f"{name}.glb"
        path.write_bytes(build().export(file_type="glb"))
        print(f"wrote {path} ({path.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
