"""``ahrs-viz eval FILE... [--filter NAME]... [--json]``: accuracy against the reference.

One row per file and filter (BROAD's total, heading and inclination RMSE, the samples counted,
the filter's throughput, warm, and beside it the filter's one-time start-up in this process: numba
and the compiled kernel loaded) and, over several files, the mean per filter. A progress bar runs on the
terminal. With several files, one that cannot be evaluated (no reference, unreadable) is named in
a warning and left out of the table and the means; the exit status is then 1.

Several files are evaluated in parallel, one file per task: ``--jobs N`` worker processes on this
machine (default: all cores; 1: in this process), or a Dask cluster with ``--scheduler ADDRESS``
(the ``[cluster]`` extra; its workers need ahrs-viz installed and the files at the same paths). The
table, ``--json`` and the order of the rows are the same whichever runs them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..errors import UserError
from . import (
    TerminalProgress,
    add_config_flag,
    add_filter_flag,
    add_gps_flags,
    add_imu_flag,
    add_location_flags,
    check_filter,
    filter_params,
    gps_arg,
    info,
    load,
    location_arg,
    profile_arg,
    warn,
)

CONNECT_TIMEOUT_S = 10  # to reach a Dask scheduler


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="accuracy against the file's reference (BROAD's metrics)")
    p.add_argument("files", nargs="+", metavar="FILE")
    add_filter_flag(p, many=True)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument(
        "--offline", action="store_true", help="score the forward-backward (acausal) estimate instead of the causal one"
    )
    add_config_flag(p)
    add_imu_flag(p)
    add_gps_flags(p)
    add_location_flags(p)
    g = p.add_argument_group("parallel")
    g.add_argument(
        "--jobs",
        "-j",
        type=int,
        default=None,
        metavar="N",
        help="evaluate N files at once in worker processes (default: all cores; 1: one after another)",
    )
    g.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run the files on a Dask cluster (e.g. tcp://host:8786; pip install 'ahrs-viz[cluster]'); "
        "its workers read the files at the same paths",
    )
    p.set_defaults(func=run)


def evaluate_file(path: str, names: list, params: dict, config, gps, gps_offset, imu, offline=False) -> dict:
    """One file's rows (one per filter), or its error, and the reader's notes: a task a worker
    process or a Dask worker runs (plain picklable arguments and result, nothing printed)."""
    from ..batch import METRIC_KEYS, evaluate

    notes: list = []
    try:
        data = load(path, config=config, gps=gps, gps_offset=gps_offset, imu=imu, notes=notes)
        rows = []
        for name in names:
            m = evaluate(data, name, params.get(name), offline=offline)
            rows.append({"file": path, "filter": name, **{k: m[k] for k in METRIC_KEYS}})
        return {"rows": rows, "notes": notes, "error": None}
    except UserError as e:
        return {"rows": [], "notes": notes, "error": str(e)}


def run(args) -> int:
    from ..batch import METRIC_KEYS

    # Rows keep the name the user gave ("default" stays "default"), once each.
    names = list(dict.fromkeys(args.filters or ["default"]))
    for n in names:
        check_filter(n)
    from ..config import load_settings

    profile = profile_arg(args)
    field = location_arg(args, load_settings())[1]
    params = {name: filter_params(args, name, field) for name in names}
    jobs = args.jobs if args.jobs is not None else (os.cpu_count() or 1)
    if jobs < 1:
        raise UserError(f"--jobs {jobs}: give 1 or more")
    task = (names, params, profile, gps_arg(args), args.gps_offset, args.imu, args.offline)
    results = run_tasks(args.files, task, jobs, args.scheduler)
    rows, skipped = [], []
    for path, res in zip(args.files, results, strict=True):
        for kind, text in res["notes"]:
            (warn if kind == "warning" else info)(text)
        if res["error"] is not None:
            if len(args.files) == 1:
                raise UserError(res["error"])
            warn(f"left out: {res['error']}")
            skipped.append({"file": path, "error": res["error"]})
        rows += res["rows"]
    if not rows:
        raise UserError("no file could be evaluated")
    if args.json:
        if len(rows) == 1 and not skipped:
            print(json.dumps(json_safe({k: rows[0][k] for k in METRIC_KEYS}), allow_nan=False))
        else:
            print(
                json.dumps(
                    json_safe({"results": rows, "means": means(rows, names), "skipped": skipped}),
                    indent=2,
                    allow_nan=False,
                )
            )
        return 1 if skipped else 0
    print_table(rows, names, len(args.files) - len(skipped) > 1)
    return 1 if skipped else 0


def run_tasks(files: list, task: tuple, jobs: int, scheduler: str | None) -> list:
    """:func:`evaluate_file` over ``files``, results in the files' order, with the progress bar:
    here (one job or one file), in a process pool, or on a Dask cluster."""
    bar = TerminalProgress()
    out: list = [None] * len(files)
    try:
        if scheduler:
            _on_dask(files, task, scheduler, out, bar)
        elif jobs == 1 or len(files) == 1:
            for k, path in enumerate(files):
                bar(k / len(files), Path(path).name)
                out[k] = evaluate_file(path, *task)
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor, as_completed

            # Forked workers inherit the kernels loaded here instead of each loading them again (where
            # the platform forks; elsewhere each worker loads them from the on-disk cache).
            ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
            if ctx is not None:
                _warm(task[0])
            with ProcessPoolExecutor(max_workers=min(jobs, len(files)), mp_context=ctx) as pool:
                futures = {pool.submit(evaluate_file, path, *task): k for k, path in enumerate(files)}
                try:
                    for done, f in enumerate(as_completed(futures), start=1):
                        k = futures[f]
                        out[k] = f.result()
                        bar(done / len(files), Path(files[k]).name)
                except BaseException:
                    pool.shutdown(wait=False, cancel_futures=True)
                    raise
        bar(1.0, "done")
    finally:
        bar.done()
    return out


def _warm(names) -> None:
    """Load (or compile) each filter's batch kernel here, on a few samples."""
    from ..batch import run_filter
    from ..samples import ImuData

    n = 4
    data = ImuData(
        t=np.arange(n) * 0.01,
        gyr=np.zeros((n, 3)),
        acc=np.tile([0.0, 0.0, -9.8], (n, 1)),
        mag=np.tile([20.0, 0.0, 40.0], (n, 1)),
    )
    for name in names:
        run_filter(name, data)


