"""Every command with bad arguments and bad files: one line on stderr, a non-zero exit, no traceback.

The table runs in-process (fast, tests/cli_proc.py's ``main_in_process``: the stderr a process would
print, warnings and log records included); a sample of it runs through the real CLI in subprocesses too. A
case that got past its checks would start a server or a device: those entry points are replaced by
ones that fail the test, so a missing check cannot hang the suite.
"""

import gzip
import os
import re

import pytest
from cli_proc import main_in_process, one_line_error, run_cli

from ahrs_viz import cli

BAD_FILES = {
    "missing": None,
    "dir": "<dir>",
    "empty.csv": b"",
    "garbage.csv": bytes(range(256)) * 8,
    "header_only.csv": b"t,gx,gy,gz,ax,ay,az\n",
    "columns.csv": b"a,b,c\n1,2,3\n",
    "text.csv": b"t,gx,gy,gz,ax,ay,az\n0,x,y,z,1,2,3\n",
    "broken.csv.gz": gzip.compress(b"t,gx,gy,gz,ax,ay,az\n")[:10] + bytes(range(256)),
    "one_instant.csv.gz": gzip.compress(b"t,gx,gy,gz,ax,ay,az\n" + b"0,0,0,0,0,0,-9.8\n" * 100)[:60],
    "data.csv": b"t,gx,gy,gz,ax,ay,az\n" + b"".join(b"%g,0,0,0,0,0,-9.8\n" % (i / 100) for i in range(300)),
    "bad.hdf5": b"\x89HDF\r\n\x1a\n" + b"\x00" * 100,
    "v9.rec": b"# ahrs-viz recording v9\n# protocol: raw\n0.1 L $RAW,1,0,0,0,0,0,-9.8,1,0,0\n",
    "noproto.rec": b"# ahrs-viz recording v1\n# protocol: mavlink\n0.1 L x\n",
    "nolines.rec": b"# ahrs-viz recording v1\n# protocol: raw\n0.1 E connected\n",
    "badprofile.rec": b'# ahrs-viz recording v1\n# protocol: raw\n# profile_data: {"baud": "fast"}\n',
    "notyaml.yaml": b"key: [unclosed\n",
    "list.yaml": b"- a\n- b\n",
    "unknown_key.yaml": b"base: minimu9-v5\nbaudrate: 9600\n",
    "wrong_type.yaml": b"base: minimu9-v5\nbaud: fast\n",
    "out_of_range.yaml": b"base: minimu9-v5\nbaud: 7\n",
    "settings_key.yaml": b"dashboard:\n  refresh: 30\n",
    "settings_range.yaml": b"dashboard:\n  refresh_hz: 1000\n",
    "settings_filter.yaml": b"filter: kalman9000\n",
    "maneuver_key.yaml": b"segments:\n  - level: {duration_s: 5, speed: fast}\n",
    "maneuver_range.yaml": b"segments:\n  - level: {duration_s: -5}\n",
    "sensor_key.yaml": b"gyroscope:\n  noise: 1\n",
    "binary.yaml": b"\xff\xfe\x00garbage",
}

