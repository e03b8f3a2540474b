"""Hostile files and commands that write: a file from outside reads no other file, cannot exhaust
memory or time, and ends in one line naming it and its problem; no command writes over its input or
replaces a file without --force."""

import json
import logging
import os
import time
import zlib

import numpy as np
import pytest

from ahrs_viz import cli
from ahrs_viz.config import ConfigError, read_yaml
from ahrs_viz.dashboard.timeline_view import nice_ticks
from ahrs_viz.errors import UserError
from ahrs_viz.formats import load, recording
from ahrs_viz.formats.plain_csv import write_csv
from ahrs_viz.samples import ImuData

h5py = pytest.importorskip("h5py", reason="h5py is needed to write the hostile HDF5 files")

SECRET = b"root:x:0:0:root:/root:/bin/bash\n" * 64


def one_line(argv, capsys) -> str:
    status = cli.main([str(a) for a in argv])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert status not in (0, None), err
    assert len(lines) == 1 and lines[0].startswith("ahrs-viz: error: ") and len(lines[0]) < 600, err
    return lines[0]


def small_data(n=200) -> ImuData:
    t = np.arange(n) * 0.01
    z = np.zeros((n, 3))
    return ImuData(t=t, gyr=z + [0.01, 0.0, 0.0], acc=z + [0, 0, -9.81], mag=z + [20.0, 0.0, 40.0])


# --------------------------------------------------------------------------- HDF5 that reads other files


def broad_file(path, n=100, **override):
    with h5py.File(path, "w") as f:
        for k in ("imu_gyr", "imu_acc", "imu_mag"):
            if k not in override:
                f[k] = np.zeros((n, 3))
        for k, v in override.items():
            if callable(v):
                v(f, k)
            elif v is not None:
                f[k] = v
        if "sampling_rate" not in override:
            f.attrs["sampling_rate"] = 100.0
    return path


