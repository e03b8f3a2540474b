"""The plain CSV's fast reader and writer hold to the careful ones: the same arrays, warnings and
errors on every file (clean, damaged, mutated at random), the same bytes out; Parquet round-trips."""

import gzip
import io
import zlib

import numpy as np
import pytest

from ahrs_viz import batch, cli, formats
from ahrs_viz import rotation as rot
from ahrs_viz.errors import FormatError
from ahrs_viz.formats import plain_csv
from ahrs_viz.samples import ImuData

HEAD = "t,gx,gy,gz,ax,ay,az,mx,my,mz"
ROW = "{t},0.01,-0.02,0.03,0.1,-0.2,-9.81,20,-1,40\n"


def rows(n, t0=0.0):
    return "".join(ROW.format(t=f"{t0 + k * 0.01:.2f}") for k in range(n))


def written(n=300, ref=True, speed=True):
    rng = np.random.default_rng(2)
    t = np.arange(n) * 0.01
    q = rot.euler_to_quat(rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-3, 3, n))
    sp = rng.uniform(0, 50, n)
    sp[::7] = np.nan
    return ImuData(
        t=t,
        gyr=rng.normal(size=(n, 3)),
        acc=rng.normal(size=(n, 3)) * 9.8,
        mag=rng.normal(size=(n, 3)) * 40,
        temp=20 + rng.normal(size=n),
        ref_q=q if ref else None,
        movement=rng.uniform(size=n) > 0.5,
        speed=sp if speed else None,
    )


def gz(b: bytes) -> bytes:
    return gzip.compress(b, mtime=0)


# name -> file bytes: every way a CSV reaches the reader (the rules of formats/plain_csv.py)
CASES = {
    "clean": (HEAD + "\n" + rows(50)).encode(),
    "crlf": (HEAD + "\n" + rows(50)).replace("\n", "\r\n").encode(),
    "lone cr": (HEAD + "\n" + rows(20)).replace("\n", "\r").encode(),
    "bom": b"\xef\xbb\xbf" + (HEAD + "\n" + rows(20)).encode(),
    "comments before the header": ("# made by hand\n#\n\n" + HEAD + "\n" + rows(20)).encode(),
    "comment rows among the data": (HEAD + "\n" + rows(5) + "# a note\n" + rows(5, 1.0)).encode(),
    "trailing comment": (HEAD + "\n" + rows(3) + ROW.format(t="0.5").replace("\n", " # hi\n")).encode(),
    "blank lines": (HEAD + "\n\n" + rows(5) + "\n\n" + rows(5, 1.0)).encode(),
    "whitespace lines": (HEAD + "\n" + rows(5) + "   \n\t\n" + rows(5, 1.0)).encode(),
    "spaces around fields": (HEAD + "\n" + rows(5).replace(",", " , ")).encode(),
    "a field not a number": (HEAD + "\n" + rows(5) + ROW.format(t="0.9").replace("0.01", "zz") + rows(3, 2)).encode(),
    "an empty field": (HEAD + "\n" + rows(5) + ROW.format(t="0.9").replace("0.01", "") + rows(3, 2)).encode(),
    "too few fields": (HEAD + "\n" + rows(5) + "0.9,1,2\n" + rows(3, 2)).encode(),
    "too many fields": (HEAD + "\n" + rows(5) + ROW.format(t="0.9").replace("\n", ",7\n") + rows(3, 2)).encode(),
    "first row too wide": (HEAD + "\n" + ROW.format(t="0").replace("\n", ",7\n") + rows(3, 2)).encode(),
    "many bad rows": (HEAD + "\n" + "x\n" * 40 + rows(5)).encode(),
    "cut mid-line": (HEAD + "\n" + rows(10) + "0.5,0.01,0.0").encode(),
    "cut after a cr": (HEAD + "\n" + rows(10)).replace("\n", "\r\n").encode()[:-1],
    "only the header": (HEAD + "\n").encode(),
    "the header without newline": HEAD.encode(),
    "no data, blank lines": (HEAD + "\n\n\n").encode(),
    "nan and inf": (HEAD + "\n" + rows(3) + "0.5,nan,NaN,-nan,inf,-inf,Infinity,+inf,1e400,-0\n").encode(),
    "nan with payload": (HEAD + "\n" + rows(3) + "0.5,nan(1),0,0,0,0,-9.8,1,1,1\n").encode(),
    "quoted field": (HEAD + "\n" + rows(3) + '"0.5",0,0,0,0,0,-9.8,1,1,1\n').encode(),
    "number forms": (HEAD + "\n" + "0,1.,.5,+1,-1e5,1E5,1e+5,0001,5e0005,1.e1\n").encode(),
    "underscore and hex": (HEAD + "\n" + rows(3) + "0.5,1_0,0x10,0,0,0,-9.8,1,1,1\n").encode(),
    "form feed in a row": (HEAD + "\n" + rows(3) + "0.5,0,0\x0c0,0,0,-9.8,1,1,1\n").encode(),
    "form feed in a comment": ("# a\x0cb\n" + HEAD + "\n" + rows(5)).encode(),
    "nul bytes": (HEAD + "\n" + rows(3)).encode() + b"\x00\x00\n" + rows(3, 1).encode(),
    "not utf-8": (HEAD + "\n" + rows(3)).encode() + b"\xff\xfe,1,2\n" + rows(3, 1).encode(),
    "text in an ignored column": ("note," + HEAD + "\n" + "".join("hi," + ROW.format(t=k) for k in range(5))).encode(),
    "columns in another order": ("az,ay,ax,gz,gy,gx,t\n" + "-9.8,0,0,0.3,0.2,0.1,0.5\n-9.8,0,0,0,0,0,0.6\n").encode(),
    "six-axis": ("t,gx,gy,gz,ax,ay,az\n" + "0,0,0,0,0,0,-9.8\n0.01,0,0,0,0,0,-9.8\n").encode(),
    "header with a trailing comma": (HEAD + ",\n" + rows(5).replace("\n", ",\n")).encode(),
    "upper-case header": (HEAD.upper() + "\n" + rows(5)).encode(),
    "time goes backwards": (HEAD + "\n" + rows(5, 1.0) + rows(5)).encode(),
    "time not finite": (HEAD + "\n" + rows(3) + ROW.format(t="nan")).encode(),
    "time in milliseconds": (HEAD + "\n" + rows(3) + ROW.format(t="1.7e12")).encode(),
    "missing column": (b"t,gx,gy,ax,ay,az\n0,0,0,0,0,-9.8\n"),
    "duplicate column": (b"t,gx,gy,gz,ax,ay,az,gx\n0,0,0,0,0,0,-9.8,1\n"),
    "gzip": gz((HEAD + "\n" + rows(50)).encode()),
    "gzip cut": gz((HEAD + "\n" + rows(400)).encode())[:-200],
    "gzip two members": gz((HEAD + "\n" + rows(5)).encode()) + gz(rows(5, 1.0).encode()),
}


