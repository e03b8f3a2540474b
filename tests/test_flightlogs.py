"""Flight controller logs (PX4 ULog, ArduPilot DataFlash, ROS 2 bags) read as any other file.

Logs are written here from the simulator's known motion (tests/flightlog_writers.py), so frames,
units and the declination are checked against the truth, not only against a flight controller; the
one real PX4 log of the shared data is read too (skipped where absent).
"""

import gc
import json
import warnings

import numpy as np
import pytest
from cli_proc import main_in_process
from conftest import SHARED
from flightlog_writers import write_bag, write_dataflash_bin, write_dataflash_text, write_ulog, write_ulog_per_sensor

from ahrs_viz import formats
from ahrs_viz import rotation as rot
from ahrs_viz.batch import evaluate
from ahrs_viz.errors import FormatError, UserError
from ahrs_viz.formats.plain_csv import write_csv
from ahrs_viz.sim.simulator import simulate

PX4_LOG = SHARED / "data" / "flightlogs" / "sample_px4_events.ulg"
GPS = (47.4, 8.5, 500.0)  # Zurich
DECL = 10.0  # degrees: the declination the logs' FC "used" (as a parameter)


@pytest.fixture(scope="module")
def flight():
    return simulate("airshow", 16, 100, seed=3)


@pytest.fixture(scope="module")
def gentle():
    return simulate("turn", 16, 100, seed=5)  # ROS bags carry no speed: a motion that needs no correction


@pytest.fixture(scope="module")
def logs(tmp_path_factory, flight, gentle):
    d = tmp_path_factory.mktemp("logs")
    px4 = {"EKF2_DECL_TYPE": 0, "EKF2_MAG_DECL": DECL}
    ap = {"COMPASS_AUTODEC": 0, "COMPASS_DEC": float(np.radians(DECL))}
    write_csv(d / "flight.csv", flight)
    write_csv(d / "gentle.csv", gentle.__class__(**{**gentle.__dict__, "speed": None}))
    write_ulog(d / "flight.ulg", flight, params=px4, truth_declination_deg=DECL, gps=GPS)
    write_dataflash_bin(d / "flight.bin", flight, params=ap, truth_declination_deg=DECL, gps=GPS)
    write_dataflash_text(d / "flight.log", flight, params=ap, truth_declination_deg=DECL, gps=GPS)
    write_bag(d / "bag", gentle)
    write_bag(d / "mcapbag", gentle, mcap=True)
    return d


