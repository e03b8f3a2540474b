"""``ahrs-viz process FILE --filter NAME --output OUT.csv``: batch estimates (``OUT.parquet``: Parquet)."""

from __future__ import annotations

from ..errors import UserError
from . import (
    add_config_flag,
    add_filter_flag,
    add_force_flag,
    add_gps_flags,
    add_imu_flag,
    add_location_flags,
    check_filter,
    check_output,
    filter_params,
    gps_arg,
    info,
    load,
    location_arg,
    profile_arg,
)


def add_parser(sub) -> None:
    p = sub.add_parser("process", help="batch estimates of a file to CSV or Parquet")
    p.add_argument("file", metavar="FILE")
    add_filter_flag(p)
    p.add_argument(
        "--offline",
        action="store_true",
        help="forward-backward (acausal) estimate of the recording, more accurate than the live one",
    )
    p.add_argument(
        "--output",
        "-o",
        required=True,
        metavar="OUT.csv|OUT.parquet",
        help="where to write t,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg (Parquet where it ends in .parquet)",
    )
    p.add_argument(
        "--timings",
        action="store_true",
        help="print where the time went (read, filter and its one-time load, write) on stderr",
    )
    add_force_flag(p)
    add_config_flag(p)
    add_imu_flag(p)
    add_gps_flags(p)
    add_location_flags(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import time

    from ..batch import run_filter, warm_up, write_estimates
    from ..config import load_settings

    check_output(args.output, [args.file, args.gps, args.config], args.force)
    name = check_filter(args.filter or "default")
    params = filter_params(args, name, location_arg(args, load_settings())[1])
    t0 = time.perf_counter()
    data = load(args.file, config=profile_arg(args), gps=gps_arg(args), gps_offset=args.gps_offset, imu=args.imu)
    t1 = time.perf_counter()
    kernel = warm_up(name, data, params, args.offline)  # (the one-time cost apart from the filter's own time)
    q, inside = run_filter(name, data, params, offline=args.offline)
    t2 = time.perf_counter()
    try:
        write_estimates(args.output, data.t, q)
    except OSError as e:
        raise UserError(f"{args.output}: cannot write ({e.strerror or e})") from None
    t3 = time.perf_counter()
    info(f"{len(q)} {'offline ' if args.offline else ''}estimates from {name} written to {args.output}")
    args.done_exit = True  # nothing left to do: the program may end without the interpreter's teardown
    if args.timings:
        info(
            f"timings: read {t1 - t0:.3f} s, filter {inside:.3f} s inside ({len(q) / max(inside, 1e-9) / 1e6:.2f} M "
            f"samples/s) after its one-time load {kernel:.3f} s, write {t3 - t2:.3f} s"
        )
    return 0
