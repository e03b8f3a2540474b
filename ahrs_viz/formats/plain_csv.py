"""Plain CSV: one row per sample under a header row.

Columns (by name, in any order; others are ignored):

- required ``t,gx,gy,gz,ax,ay,az``: time (s), body rate (rad/s), specific force (m/s²), body FRD;
- ``mx,my,mz``: magnetic field (µT), body FRD; without them the file is 6-axis;
- ``qw,qx,qy,qz``: reference attitude (body -> NED); ``temp_c``: temperature (°C);
- ``movement``: 1 where errors are to be computed (BROAD's mask), 0 elsewhere;
- ``speed_mps``: forward speed along body x (m/s; GPS ground speed, airspeed) for the centripetal
  correction; ``nan`` where unknown;
- ``north_m,east_m``: the true position (the simulator's), metres north and east, in ``meta["true_ne"]``.

Lines starting with ``#`` are comments. A row that does not parse, or has more or fewer fields than
the header, is counted, skipped and named in a warning; a gzip-compressed file (``.csv.gz``) is read
the same way. A UTF-8 byte-order mark (as spreadsheets save CSV) is ignored. A file is refused, in
one line, beyond the bounds of :mod:`ahrs_viz.limits` (text size, line length, rows, time span).
"""

from __future__ import annotations

import gzip
import io
import re
import typing
import warnings as _warnings
import zlib
from pathlib import Path

import numpy as np

from ..errors import FormatError
from ..limits import MAX_CSV_ROWS, MAX_LINE_BYTES, MAX_TEXT_BYTES, check_rows, check_times
from ..samples import ImuData

REQUIRED = ("t", "gx", "gy", "gz", "ax", "ay", "az")
MAG = ("mx", "my", "mz")
REF = ("qw", "qx", "qy", "qz")
SPEED = "speed_mps"
TRUE_NE = ("north_m", "east_m")  # the simulator's true position (m from true north's origin), meta["true_ne"]
COLUMNS = REQUIRED + MAG + REF + ("temp_c", "movement", SPEED) + TRUE_NE  # every column read; others are ignored
MAX_WARNINGS = 20
ROWS_PER_BLOCK = 16384  # rows formatted by one % operation in write_rows
COMPILED_ROWS = 20000  # from this many rows write_rows formats compiled (fewer: not worth loading numba)
COMPILED_BLOCK = 1 << 16  # rows formatted by one compiled call (bounds the buffer: ~8 MB)


def _open_text(path: Path) -> io.TextIOBase:
    with open(path, "rb") as f:
        magic = f.read(2)
    if magic == b"\x1f\x8b":
        return io.TextIOWrapper(gzip.open(path, "rb"), encoding="utf-8-sig", errors="replace", newline="")
    return open(path, encoding="utf-8-sig", errors="replace", newline="")


def read_header(path: Path) -> tuple[list[str], int]:
    """Column names and the 1-based line number of the header row."""
    with _open_text(path) as f:
        for lineno in range(1, 1001):  # (a header after 1000 comment lines is no CSV of ours)
            line = f.readline(MAX_LINE_BYTES)  # bounded: a gzip bomb may be one endless line
            if not line:
                break
            if len(line) >= MAX_LINE_BYTES:
                raise FormatError(f"{path}:{lineno}: line longer than {MAX_LINE_BYTES} bytes")
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            return [c.strip().lower() for c in s.split(",")], lineno
    raise FormatError(f"{path}: no header row (expected columns {','.join(REQUIRED + MAG)})")


def looks_like_csv(path: Path) -> bool:
    try:
        cols, _ = read_header(path)
    except (FormatError, OSError, EOFError, zlib.error, UnicodeDecodeError):  # (BadGzipFile is an OSError)
        return False
    return all(c in cols for c in REQUIRED)