# (case id, argv with {name} for a file of BAD_FILES, text the error line must hold)
CASES = [
    ("unknown-command", ["frobnicate"], "invalid choice"),
    ("unknown-option", ["--bogus"], "unrecognized arguments"),
    ("demo-maneuver", ["demo", "--maneuver", "nope"], "unknown maneuver 'nope'"),
    ("demo-maneuver-file", ["demo", "--maneuver", "{missing}.yaml"], "no such"),
    ("demo-maneuver-yaml", ["demo", "--maneuver", "{notyaml.yaml}"], "not valid YAML"),
    ("demo-maneuver-key", ["demo", "--maneuver", "{maneuver_key.yaml}"], "speed"),
    ("demo-maneuver-range", ["demo", "--maneuver", "{maneuver_range.yaml}"], "duration_s"),
    ("demo-rate-0", ["demo", "--rate", "0"], "--rate"),
    ("demo-rate-nan", ["demo", "--rate", "nan"], "--rate"),
    ("demo-rate-word", ["demo", "--rate", "fast"], "invalid float value"),
    ("demo-profile", ["demo", "--profile", "nope"], "unknown sensor profile"),
    ("demo-profile-key", ["demo", "--profile", "{sensor_key.yaml}"], "noise"),
    ("demo-port", ["demo", "--port", "99999"], "--port 99999"),
    ("demo-filter", ["demo", "--filter", "nope"], "unknown filter 'nope'"),
    ("demo-compare", ["demo", "--compare", "nope"], "unknown filter 'nope'"),
    ("demo-declination", ["demo", "--declination", "200"], "--declination"),
    ("demo-settings-missing", ["demo", "--settings", "{missing}"], "no such file"),
    ("demo-settings-key", ["demo", "--settings", "{settings_key.yaml}"], "dashboard.refresh: unknown key"),
    ("demo-settings-range", ["demo", "--settings", "{settings_range.yaml}"], "dashboard.refresh_hz: 1000"),
    ("demo-settings-filter", ["demo", "--settings", "{settings_filter.yaml}"], "kalman9000"),
    ("demo-settings-list", ["demo", "--settings", "{list.yaml}"], "expected a mapping"),
    ("demo-settings-binary", ["demo", "--settings", "{binary.yaml}"], "binary.yaml"),
    ("replay-missing", ["replay", "{missing}"], "no such file"),
    ("replay-dir", ["replay", "{dir}"], "dir"),
    ("replay-empty", ["replay", "{empty.csv}"], "empty.csv"),
    ("replay-garbage", ["replay", "{garbage.csv}"], "garbage.csv"),
    ("replay-header-only", ["replay", "{header_only.csv}"], "header_only.csv"),
    ("replay-columns", ["replay", "{columns.csv}"], "columns.csv"),
    ("replay-text", ["replay", "{text.csv}"], "text.csv"),
    ("replay-broken-gz", ["replay", "{broken.csv.gz}"], "broken.csv.gz"),
    ("replay-bad-hdf5", ["replay", "{bad.hdf5}"], "bad.hdf5"),
    ("replay-rec-version", ["replay", "{v9.rec}"], "v9"),
    ("replay-rec-protocol", ["replay", "{noproto.rec}"], "mavlink"),
    ("replay-rec-nolines", ["replay", "{nolines.rec}"], "no samples"),
    ("replay-rec-profile", ["replay", "{badprofile.rec}"], "baud"),
    ("replay-speed-0", ["replay", "--speed", "0", "{header_only.csv}"], "--speed"),
    ("replay-speed-nan", ["replay", "--speed", "nan", "{header_only.csv}"], "--speed"),
    ("replay-settings", ["replay", "--settings", "{settings_key.yaml}", "{missing}"], ""),
    ("export-no-output", ["export", "{data.csv}"], "--output"),
    ("export-missing", ["export", "{missing}", "-o", "{dir}/o.csv"], "no such file"),
    ("export-exists", ["export", "{data.csv}", "-o", "{empty.csv}"], "empty.csv"),
    ("export-nodir", ["export", "{data.csv}", "-o", "{missing}/o.csv"], "o.csv"),
    ("export-range", ["export", "{data.csv}", "-o", "{dir}/o.csv", "--from", "2", "--to", "1"], ""),
    ("export-rec-from-csv", ["export", "{data.csv}", "-o", "{dir}/o.rec"], ""),
    ("export-kind", ["export", "{data.csv}", "-o", "{dir}/o.xlsx"], "o.xlsx"),
    ("export-garbage", ["export", "{garbage.csv}", "-o", "{dir}/o.csv"], "garbage.csv"),
    ("process-config", ["process", "SHIPPED", "-o", "{dir}/o.csv", "--config", "{unknown_key.yaml}"], "baudrate"),
    ("process-gps-missing", ["process", "SHIPPED", "-o", "{dir}/o.csv", "--gps", "{missing}"], "no such file"),
    ("process-gps-garbage", ["process", "SHIPPED", "-o", "{dir}/o.csv", "--gps", "{garbage.csv}"], "garbage.csv"),
    ("process-location", ["process", "SHIPPED", "-o", "{dir}/o.csv", "--location", "north"], "north"),
    ("process-location-range", ["process", "SHIPPED", "-o", "{dir}/o.csv", "--location", "95,10"], "95"),
    ("process-wmm-prior", ["process", "SHIPPED", "-o", "{dir}/o.csv", "--wmm-prior"], "--wmm-prior"),
    ("eval-location", ["eval", "SHIPPED", "--location", "1,2,3,4,5"], "1,2,3,4,5"),
    ("demo-location", ["demo", "--location", "nan,nan"], "nan"),
    (
        "live-gps-baud",
        ["live", "--serial", "auto", "--no-record", "--gps", "/dev/null", "--gps-baud", "7"],
        "--gps-baud 7",
    ),
    ("process-no-output", ["process", "{missing}"], "--output"),
    ("process-missing", ["process", "{missing}", "--output", "{dir}/o.csv"], "no such file"),
    ("process-output-dir", ["process", "SHIPPED", "--output", "{dir}"], "dir"),
    ("process-output-nodir", ["process", "SHIPPED", "--output", "{missing}/o.csv"], "o.csv"),
    ("process-output-proc", ["process", "SHIPPED", "--output", "/proc/o.csv"], "o.csv"),
    ("process-filter", ["process", "SHIPPED", "--output", "{dir}/o.csv", "--filter", "nope"], "unknown filter"),
    ("eval-missing", ["eval", "{missing}"], "no such file"),
    ("eval-garbage", ["eval", "{garbage.csv}"], "garbage.csv"),
    ("filters-extra", ["filters", "extra"], "unrecognized arguments"),
    ("simulate-seconds-0", ["simulate", "--seconds", "0", "-o", "{dir}/s.csv"], "seconds"),
    ("simulate-seconds-huge", ["simulate", "--seconds", "1e12", "-o", "{dir}/s.csv"], "seconds"),
    ("simulate-rate-0", ["simulate", "--rate", "0", "-o", "{dir}/s.csv"], "rate"),
    ("simulate-rate-huge", ["simulate", "--rate", "1e9", "-o", "{dir}/s.csv"], "rate"),
    ("simulate-maneuver", ["simulate", "--maneuver", "nope", "-o", "{dir}/s.csv"], "unknown maneuver"),
    ("simulate-output-nodir", ["simulate", "-s", "1", "-o", "{missing}/s.csv"], "s.csv"),
    ("simulate-profile", ["simulate", "--profile", "{notyaml.yaml}", "-o", "{dir}/s.csv"], "not valid YAML"),
    (
        "simulate-gps-noise",
        ["simulate", "-s", "1", "-o", "{dir}/s.csv", "--gps-output", "{dir}/g.nmea", "--gps-noise", "-1"],
        "--gps-noise",
    ),
    ("track-no-gps", ["track", "{data.csv}", "-o", "{dir}/t.csv"], "--gps"),
    ("track-gps-missing", ["track", "{data.csv}", "--gps", "{missing}", "-o", "{dir}/t.csv"], "no such file"),
    ("track-gps-garbage", ["track", "{data.csv}", "--gps", "{garbage.csv}", "-o", "{dir}/t.csv"], "no GPS fix"),
    (
        "track-origin",
        ["track", "{data.csv}", "--gps", "{garbage.csv}", "-o", "{dir}/t.csv", "--origin", "x"],
        "--origin",
    ),
    ("track-jerk", ["track", "{data.csv}", "--gps", "{garbage.csv}", "-o", "{dir}/t.csv", "--jerk", "0"], "jerk"),
    ("calibrate-nothing", ["calibrate"], ""),
    ("calibrate-missing", ["calibrate", "mag", "{missing}"], "no such file"),
    ("calibrate-garbage", ["calibrate", "gyro", "{garbage.csv}"], "garbage.csv"),
    ("calibrate-window", ["calibrate", "gyro", "SHIPPED", "--window", "-1"], "--window"),
    ("calibrate-range", ["calibrate", "mag", "SHIPPED", "--start", "10", "--end", "5"], ""),
    ("calibrate-output-yaml", ["calibrate", "mag", "SHIPPED", "-o", "{notyaml.yaml}"], "not valid YAML"),
    ("calibrate-output-nodir", ["calibrate", "gyro", "SHIPPED", "-o", "{missing}/p.yaml"], "does not exist"),
    ("calibrate-accel-still", ["calibrate", "accel", "{header_only.csv}"], "header_only.csv"),
    ("live-no-serial", ["live"], "--serial"),
    ("live-baud", ["live", "--serial", "auto", "--baud", "7", "--no-record", "--headless"], "--baud 7"),
    ("live-config-name", ["live", "--serial", "auto", "--config", "nope-v9"], "no device profile 'nope-v9'"),
    ("live-config-missing", ["live", "--serial", "auto", "--config", "{missing}.yaml"], "no such file"),
    ("live-config-key", ["live", "--serial", "auto", "--config", "{unknown_key.yaml}"], "baudrate: unknown key"),
    ("live-config-type", ["live", "--serial", "auto", "--config", "{wrong_type.yaml}"], "baud"),
    ("live-config-range", ["live", "--serial", "auto", "--config", "{out_of_range.yaml}"], "baud: 7"),
    ("live-duration", ["live", "--serial", "auto", "--headless", "--duration", "0", "--no-record"], "--duration"),
    ("live-protocol", ["live", "--serial", "auto", "--protocol", "mavlink"], "invalid choice"),
    ("live-filter", ["live", "--serial", "auto", "--filter", "nope", "--no-record"], "unknown filter"),
    ("live-record-exists", ["live", "--serial", "auto", "--record", "{empty.csv}"], "exists already"),
    ("live-settings", ["live", "--serial", "auto", "--no-record", "--settings", "{settings_range.yaml}"], "refresh_hz"),
    ("devices-extra", ["devices", "extra"], "unrecognized arguments"),
    ("fake-no-link", ["fake-device", "--protocol", "raw", "--source", "sim"], "--link"),
    ("fake-source", ["fake-device", "--protocol", "raw", "--source", "{missing}", "--link", "{dir}/t"], "no such"),
    (
        "fake-garbage",
        ["fake-device", "--protocol", "raw", "--source", "sim", "--link", "x", "--garbage", "2"],
        "--garbage",
    ),
    ("fake-rate", ["fake-device", "--protocol", "raw", "--source", "sim", "--link", "x", "--rate", "0"], "--rate"),
    (
        "fake-unplug",
        ["fake-device", "--protocol", "raw", "--source", "sim", "--link", "x", "--unplug-every", "-1"],
        "--unplug-every",
    ),
    (
        "fake-config",
        ["fake-device", "--protocol", "raw", "--source", "sim", "--link", "x", "--config", "{unknown_key.yaml}"],
        "baudrate",
    ),
]