@pytest.mark.parametrize("name", ["flight.ulg", "flight.bin", "flight.log", "bag", "mcapbag"])
def test_reading_a_log_closes_its_files(logs, name):
    """The Files tab and eval read log after log in one process: a reader must close what it opened,
    not leave it to the garbage collector (which warns, and runs when it likes)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ResourceWarning)
        formats.load(logs / name)
        gc.collect()
    assert not [str(w.message) for w in caught if issubclass(w.category, ResourceWarning)]


def angle_deg(q, q_ref):
    return np.rad2deg(rot.quat_angle(rot.quat_multiply(q, rot.quat_conjugate(q_ref))))


@pytest.mark.parametrize(
    "name, kind, fc",
    [
        ("flight.ulg", "ulog", "PX4 EKF2"),
        ("flight.bin", "dataflash", "ArduPilot EKF"),
        ("flight.log", "dataflash", "ArduPilot EKF"),
    ],
)
def test_fc_logs_carry_the_truth_in_frd_ned_si(logs, flight, name, kind, fc):
    data = formats.load(logs / name)
    assert formats.detect_format(logs / name) == kind
    assert data.ref_name == fc
    assert len(data) == len(flight)
    np.testing.assert_allclose(data.t - data.t[0], flight.t - flight.t[0], atol=1e-6)  # sorted by the FC's clock
    np.testing.assert_allclose(data.gyr, flight.gyr, atol=1e-5)  # rad/s, FRD
    np.testing.assert_allclose(data.acc, flight.acc, atol=1e-4)  # m/s², specific force
    np.testing.assert_allclose(data.mag, flight.mag, atol=0.051)  # µT (DataFlash: whole milligauss)
    # the FC's estimate (written true-north, at half the rate) back in the magnetic frame, interpolated
    assert data.meta["reference_declination_deg"] == pytest.approx(DECL, abs=1e-5)
    assert np.nanmax(angle_deg(data.ref_q, flight.ref_q)) < 0.05
    assert np.nanmedian(np.abs(data.speed - flight.speed)) < 0.01


@pytest.mark.parametrize("name", ["flight.ulg", "flight.bin", "flight.log"])
def test_fc_logs_evaluate_as_the_same_data_in_csv(logs, name):
    csv = evaluate(formats.load(logs / "flight.csv"), "default")
    log = evaluate(formats.load(logs / name), "default")
    assert abs(log["total_rmse_deg"] - csv["total_rmse_deg"]) < 0.5
    assert abs(log["heading_rmse_deg"] - csv["heading_rmse_deg"]) < 0.5


@pytest.mark.parametrize("bag", ["bag", "mcapbag"])
def test_ros_bags_turn_flu_enu_into_frd_ned(logs, gentle, bag):
    data = formats.load(logs / bag)
    assert formats.detect_format(logs / bag) == "rosbag"
    assert data.ref_name == "/imu/data orientation"
    np.testing.assert_allclose(data.gyr, gentle.gyr, atol=1e-9)
    np.testing.assert_allclose(data.acc, gentle.acc, atol=1e-9)
    np.testing.assert_allclose(data.mag, gentle.mag, atol=1e-6)  # tesla -> µT
    assert np.nanmax(angle_deg(data.ref_q, gentle.ref_q)) < 1e-6
    csv = evaluate(formats.load(logs / "gentle.csv"), "default")
    assert abs(evaluate(data, "default")["total_rmse_deg"] - csv["total_rmse_deg"]) < 0.5


def test_the_in_place_cdr_reading_equals_rosbags_deserialiser(logs):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from ahrs_viz.formats import rosbag

    with AnyReader([logs / "bag"], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        n = 0
        for c, _, raw in r.messages():
            n += 1
            is_imu = c.msgtype == rosbag.IMU
            fast = rosbag._cdr(raw, 37 if is_imu else 12)
            assert fast is not None and fast == rosbag._fields(r.deserialize(raw, c.msgtype), is_imu)
            assert rosbag._cdr(raw[:-8], 37 if is_imu else 12) is None  # a short message: the general path
    assert n == 2 * 1600


def test_a_bare_mcap_or_db3_file_reads_as_its_bag(logs):
    for f in [*logs.joinpath("mcapbag").glob("*.mcap"), *logs.joinpath("bag").glob("*.db3")]:
        assert len(formats.load(f)) == len(formats.load(f.parent))


def test_px4_declination_from_the_world_magnetic_model_at_the_gps_fix(tmp_path, flight):
    from ahrs_viz.earth import magnetic_field

    wmm = magnetic_field(*GPS).declination_deg
    p = tmp_path / "geo.ulg"
    write_ulog(p, flight, params={"EKF2_DECL_TYPE": 1, "EKF2_MAG_DECL": 0.0}, truth_declination_deg=wmm, gps=GPS)
    data = formats.load(p)
    assert data.meta["reference_declination_deg"] == pytest.approx(wmm, abs=1e-6)
    assert "World Magnetic Model" in data.meta["reference_declination_from"]
    assert np.nanmax(angle_deg(data.ref_q, flight.ref_q)) < 0.05


def test_absurd_parameters_do_not_stop_a_log(tmp_path, flight):
    p = tmp_path / "params.ulg"
    write_ulog(
        p,
        flight,
        params={"EKF2_DECL_TYPE": float("nan"), "EKF2_MAG_DECL": float("inf"), "SYS_MC_EST_GROUP": float("nan")},
    )
    data = formats.load(p)
    assert data.ref_name == "PX4 EKF2" and data.meta["reference_declination_deg"] == 0.0
    assert "none known" in data.meta["reference_declination_from"]


def test_six_axis_and_no_reference_are_said(tmp_path, flight):
    p = tmp_path / "bare.ulg"
    write_ulog(p, flight, attitude=False, magnetometer=False)
    data = formats.load(p)
    assert data.mag is None and data.ref_q is None
    text = " ".join(data.meta["warnings"])
    assert "6-axis" in text and "no reference" in text
    with pytest.raises(UserError, match="no reference"):
        evaluate(data, "default")
    b = tmp_path / "bare"
    write_bag(b, flight, orientation=False, magnetometer=False)
    data = formats.load(b)
    assert data.mag is None and data.ref_q is None and len(data.meta["warnings"]) == 2


def test_ulog_per_sensor_topics_take_the_selected_imu_or_the_one_asked(tmp_path, flight):
    p = tmp_path / "two-imus.ulg"
    write_ulog_per_sensor(p, flight, selected=1)
    data = formats.load(p)  # no sensor_combined: the instance sensor_selection names
    assert data.meta["imu"] == "sensor_gyro/sensor_accel instance 1" and data.meta["imu_instances"] == [0, 1]
    np.testing.assert_allclose(data.gyr, flight.gyr + 0.01, atol=1e-5)
    np.testing.assert_allclose(data.acc, flight.acc, atol=1e-4)
    np.testing.assert_allclose(formats.load(p, imu=0).gyr, flight.gyr, atol=1e-5)
    with pytest.raises(UserError, match=r"no IMU instance 2 .*: 0, 1\)"):
        formats.load(p, imu=2)


def test_dataflash_imu_instances(tmp_path, flight):
    p = tmp_path / "two-imus.bin"
    write_dataflash_bin(p, flight, imus=2)
    assert formats.load(p).meta["imu_instances"] == [0, 1]
    np.testing.assert_allclose(formats.load(p).gyr, flight.gyr, atol=1e-5)  # instance 0 by default
    np.testing.assert_allclose(formats.load(p, imu=1).gyr, flight.gyr + 0.01, atol=1e-5)


def test_imu_option_picks_or_names_the_instances(logs, tmp_path):
    with pytest.raises(UserError, match="no IMU instance 3"):
        formats.load(logs / "flight.ulg", imu=3)
    with pytest.raises(UserError, match=r"instances in the log: 0"):
        formats.load(logs / "flight.bin", imu=2)
    with pytest.raises(UserError, match=r"0: /imu/data"):
        formats.load(logs / "bag", imu=1)
    assert len(formats.load(logs / "flight.bin", imu=0)) > 0
    with pytest.raises(UserError, match="--imu picks a sensor of a flight log"):
        formats.load(logs / "flight.csv", imu=0)


def test_damaged_logs_keep_their_readable_part(logs, tmp_path):
    for name in ("flight.ulg", "flight.bin"):
        raw = (logs / name).read_bytes()
        cut = tmp_path / f"cut-{name}"
        cut.write_bytes(raw[: len(raw) // 2])
        part = formats.load(cut)
        assert 0.3 * 1600 < len(part) < 0.7 * 1600  # about half of the 1600 samples
        bad = tmp_path / f"bad-{name}"
        bad.write_bytes(raw[: len(raw) // 2] + bytes(range(256)) * 8 + raw[len(raw) // 2 :])
        assert len(formats.load(bad)) > 0.9 * 1600
    with pytest.raises(FormatError, match="cut-head.ulg"):
        (tmp_path / "cut-head.ulg").write_bytes((logs / "flight.ulg").read_bytes()[:12])
        formats.load(tmp_path / "cut-head.ulg")


@pytest.mark.parametrize(
    "content",
    [
        b"ULog\x01\x12\x35\x01" + b"\xff" * 64,
        b"\xa3\x95\x80" + b"\x00" * 40,
        b"FMT, nonsense\nIMU, 1, 2\n",
        b"\x89MCAP0\r\n" + b"\x00" * 50,
    ],
)
def test_hostile_logs_are_one_line_naming_the_file(tmp_path, content):
    p = tmp_path / "hostile.bin"
    p.write_bytes(content)
    r = main_in_process("eval", p, "--json")
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "hostile.bin" in lines[0] and "Traceback" not in r.stderr


def test_a_ulog_declaring_absurd_fields_is_refused_in_bounded_memory(tmp_path):
    import resource
    import struct

    from flightlog_writers import _ulog_msg

    out = [
        b"ULog\x01\x12\x35\x01" + struct.pack("<Q", 0),
        _ulog_msg("B", bytes(40)),
        _ulog_msg("F", b"sensor_combined:uint64_t timestamp;float[1000000000] gyro_rad;float[3] accelerometer_m_s2;"),
        _ulog_msg("A", struct.pack("<BH", 0, 0) + b"sensor_combined"),
    ]
    out += [_ulog_msg("D", struct.pack("<HQ", 0, i * 1000) + bytes(24)) for i in range(1000)]
    p = tmp_path / "absurd.ulg"
    p.write_bytes(b"".join(out))
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(FormatError, match="absurd.ulg: no IMU data"):
        formats.load(p)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 200_000  # kB: no 4 GB array


def test_a_ulog_cut_inside_a_damaged_definitions_section_does_not_hang(tmp_path):
    """pyulog steps back by a corrupt header's size even when the read came up short (the file ends):
    where that lands on a message boundary before the header, it reads to the header again, for ever
    (what a fuzzed log did), without the read budget."""
    import struct

    from flightlog_writers import _ulog_msg

    out = [b"ULog\x01\x12\x35\x01" + struct.pack("<Q", 0), _ulog_msg("B", bytes(40))]
    # an info message of 19989 bytes, then a zeroed-type header promising 20000 bytes with 10 left:
    # pyulog seeks back 2 + 20000 from the end, to the info message's start, and reads on to the header
    key = b"char[19969] note"
    out.append(_ulog_msg("I", bytes([len(key)]) + key + bytes(19969)))
    assert len(out[-1]) == 19989
    out.append(struct.pack("<HB", 20000, 0) + bytes(10))
    p = tmp_path / "loop.ulg"
    p.write_bytes(b"".join(out))
    with pytest.raises(FormatError, match="loop.ulg: damaged beyond recovery"):
        formats.load(p)


def test_mutated_logs_are_read_or_refused_never_crash(logs, tmp_path):
    """Cuts, flipped bytes, spliced garbage and zeroed blocks (seeded): each file reads, or is one
    FormatError/UserError, quickly (benchmark-sized runs of the same found pyulog's loop above)."""
    import random
    import warnings

    rng = random.Random(19)
    sources = {
        "ulg": (logs / "flight.ulg").read_bytes(),
        "bin": (logs / "flight.bin").read_bytes(),
        "mcap": next(logs.joinpath("mcapbag").glob("*.mcap")).read_bytes(),
    }
    for k in range(36):
        ext = list(sources)[k % 3]
        raw = bytearray(sources[ext])
        op = k // 3 % 4
        i = rng.randrange(len(raw))
        if op == 0:
            raw = raw[:i]
        elif op == 1:
            for _ in range(rng.randrange(1, 50)):
                raw[rng.randrange(len(raw))] = rng.randrange(256)
        elif op == 2:
            raw = raw[:i] + bytes(rng.randrange(256) for _ in range(rng.randrange(1, 2000))) + raw[i:]
        else:
            raw[i : i + 5000] = bytes(len(raw[i : i + 5000]))
        p = tmp_path / f"m{k}.{ext}"
        p.write_bytes(bytes(raw))
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)  # no numpy overflow escapes either
            try:
                data = formats.load(p)
            except UserError as e:
                assert str(e).startswith(str(p)) and "\n" not in str(e)
            else:
                assert len(data) > 0 and np.all(np.isfinite(data.t))


