"""What the commands say and how they stop, as a new user meets them: units on every figure, aligned
columns, a dashboard that says "stopping" on SIGTERM, a background job that Ctrl-C still stops."""

import re
import signal
import subprocess
import sys
import time

import pytest
from cli_proc import Cli

from ahrs_viz import cli


def test_calibrate_mag_gives_its_figures_with_units_and_a_share_that_is_not_zero(tmp_path, capsys):
    turns = tmp_path / "turns.csv"
    assert (
        cli.main(
            [
                "simulate",
                "-m",
                "calibration-turns",
                "--profile",
                "iron",
                "--seed",
                "1",
                "--rate",
                "50",
                "-s",
                "60",
                "-o",
                str(turns),
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert cli.main(["calibrate", "mag", str(turns)]) == 0
    err = capsys.readouterr().err
    m = re.search(
        r"hard iron \[[^]]+\] µT, field ([\d.]+) µT, residual ([\d.e-]+) µT RMS \(([\d.e-]+) % of the field\)", err
    )
    assert m, err
    field, residual, share = map(float, m.groups())
    assert 40 < field < 60 and residual > 0
    assert share > 0 and share == pytest.approx(100 * residual / field, rel=0.06)  # 2 figures: not "0.0%"


def test_simulate_list_aligns_every_description_in_one_column(capsys):
    from ahrs_viz.sim import load_maneuver, maneuver_names

    assert cli.main(["simulate", "--list"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln and not ln.startswith("sensor profiles")]
    names = maneuver_names()
    assert len(lines) == len(names) and "calibration-turns" in names
    starts = {ln.index(load_maneuver(n).description) for n, ln in zip(names, lines, strict=True)}
    assert len(starts) == 1 and starts.pop() >= max(map(len, names)) + 2


def test_demo_stops_on_sigterm_saying_so():
    with Cli("demo", "--port", "0", "--no-browser") as c:
        c.url(timeout=120)
        assert c.stop(signal.SIGTERM, timeout=30) == 0
        assert "ahrs-viz: stopping" in c.stderr and "Traceback" not in c.stderr


def test_a_fake_board_started_as_a_background_job_still_stops_on_ctrl_c(tmp_path):
    """``cmd &`` in a script starts cmd with SIGINT ignored; Ctrl-C (SIGINT) must stop it all the same,
    cleanly: exit status 0 and its link removed."""
    link = tmp_path / "board"
    proc = subprocess.Popen(
        [
            "sh",
            "-c",
            'trap "" INT; exec "$0" -m ahrs_viz "$@"',
            sys.executable,
            "fake-device",
            "--protocol",
            "raw",
            "--source",
            "sim",
            "--link",
            str(link),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not link.is_symlink() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert link.is_symlink(), proc.stderr.read() if proc.poll() is not None else "no link within 60 s"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 0 and "stopping" in err, err
        assert not link.exists() and not link.is_symlink()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