def read_csv(path: str | Path, *, fast: bool = True) -> ImuData:
    """Read a plain CSV file into :class:`ImuData` (``fast=False``: without pyarrow, see
    :func:`_parse_rows`)."""
    path = Path(path)
    cols, header_line = read_header(path)
    missing = [c for c in REQUIRED if c not in cols]
    if missing:
        raise FormatError(
            f"{path}: header lacks column(s) {','.join(missing)} (found {','.join(cols)}); "
            f"expected at least {','.join(REQUIRED + MAG)}"
        )
    if len(set(cols)) != len(cols):
        dup = sorted({c for c in cols if cols.count(c) > 1})
        raise FormatError(f"{path}: column(s) {','.join(dup)} appear more than once in the header")
    wanted = [c for c in COLUMNS if c in cols]
    idx = [cols.index(c) for c in wanted]
    bad_at: list[tuple[int, str]] = []
    table, warnings, bad = _parse_rows(path, header_line, len(cols), idx, bad_at, fast)
    if len(table) == 0:
        raise FormatError(f"{path}: no data rows after the header")
    check_times(path, table[:, wanted.index("t")], 1, "data row")
    col = {name: table[:, k] for k, name in enumerate(wanted)}
    # bad_at: (index of the next good row, "line N: why") of each row skipped (a replay marks them)
    return columns_to_data(
        col, {"format": "csv", "path": str(path), "warnings": warnings, "bad_lines": bad, "bad_at": bad_at}
    )