def test_a_bag_folder_with_a_broken_metadata_file(tmp_path):
    b = tmp_path / "broken"
    b.mkdir()
    (b / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    with pytest.raises(FormatError, match="broken"):
        formats.load(b)


@pytest.mark.parametrize(
    "name, ghost", [("flight.ulg", "PX4 EKF2"), ("flight.bin", "ArduPilot EKF"), ("bag", "/imu/data orientation")]
)
def test_replay_ghost_is_named_after_the_flight_controller(logs, name, ghost):
    from ahrs_viz.dashboard.plots import TRUTH, ghost_color
    from ahrs_viz.dashboard.timeline_view import error_charts_svg
    from ahrs_viz.dashboard.view import view_model
    from ahrs_viz.replay import session_from_data

    session = session_from_data(formats.load(logs / name), ["default"])
    vm = view_model(session.snapshot(len(session) // 2))
    assert ghost in vm.ghosts and "truth" not in vm.ghosts
    assert ghost in vm.errors or session.filters[0] in vm.errors  # the error now, against it
    assert session.has_reference and np.isfinite(session.tracks[session.main].errors["total"]).any()  # charted
    assert f"error against {ghost}" in error_charts_svg(session, 0.0, session.duration)
    assert ghost_color(ghost, []) == TRUTH
    from ahrs_viz.replay import Player

    rows = dict(view_model(Player(session, playing=False).latest()).status_rows)
    assert rows["reference"].startswith(ghost)  # the status panel says what the reference is


def test_files_tab_lists_flight_logs(logs, tmp_path):
    from ahrs_viz.replay.folders import Folder, list_recordings

    names = {e.name for e in list_recordings([Folder("logs", logs)])}
    assert {"flight.ulg", "flight.bin", "flight.log", "flight.csv"} <= names
    assert any(n.endswith(".mcap") for n in names) and any(n.endswith(".db3") for n in names)


def test_cli_eval_and_process_take_a_log(logs, tmp_path):
    r = main_in_process("eval", logs / "flight.bin", "--filter", "default", "--json")
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    assert all(np.isfinite(v) for v in m.values())
    out = tmp_path / "est.csv"
    r = main_in_process("process", logs / "bag", "--output", out)
    assert r.returncode == 0, r.stderr
    assert len(out.read_text().splitlines()) == 1 + 1600


def test_export_a_log_range_to_csv_keeps_its_reference(logs, tmp_path):
    out = tmp_path / "cut.csv"
    r = main_in_process("export", logs / "flight.ulg", "--from", "2", "--to", "10", "--output", out)
    assert r.returncode == 0, r.stderr
    cut, whole = formats.load(out), formats.load(logs / "flight.ulg")
    i0 = int(np.searchsorted(whole.t - whole.t[0], 2.0 - 1e-9))
    assert len(cut) == 801 and cut.ref_q is not None
    np.testing.assert_allclose(cut.ref_q, whole.ref_q[i0 : i0 + 801], atol=1e-6)


def test_real_px4_log_evaluates_against_ekf2():
    if not PX4_LOG.is_file():
        pytest.skip(f"the shared PX4 log is absent ({PX4_LOG}; set AHRS_VIZ_SHARED)")
    data = formats.load(PX4_LOG)
    assert data.ref_name == "PX4 EKF2" and data.meta["imu"] == "sensor_combined"
    assert data.meta["magnetometer"] == "vehicle_magnetometer"
    assert 240 < data.sample_rate < 260  # sensor_combined at 250 Hz, by the FC's timestamps
    assert np.all(np.diff(data.t) > 0)
    # a vehicle on the ground or hovering: gravity along body down, the field tens of µT
    assert np.median(data.acc[:, 2]) == pytest.approx(-9.8, abs=0.3)
    assert 25 < np.median(np.linalg.norm(data.mag, axis=1)) < 65
    r = main_in_process("eval", PX4_LOG, "--filter", "default", "--json")
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    assert all(np.isfinite(v) for v in m.values()) and m["samples"] > 7000
