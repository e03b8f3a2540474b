"""``eval`` over many files: a process pool (``--jobs``) and a Dask cluster (``--scheduler``) give
the same table and JSON as one file after another."""

import json

import numpy as np
import pytest

from ahrs_viz import cli
from ahrs_viz.formats.plain_csv import write_csv
from ahrs_viz.sim.simulator import simulate


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("many")
    out = []
    for k, maneuver in enumerate(("turn", "level", "loop")):
        p = d / f"{k}-{maneuver}.csv"
        write_csv(p, simulate(maneuver, 8, 50, seed=k))
        out.append(str(p))
    bad = d / "no-reference.csv"
    bad.write_text("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,-9.8\n0.01,0,0,0,0,0,-9.8\n")
    return out[:2] + [str(bad)] + out[2:]


def run_json(capsys, *args):
    rc = cli.main(["eval", *args, "--filter", "default", "--filter", "dcm", "--json"])
    doc = json.loads(capsys.readouterr().out)
    for r in doc["results"]:
        # the two timings, which depend on the machine's load (each is a finite time all the same)
        for key in ("filter_samples_per_s", "filter_startup_s"):
            assert r[key] is not None and r[key] >= 0
            r.pop(key)
    return rc, doc


def test_jobs_give_the_same_results_in_the_same_order(files, capsys):
    rc1, one = run_json(capsys, *files, "--jobs", "1")
    rc2, two = run_json(capsys, *files, "--jobs", "2")
    assert rc1 == rc2 == 1  # one file has no reference: left out, named, exit status 1
    assert one == two
    assert [r["file"] for r in two["results"]] == [f for f in files if "no-reference" not in f for _ in range(2)]
    assert len(two["skipped"]) == 1 and "no reference" in two["skipped"][0]["error"]
    assert all(np.isfinite(r["total_rmse_deg"]) for r in two["results"])


def test_jobs_must_be_positive(files, capsys):
    assert cli.main(["eval", files[0], "--jobs", "0"]) == 1
    assert "--jobs 0" in capsys.readouterr().err


def test_a_dask_cluster_gives_the_same_results(files, capsys):
    distributed = pytest.importorskip("dask.distributed", reason="the [cluster] extra (dask[distributed]) is absent")
    _, here = run_json(capsys, *files, "--jobs", "1")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as c:
        rc, there = run_json(capsys, *files, "--scheduler", c.scheduler_address)
    assert rc == 1 and there == here


def test_an_unreachable_scheduler_is_one_line(files, capsys, monkeypatch):
    pytest.importorskip("dask.distributed", reason="the [cluster] extra (dask[distributed]) is absent")
    from ahrs_viz.commands import eval as ev

    monkeypatch.setattr(ev, "CONNECT_TIMEOUT_S", 1)
    assert cli.main(["eval", *files[:2], "--scheduler", "tcp://127.0.0.1:9"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot connect" in err[0]
