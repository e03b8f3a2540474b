"""``ahrs-viz replay [FILE]``: the dashboard over a file with a timeline: play, scrub, compare.

The file is decoded, then the dashboard serves with the timeline (playing in real time, looping)
at once: the main filter's estimates and then the compared filters' (``--compare``, else
``replay.compare`` in the config: the seed's ``dcm``) are computed in the background and appear
when ready (on a first launch compiling the filter takes most of that time). Meanwhile the truth,
the sensors and the timeline show and the status says the estimates are being computed. Without FILE the first recording of the
browser's folders opens (the shipped BROAD trial).
"""

from __future__ import annotations

import time
from pathlib import Path

from ..errors import UserError
from . import (
    TerminalProgress,
    add_config_flag,
    add_filter_flag,
    add_gps_flags,
    add_imu_flag,
    add_server_flags,
    check_filter,
    gps_arg,
    info,
    load,
    profile_arg,
    stop_on_sigterm,
    warn,
)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "replay", help="the dashboard over a file (plain CSV, recording, BROAD HDF5, flight log) with a timeline"
    )
    p.add_argument(
        "file",
        metavar="FILE",
        nargs="?",
        help="a recording, plain CSV, BROAD HDF5, PX4 ULog, ArduPilot DataFlash or ROS 2 bag "
        "(default: the first in the browser's folders)",
    )
    add_filter_flag(p)
    p.add_argument("--no-compare", action="store_true", help="compare no filter (not even replay.compare's)")
    p.add_argument(
        "--offline",
        action="store_true",
        help="the main filter's track is its forward-backward (acausal) estimate of the file; "
        "a parameter change or restart in the dashboard recomputes it causally",
    )
    p.add_argument("--speed", type=float, default=None, help="playback speed, 0.1 to 10 (default 1)")
    p.add_argument("--once", action="store_true", help="stop at the end instead of looping")
    p.add_argument("--paused", action="store_true", help="start paused at the beginning")
    p.add_argument(
        "--folder",
        action="append",
        default=[],
        metavar="DIR",
        help="a folder for the recordings browser (repeatable; besides replay.folders in the config)",
    )
    add_config_flag(p)
    add_imu_flag(p)
    add_gps_flags(p)
    add_server_flags(p)
    p.set_defaults(func=run)


def offline_track(session) -> None:
    """Replace the main track's estimates by the forward-backward estimate (ahrs_viz.offline)."""
    import numpy as np

    from .. import metrics, offline

    track = session.tracks[session.main]
    d = session.data
    q = offline.smooth(track.name, d.t, d.gyr, d.acc, d.mag, track.params, speed=d.speed)
    raw = ~track.from_device
    track.q = np.where(raw[:, None], q, track.q)
    if session.has_reference:
        with np.errstate(invalid="ignore"):  # NaN where the reference is (occluded markers)
            track.errors = metrics.error_angles(track.q, d.ref_q)


def run(args) -> int:
    from ..config import load_settings
    from ..replay import Player, check_speed, session_from_data
    from ..replay.folders import list_recordings, replay_folders
    from .serve import check_port, serve_feed

    check_port(args)
    stop_on_sigterm()
    settings = load_settings(args.settings)
    rs = settings.replay
    main = check_filter(args.filter or settings.filter)
    compare = [] if args.no_compare else list(args.compare if args.compare is not None else rs.compare)
    for n in compare:
        check_filter(n)
    speed = check_speed(rs.speed if args.speed is None else args.speed, "--speed")
    if args.wmm_prior:
        warn("--wmm-prior: a replay runs its filters with their defaults; give it to process, eval, demo or live")
    folders = replay_folders(list(rs.folders) + list(args.folder))
    for f in folders:
        if f.configured and not f.exists:
            warn(f"{f.path}: no such folder (replay.folders / --folder)")
    path = args.file
    if path is None:
        entries = list_recordings(folders)
        if not entries:
            raise UserError("no FILE given and no recordings in the browser's folders")
        path = str(entries[0].path())
        info(f"no FILE given: opening {entries[0].key}")
    profile = profile_arg(args)

    def opener(file, filters, progress, compute=True):
        """Read with the command's options (its reader warnings printed), then index. The profile
        applies to every file; --gps to the file it was given with (others: a companion X.gps.rec)."""
        t = time.perf_counter()
        progress(0.0, f"reading {Path(file).name}")
        given = Path(file).resolve() == Path(path).resolve()
        data = load(
            file,
            config=profile,
            gps=gps_arg(args) if given else (False if args.no_gps else None),
            gps_offset=args.gps_offset if given else None,
            imu=args.imu if given else None,
        )
        return session_from_data(
            data,
            filters,
            progress,
            timings={"read": time.perf_counter() - t},
            compute=compute,
            finish=offline_track if args.offline else None,
        )

    bar = TerminalProgress()
    t0 = time.perf_counter()
    try:
        session = opener(path, [main], bar, compute=False)  # the filters run once the dashboard serves
    finally:
        bar.done()
    info(f"{session.name}: {len(session)} samples, {session.duration:.1f} s, read in {time.perf_counter() - t0:.2f} s")
    player = Player(session, speed=speed, loop=rs.loop and not args.once, playing=not args.paused, opener=opener)

    def started(dash) -> None:
        def work():
            ebar = TerminalProgress()
            player.compute_estimates(progress=ebar)
            ebar.done()
            s = player.session
            if s is session and s.ready:
                info(
                    f"{s.main}: estimates ready {time.perf_counter() - t0:.2f} s after the start; "
                    f"{len(s.markers)} markers"
                )
            if not compare:
                return
            cbar = TerminalProgress()
            try:
                keys = player.set_compare(compare, progress=cbar)  # the GUI's progress bar shows it too
            except UserError as e:
                cbar.done()
                warn(f"compare: {e}")
                return
            cbar.done()
            info(f"compared with {', '.join(keys)}")

        player.in_background(work)

    return serve_feed(player, args, settings, folders=folders, started=started)
