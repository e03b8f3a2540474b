"""A time range of a replay as one self-contained HTML file of the 3D scene.

viser (1.1) records the scene's messages with ``server.get_scene_serializer()`` and writes them,
with its whole client inlined, as a standalone page (``StateSerializer.as_html``) that plays them
back in any browser, offline: no server, nothing fetched. We build the dashboard's scene on a
private server (never shown to anyone), then move the model and the ghosts (truth, compared
filters) frame by frame through the range with a pause of one frame period between frames.

Only the 3D scene is recorded (viser leaves the GUI out of scene recordings): no instruments, no
plots. The page has viser's own playback bar (play, pause, seek).
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np

from ..errors import UserError
from .scene import Scene
from .view import Display, view_model

FPS = 20.0
MAX_FRAMES = 20_000  # 16 min at 20 fps; longer ranges are played at a lower frame rate


def scene_html(session, t_from: float, t_to: float, *, fps: float = FPS, model: str = "aircraft") -> tuple[str, int]:
    """(the page, frames) for the range ``[t_from, t_to]`` seconds since the file's first sample."""
    import viser

    from ..replay.player import Player

    if not t_to > t_from:
        raise UserError(f"an empty range ({t_from:g} s to {t_to:g} s): nothing to play")
    if not fps > 0:
        raise UserError(f"--fps {fps:g}: must be greater than 0")
    frames = int(min(MAX_FRAMES, max(2, round((t_to - t_from) * fps) + 1)))
    times = np.linspace(t_from, t_to, frames)
    dt = (t_to - t_from) / (frames - 1)
    player = Player(session, playing=False)
    quiet = contextlib.redirect_stdout(io.StringIO())  # viser prints its URL banner: this server is private
    with quiet:
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = Scene(server, model)
        display = Display()
        serializer = server.get_scene_serializer()
        for t in times:
            player.seek(float(t))
            vm = view_model(player.latest(), display)
            with server.atomic():
                scene.body.wxyz = vm.wxyz
                scene.update_ghosts(vm, player.compare_names)
            serializer.insert_sleep(dt)
        return serializer.as_html(), frames
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def write_scene_html(
    session, t_from: float, t_to: float, output: str | Path, *, fps: float = FPS, model: str = "aircraft"
) -> int:
    """Write :func:`scene_html` to ``output``; returns the samples the range covers."""
    page, _ = scene_html(session, t_from, t_to, fps=fps, model=model)
    try:
        Path(output).write_text(page, encoding="utf-8")
    except OSError as e:
        raise UserError(f"{output}: cannot write ({e.strerror or e})") from None
    i0, i1 = session.range_indices(t_from, t_to)
    return i1 - i0
