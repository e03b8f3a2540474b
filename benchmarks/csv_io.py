"""Which CSV reader and writer plain_csv uses, measured: an hour at 100 Hz (the simulator's airshow,
360,000 rows, 16 columns) read, and its estimates (8 columns of ``%.6f``/``%.9f``/``%.4f``)
written, by every candidate installed, beside the machine's floor in the same run.

    python benchmarks/csv_io.py [--hours 1] [--repeat 3] [--file X.csv]

Readers: ``np.loadtxt`` over the lines (the careful path), ``np.genfromtxt``, ``pyarrow.csv``
(threads and one thread), ``pandas.read_csv`` and ``polars.read_csv`` where installed; each gives
the same array or is marked. Writers: ``np.savetxt``, a block of rows per ``%``
(``plain_csv.write_rows`` in Python), the compiled fixed-point formatter (``fixed_text``), and
``pyarrow.csv.write_csv``, ``pandas``, ``polars`` where installed; those that do not write
Python's ``%`` text byte for byte are marked (pyarrow writes the shortest repr: other text). The
floor: reading the file's bytes, and writing as many bytes to a file. Figures: best of --repeat,
wall and CPU seconds (CPU counts every thread; on a loaded machine it is the steadier figure),
with the load average.
"""

from __future__ import annotations

import argparse
import io
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

FMTS = ["%.6f"] + ["%.9f"] * 4 + ["%.4f"] * 3


def cpu() -> float:
    t = os.times()
    return t.user + t.system


def best(fn, repeat: int):
    """(wall s, CPU s, result) of the fastest of ``repeat`` calls."""
    out = None
    runs = []
    for _ in range(repeat):
        w, c = time.perf_counter(), cpu()
        out = fn()
        runs.append((time.perf_counter() - w, cpu() - c))
    wall, c = min(runs)
    return wall, c, out


def readers(path: Path, ncols: int):
    raw = path.read_bytes()
    off = raw.index(b"\n") + 1

    def loadtxt():
        lines = raw.decode("utf-8").splitlines(keepends=True)[1:]
        return np.loadtxt(lines, delimiter=",", comments="#", ndmin=2)

    def genfromtxt():
        return np.genfromtxt(io.BytesIO(raw[off:]), delimiter=",", comments="#")

    out = {"np.loadtxt (the careful path)": loadtxt, "np.genfromtxt": genfromtxt}
    try:
        import pyarrow as pa
        from pyarrow import csv as pacsv

        names = [f"c{k}" for k in range(ncols)]

        def arrow(threads):
            def read():
                t = pacsv.read_csv(
                    pa.py_buffer(memoryview(raw)[off:]),
                    read_options=pacsv.ReadOptions(column_names=names, use_threads=threads, block_size=1 << 22),
                    parse_options=pacsv.ParseOptions(quote_char=False, escape_char=False, double_quote=False),
                    convert_options=pacsv.ConvertOptions(
                        column_types={c: pa.float64() for c in names}, null_values=[], strings_can_be_null=False
                    ),
                )
                return np.column_stack([c.to_numpy() for c in t.columns])

            return read

        out["pyarrow.csv, threads"] = arrow(True)
        out["pyarrow.csv, one thread"] = arrow(False)
    except ImportError:
        pass
    try:
        import pandas as pd

        out["pandas.read_csv (c engine)"] = lambda: pd.read_csv(io.BytesIO(raw), comment="#").to_numpy()
    except ImportError:
        pass
    try:
        import polars as pl

        out["polars.read_csv"] = lambda: pl.read_csv(io.BytesIO(raw), comment_prefix="#").to_numpy()
    except ImportError:
        pass
    return out


