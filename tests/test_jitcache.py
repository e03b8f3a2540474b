"""The package build compiles the kernels into the package (ahrs_viz.jitcache): a first run with an
empty numba cache loads them instead of compiling, and a changed source is compiled anew, never
loaded stale."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent

pytest.importorskip("numba")

KERNEL = """
import numba
from ahrs_viz.jitcache import files_stamp, use_cache


def _stamp(py_file):
    return files_stamp((py_file,))


def scale(x):
    return x * 3.0


scale = use_cache(numba.njit(scale), _stamp)
"""

PROBE = """
import json, kern
value = kern.scale(2.0)
s = kern.scale.stats
print(json.dumps({"value": value, "hits": sum(s.cache_hits.values()), "misses": sum(s.cache_misses.values())}))
"""


def _run(folder: Path, user_cache: Path, build: bool) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "AHRS_VIZ_COMPILE_INTO_PACKAGE"}
    env.update(PYTHONPATH=os.pathsep.join([str(folder), str(ROOT)]), NUMBA_CACHE_DIR=str(user_cache))
    if build:
        env["AHRS_VIZ_COMPILE_INTO_PACKAGE"] = "1"
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_what_the_build_compiled_is_loaded_by_a_first_run_and_a_changed_source_compiles_again(tmp_path):
    folder = tmp_path / "pkg"
    folder.mkdir()
    (folder / "kern.py").write_text(KERNEL)

    built = _run(folder, tmp_path / "build-user-cache", build=True)
    assert built["value"] == 6.0 and built["misses"] == 1  # compiled, into the package's folder
    assert any((folder / "_compiled").glob("kern.scale-*.nbc"))
    assert not (tmp_path / "build-user-cache").exists() or not any((tmp_path / "build-user-cache").rglob("*.nbc"))

    first = _run(folder, tmp_path / "user-cache", build=False)  # an empty user cache: loaded, not compiled
    assert first == {"value": 6.0, "hits": 1, "misses": 0}

    (folder / "kern.py").write_text(KERNEL.replace("x * 3.0", "x * 4.0"))  # the source changed
    changed = _run(folder, tmp_path / "user-cache", build=False)
    assert changed == {"value": 8.0, "hits": 0, "misses": 1}
    again = _run(folder, tmp_path / "user-cache", build=False)  # now from the user's cache
    assert again == {"value": 8.0, "hits": 1, "misses": 0}


@pytest.mark.slow  # (about 12 s: a filter and the formatter compiled, then a process)
def test_after_the_builds_precompile_a_first_process_compiles_nothing(tmp_path):
    """What setup.py does to the built copy: precompile (one filter here, for time), then a first
    `process` of that copy with an empty numba cache loads every kernel it needs (the filter's
    batch loop and the CSV formatter) and writes nothing to the user's cache."""
    import shutil

    copy = tmp_path / "site"
    shutil.copytree(ROOT / "ahrs_viz", copy / "ahrs_viz", ignore=shutil.ignore_patterns("__pycache__", "_compiled"))
    shutil.copytree(ROOT / "configs", copy / "ahrs_viz" / "configs")  # (package-dir: configs/ ships inside)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(PYTHONPATH=str(copy), AHRS_VIZ_COMPILE_INTO_PACKAGE="1")
    r = subprocess.run(
        [sys.executable, "-m", "ahrs_viz.precompile", "quaternion"],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,  # (python -m imports from the working directory first: not the checkout's package)
    )
    assert r.returncode == 0, r.stderr
    assert any((copy / "ahrs_viz" / "fusion" / "_compiled").glob("kernels.run_quaternion-*.nbc"))

    rows = 25_000  # enough for write_rows to take the compiled formatter
    t = np.arange(rows) * 0.01
    data = np.column_stack([t, np.zeros((rows, 3)), np.tile([0.0, 0.0, -9.81], (rows, 1))])
    src = tmp_path / "in.csv"
    np.savetxt(src, data, delimiter=",", header="t,gx,gy,gz,ax,ay,az", comments="", fmt="%.6f")
    user = tmp_path / "user-cache"
    env.pop("AHRS_VIZ_COMPILE_INTO_PACKAGE")
    env["NUMBA_CACHE_DIR"] = str(user)
    cmd = [
        sys.executable,
        "-m",
        "ahrs_viz",
        "process",
        str(src),
        "--filter",
        "quaternion",
        "-o",
        str(tmp_path / "o.csv"),
    ]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert len((tmp_path / "o.csv").read_text().splitlines()) == rows + 1
    assert not list(user.rglob("*.nbc")), "compiled on the first run: " + ", ".join(p.name for p in user.rglob("*.nbc"))
