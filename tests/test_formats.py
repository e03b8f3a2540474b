import gzip

import numpy as np
import pytest

from ahrs_viz import formats
from ahrs_viz import rotation as rot
from ahrs_viz.errors import FormatError, UserError
from ahrs_viz.formats import plain_csv
from ahrs_viz.samples import ImuData


def small_data(n=50, with_ref=True):
    rng = np.random.default_rng(1)
    t = np.arange(n) * 0.01
    q = rot.euler_to_quat(rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-3, 3, n))
    return ImuData(
        t=t,
        gyr=rng.normal(size=(n, 3)),
        acc=rng.normal(size=(n, 3)) * 9.8,
        mag=rng.normal(size=(n, 3)) * 40,
        temp=20 + rng.normal(size=n),
        ref_q=q if with_ref else None,
        movement=rng.uniform(size=n) > 0.5,
    )


def test_broad_at_rest_matches_gravity_in_the_reference(trial02):
    d = formats.load(trial02)
    assert d.meta["format"] == "broad"
    assert d.sample_rate == pytest.approx(285.714, rel=1e-3)
    # Before the movement phase the IMU lies still; take 5 s of it where markers were seen.
    first_ref = int(np.argmax(np.all(np.isfinite(d.ref_q), axis=1)))
    assert first_ref < np.argmax(d.movement) - 6 * d.sample_rate
    rest = slice(first_ref, first_ref + int(5 * d.sample_rate))
    assert np.abs(d.gyr[rest]).max() < 0.05
    ref = d.ref_q[rest]
    ok = np.all(np.isfinite(ref), axis=1)
    assert ok.sum() > 100
    roll_acc, pitch_acc = rot.roll_pitch_from_specific_force(d.acc[rest][ok].mean(axis=0))
    roll_ref, pitch_ref, _ = rot.quat_to_euler(rot.quat_normalize(ref[ok].mean(axis=0)))
    assert np.rad2deg(rot.wrap_angle(roll_acc - roll_ref)) == pytest.approx(0, abs=1.5)
    assert np.rad2deg(pitch_acc - pitch_ref) == pytest.approx(0, abs=1.5)
    # Specific force in FRD: a board lying flat reads about (0, 0, -g).
    assert d.acc[rest].mean(axis=0)[2] == pytest.approx(-9.81, abs=0.1)
    # Gravity in the reference's NED frame points down: R @ f_body = (0, 0, -g).
    f_earth = rot.quat_rotate(ref[ok], d.acc[rest][ok]).mean(axis=0)
    assert np.allclose(f_earth, [0, 0, -9.81], atol=0.3)
    assert d.movement is not None and d.movement.any() and not d.movement.all()


def test_csv_round_trip(tmp_path):
    d = small_data()
    path = tmp_path / "x.csv"
    plain_csv.write_csv(path, d, comments=["a comment"])
    back = formats.load(path)
    assert back.meta["format"] == "csv"
    for name in ("t", "gyr", "acc", "mag", "temp", "ref_q"):
        tol = 1e-3 if name == "temp" else 1e-6  # temperature is written to a thousandth of a degree
        assert np.allclose(getattr(back, name), getattr(d, name), rtol=1e-6, atol=tol), name
    assert np.array_equal(back.movement, d.movement)


def test_csv_gzip_and_column_order_and_extra_columns(tmp_path):
    path = tmp_path / "x.csv.gz"
    with gzip.open(path, "wt") as f:
        f.write("extra,mz,my,mx,az,ay,ax,gz,gy,gx,t\n")
        f.write("hello,3,2,1,-9.8,0,0,0.3,0.2,0.1,0.5\n")
    d = formats.load(path)
    assert d.t.tolist() == [0.5]
    assert d.gyr.tolist() == [[0.1, 0.2, 0.3]]
    assert d.mag.tolist() == [[1, 2, 3]]
    assert d.ref_q is None


def test_csv_without_magnetometer_is_six_axis(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,-9.8\n0.01,0,0,0,0,0,-9.8\n")
    d = formats.load(path)
    assert d.mag is None and len(d) == 2


def test_csv_malformed_rows_are_counted_and_skipped(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text(
        "t,gx,gy,gz,ax,ay,az,mx,my,mz\n"
        "0,0,0,0,0,0,-9.8,20,0,40\n"
        "0.01,0,zz,0,0,0,-9.8,20,0,40\n"
        "0.02,0,0,0\n"
        "0.03,0,0,0,0,0,-9.8,20,0,40\n"
    )
    d = formats.load(path)
    assert d.t.tolist() == [0.0, 0.03]
    assert d.meta["bad_lines"] == 2
    assert any(":3:" in w for w in d.meta["warnings"]) and any(":4:" in w for w in d.meta["warnings"])


def test_csv_cut_mid_line_opens_to_the_last_whole_line(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("t,gx,gy,gz,ax,ay,az,mx,my,mz\n0,0,0,0,0,0,-9.8,20,0,40\n0.01,0,0,0,0,0,-9.8,20,0,4")
    d = formats.load(path)
    assert d.t.tolist() == [0.0]
    assert any("mid-line" in w and ":3:" in w for w in d.meta["warnings"])


def test_csv_missing_columns_named(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("t,gx,gy,ax,ay,az\n0,0,0,0,0,-9.8\n")
    with pytest.raises(FormatError, match="gz"):
        formats.load(path)


def test_unknown_format_and_missing_file_are_user_errors(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("hello\nworld\n")
    with pytest.raises(FormatError, match="unknown format"):
        formats.load(path)
    with pytest.raises(UserError, match="no such file"):
        formats.load(tmp_path / "nope.csv")


def test_bulk_csv_rows_are_the_text_savetxt_writes():
    import io

    from ahrs_viz.formats.plain_csv import ROWS_PER_BLOCK, write_rows

    rng = np.random.default_rng(4)
    table = rng.normal(0, 1e3, (2 * ROWS_PER_BLOCK + 17, 5)) * rng.choice(
        [1e-9, 1.0, 1e6], (2 * ROWS_PER_BLOCK + 17, 5)
    )
    table[3, 1], table[4, 2], table[5, 3] = np.nan, np.inf, -np.inf
    table[:, 4] = rng.integers(0, 2, len(table))
    fmts = ["%.6f", "%.7g", "%.9f", "%.3f", "%d"]
    ours, theirs = io.StringIO(), io.StringIO()
    write_rows(ours, table, fmts)
    np.savetxt(theirs, table, fmt=fmts, delimiter=",")
    assert ours.getvalue() == theirs.getvalue()
    write_rows(ours, np.zeros((0, 5)), fmts)  # nothing to write: nothing written
    assert ours.getvalue() == theirs.getvalue()
