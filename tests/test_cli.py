"""The CLI contract: names, outputs and errors that scripts depend on."""

import json
import subprocess
import sys

import numpy as np
import pytest
from cli_proc import main_in_process

from ahrs_viz import cli, fusion
from ahrs_viz.commands.demo import DEMO_RECORDING

KEYS = {
    "total_rmse_deg",
    "heading_rmse_deg",
    "inclination_rmse_deg",
    "samples",
    "filter_samples_per_s",
    "filter_startup_s",
}

# Measured on trial 02 (slow rotation): dcm total RMSE 1.98°, heading 1.60°, inclination 1.16°.
DCM_TRIAL02_TOTAL_BOUND = 2.5


@pytest.fixture(scope="module")
def eval_json(request):
    from conftest import broad_trial

    r = main_in_process("eval", str(broad_trial("02_")), "--filter", "dcm", "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_eval_json_has_exactly_the_six_keys(eval_json):
    assert set(eval_json) == KEYS
    assert all(np.isfinite(v) for v in eval_json.values())
    assert eval_json["samples"] > 30000  # the movement samples with a valid reference


def test_dcm_accuracy_on_trial02(eval_json):
    assert eval_json["total_rmse_deg"] < DCM_TRIAL02_TOTAL_BOUND


def test_process_writes_one_finite_row_per_sample(tmp_path, trial02):
    out = tmp_path / "est.csv"
    assert cli.main(["process", str(trial02), "--filter", "default", "--output", str(out)]) == 0
    header = out.read_text().splitlines()[0]
    assert header == "t,qw,qx,qy,qz,roll_deg,pitch_deg,yaw_deg"
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    from ahrs_viz import formats

    assert table.shape == (len(formats.load(trial02)), 8)
    assert np.all(np.isfinite(table))
    assert np.allclose(np.linalg.norm(table[:, 1:5], axis=1), 1.0, atol=1e-6)


def test_filters_lists_default_and_every_registered_filter():
    r = main_in_process("filters")
    assert r.returncode == 0
    names = [line.split()[0] for line in r.stdout.splitlines()]
    assert "default" in names and "dcm" in names
    assert set(fusion.FILTERS) <= set(names)
    assert all(len(line.split(None, 1)) == 2 for line in r.stdout.splitlines())  # name, then a description


@pytest.mark.parametrize(
    "args, message",
    [
        (["eval", "/no/such/file.csv"], "no such file"),
        (["process", "/no/such/file.csv", "--output", "x.csv"], "no such file"),
        (["eval", "README.md", "--filter", "nonsense"], "unknown filter 'nonsense'"),
        (["replay", "x.csv", "--bogus"], "unrecognized arguments"),
        (["frobnicate"], "invalid choice"),
        (["process", "x.csv"], "--output"),
    ],
)
def test_user_errors_are_one_line_without_traceback(args, message):
    r = main_in_process(*args)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert message in lines[0]
    assert "Traceback" not in r.stderr


def test_unknown_format_is_a_clear_error(tmp_path):
    p = tmp_path / "notes.txt"
    p.write_text("just some text\n")
    r = main_in_process("eval", str(p))
    assert r.returncode != 0 and "unknown format" in r.stderr and str(p) in r.stderr


def test_eval_without_reference_is_a_clear_error(tmp_path):
    p = tmp_path / "noref.csv"
    p.write_text("t,gx,gy,gz,ax,ay,az,mx,my,mz\n0,0,0,0,0,0,-9.8,20,0,40\n0.01,0,0,0,0,0,-9.8,20,0,40\n")
    r = main_in_process("eval", str(p))
    assert r.returncode != 0 and "no reference" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_eval_table_over_several_files_and_filters(tmp_path, capsys):
    from ahrs_viz import rotation as rot
    from ahrs_viz.formats import plain_csv
    from ahrs_viz.samples import ImuData

    paths = []
    for k in range(2):
        n = 300
        q = np.tile(rot.euler_to_quat(0.1 * k, 0.2, 0.3), (n, 1))
        f = rot.quat_to_dcm(q[0]).T @ [0, 0, -9.81]
        m = rot.quat_to_dcm(q[0]).T @ [20, 0, 40]
        d = ImuData(t=np.arange(n) / 100, gyr=np.zeros((n, 3)), acc=np.tile(f, (n, 1)), mag=np.tile(m, (n, 1)), ref_q=q)
        paths.append(tmp_path / f"f{k}.csv")
        plain_csv.write_csv(paths[-1], d)
    assert cli.main(["eval", *map(str, paths), "--filter", "dcm", "--filter", "default"]) == 0
    out = capsys.readouterr().out
    assert out.count("f0.csv") == 2 and out.count("mean") == 2
    assert cli.main(["eval", *map(str, paths), "--filter", "dcm", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["results"]) == 2 and doc["means"]["dcm"]["total_rmse_deg"] < 0.01


def test_shipped_data_is_found_from_any_folder(tmp_path):
    code = (
        "from ahrs_viz.resources import data_dir; "
        "print(*[sorted(p.name for p in data_dir(k).iterdir()) for k in ('static', 'configs', 'recordings')], sep='|')"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=60)
    assert r.returncode == 0, r.stderr
    static, configs, recordings = r.stdout.strip().split("|")
    assert "models" in static and "default.yaml" in configs and DEMO_RECORDING in recordings
