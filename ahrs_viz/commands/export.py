"""``ahrs-viz export FILE --from S --to S --output OUT``: a time range of a file, to a new file.

``OUT.csv`` / ``OUT.csv.gz``: the samples as plain CSV (any input; ``OUT.parquet``: as Parquet); ``OUT.rec``: a lossless cut of
a recording (a recording input only); ``OUT.html``: a self-contained page playing the 3D scene of
the range (the model, the truth and the ``--compare`` filters as ghosts). Times are seconds since
the file's first sample, as the replay's timeline shows them. An existing OUT is kept unless
``--force``.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError
from . import TerminalProgress, add_force_flag, add_imu_flag, check_filter, check_output, info, load


def add_parser(sub) -> None:
    p = sub.add_parser("export", help="a time range of a file to a new recording, plain CSV or 3D HTML page")
    p.add_argument("file", metavar="FILE", help="a recording, plain CSV, BROAD HDF5 file or flight log")
    p.add_argument(
        "--from",
        dest="t_from",
        type=float,
        default=None,
        metavar="S",
        help="start, seconds after the first sample (default: the start)",
    )
    p.add_argument(
        "--to",
        dest="t_to",
        type=float,
        default=None,
        metavar="S",
        help="end, seconds after the first sample (default: the end)",
    )
    p.add_argument(
        "--output",
        "-o",
        required=True,
        metavar="OUT.csv|OUT.parquet|OUT.rec|OUT.html",
        help="what to write, by its name: .csv or .csv.gz, .parquet, .rec (from a recording), .html",
    )
    add_force_flag(p)
    add_imu_flag(p)
    g = p.add_argument_group("3D HTML")
    g.add_argument("--filter", default=None, metavar="NAME", help="the filter shown as the model (default: default)")
    g.add_argument("--compare", action="append", default=[], metavar="NAME", help="also a ghost (repeatable)")
    g.add_argument("--fps", type=float, default=20.0, help="frames per second of the page (default 20)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..replay import export as ex

    kind = ex.output_kind(args.output)
    src = Path(args.file)
    from ..formats.gps import companion_path

    out = check_output(args.output, [src, companion_path(src)], args.force)
    if kind == "html":
        from ..dashboard.scene_export import write_scene_html
        from ..replay import open_replay

        filters = [check_filter(args.filter or "default")] + [check_filter(c) for c in args.compare]
        bar = TerminalProgress()
        try:
            session = open_replay(args.file, filters, bar, imu=args.imu)
        finally:
            bar.done()
        t0, t1 = ex.check_range(args.t_from, args.t_to, session.duration)
        n = write_scene_html(session, t0, t1, out, fps=args.fps)
        info(f"{n} samples ({t0:.2f} s to {t1:.2f} s) as a 3D replay page: {out}")
        return 0
    if kind == "recording":
        from ..formats import detect_format

        if detect_format(args.file) != "recording":
            raise UserError(f"{args.file}: only a recording can be cut to a recording (.rec); write .csv instead")
    data = load(args.file, imu=args.imu)
    t0, t1 = ex.check_range(args.t_from, args.t_to, data.duration)
    if kind == "csv":
        n = ex.export_csv(data, t0, t1, out)
    else:
        n = ex.export_recording(args.file, t0, t1, out, data=data)
    info(f"{n} samples ({t0:.2f} s to {t1:.2f} s) written to {out}")
    return 0