def _on_dask(files, task, scheduler: str, out: list, bar) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise UserError("--scheduler needs Dask: pip install 'ahrs-viz[cluster]'") from None
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as e:
        raise UserError(f"--scheduler {scheduler}: cannot connect ({e})") from None
    with client:
        futures = [
            client.submit(evaluate_file, path, *task, key=f"ahrs-viz-eval-{k}-{Path(path).name}", pure=False)
            for k, path in enumerate(files)
        ]
        index = {f.key: k for k, f in enumerate(futures)}
        for done, f in enumerate(as_completed(futures), start=1):
            k = index[f.key]
            try:
                out[k] = f.result()
            except Exception as e:  # the worker died or could not import ahrs-viz: that file's error
                out[k] = {"rows": [], "notes": [], "error": f"{files[k]}: the cluster could not evaluate it ({e})"}
            bar(done / len(files), Path(files[k]).name)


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
        out[name] = {
            k: float(np.mean([r[k] for r in rs]))
            for k in ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg")
        }
    return out


def print_table(rows, names, with_means: bool) -> None:
    header = (
        f"{'file':<40} {'filter':<14} {'total°':>8} {'heading°':>9} {'incl.°':>8} {'samples':>8} "
        f"{'samples/s':>11} {'start-up s':>10}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{Path(r['file']).name[:40]:<40} {r['filter']:<14} {r['total_rmse_deg']:>8.2f} "
            f"{r['heading_rmse_deg']:>9.2f} {r['inclination_rmse_deg']:>8.2f} {r['samples']:>8d} "
            f"{r['filter_samples_per_s']:>11.0f} {r['filter_startup_s']:>10.3f}"
        )
    if with_means:
        print("-" * len(header))
        for name, m in means(rows, names).items():
            print(
                f"{'mean':<40} {name:<14} {m['total_rmse_deg']:>8.2f} {m['heading_rmse_deg']:>9.2f} "
                f"{m['inclination_rmse_deg']:>8.2f}"
            )
