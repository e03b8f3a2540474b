"""``ahrs-viz process FILE --filter NAME --output OUT.csv``: batch estimates (``OUT.parquet``: Parquet)."""

from __future__ import annotations

from ..errors import UserError
from . import (add_config_flag, add_filter_flag, add_force_flag, add_gps_flags, add_location_flags, check_filter,
               check_output, filter_params, gps_arg, info, load, location_arg, profile_arg)


def add_parser(sub) -> None:
    p = sub.add_parser("process", help="batch estimates of a file to CSV or Parquet")
    p.add_argument("file", metavar="FILE")
    add_filter_flag(p)
    p.add_argument("--output", "-o", required=True, metavar="OUT.csv|OUT.parquet",
                   help="where to write t,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg (Parquet where it ends in "
                        ".parquet)")
    add_force_flag(p)
    add_config_flag(p)
    add_gps_flags(p)
    add_location_flags(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..batch import run_filter, write_estimates

    from ..config import load_settings

    check_output(args.output, [args.file, args.gps, args.config], args.force)
    name = check_filter(args.filter or "default")
    params = filter_params(args, name, location_arg(args, load_settings())[1])
    data = load(args.file, config=profile_arg(args), gps=gps_arg(args), gps_offset=args.gps_offset)
    q, _ = run_filter(name, data, params)
    try:
        write_estimates(args.output, data.t, q)
    except OSError as e:
        raise UserError(f"{args.output}: cannot write ({e.strerror or e})") from None
    info(f"{len(q)} estimates from {name} written to {args.output}")
    return 0