def columns_to_data(col: dict, meta: dict) -> ImuData:
    """:class:`ImuData` from float columns named as a CSV's (``t``, ``gx``...; a Parquet file's
    too): the reference normalised, ``movement`` as a mask; a warning in ``meta`` where time goes
    backwards."""

    def group(names: tuple[str, ...] | list[str]) -> np.ndarray | None:
        return np.column_stack([col[c] for c in names]) if all(c in col for c in names) else None

    ref = group(REF)
    if ref is not None:
        n = np.linalg.norm(ref, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            ref = np.where(n > 0, ref / n, np.nan)
    true_ne = group(TRUE_NE)
    if true_ne is not None:
        meta["true_ne"] = true_ne
    t = col["t"]
    gyr, acc = group(("gx", "gy", "gz")), group(("ax", "ay", "az"))
    assert gyr is not None and acc is not None  # REQUIRED columns: the header was checked before
    back = int(np.sum(np.diff(t) < 0))
    if back:
        meta["warnings"].append(f"{meta['path']}: time goes backwards at {back} row(s)")
    return ImuData(
        t=t,
        gyr=gyr,
        acc=acc,
        mag=group(MAG),
        temp=col.get("temp_c"),
        ref_q=ref,
        movement=None if "movement" not in col else np.nan_to_num(col["movement"]) > 0.5,
        speed=col.get(SPEED),
        meta=meta,
    )


def _read_bytes(path: Path) -> tuple[bytes, str | None, int]:
    """The whole text as bytes (a UTF-8 byte-order mark removed), its count of ``\\n``, and what
    went wrong where a compressed file is damaged or cut off: then the text is what decompressed before the damage
    (the rows up to it still count). Refused beyond :data:`MAX_TEXT_BYTES` of text or a line of
    :data:`MAX_LINE_BYTES` (a gzip bomb: 1 MB that inflates to a 1 GiB line), checked as it
    inflates, so memory stays bounded."""
    size = path.stat().st_size
    lines = _LineCheck(path)
    if size > MAX_TEXT_BYTES:
        raise FormatError(f"{path}: {size} bytes, more than the {MAX_TEXT_BYTES} ahrs-viz reads as text")
    raw = path.read_bytes()
    if raw[:2] != b"\x1f\x8b":
        lines.feed(raw)
        return _no_bom(raw), None, lines.lineno - 1
    out: list[bytes] = []
    total = 0
    problem = None
    while raw:
        d = zlib.decompressobj(16 + zlib.MAX_WBITS)  # one gzip member
        i, step = 0, 1 << 16
        try:
            while i < len(raw) and not d.eof:  # in pieces: damage loses at most the piece it is in
                piece = d.decompress(raw[i : i + step], 1 << 20)
                i += step
                while True:
                    total += len(piece)
                    if total > MAX_TEXT_BYTES:
                        raise FormatError(
                            f"{path}: inflates to more than {MAX_TEXT_BYTES} bytes of text (a compression bomb?)"
                        )
                    lines.feed(piece)
                    out.append(piece)
                    if not d.unconsumed_tail:
                        break
                    piece = d.decompress(d.unconsumed_tail, 1 << 20)
        except zlib.error as e:
            problem = f"damaged compressed data ({e})"
            break
        if not d.eof:
            problem = "the compressed file ends early (cut off)"
            break
        raw = (d.unused_data + raw[i:]).lstrip(b"\x00")  # the next member, if any
    return _no_bom(b"".join(out)), problem, lines.lineno - 1


def _no_bom(raw: bytes) -> bytes:
    return raw[3:] if raw.startswith(b"\xef\xbb\xbf") else raw


class _LineCheck:
    """Refuses a line longer than MAX_LINE_BYTES, or more lines than a CSV may have (the header
    among the first 1000), fed the text piece by piece: a bomb stops as soon as it is one."""

    def __init__(self, path: str | Path) -> None:
        self.path, self.run, self.lineno = path, 0, 1

    def feed(self, piece: bytes) -> None:
        nl = np.flatnonzero(np.frombuffer(piece, dtype=np.uint8) == 10)
        if len(nl) == 0:
            longest, at = self.run + len(piece), 0
            self.run += len(piece)
        else:
            lens = np.diff(nl, prepend=-1) - 1
            lens[0] += self.run
            at = int(np.argmax(lens))
            longest = int(lens[at])
            self.run = len(piece) - 1 - int(nl[-1])
        if max(longest, self.run) > MAX_LINE_BYTES:
            raise FormatError(f"{self.path}:{self.lineno + at}: line longer than {MAX_LINE_BYTES} bytes")
        self.lineno += len(nl)
        if self.lineno > MAX_CSV_ROWS + 1000:
            raise FormatError(f"{self.path}: more than {MAX_CSV_ROWS} lines, more than ahrs-viz reads from one file")


def _parse_rows(
    path: Path, header_line: int, ncols: int, idx: list[int], bad_at: list | None = None, fast: bool = True
) -> tuple[np.ndarray, list[str], int]:
    """All data rows as a float array: pyarrow's CSV reader where the file is clean (no comment
    row after the header, every field a number, every row as wide as the header), else NumPy's
    parser, and a line-by-line pass where that fails. ``fast=False`` skips pyarrow (the tests
    hold both to the same arrays, warnings and errors on every file).

    A last line without its newline was cut off (crash, full disk): it is dropped with a warning
    even when what is left of it would parse, since its last number may be incomplete. ``bad_at``
    receives (index of the next good row, "line N: why") for each row skipped.
    """
    raw, problem, newlines = _read_bytes(path)
    if fast:
        done = _parse_arrow(path, raw, problem, newlines, header_line, ncols, idx, bad_at)
        if done is not None:
            return done
    text = raw.decode("utf-8", "replace")
    del raw
    warnings: list[str] = []
    bad = 0
    check_rows(path, text.count("\n") - header_line, "lines", MAX_CSV_ROWS)  # before a string is made of each
    lines = text.splitlines(keepends=True)
    del text
    cut = len(lines) if lines and not lines[-1].endswith(("\n", "\r")) and len(lines) > header_line else None
    end = _end_warning(path, len(lines), problem, cut is not None)
    if end:
        warnings.append(end)
    if cut is not None:
        bad += 1
        lines = lines[:-1]
    body = lines[header_line:]
    try:
        with _warnings.catch_warnings():
            _warnings.simplefilter("ignore", UserWarning)  # "input contained no data": said below, in one line
            table = np.loadtxt(body, delimiter=",", comments="#", ndmin=2)
        if len(table) == 0:
            table = np.zeros((0, len(idx)))
        elif table.shape[1] != ncols:  # (loadtxt wants every row as wide as the first only)
            raise ValueError
        else:
            table = table[:, idx].reshape(-1, len(idx))
        if cut is not None and bad_at is not None:
            bad_at.append((len(table), f"line {cut}: cut off"))
        return table, warnings, bad
    except ValueError:
        pass
    rows = []
    for lineno, line in enumerate(body, start=header_line + 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split(",")
        reason = None
        if len(parts) != ncols:
            reason = f"{len(parts)} fields, expected {ncols}"
        else:
            try:
                rows.append([float(parts[i]) for i in idx])
            except ValueError:
                reason = "a field is not a number"
        if reason:
            bad += 1
            if bad_at is not None:
                bad_at.append((len(rows), f"line {lineno}: {reason}"))
            if len(warnings) < MAX_WARNINGS:
                warnings.append(f"{path}:{lineno}: skipped row: {reason}")
    if cut is not None and bad_at is not None:
        bad_at.append((len(rows), f"line {cut}: cut off"))
    if bad > MAX_WARNINGS:
        warnings.append(f"{path}: {bad} malformed rows skipped in all")
    return np.array(rows, dtype=float).reshape(-1, len(idx)), warnings, bad


def _end_warning(path: Path, total: int, problem: str | None, cut: bool) -> str | None:
    """The warning about the file's end (``total``: its lines): the last line cut off, the
    compressed data damaged or cut."""
    if cut:
        return f"{path}:{total}: " + (
            f"{problem}: read up to line {total - 1}"
            if problem
            else "dropped the last line: the file ends mid-line (cut off)"
        )
    return f"{path}:{total}: {problem}: read up to line {total}" if problem else None


def _parse_arrow(
    path: Path,
    raw: bytes,
    problem: str | None,
    newlines: int,
    header_line: int,
    ncols: int,
    idx: list[int],
    bad_at: list | None,
) -> tuple[np.ndarray, list[str], int] | None:
    """:func:`_parse_rows`'s result through pyarrow, or None where the file needs the careful
    path. It takes only text whose lines the careful path splits the same way (``\\n`` or
    ``\\r\\n`` endings) with no comment after the header and no ``nan(...)`` (which pyarrow
    reads and NumPy refuses); any row pyarrow cannot take whole (a field that is no number, too
    few or too many fields) sends the file to the careful path, which names the line."""
    if raw.find(b"\r") >= 0 and raw.count(b"\r") != raw.count(b"\r\n"):
        return None
    off = 0
    for _ in range(header_line):
        off = raw.find(b"\n", off) + 1
        if off == 0:
            return None
    if len(raw[:off].decode("utf-8", "replace").splitlines()) != header_line:  # (a form feed in a comment)
        return None
    body = memoryview(raw)[off:]
    if raw.find(b"#", off) >= 0 or raw.find(b"(", off) >= 0:
        return None
    n_lines = newlines - header_line  # (the header and the lines before it end in one each)
    warnings: list[str] = []
    bad = 0
    cut = None
    if len(body) and raw[-1:] != b"\n":
        n_lines += 1
        bad += 1
        body = body[: raw.rfind(b"\n") + 1 - off]
        cut = header_line + n_lines
    end = _end_warning(path, header_line + n_lines, problem, cut is not None)
    if end:
        warnings.append(end)
    check_rows(path, newlines - header_line, "lines", MAX_CSV_ROWS)  # (the careful path's check)
    try:
        import pyarrow as pa
        from pyarrow import csv as pacsv
    except ImportError:  # pragma: no cover - pyarrow is a dependency; the careful path still works
        return None
    names = [f"c{k}" for k in range(ncols)]
    try:
        table = pacsv.read_csv(
            pa.py_buffer(body),
            read_options=pacsv.ReadOptions(column_names=names, block_size=1 << 22),
            parse_options=pacsv.ParseOptions(quote_char=False, escape_char=False, double_quote=False),
            convert_options=pacsv.ConvertOptions(
                include_columns=names,
                column_types={c: pa.float64() for c in names},
                null_values=[],
                strings_can_be_null=False,
                quoted_strings_can_be_null=False,
            ),
        )
    except (pa.ArrowException, ValueError):
        return None
    if table.num_rows == 0:
        return None  # no data rows: the careful path says so as before
    out = np.empty((len(idx), table.num_rows))
    for k, i in enumerate(idx):
        out[k] = table.column(i).to_numpy()
    out = out.T  # (rows, columns) with each column contiguous, as the arrays made of them want
    if cut is not None and bad_at is not None:
        bad_at.append((len(out), f"line {cut}: cut off"))
    return out, warnings, bad


def write_csv(path: str | Path, data: ImuData, comments: list[str] | None = None, extra: dict | None = None) -> None:
    """Write ``data`` as plain CSV (with reference, temperature, mask and speed columns when present,
    then the ``extra`` columns: name -> (N,) array)."""
    names, blocks, fmts = data_columns(data, extra)
    table = np.hstack(blocks)
    header = "".join(f"# {c}\n" for c in (comments or [])) + ",".join(names)
    opener = gzip.open if str(path).endswith(".gz") else open
    with opener(path, "wt", newline="\n") as f:
        f.write(header + "\n")
        write_rows(f, table, fmts)


def data_columns(data: ImuData, extra: dict | None = None) -> tuple[list[str], list[np.ndarray], list[str]]:
    """The columns a file of ``data`` has (then the ``extra`` ones: name -> (N,) array): their
    names, the (N, k) blocks of values, and each column's printf format in a CSV."""
    names = list(REQUIRED)
    blocks = [data.t[:, None], data.gyr, data.acc]
    fmts = ["%.6f"] + ["%.7g"] * 6
    if data.mag is not None:
        names += MAG
        blocks.append(data.mag)
        fmts += ["%.7g"] * 3
    if data.ref_q is not None:
        names += REF
        blocks.append(data.ref_q)
        fmts += ["%.9f"] * 4
    if data.temp is not None:
        names.append("temp_c")
        blocks.append(data.temp[:, None])
        fmts.append("%.3f")
    if data.movement is not None:
        names.append("movement")
        blocks.append(data.movement[:, None].astype(float))
        fmts.append("%d")
    if data.speed is not None:
        names.append(SPEED)
        blocks.append(data.speed[:, None])
        fmts.append("%.3f")
    for name, values in (extra or {}).items():
        names.append(name)
        blocks.append(np.asarray(values, dtype=float).reshape(-1, 1))
        fmts.append("%.3f")
    return names, blocks, fmts


def write_rows(f: typing.IO[str], table: np.ndarray, fmts: list[str]) -> None:
    """The rows of ``table`` as CSV lines, column k formatted by the printf format ``fmts[k]``.

    The same text as ``np.savetxt(f, table, fmt=fmts, delimiter=",")``. Formats all ``%.Nf``
    over at least :data:`COMPILED_ROWS` rows: compiled (:mod:`.fixed_text`, ten times Python's
    speed); else a block of rows at a time with a single ``%`` (twice savetxt's speed: savetxt
    formats row by row in Python).
    """
    table = np.asarray(table, dtype=float)
    decimals = fixed_decimals(fmts)
    binary = getattr(f, "buffer", None)
    if decimals is not None and len(table) >= COMPILED_ROWS and binary is not None:
        from .fixed_text import format_fixed

        f.flush()
        for i in range(0, len(table), COMPILED_BLOCK):
            binary.write(format_fixed(table[i : i + COMPILED_BLOCK], decimals, fmts))
        return
    row = ",".join(fmts) + "\n"
    for i in range(0, len(table), ROWS_PER_BLOCK):
        block = table[i : i + ROWS_PER_BLOCK]
        f.write((row * len(block)) % tuple(block.ravel().tolist()))


def fixed_decimals(fmts: list[str]) -> list[int] | None:
    """The decimals of each ``%.Nf`` format (N <= 15), or None if any format is another kind."""
    out = []
    for fmt in fmts:
        m = re.fullmatch(r"%\.(\d{1,2})f", fmt)
        if m is None or int(m.group(1)) > 15:
            return None
        out.append(int(m.group(1)))
    return out