def writers(table: np.ndarray, folder: Path):
    from ahrs_viz.formats import plain_csv

    target = folder / "out.csv"

    def savetxt():
        np.savetxt(target, table, fmt=FMTS, delimiter=",")

    def blocks():
        with open(target, "w", newline="\n") as f:
            row = ",".join(FMTS) + "\n"
            for i in range(0, len(table), plain_csv.ROWS_PER_BLOCK):
                b = table[i : i + plain_csv.ROWS_PER_BLOCK]
                f.write((row * len(b)) % tuple(b.ravel().tolist()))

    def compiled():
        with open(target, "w", newline="\n") as f:
            plain_csv.write_rows(f, table, FMTS)  # (all %.Nf, over COMPILED_ROWS rows: compiled)

    out = {"np.savetxt": savetxt, "% per block of rows (Python)": blocks, "compiled %.Nf (fixed_text)": compiled}
    try:
        import pyarrow as pa
        from pyarrow import csv as pacsv

        names = [f"c{k}" for k in range(table.shape[1])]

        def arrow():
            pacsv.write_csv(
                pa.table({n: table[:, k] for k, n in enumerate(names)}),
                target,
                pacsv.WriteOptions(include_header=False, quoting_style="none"),
            )

        out["pyarrow.csv.write_csv"] = arrow
    except ImportError:
        pass
    try:
        import pandas as pd

        out["pandas.to_csv (float_format %.9f)"] = lambda: pd.DataFrame(table).to_csv(
            target, header=False, index=False, float_format="%.9f"
        )
    except ImportError:
        pass
    return out, target


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--file", type=Path, default=None, help="a plain CSV to read instead of the simulated hour")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import broad

    from ahrs_viz import rotation as rot
    from ahrs_viz.formats import plain_csv
    from ahrs_viz.sim import simulate

    print("machine:", broad.machine(), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        if args.file is None:
            path = folder / "hour.csv"
            data = simulate("airshow", seconds=3600.0 * args.hours, rate=100.0, seed=1)
            plain_csv.write_csv(path, data)
        else:
            from ahrs_viz import formats

            path, data = args.file, formats.load(args.file)
        ncols = len(path.open().readline().split(","))
        size = path.stat().st_size
        print(
            f"read: {path.name}, {len(data)} rows x {ncols} columns, {size / 1e6:.0f} MB "
            f"(best of {args.repeat}; load {os.getloadavg()[0]:.1f})",
            flush=True,
        )
        wall, c, _ = best(path.read_bytes, args.repeat)
        print(f"  {'floor: the bytes read (page cache)':<40} {wall:6.3f} s wall {c:6.3f} s CPU", flush=True)
        ref = None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for name, fn in readers(path, ncols).items():
                wall, c, arr = best(fn, args.repeat)
                ref = arr if ref is None else ref
                same = "same array" if np.array_equal(arr, ref, equal_nan=True) else "OTHER VALUES"
                print(
                    f"  {name:<40} {wall:6.3f} s wall {c:6.3f} s CPU  {size / wall / 1e6:5.0f} MB/s  {same}; "
                    f"load {os.getloadavg()[0]:.1f}",
                    flush=True,
                )
        q = data.ref_q
        table = np.column_stack([data.t, q, np.rad2deg(rot.quat_to_euler(q))])
        expected = "".join((",".join(FMTS) + "\n") % tuple(r) for r in table.tolist()).encode()
        print(f"write: {len(table)} estimates x 8 columns, {len(expected) / 1e6:.0f} MB of text", flush=True)
        floor = folder / "floor.bin"
        wall, c, _ = best(lambda: floor.write_bytes(expected), args.repeat)
        print(f"  {'floor: as many bytes written':<40} {wall:6.3f} s wall {c:6.3f} s CPU", flush=True)
        fns, target = writers(table, folder)
        fns["compiled %.Nf (fixed_text)"]()  # numba: load the formatter from its cache (or compile it) first
        for name, fn in fns.items():
            wall, c, _ = best(fn, args.repeat)
            same = "Python's % text" if target.read_bytes() == expected else "OTHER TEXT"
            print(
                f"  {name:<40} {wall:6.3f} s wall {c:6.3f} s CPU  {len(expected) / wall / 1e6:5.0f} MB/s  {same}; "
                f"load {os.getloadavg()[0]:.1f}",
                flush=True,
            )
    print("machine:", broad.machine())
    return 0


if __name__ == "__main__":
    sys.exit(main())
