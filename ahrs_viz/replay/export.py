"""A time range of a file, written to a new recording or plain CSV.

- To plain CSV (``.csv``, ``.csv.gz``) or Parquet (``.parquet``: the same columns), from any file: the samples in the range as ahrs-viz reads
  them (decoded and calibrated for a recording), with the reference and the movement mask where
  the file has them. Times are kept as in the source, so a cut lines up with the original.
- To a recording (``.rec``), from a recording only, losslessly: the header and every entry (device
  lines, rejected lines, host events) of the range, byte for byte, at their original times; and,
  before the range, the device's lines that were not samples (its banner, identification, replies),
  since the decoder's state may depend on them. ``ahrs-viz`` decodes the cut to exactly the samples
  of the range. A plain CSV or BROAD file has no device lines to cut, so it cannot become one.

Range bounds are seconds since the file's first sample (what the timeline shows), both included.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import UserError

CSV_SUFFIXES = (".csv", ".csv.gz", ".parquet")  # (Parquet: the same columns, every digit)
REC_SUFFIX = ".rec"


def output_kind(path: str | Path) -> str:
    """``csv``, ``recording`` or ``html``, from the output's name."""
    name = str(path).lower()
    if name.endswith(CSV_SUFFIXES):
        return "csv"
    if name.endswith(REC_SUFFIX):
        return "recording"
    if name.endswith((".html", ".htm")):
        return "html"
    raise UserError(f"{path}: name the output .csv, .csv.gz, .parquet, .rec or .html")


def check_range(t_from: float | None, t_to: float | None, duration: float) -> tuple[float, float]:
    lo = 0.0 if t_from is None else float(t_from)
    hi = duration if t_to is None else float(t_to)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise UserError(f"--from {lo:g} --to {hi:g}: not finite")
    if lo < 0 or hi < lo:
        raise UserError(f"--from {lo:g} --to {hi:g}: expected 0 <= from <= to")
    if lo > duration:
        raise UserError(f"--from {lo:g}: after the end of the file ({duration:.3f} s)")
    return lo, min(hi, duration)


def range_indices(data, t_from: float, t_to: float) -> tuple[int, int]:
    """``[i0, i1)`` of the samples with ``t_from <= t - t[0] <= t_to``."""
    import numpy as np

    from .session import TIME_EPS

    t = data.t - data.t[0]
    t = np.maximum.accumulate(np.where(np.isfinite(t), t, 0.0))
    i0 = int(np.searchsorted(t, t_from - TIME_EPS, side="left"))
    i1 = int(np.searchsorted(t, t_to + TIME_EPS, side="right"))
    if i1 <= i0:
        raise UserError(f"no samples between {t_from:g} s and {t_to:g} s")
    return i0, i1


def export_csv(data, t_from: float, t_to: float, output: str | Path) -> int:
    """The samples in the range as plain CSV (Parquet where ``output`` ends in ``.parquet``);
    returns how many."""
    from ..formats.parquet import write_data
    from ..formats.plain_csv import write_csv

    i0, i1 = range_indices(data, t_from, t_to)
    src = Path(str(data.meta.get("path", "data"))).name
    comments = [
        f"cut from {src}: {t_from:.3f} s to {t_to:.3f} s after its first sample (samples {i0} to "
        f"{i1 - 1}); times as in the source"
    ]
    try:
        if str(output).lower().endswith(".parquet"):
            write_data(output, data.slice(i0, i1), note=comments[0])
        else:
            write_csv(output, data.slice(i0, i1), comments=comments)
    except OSError as e:
        raise UserError(f"{output}: cannot write ({e.strerror or e})") from None
    return i1 - i0


def export_recording(source: str | Path, t_from: float, t_to: float, output: str | Path, config=None, data=None) -> int:
    """The range of a recording as a new recording, losslessly; returns the samples it decodes to.
    ``data``: the recording decoded already (saves decoding it twice)."""
    from .. import formats
    from ..formats import recording

    if formats.detect_format(source) != "recording":
        raise UserError(f"{source}: only a recording can be cut to a recording (.rec); write .csv instead")
    rec = recording.read_recording(source)
    if data is None:
        data = recording.load_recording(source, config=config)
    i0, i1 = range_indices(data, t_from, t_to)
    device = recording.recording_device(rec, config)
    n = 0  # samples decoded before the entry
    kept = []
    for e in rec.entries:
        if e.kind == "E":
            if i0 <= n < i1:
                kept.append(e)
            continue
        r = device.feed(e.payload, e.t)
        if r.sample is not None:
            if i0 <= n < i1:
                kept.append(e)
            n += 1
        elif (i0 < n < i1) or (n <= i0 and r.bad is None):  # the range's other lines; the device's set-up
            kept.append(e)
    header = dict(rec.header)
    header["cut_from"] = f"{Path(source).name} {t_from:.3f} s to {t_to:.3f} s after its first sample"
    text = recording.header_text(header) + "".join(recording.entry_text(e.t, e.kind, e.payload) for e in kept)
    try:
        Path(output).write_text(text, encoding="ascii", newline="\n")
    except OSError as e:
        raise UserError(f"{output}: cannot write ({e.strerror or e})") from None
    return i1 - i0
