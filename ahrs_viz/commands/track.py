"""``ahrs-viz track``: a GPS file's fixes through the seed's position Kalman filter, as a CSV track."""

from __future__ import annotations

import math

import numpy as np

from ..errors import UserError
from . import add_config_flag, add_force_flag, check_output, info, profile_arg

HEADER = "t,north_m,east_m,vn_mps,ve_mps,an_mps2,ae_mps2,speed_mps,course_deg"


def add_parser(sub) -> None:
    p = sub.add_parser("track", help="smooth a GPS file's position fixes (the seed's Kalman filter) into a CSV track")
    p.add_argument("file", help="the IMU file whose samples give the time base (as --gps aligns a GPS file to it)")
    p.add_argument("--gps", required=True, metavar="FILE", help="an NMEA log or the X.gps.rec 'live --gps' records")
    p.add_argument(
        "--gps-offset",
        type=float,
        default=None,
        metavar="S",
        help="an NMEA log's first fix is S seconds after the file's first sample (default 0)",
    )
    p.add_argument("--output", "-o", required=True, metavar="TRACK.csv", help="where to write the track")
    add_force_flag(p)
    p.add_argument(
        "--model",
        choices=("ca", "seed"),
        default="ca",
        help="ca: constant acceleration (default); seed: the thesis' MATLAB matrices as printed",
    )
    p.add_argument(
        "--accuracy",
        type=float,
        default=10.0,
        metavar="M",
        help="the receiver's position accuracy, 1 sigma per horizontal axis (default 10 m)",
    )
    p.add_argument(
        "--jerk",
        type=float,
        default=None,
        metavar="M/S2",
        help="process noise: how much the acceleration may change in a second (m/s^2 per sqrt s; "
        "default 10, an aircraft)",
    )
    p.add_argument(
        "--velocity-accuracy",
        type=float,
        default=0.2,
        metavar="M/S",
        help="the receiver's velocity (RMC speed and course) accuracy, 1 sigma per axis (default 0.2)",
    )
    p.add_argument(
        "--positions-only",
        action="store_true",
        help="correct with the positions only (as the seed's filter), not the receiver's velocity",
    )
    p.add_argument(
        "--causal",
        action="store_true",
        help="each row from the fixes up to it only (what the live correction sees); default: "
        "smoothed over the whole file (Rauch-Tung-Striebel)",
    )
    p.add_argument(
        "--origin", metavar="LAT,LON", default=None, help="the local plane's origin in degrees (default the first fix)"
    )
    add_config_flag(p)
    p.set_defaults(func=run)


def _origin(text: str | None):
    if text is None:
        return None
    try:
        parts = [float(x) for x in text.split(",")]
    except ValueError:
        raise UserError(f"--origin {text!r}: not LAT,LON in degrees") from None
    if (
        len(parts) not in (2, 3)
        or not (abs(parts[0]) <= 90 and abs(parts[1]) <= 180)
        or not all(math.isfinite(x) for x in parts)
    ):
        raise UserError(f"--origin {text!r}: not LAT,LON in degrees (latitude within ±90, longitude ±180)")
    return (parts[0], parts[1], parts[2] if len(parts) == 3 else 0.0)


def truth_errors(t, true_ne, tr) -> dict:
    """RMS position (m) and ground speed (m/s) errors of track ``tr`` against true positions (N, 2) at
    times ``t``; the true speed is the positions' derivative (central differences)."""
    t = np.asarray(t, dtype=float)
    ok = np.isfinite(tr.pos[:, 0]) & np.all(np.isfinite(true_ne), axis=1)
    true_v = np.column_stack([np.gradient(true_ne[:, 0], t), np.gradient(true_ne[:, 1], t)])
    pos = np.linalg.norm(tr.pos[ok, :2] - true_ne[ok], axis=1)
    speed = tr.ground_speed[ok] - np.hypot(true_v[ok, 0], true_v[ok, 1])
    return {
        "position_rms_m": float(np.sqrt(np.mean(pos**2))),
        "speed_rms_mps": float(np.sqrt(np.mean(speed**2))),
        "rows": int(ok.sum()),
    }


def run(args) -> int:
    from .. import batch
    from ..formats.gps import read_gps
    from ..formats.plain_csv import write_rows
    from ..fusion import track as trk
    from ..sensors.gps import track_times
    from . import load

    check_output(args.output, [args.file, args.gps, getattr(args, "config", None)], args.force)
    try:
        model = trk.TrackModel(
            args.model,
            args.accuracy,
            None,
            trk.DEFAULT_JERK if args.jerk is None else args.jerk,
            None if args.positions_only else args.velocity_accuracy,
        )
    except ValueError as e:
        raise UserError(str(e)) from None
    origin = _origin(args.origin)
    data = load(args.file, profile_arg(args))
    gps = read_gps(args.gps)
    times, how = track_times(data, gps, args.gps_offset)
    t_fix, pos, vel, first = batch.gps_positions(gps, origin)
    if len(np.unique(t_fix)) < 2:
        raise UserError(f"{args.gps}: fewer than two position fixes (GGA or RMC with a fix): no track")
    smoothed = not args.causal and args.model != "seed"
    run_ = trk.run_filter(t_fix, pos, model, vel)
    tr = trk.track(t_fix, pos, times, smoothed=smoothed, run=run_)
    table = np.column_stack(
        [
            data.t,
            tr.pos[:, 0],
            tr.pos[:, 1],
            tr.vel[:, 0],
            tr.vel[:, 1],
            tr.acc[:, 0],
            tr.acc[:, 1],
            tr.ground_speed,
            tr.course_deg,
        ]
    )
    o = first
    try:
        with open(args.output, "w", newline="\n") as f:
            f.write(
                f"# ahrs-viz track: {args.gps} over the samples of {args.file} ({how}); model {args.model}, "
                f"accuracy {args.accuracy:g} m, jerk {model.jerk:g} m/s^2/sqrt(s), "
                f"{'smoothed' if smoothed else 'causal'}\n"
            )
            f.write(f"# north_m,east_m from {o[0]:.7f} N {o[1]:.7f} E; speed and course over ground\n")
            f.write(HEADER + "\n")
            write_rows(f, table, ["%.6f"] + ["%.3f"] * 6 + ["%.3f", "%.2f"])
    except OSError as e:
        raise UserError(f"{args.output}: cannot write ({e.strerror or e})") from None
    c = gps.counters
    info(
        f"{len(run_.t)} fixes of {args.gps} ({c.get('bad', 0)} bad lines) -> {int(np.isfinite(tr.pos[:, 0]).sum())} "
        f"of {len(data)} rows with a position, written to {args.output}"
    )
    truth = data.meta.get("true_ne")
    if truth is not None:
        ok = np.isfinite(tr.pos[:, 0]) & np.all(np.isfinite(truth), axis=1)
        if ok.any():
            err = truth_errors(data.t, truth, tr)
            info(
                f"against the file's true north_m,east_m: position error {err['position_rms_m']:.2f} m RMS, "
                f"ground speed error {err['speed_rms_mps']:.3f} m/s RMS"
                + ("" if origin is not None else " (origin the first fix: give --origin for the file's own)")
            )
    return 0
