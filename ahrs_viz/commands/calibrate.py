"""``ahrs-viz calibrate mag|gyro|accel FILE [--output PROFILE.yaml]``: calibrations from a file.

Each subcommand reads any supported file (recording, plain CSV, BROAD), fits one calibration, prints
a summary on stderr, and writes its section (``magnetometer``, ``gyroscope`` or ``accelerometer``)
into PROFILE.yaml, keeping every other key; without ``--output`` it prints the section as YAML.
The schema and the methods are in docs/calibration.md.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from ..errors import UserError
from . import info, load

SECTIONS = {"mag": "magnetometer", "gyro": "gyroscope", "accel": "accelerometer"}


def add_parser(sub) -> None:
    from .. import rest
    from ..sensors import calibration as cal

    p = sub.add_parser("calibrate", help="magnetometer, gyro or accelerometer calibration from a file, into a profile")
    kinds = p.add_subparsers(dest="kind", metavar="SENSOR", parser_class=type(p))
    kinds.required = True

    def common(q: argparse.ArgumentParser) -> None:
        q.add_argument("file", metavar="FILE", help="a recording, plain CSV or BROAD HDF5 file")
        q.add_argument(
            "--output",
            "-o",
            metavar="PROFILE.yaml",
            help="device profile to write the section into (created if missing; other keys are kept); "
            "default: print the section",
        )
        q.add_argument(
            "--start", type=float, default=None, metavar="S", help="use samples from S seconds into the file"
        )
        q.add_argument("--end", type=float, default=None, metavar="S", help="use samples up to S seconds into the file")

    def rest_flags(q: argparse.ArgumentParser) -> None:
        g = q.add_argument_group("still-period detection")
        g.add_argument(
            "--window",
            type=float,
            default=rest.REST_WINDOW_S,
            metavar="S",
            help=f"window over which the sensors must be still (default {rest.REST_WINDOW_S:g} s)",
        )
        g.add_argument(
            "--gyr-std",
            type=float,
            default=rest.REST_GYR_STD,
            metavar="RAD/S",
            help=f"largest gyro standard deviation at rest (default {rest.REST_GYR_STD:g} rad/s)",
        )
        g.add_argument(
            "--acc-std",
            type=float,
            default=rest.REST_ACC_STD,
            metavar="M/S2",
            help=f"largest accelerometer standard deviation at rest (default {rest.REST_ACC_STD:g} m/s²)",
        )
        g.add_argument(
            "--min-rest",
            type=float,
            default=rest.MIN_REST_S,
            metavar="S",
            help=f"shortest still period used (default {rest.MIN_REST_S:g} s)",
        )

    q = kinds.add_parser("mag", help="hard and soft iron (ellipsoid fit) from samples over many orientations")
    common(q)
    q.add_argument(
        "--method",
        choices=sorted(cal.MAG_METHODS),
        default="ellipsoid",
        help="ellipsoid: least-squares ellipsoid fit (Li & Griffiths 2004, default); "
        "minmax: the MinIMU-9 sketch's per-axis min/max",
    )
    q.add_argument(
        "--min-coverage",
        type=float,
        default=cal.MIN_COVERAGE,
        metavar="F",
        help=f"refuse when the samples cover less of the sphere than this fraction (default {cal.MIN_COVERAGE:g})",
    )
    q.add_argument(
        "--max-residual",
        type=float,
        default=cal.MAX_RESIDUAL,
        metavar="F",
        help="refuse when the calibrated samples scatter by more than this fraction of the field "
        f"(default {cal.MAX_RESIDUAL:g})",
    )
    q.set_defaults(func=run_mag)

    q = kinds.add_parser("gyro", help="gyro bias (and its temperature slope) from still periods")
    common(q)
    rest_flags(q)
    q.add_argument(
        "--temp-ref",
        type=float,
        default=None,
        metavar="°C",
        help="reference temperature of the bias (default: the mean temperature at rest)",
    )
    q.set_defaults(func=run_gyro)

    q = kinds.add_parser("accel", help="accelerometer bias and scale from six still poses")
    common(q)
    rest_flags(q)
    q.set_defaults(func=run_accel)


def _check_output(path) -> None:
    """A profile to write into must be readable, and its folder there, before the (long) fit runs."""
    from pathlib import Path

    from ..config import read_yaml

    p = Path(path)
    if p.exists() and not p.is_dir():
        read_yaml(p)
    if not p.parent.is_dir():
        raise UserError(f"{p}: the folder {p.parent} does not exist")


def _data(args):
    if args.output is not None:
        from . import same_file

        if same_file(args.output, args.file):
            raise UserError(f"{args.output}: is the input file {args.file}; choose another --output")
        _check_output(args.output)
    data = load(args.file, calibrated=False)  # fit from what the decoder gives, as the stage applies it
    t0 = data.t[0] if len(data) else 0.0
    lo = -math.inf if args.start is None else t0 + args.start
    hi = math.inf if args.end is None else t0 + args.end
    if args.start is not None or args.end is not None:
        keep = np.flatnonzero((data.t >= lo) & (data.t <= hi))
        if len(keep) == 0:
            raise UserError(f"{args.file}: no samples between --start and --end")
        data = data.slice(int(keep[0]), int(keep[-1]) + 1)
    return data


def _rest_options(args) -> dict:
    for name in ("window", "gyr_std", "acc_std", "min_rest"):
        if not getattr(args, name) > 0:
            raise UserError(f"--{name.replace('_', '-')} {getattr(args, name)}: must be greater than 0")
    return {"window_s": args.window, "gyr_std": args.gyr_std, "acc_std": args.acc_std, "min_rest_s": args.min_rest}


def _fmt(v, digits=4) -> str:
    return "[" + ", ".join(f"{x:.{digits}g}" for x in v) + "]"


def _emit(args, section: str, values: dict) -> int:
    import yaml

    if args.output is None:
        print(yaml.safe_dump({section: values}, sort_keys=False, default_flow_style=None), end="")
        return 0
    from ..sensors.calibration_store import update_profile

    backup = update_profile(args.output, {section: values})
    if backup is not None:
        info(f"{args.output} had comments, which YAML rewriting cannot keep; the old file is at {backup}")
    info(f"{section} written to {args.output}")
    return 0


def run_mag(args) -> int:
    from ..sensors import calibration as cal

    data = _data(args)
    if data.mag is None:
        raise UserError(f"{args.file}: has no magnetometer columns (mx, my, mz)")
    if not 0.0 <= args.min_coverage <= 1.0:
        raise UserError(f"--min-coverage {args.min_coverage}: must be between 0 and 1")
    if not args.max_residual > 0:
        raise UserError(f"--max-residual {args.max_residual}: must be greater than 0")
    c = cal.MAG_METHODS[args.method](data.mag, min_coverage=args.min_coverage, max_residual=args.max_residual)
    # ImuData holds µT whatever the file's units; the residual's share of the field to 2 figures (0.0% said nothing)
    info(
        f"magnetometer ({c.method}, {c.samples} samples): hard iron {_fmt(c.hard_iron)} µT, field {c.field:.4g} µT, "
        f"residual {c.residual:.3g} µT RMS ({100 * c.residual / c.field:.2g} % of the field), "
        f"coverage {c.coverage:.0%}"
    )
    info("soft iron " + ", ".join(_fmt(row) for row in c.soft_iron))
    if data.ref_q is not None:
        ok = np.all(np.isfinite(data.ref_q), axis=1) & np.all(np.isfinite(data.mag), axis=1)
        if np.any(ok):

            def rms(m):
                return math.degrees(float(np.sqrt(np.mean(cal.heading_errors(m, data.ref_q[ok], True) ** 2))))

            info(
                f"compass heading against the file's reference (roll/pitch from the reference, constant "
                f"offset removed): RMS {rms(data.mag[ok]):.2f}° raw, {rms(c.apply(data.mag[ok])):.2f}° calibrated"
            )
    return _emit(args, "magnetometer", cal.mag_to_profile(c))


def run_gyro(args) -> int:
    from ..sensors import calibration as cal

    data = _data(args)
    c = cal.fit_gyro_bias(data.t, data.gyr, data.acc, data.temp, temp_ref_c=args.temp_ref, **_rest_options(args))
    info(f"gyroscope: bias {_fmt(np.degrees(c.bias))} °/s at {c.temp_ref_c:.1f} °C from {c.rest_s:.1f} s still")
    if c.has_temp_model:
        info(f"temperature slope {_fmt(np.degrees(c.temp_coeff))} (°/s)/°C over {c.temp_span_c:.1f} °C")
    elif data.temp is None:
        info("no temperature column: bias only")
    else:
        info(f"temperature spans {c.temp_span_c:.1f} °C at rest (under {cal.MIN_TEMP_SPAN_C:g} °C): bias only")
    return _emit(args, "gyroscope", cal.gyro_to_profile(c))


def run_accel(args) -> int:
    from ..sensors import calibration as cal

    data = _data(args)
    c = cal.fit_accel_from_rest(data.t, data.gyr, data.acc, **_rest_options(args))
    info(
        f"accelerometer ({c.poses} poses): bias {_fmt(c.bias)} m/s², scale {_fmt(c.scale, 5)}, "
        f"residual {c.residual:.3g} m/s²"
    )
    return _emit(args, "accelerometer", cal.accel_to_profile(c))
