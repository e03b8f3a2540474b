"""``ahrs-viz eval FILE... [--filter NAME]... [--json]``: accuracy against the reference.

One row per file and filter (BROAD's total, heading and inclination RMSE, the samples counted,
the filter's throughput, warm, and beside it the filter's one-time start-up in this process: numba
and the compiled kernel loaded) and, over several files, the mean per filter. A progress bar runs on the
terminal. With several files, one that cannot be evaluated (no reference, unreadable) is named in
a warning and left out of the table and the means; the exit status is then 1.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import UserError
from . import (TerminalProgress, add_config_flag, add_filter_flag, add_gps_flags, add_location_flags, check_filter,
               filter_params, gps_arg, load, location_arg, profile_arg, warn)


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="accuracy against the file's reference (BROAD's metrics)")
    p.add_argument("files", nargs="+", metavar="FILE")
    add_filter_flag(p, many=True)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    add_config_flag(p)
    add_gps_flags(p)
    add_location_flags(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..batch import METRIC_KEYS, evaluate

    # Rows keep the name the user gave ("default" stays "default"), once each.
    names = list(dict.fromkeys(args.filters or ["default"]))
    for n in names:
        check_filter(n)
    from ..config import load_settings

    profile = profile_arg(args)
    field = location_arg(args, load_settings())[1]
    rows = []
    skipped = []
    bar = TerminalProgress()
    steps = len(args.files) * len(names)
    try:
        for k, path in enumerate(args.files):
            bar(k * len(names) / steps, f"reading {Path(path).name}")
            try:
                data = load(path, config=profile, gps=gps_arg(args), gps_offset=args.gps_offset)
                for j, name in enumerate(names):
                    bar((k * len(names) + j) / steps, f"{Path(path).name}: {name}")
                    m = evaluate(data, name, filter_params(args, name, field))
                    rows.append({"file": path, "filter": name, **{k: m[k] for k in METRIC_KEYS}})
            except UserError as e:
                if len(args.files) == 1:
                    raise
                bar.done()
                warn(f"left out: {e}")
                skipped.append({"file": path, "error": str(e)})
        bar(1.0, "done")
    finally:
        bar.done()
    if not rows:
        raise UserError("no file could be evaluated")
    if args.json:
        if len(rows) == 1 and not skipped:
            print(json.dumps(json_safe({k: rows[0][k] for k in METRIC_KEYS}), allow_nan=False))
        else:
            print(json.dumps(json_safe({"results": rows, "means": means(rows, names), "skipped": skipped}),
                             indent=2, allow_nan=False))
        return 1 if skipped else 0
    print_table(rows, names, len(args.files) - len(skipped) > 1)
    return 1 if skipped else 0


def json_safe(v):
    """``v`` with every NaN or infinity as null (JSON has neither; a metric is NaN when no sample
    is in the file's ``movement``)."""
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return float(v) if np.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def means(rows, names) -> dict:
    out = {}
    for name in names:
        rs = [r for r in rows if r["filter"] == name]
        out[name] = {k: float(np.mean([r[k] for r in rs]))
                     for k in ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg")}
    return out


def print_table(rows, names, with_means: bool) -> None:
    header = (f"{'file':<40} {'filter':<14} {'total°':>8} {'heading°':>9} {'incl.°':>8} {'samples':>8} "
              f"{'samples/s':>11} {'start-up s':>10}")
    print(header)
    print("-" * len(header))
    for r in rows:
        print(f"{Path(r['file']).name[:40]:<40} {r['filter']:<14} {r['total_rmse_deg']:>8.2f} "
              f"{r['heading_rmse_deg']:>9.2f} {r['inclination_rmse_deg']:>8.2f} {r['samples']:>8d} "
              f"{r['filter_samples_per_s']:>11.0f} {r['filter_startup_s']:>10.3f}")
    if with_means:
        print("-" * len(header))
        for name, m in means(rows, names).items():
            print(f"{'mean':<40} {name:<14} {m['total_rmse_deg']:>8.2f} {m['heading_rmse_deg']:>9.2f} "
                  f"{m['inclination_rmse_deg']:>8.2f}")