SHIPPED = "recordings/broad_02_undisturbed_slow_rotation.csv.gz"


@pytest.fixture
def bad_files(tmp_path):
    paths = {}
    for name, content in BAD_FILES.items():
        p = tmp_path / name
        if content == "<dir>":
            p.mkdir()
        elif content is not None:
            p.write_bytes(content)
        paths[name] = str(p)
    return paths


def argv_for(args, files):
    from ahrs_viz.resources import data_file

    shipped = str(data_file("recordings", SHIPPED.split("/", 1)[1]))
    return [re.sub(r"\{([^}]+)\}", lambda m: files[m.group(1)], a.replace("SHIPPED", shipped)) for a in args]


class Reached(AssertionError):
    pass


@pytest.fixture
def no_serving(monkeypatch):
    """A case that gets past its checks fails here instead of serving or sending forever."""
    from ahrs_viz.dashboard.app import Dashboard
    from ahrs_viz.pipeline import Pipeline
    from ahrs_viz.sources.fake_device import FakeDevice

    def reached(*a, **kw):
        raise Reached("the command got past its checks")

    for cls, name in ((Pipeline, "start"), (Dashboard, "__init__"), (FakeDevice, "start")):
        monkeypatch.setattr(cls, name, reached)


def test_every_command_has_a_bad_argument_case():
    covered = {c[1][0] for c in CASES}
    assert set(cli.COMMANDS) <= covered, set(cli.COMMANDS) - covered


