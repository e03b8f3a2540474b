"""Every configuration file ahrs-viz reads: ``yaml.safe_load`` only, and an unknown key, a wrong type
or a value out of range fails with a message naming the file, the key and the value."""

import re
from pathlib import Path

import pytest
import yaml

from ahrs_viz.config import ConfigError, load_settings
from ahrs_viz.errors import UserError
from ahrs_viz.sensors.calibration_store import load_calibration
from ahrs_viz.sensors.profiles import load_profile
from ahrs_viz.sim import load_maneuver
from ahrs_viz.sim import load_profile as load_sensor_profile

ROOT = Path(__file__).resolve().parent.parent

# (what, loader, the file's text, the key the message must name, the value it must show)
CASES = [
    ("settings", load_settings, "dashboard:\n  refrsh_hz: 30\n", "dashboard.refrsh_hz", "30"),
    ("settings", load_settings, "dashboard:\n  refresh_hz: fast\n", "dashboard.refresh_hz", "'fast'"),
    ("settings", load_settings, "dashboard:\n  refresh_hz: 1000\n", "dashboard.refresh_hz", "1000"),
    ("settings", load_settings, "dashboard:\n  model: teapot\n", "dashboard.model", "'teapot'"),
    ("settings", load_settings, "dashboard:\n  declination_deg: .nan\n", "dashboard.declination_deg", "nan"),
    ("settings", load_settings, "filter: [dcm]\n", "filter", "['dcm']"),
    ("device profile", load_profile, "base: minimu9-v5\nbauds: 9600\n", "bauds", "9600"),
    (
        "device profile",
        load_profile,
        "base: minimu9-v5\ngyroscope:\n  gain_dps: high\n",
        "gyroscope.gain_dps",
        "'high'",
    ),
    ("device profile", load_profile, "base: minimu9-v5\nbaud: 7\n", "baud", "7"),
    (
        "device profile",
        load_profile,
        "base: minimu9-v5\naccelerometer:\n  range_g: -2\n",
        "accelerometer.range_g",
        "-2",
    ),
    (
        "device profile",
        load_profile,
        "base: minimu9-v5\nsensor_sign: [1, 1, 1, 1, 1, 1, 1, 1, 2]\n",
        "sensor_sign[8]",
        "2",
    ),
    (
        "device profile",
        load_profile,
        "base: minimu9-v5\nrazor:\n  command_delay_s: 99\n",
        "razor.command_delay_s",
        "99",
    ),
    ("maneuver", load_maneuver, "segments:\n  - level: {duration_s: 5, sped: 3}\n", "segments[0].level.sped", "3"),
    ("maneuver", load_maneuver, "segments:\n  - level: {duration_s: five}\n", "segments[0].level.duration_s", "'five'"),
    ("maneuver", load_maneuver, "segments:\n  - level: {duration_s: -5}\n", "segments[0].level.duration_s", "-5"),
    (
        "maneuver",
        load_maneuver,
        "start: {speed_mps: 50, altitud_m: 3}\nsegments:\n  - level: {duration_s: 5}\n",
        "start.altitud_m",
        "3",
    ),
    ("sensor profile", load_sensor_profile, "gyroscope:\n  noise: 1\n", "gyroscope.noise", "1"),
    ("sensor profile", load_sensor_profile, "gyroscope:\n  range_dps: lots\n", "gyroscope.range_dps", "'lots'"),
    ("sensor profile", load_sensor_profile, "gyroscope:\n  range_dps: -1\n", "gyroscope.range_dps", "-1"),
    ("calibration", load_calibration, "magnetometer:\n  hard_iron: [1, 2]\n", "magnetometer.hard_iron", "[1, 2]"),
    ("calibration", load_calibration, "gyroscope:\n  bias: fast\n", "gyroscope.bias", "'fast'"),
    (
        "calibration",
        load_calibration,
        "magnetometer:\n  hard_iron: [0, 0, 0]\n  field: -3\n",
        "magnetometer.field",
        "-3",
    ),
    ("calibration", load_calibration, "accelerometer:\n  scale: [1, 0, 1]\n", "accelerometer.scale", "0.0"),
]


@pytest.mark.parametrize(
    "what, loader, text, key, value", CASES, ids=[f"{c[0]}-{c[3]}-{i}" for i, c in enumerate(CASES)]
)
def test_a_bad_config_names_the_file_the_key_and_the_value(tmp_path, what, loader, text, key, value):
    path = tmp_path / f"my-{what.replace(' ', '-')}.yaml"
    path.write_text(text)
    with pytest.raises(UserError) as e:
        loader(str(path))
    msg = str(e.value)
    assert str(path) in msg, msg
    assert key in msg, msg
    assert value in msg, msg
    assert "\n" not in msg


@pytest.mark.parametrize("loader", [load_settings, load_profile, load_maneuver, load_sensor_profile, load_calibration])
def test_yaml_that_would_run_code_or_build_objects_is_refused(tmp_path, loader):
    path = tmp_path / "evil.yaml"
    path.write_text("name: !!python/object/apply:os.system ['echo pwned > " + str(tmp_path / "pwned") + "']\n")
    with pytest.raises(ConfigError) as e:
        loader(str(path))
    assert str(path) in str(e.value) and not (tmp_path / "pwned").exists()


def test_only_safe_load_reads_yaml_in_the_package():
    unsafe = re.compile(r"yaml\.(load|unsafe_load|full_load|load_all|unsafe_load_all|full_load_all)\(|Loader\b")
    hits = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in (ROOT / "ahrs_viz").rglob("*.py")
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if unsafe.search(line)
    ]
    # one place reads YAML: config.py's loader, a yaml.SafeLoader with bounds
    assert all(h.startswith("ahrs_viz/config.py:") for h in hits), hits
    assert "class _BoundedLoader(yaml.SafeLoader):" in (ROOT / "ahrs_viz" / "config.py").read_text()
    readers = [p for p in (ROOT / "ahrs_viz").rglob("*.py") if "yaml.safe_load(" in p.read_text()]
    assert not readers, readers


def test_the_shipped_configs_all_load():
    for p in sorted((ROOT / "configs" / "devices").glob("*.yaml")):
        load_profile(str(p))
    for p in sorted((ROOT / "configs" / "maneuvers").glob("*.yaml")):
        load_maneuver(str(p))
    for p in sorted((ROOT / "configs" / "sensors").glob("*.yaml")):
        load_sensor_profile(str(p))
    load_settings(str(ROOT / "configs" / "default.yaml"))
    assert yaml.safe_load((ROOT / "configs" / "default.yaml").read_text())["filter"] == "default"
