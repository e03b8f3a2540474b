"""Parquet (Apache Parquet, through pyarrow): the same columns as a plain CSV, for people who go on
in pandas or polars.

In: a table with the plain CSV's column names (:data:`.plain_csv.COLUMNS`; ``t,gx,gy,gz,ax,ay,az``
required, others ignored), numeric columns (a null reads as NaN). Its bounds are checked from the
file's footer before any column is read (rows, uncompressed bytes), so that a small file cannot
inflate without end. Out: :func:`write_data` (the samples, with the CSV's columns) and
:func:`write_table` (any float columns: the estimates), float64, zstd-compressed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import FormatError
from ..limits import MAX_SAMPLES, check_rows, check_times
from ..samples import ImuData
from .plain_csv import COLUMNS, REQUIRED, columns_to_data, data_columns

MAGIC = b"PAR1"
MAX_BYTES = MAX_SAMPLES * 8 * len(COLUMNS)  # uncompressed bytes of the columns read


def looks_like_parquet(path: Path) -> bool:
    with open(path, "rb") as f:
        if f.read(4) != MAGIC:
            return False
        f.seek(-4, 2)
        return f.read(4) == MAGIC


def read_parquet(path: str | Path) -> ImuData:
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        pf = pq.ParquetFile(path)
        meta = pf.metadata
        names = [c.lower() for c in pf.schema_arrow.names]
    except (pa.ArrowException, OSError, ValueError) as e:
        raise FormatError(f"{path}: cannot read it as Parquet ({e})") from None
    missing = [c for c in REQUIRED if c not in names]
    if missing:
        raise FormatError(f"{path}: lacks column(s) {','.join(missing)} (found {','.join(names[:40])})")
    if len(set(names)) != len(names):
        dup = sorted({c for c in names if names.count(c) > 1})
        raise FormatError(f"{path}: column(s) {','.join(dup)} appear more than once")
    check_rows(path, meta.num_rows)
    wanted = [c for c in COLUMNS if c in names]
    picked = [pf.schema_arrow.names[names.index(c)] for c in wanted]
    schema = pf.schema_arrow
    for c, orig in zip(wanted, picked, strict=True):
        typ = schema.field(orig).type
        if not (pa.types.is_floating(typ) or pa.types.is_integer(typ) or pa.types.is_boolean(typ)):
            raise FormatError(f"{path}: column {c} is {typ}, not numbers")
    at = [names.index(c) for c in wanted]
    size = sum(meta.row_group(g).column(k).total_uncompressed_size for g in range(meta.num_row_groups) for k in at)
    if size > MAX_BYTES:
        raise FormatError(f"{path}: its columns inflate to {size} bytes, more than the {MAX_BYTES} ahrs-viz reads")
    try:
        table = pf.read(columns=picked)
    except (pa.ArrowException, OSError, ValueError) as e:
        raise FormatError(f"{path}: cannot read it as Parquet ({e})") from None
    if table.num_rows == 0:
        raise FormatError(f"{path}: no rows")
    col = {}
    for c, orig in zip(wanted, picked, strict=True):
        a = table.column(orig).cast(pa.float64()).fill_null(np.nan)
        col[c] = np.ascontiguousarray(a.to_numpy(), dtype=float)
    check_times(path, col["t"], 0, "row")
    return columns_to_data(col, {"format": "parquet", "path": str(path), "warnings": [], "bad_lines": 0, "bad_at": []})


def write_table(path: str | Path, names: list[str], columns: list[np.ndarray], note: str | None = None) -> None:
    """Columns of float64 named ``names`` as a Parquet file; ``note`` in its metadata (``comment``)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({n: np.ascontiguousarray(c, dtype=float) for n, c in zip(names, columns, strict=True)})
    if note:
        table = table.replace_schema_metadata({"comment": note})
    pq.write_table(table, path, compression="zstd")


def write_data(path: str | Path, data: ImuData, note: str | None = None) -> None:
    """``data`` as Parquet with the plain CSV's columns (all digits kept)."""
    names, blocks, _ = data_columns(data)
    table = np.hstack(blocks)
    write_table(path, names, list(table.T), note)