def case_files(tmp_path):
    out = {}
    for k, (name, data) in enumerate(CASES.items()):
        path = tmp_path / f"case{k:02d}.csv"
        path.write_bytes(data)
        out[name] = path
    d = written()
    for name, data in (("written", d), ("written six-axis, no speed", ImuData(t=d.t, gyr=d.gyr, acc=d.acc))):
        path = tmp_path / f"{len(out):02d}.csv"
        plain_csv.write_csv(path, data, comments=["a comment"])
        out[name] = path
    damaged = bytearray(gz(path.read_bytes()))
    damaged[len(damaged) // 2] ^= 0xFF
    out["gzip damaged"] = tmp_path / "damaged.csv.gz"
    out["gzip damaged"].write_bytes(bytes(damaged))
    return out


def outcome(path, fast):
    """What reading ``path`` gives: the arrays and meta, or the error's text."""
    try:
        d = plain_csv.read_csv(path, fast=fast)
    except (FormatError, OSError, EOFError, zlib.error) as e:
        return ("error", type(e).__name__, str(e))
    arrays = {
        k: None if getattr(d, k) is None else np.asarray(getattr(d, k))
        for k in ("t", "gyr", "acc", "mag", "temp", "ref_q", "movement", "speed")
    }
    return arrays, d.meta


def assert_same(a, b, what):
    if a[0] == "error" or b[0] == "error":
        assert a == b, what
        return
    for k in a[0]:
        x, y = a[0][k], b[0][k]
        assert (x is None) == (y is None), (what, k)
        if x is not None:
            assert x.dtype == y.dtype and x.shape == y.shape, (what, k)
            assert x.tobytes() == y.tobytes(), (what, k)  # to the bit, NaNs included
    assert a[1] == b[1], what


def arrow_counted(monkeypatch) -> list:
    """The files pyarrow read (the others went the careful way): a test that the fast path ran."""
    taken = []
    real = plain_csv._parse_arrow

    def counted(path, *a):
        out = real(path, *a)
        if out is not None:
            taken.append(path)
        return out

    monkeypatch.setattr(plain_csv, "_parse_arrow", counted)
    return taken


def test_fast_reader_is_the_careful_one_on_every_case(tmp_path, monkeypatch):
    files = case_files(tmp_path)
    taken = arrow_counted(monkeypatch)
    seen_error = seen_warning = 0
    for name, path in files.items():
        fast, careful = outcome(path, True), outcome(path, False)
        assert_same(fast, careful, name)
        seen_error += fast[0] == "error"
        seen_warning += fast[0] != "error" and bool(fast[1]["warnings"])
    assert seen_error >= 5 and seen_warning >= 10  # the cases do reach the error and warning paths
    assert len(taken) >= 15  # and pyarrow read a good share of them


def test_fast_reader_names_the_bad_lines_as_before(tmp_path):
    files = case_files(tmp_path)
    d = plain_csv.read_csv(files["a field not a number"])
    why = f"{files['a field not a number']}:7: skipped row: a field is not a number"
    assert d.meta["bad_lines"] == 1 and d.meta["warnings"] == [why]
    d = plain_csv.read_csv(files["cut mid-line"])
    assert len(d) == 10 and "mid-line" in d.meta["warnings"][0] and ":12:" in d.meta["warnings"][0]


def test_fast_reader_is_the_careful_one_on_mutated_files(tmp_path, monkeypatch):
    """Random damage to a written file: bytes replaced, deleted, inserted (separators, comment
    marks, line ends, letters), the file cut anywhere."""
    rng = np.random.default_rng(7)
    base = tmp_path / "base.csv"
    plain_csv.write_csv(base, written(60))
    clean = base.read_bytes()
    alphabet = list(b',#\n\r.-+e 0123456789nanif\x00\x0c"(') + [0xC3, 0xFF]
    taken = arrow_counted(monkeypatch)
    for k in range(300):
        b = bytearray(clean)
        for _ in range(int(rng.integers(1, 4))):
            at = int(rng.integers(len(b) // 4, len(b)))
            op = rng.integers(0, 4)
            if op == 0:
                b[at] = alphabet[int(rng.integers(len(alphabet)))]
            elif op == 1:
                del b[at]
            elif op == 2:
                b.insert(at, alphabet[int(rng.integers(len(alphabet)))])
            else:
                del b[at:]
        path = tmp_path / f"m{k}.csv"
        path.write_bytes(bytes(b))
        assert_same(outcome(path, True), outcome(path, False), f"mutation {k}: {bytes(b)[-200:]!r}")
    assert 30 <= len(taken) <= 270  # both ways taken


def test_compiled_rows_are_the_text_python_writes():
    from ahrs_viz.formats.fixed_text import format_fixed

    rng = np.random.default_rng(5)
    n = 30000
    fmts = ["%.6f", "%.9f", "%.4f", "%.0f", "%.3f", "%.15f"]
    cols = []
    for d in (6, 9, 4, 0, 3, 15):
        wide = rng.normal(0, 1, n) * rng.choice([1e-12, 1e-6, 1.0, 1e3, 1e9, 1e17], n)
        near_ties = (rng.integers(-(10**6), 10**6, n) + 0.5) / 10.0**d  # halves, as close as doubles get
        exact_ties = rng.integers(-1000, 1000, n) / 8.0  # binary-exact halves: ties to even
        pick = rng.uniform(size=n)
        cols.append(np.where(pick < 0.02, near_ties, np.where(pick < 0.04, exact_ties, wide)))
    table = np.column_stack(cols)
    table[::97, 1], table[::89, 2], table[::83, 3], table[::79, 4], table[::73, 0] = (
        np.nan,
        np.inf,
        -np.inf,
        -0.0,
        -1e-9,
    )
    row = ",".join(fmts) + "\n"
    expected = "".join(row % tuple(r) for r in table.tolist()).encode()
    assert format_fixed(table, [6, 9, 4, 0, 3, 15], fmts) == expected
    assert format_fixed(table[:0], [6, 9, 4, 0, 3, 15], fmts) == b""


def test_estimates_csv_bytes_are_the_python_ones(tmp_path, monkeypatch):
    n = plain_csv.COMPILED_ROWS + 5
    rng = np.random.default_rng(3)
    q = rot.quat_normalize(rng.normal(size=(n, 4)))
    q[7] = np.nan
    t = np.arange(n) / 100.0
    batch.write_estimates(tmp_path / "fast.csv", t, q)
    monkeypatch.setattr(plain_csv, "COMPILED_ROWS", 10**9)
    batch.write_estimates(tmp_path / "python.csv", t, q)
    euler = np.rad2deg(rot.quat_to_euler(q))
    theirs = io.StringIO()
    np.savetxt(theirs, np.column_stack([t, q, euler]), fmt=["%.6f"] + ["%.9f"] * 4 + ["%.4f"] * 3, delimiter=",")
    fast = (tmp_path / "fast.csv").read_bytes()
    assert fast == (tmp_path / "python.csv").read_bytes()
    assert fast == (batch.ESTIMATES_HEADER + "\n" + theirs.getvalue()).encode()


def test_process_writes_parquet_and_parquet_reads_back(tmp_path, capsys):
    pq = pytest.importorskip("pyarrow.parquet", reason="pyarrow writes Parquet")
    d = written(400)
    src = tmp_path / "in.csv"
    plain_csv.write_csv(src, d)
    assert cli.main(["process", str(src), "-o", str(tmp_path / "est.parquet")]) == 0
    assert "timings" not in capsys.readouterr().err
    assert cli.main(["process", str(src), "-o", str(tmp_path / "est.csv"), "--timings"]) == 0
    timings = [x for x in capsys.readouterr().err.splitlines() if "timings:" in x]
    assert len(timings) == 1 and all(w in timings[0] for w in ("read", "filter", "one-time load", "write"))
    table = pq.read_table(tmp_path / "est.parquet")
    assert table.column_names == batch.ESTIMATES_HEADER.split(",")
    est = np.column_stack([c.to_numpy() for c in table.columns])
    text = np.loadtxt(tmp_path / "est.csv", delimiter=",", skiprows=1)
    assert np.allclose(est, text, atol=1e-4, rtol=0)  # the CSV keeps 4 to 9 decimals, Parquet all
    # the samples exported to Parquet read back as the CSV they came from, every digit kept
    back = formats.load(src)
    assert cli.main(["export", str(src), "-o", str(tmp_path / "in.parquet")]) == 0
    p = formats.load(tmp_path / "in.parquet")
    assert p.meta["format"] == "parquet"
    for k in ("t", "gyr", "acc", "mag", "temp", "movement", "speed"):
        assert np.array_equal(getattr(p, k), getattr(back, k), equal_nan=True), k
    assert np.allclose(p.ref_q, back.ref_q, rtol=0, atol=1e-15)  # (normalised once more)
    assert b"cut from in.csv" in pq.read_schema(tmp_path / "in.parquet").metadata[b"comment"]
    # columns by name in any order, others ignored
    from ahrs_viz.formats.parquet import write_table

    write_table(
        tmp_path / "few.parquet",
        ["extra", "az", "ay", "ax", "gz", "gy", "gx", "t"],
        [np.ones(3), np.full(3, -9.8), *np.zeros((5, 3)), np.arange(3.0)],
    )
    few = formats.load(tmp_path / "few.parquet")
    assert few.mag is None and few.t.tolist() == [0, 1, 2] and few.acc[:, 2].tolist() == [-9.8] * 3


def test_hostile_parquet_is_one_line(tmp_path, capsys):
    pa = pytest.importorskip("pyarrow", reason="pyarrow writes Parquet")
    import pyarrow.parquet as pq

    cases = {}
    pq.write_table(pa.table({"t": [0.0, 1.0], "gx": [0.0, 0.0]}), tmp_path / "few.parquet")
    cases["few.parquet"] = "lacks column(s) gy,gz,ax,ay,az"
    cols = {c: [0.0, 0.01] for c in plain_csv.REQUIRED}
    pq.write_table(pa.table({**cols, "gx": ["a", "b"]}), tmp_path / "text.parquet")
    cases["text.parquet"] = "column gx is string, not numbers"
    pq.write_table(pa.table({**cols, "t": [0.0, float("nan")]}), tmp_path / "nan.parquet")
    cases["nan.parquet"] = "time nan is not a number"
    good = (tmp_path / "text.parquet").read_bytes()
    (tmp_path / "cut.parquet").write_bytes(good[:4] + good[len(good) // 2 :])
    cases["cut.parquet"] = "cannot read it as Parquet"
    for name, why in cases.items():
        status = cli.main(["process", str(tmp_path / name), "-o", str(tmp_path / "o.csv")])
        err = capsys.readouterr().err.strip().splitlines()
        assert status == 1 and len(err) == 1 and why in err[0] and name in err[0], (name, err)