def test_hdf5_external_storage_links_and_virtual_datasets_are_refused(tmp_path, capsys):
    secret = tmp_path / "passwd"
    secret.write_bytes(SECRET)
    other = broad_file(tmp_path / "other.hdf5")

    def external(f, k):
        f.create_dataset(k, shape=(len(SECRET) // 24, 3), dtype="<f8", external=[(str(secret), 0, len(SECRET))])

    def ext_link(f, k):
        f[k] = h5py.ExternalLink(str(other), "/imu_gyr")

    def virtual(f, k):
        layout = h5py.VirtualLayout(shape=(100, 3), dtype="f8")
        layout[:] = h5py.VirtualSource(str(other), "imu_gyr", shape=(100, 3))
        f.create_virtual_dataset(k, layout)

    for make, why in (
        (external, "stored outside the file"),
        (ext_link, "a link to another file"),
        (virtual, "a virtual dataset"),
    ):
        same_length = {"imu_acc": np.zeros((len(SECRET) // 24, 3)), "imu_mag": np.zeros((len(SECRET) // 24, 3))}
        path = broad_file(tmp_path / f"{make.__name__}.hdf5", imu_gyr=make, **(same_length if make is external else {}))
        line = one_line(["process", path, "-o", tmp_path / "out.csv"], capsys)
        assert str(path) in line and why in line and "refused" in line, line
        assert not (tmp_path / "out.csv").exists()


@pytest.mark.parametrize(
    "case, override, why",
    [
        ("group", {"imu_gyr": lambda f, k: f.create_group(k)}, "not a dataset"),
        ("n-by-2", {"imu_acc": np.zeros((100, 2))}, "shape (100, 2)"),
        ("1-d", {"imu_acc": np.zeros(100)}, "shape (100,)"),
        ("3-d", {"imu_mag": np.zeros((100, 3, 2))}, "shape (100, 3, 2)"),
        ("scalar", {"imu_gyr": np.float64(1.0)}, "shape ()"),
        ("lengths", {"imu_mag": np.zeros((99, 3))}, "differ in length"),
        ("text-rate", {"sampling_rate": lambda f, k: f.attrs.__setitem__(k, "fast")}, "sampling_rate"),
        ("array-rate", {"sampling_rate": lambda f, k: f.attrs.__setitem__(k, [100.0, 200.0])}, "sampling_rate"),
        (
            "soft-loop",
            {
                "imu_gyr": lambda f, k: f.__setitem__(k, h5py.SoftLink("/loop")),
                "loop": lambda f, k: f.__setitem__(k, h5py.SoftLink("/imu_gyr")),
            },
            "SoftLink",
        ),
        (
            "2e9-rows",
            {"imu_gyr": lambda f, k: f.create_dataset(k, shape=(2_000_000_000, 3), dtype="f8", chunks=(4096, 3))},
            "2000000000 rows",
        ),
        ("text-data", {"imu_gyr": lambda f, k: f.create_dataset(k, data=np.array([[b"a"] * 3] * 100))}, "not numbers"),
    ],
)
def test_malformed_hdf5_is_one_line(tmp_path, capsys, case, override, why):
    path = broad_file(tmp_path / f"{case}.hdf5", **override)
    line = one_line(["process", path, "-o", tmp_path / "out.csv"], capsys)
    assert str(path) in line and why in line, line


# --------------------------------------------------------------------------- sizes taken from the data


def test_a_millisecond_time_among_seconds_is_refused_with_its_reason(tmp_path, capsys):
    rows = ["t,gx,gy,gz,ax,ay,az"] + [f"{i * 0.01:.2f},0,0,0,0,0,-9.81" for i in range(101)]
    rows[51] = "1.7e12,0,0,0,0,0,-9.81"
    path = tmp_path / "ms.csv"
    path.write_text("\n".join(rows) + "\n")
    for cmd in (["process", path, "-o", tmp_path / "o.csv"], ["replay", path, "--no-browser", "--port", "0"]):
        line = one_line(cmd, capsys)
        assert str(path) in line and "data row 51" in line and "milliseconds" in line, line


def test_timeline_ticks_are_bounded_whatever_the_span():
    for span in (1.0, 7200.0, 1e6, 1.7e12, 1e300, float("inf"), float("nan")):
        ticks = nice_ticks(0.0, span, 6)
        assert 1 <= len(ticks) <= 26, (span, len(ticks))


def test_a_gzip_bomb_is_refused_as_it_inflates(tmp_path, capsys):
    path = tmp_path / "bomb.csv.gz"
    c = zlib.compressobj(9, zlib.DEFLATED, 16 + zlib.MAX_WBITS)
    with open(path, "wb") as f:
        f.write(c.compress(b"t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,-9.8\n"))
        block = b"1" * (1 << 20)
        for _ in range(256):  # a 256 MiB line from 250 kB
            f.write(c.compress(block))
        f.write(c.flush())
    assert path.stat().st_size < 1 << 20
    line = one_line(["process", path, "-o", tmp_path / "o.csv"], capsys)
    assert str(path) in line and "longer than" in line, line


# --------------------------------------------------------------------------- YAML

BILLION_LAUGHS = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + "".join(
    f"{chr(98 + i)}: &{chr(98 + i)} [" + ",".join(["*" + chr(97 + i)] * 9) + "]\n" for i in range(9)
)


@pytest.mark.parametrize(
    "case, text, why",
    [
        ("deep-flow", "a: " + "[" * 20000 + "]" * 20000 + "\n", "nested deeper"),
        ("deep-block", "".join("  " * i + f"k{i}:\n" for i in range(300)), "nested deeper"),
        ("long-int", "filter: " + "9" * 5000 + "\n", "5000 digits"),
        ("billion-laughs", BILLION_LAUGHS, "billion laughs"),
        (
            "wide-laughs",
            "a: &a [" + ",".join(["x" * 100] * 300) + "]\nb: [" + ",".join(["*a"] * 400) + "]\n",
            "billion laughs",
        ),
        ("huge", "a: " + "x" * (2 << 20) + "\n", "more than"),
    ],
)
def test_hostile_yaml_is_one_bounded_line(tmp_path, capsys, case, text, why):
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as e:
        read_yaml(path)
    assert str(path) in str(e.value) and why in str(e.value) and len(str(e.value)) < 400, str(e.value)[:400]
    line = one_line(["process", tmp_path / "none.csv", "--config", path, "-o", tmp_path / "o.csv"], capsys)
    assert why in line or "no such file" in line, line


def test_a_recording_header_with_a_deep_profile_is_one_line(tmp_path, capsys):
    path = tmp_path / "deep.rec"
    deep = "[" * 100000 + "]" * 100000
    path.write_text(
        f"{recording.MAGIC} v{recording.VERSION}\n# protocol: raw\n# profile_data: {deep}\n"
        "0.000000 L $RAW,1,0,0,0,0,0,-9.8,20,0,40\n"
    )
    line = one_line(["process", path, "-o", tmp_path / "o.csv"], capsys)
    assert str(path) in line and "profile_data" in line, line


# --------------------------------------------------------------------------- recording onto a full disk


def test_a_disk_full_at_the_start_of_a_recording_is_one_line_and_leaves_no_file(tmp_path, monkeypatch):
    import errno

    real_open = open

    class Full:
        def __init__(self, f):
            self.f = f

        def write(self, s):
            raise OSError(errno.ENOSPC, "No space left on device")

        def __getattr__(self, name):
            return getattr(self.f, name)

    monkeypatch.setattr(recording, "open", lambda *a, **kw: Full(real_open(*a, **kw)), raising=False)
    path = tmp_path / "r.rec"
    with pytest.raises(UserError) as e:
        recording.RecordingWriter(path, protocol="raw")
    assert str(e.value) == f"{path}: cannot write the recording (the disk is full)"
    assert not path.exists()


# --------------------------------------------------------------------------- never over an input, never without --force


def test_process_never_writes_over_its_input(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    src = tmp_path / "in.csv"
    write_csv(src, small_data())
    before = src.read_bytes()
    os.symlink(src, tmp_path / "link.csv")
    os.link(src, tmp_path / "hard.csv")
    for out in ("in.csv", "./in.csv", str(src), "link.csv", "hard.csv", "sub/../in.csv"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        for force in ([], ["--force"]):
            line = one_line(["process", "in.csv", "--output", out, *force], capsys)
            assert "is the input file" in line, line
        assert src.read_bytes() == before
    for cmd in (["simulate", "--seconds", "1", "-o", "in.csv"], ["export", "in.csv", "-o", "./in.csv", "--force"]):
        assert "exists already" in one_line(cmd, capsys) or "is the input file" in one_line(cmd, capsys)
    assert src.read_bytes() == before


def test_replacing_an_existing_output_needs_force(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_csv(tmp_path / "in.csv", small_data())
    for cmd in (
        ["process", "in.csv", "-o", "old.csv"],
        ["simulate", "--seconds", "1", "-o", "old.csv"],
        ["export", "in.csv", "-o", "old.csv"],
    ):
        (tmp_path / "old.csv").write_text("mine\n")
        assert "exists already (--force replaces it)" in one_line(cmd, capsys)
        assert (tmp_path / "old.csv").read_text() == "mine\n"
        assert cli.main(cmd + ["--force"]) == 0
        capsys.readouterr()
        assert (tmp_path / "old.csv").read_text() != "mine\n"


def test_calibrate_refuses_its_input_as_the_profile(tmp_path, capsys):
    src = tmp_path / "in.csv"
    write_csv(src, small_data())
    before = src.read_bytes()
    assert "is the input file" in one_line(["calibrate", "gyro", src, "-o", src], capsys)
    assert src.read_bytes() == before


def test_live_refuses_an_existing_recording_unless_forced(tmp_path):
    from ahrs_viz.commands.live import check_recording

    old = tmp_path / "old.rec"
    old.write_text("kept\n")
    with pytest.raises(UserError, match="exists already"):
        check_recording(old)
    assert old.read_text() == "kept\n"
    assert check_recording(old, force=True) == (old, "") and not old.exists()
    with pytest.raises(UserError, match="is a folder"):
        check_recording(tmp_path, force=True)


# --------------------------------------------------------------------------- smaller


def test_a_csv_with_a_byte_order_mark_reads_as_csv(tmp_path):
    path = tmp_path / "excel.csv"
    write_csv(path, small_data())
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    d = load(path)
    assert len(d) == 200 and d.meta["format"] == "csv"


def test_a_row_with_more_fields_than_the_header_is_skipped_not_used(tmp_path):
    path = tmp_path / "extra.csv"
    path.write_text("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,-9.8\n0.01,5,5,5,5,5,5,99\n0.02,0,0,0,0,0,-9.8\n")
    d = load(path)
    assert len(d) == 2 and d.meta["bad_lines"] == 1 and not np.any(d.gyr == 5)
    assert d.meta["warnings"] == [f"{path}:3: skipped row: 8 fields, expected 7"]


def test_eval_json_is_valid_json_when_a_metric_is_nan(tmp_path, capsys):
    d = small_data()
    d.ref_q = np.tile([1.0, 0, 0, 0], (len(d), 1))
    d.movement = np.zeros(len(d), bool)  # no sample to compute errors over
    write_csv(tmp_path / "none.csv", d)
    cli.main(["eval", str(tmp_path / "none.csv"), "--json"])
    out = capsys.readouterr().out
    json.loads(out, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))


def test_malformed_websocket_messages_are_one_throttled_line(caplog):
    import viser
    from websockets.sync.client import connect

    from ahrs_viz.dashboard import security

    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    security.guard_handshake(s, "127.0.0.1")
    try:
        with caplog.at_level(logging.WARNING):
            for _ in range(security.LOG_FIRST + 5):
                with connect(f"ws://127.0.0.1:{s.get_port()}", subprotocols=[f"viser-v{viser.__version__}"]) as c:
                    c.send(b"\x81\xa1x\x01")
                    try:
                        c.recv(timeout=5)
                        while True:
                            c.recv(timeout=5)
                    except Exception:
                        pass
            time.sleep(0.2)
    finally:
        s.stop()
    dropped = [r for r in caplog.records if "malformed message" in r.getMessage()]
    assert len(dropped) == security.LOG_FIRST
    assert not any(r.exc_info for r in caplog.records if r.name.startswith("websockets"))


def test_markers_are_bounded_however_many_gaps_a_file_has():
    from ahrs_viz.replay.markers import MAX_PER_KIND, find_markers

    n = 20000
    t = np.cumsum(np.where(np.arange(n) % 2, 0.01, 1.0))  # a gap every other sample
    d = ImuData(t=t, gyr=np.zeros((n, 3)), acc=np.tile([0, 0, -9.8], (n, 1)))
    markers, masks = find_markers(t - t[0], d, np.tile([1.0, 0, 0, 0], (n, 1)), 100.0)
    gaps = [m for m in markers if m.kind == "gap"]
    assert len(gaps) == MAX_PER_KIND and "more gap markers, not listed" in gaps[-1].detail
    assert masks["gap"].sum() > MAX_PER_KIND  # the mask keeps every gap: only the list is cut


def test_a_gzip_bomb_of_short_lines_stops_at_the_line_bound(tmp_path, capsys):
    from ahrs_viz.limits import MAX_CSV_ROWS

    path = tmp_path / "lines.csv.gz"
    c = zlib.compressobj(9, zlib.DEFLATED, 16 + zlib.MAX_WBITS)
    block = b"0,0,0,0,0,0,9\n" * (1 << 16)
    with open(path, "wb") as f:
        f.write(c.compress(b"t,gx,gy,gz,ax,ay,az\n"))
        for _ in range(MAX_CSV_ROWS // (1 << 16) + 2):
            f.write(c.compress(block))
        f.write(c.flush())
    line = one_line(["process", path, "-o", tmp_path / "o.csv"], capsys)
    assert str(path) in line and f"more than {MAX_CSV_ROWS} lines" in line, line