@pytest.mark.parametrize("case, args, message", CASES, ids=[c[0] for c in CASES])
def test_bad_arguments_and_files_are_one_line(case, args, message, bad_files, no_serving, tmp_path):
    argv = argv_for(args, bad_files)
    # in this process (tests/cli_proc.py: stderr with the warnings and log records the program would
    # print), from tmp_path: nothing lands in the repository (recordings/, fake links)
    r = main_in_process(*argv, cwd=tmp_path)
    status, err = r.returncode, r.stderr
    assert status not in (0, None), f"{argv}: exit status {status}; stderr: {err}"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("ahrs-viz: error: "), err
    assert message in lines[0], lines[0]


# The table above runs in-process with what a process would print; a few cases through the real
# program too (argparse, h5py and gzip, a profile, the calibration's numerics), each a fresh interpreter.
SUBPROCESS_SAMPLE = [
    "unknown-option",
    "replay-bad-hdf5",
    "replay-broken-gz",
    "live-config-key",
    "calibrate-accel-still",
]


def test_a_sample_through_the_real_cli(bad_files, tmp_path):
    import subprocess
    import sys

    cases = {c[0]: c for c in CASES}
    procs = {}
    for name in SUBPROCESS_SAMPLE:  # all at once: each spends most of a second importing
        argv = argv_for(cases[name][1], bad_files)
        procs[name] = subprocess.Popen(
            [sys.executable, "-m", "ahrs_viz", *argv],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=tmp_path,
            env=dict(os.environ, PYTHONWARNINGS="default"),
        )
    for name, p in procs.items():
        try:
            out, err = p.communicate(timeout=120)
        finally:
            p.kill()
        line = one_line_error(subprocess.CompletedProcess(p.args, p.returncode, out, err))
        assert cases[name][2] in line, (name, line)


def test_usage_errors_exit_2_and_others_1(bad_files):
    assert one_line_error(run_cli("--bogus", timeout=60), status=2)
    assert one_line_error(run_cli("replay", bad_files["missing"], timeout=60), status=1)


def test_a_file_whose_samples_share_one_instant_replays_on_the_dashboard():
    import numpy as np

    from ahrs_viz.dashboard.app import Dashboard
    from ahrs_viz.replay import Player, session_from_data
    from ahrs_viz.samples import ImuData

    n = 100
    data = ImuData(t=np.zeros(n), gyr=np.zeros((n, 3)), acc=np.tile([0.0, 0.0, -9.8], (n, 1)))
    dash = Dashboard(Player(session_from_data(data, ["default"]), playing=False), host="127.0.0.1", port=0)
    try:
        assert dash.timeline.slider.max > dash.timeline.slider.min  # (viser refuses an empty range)
        dash.refresh()
    finally:
        dash.stop()
