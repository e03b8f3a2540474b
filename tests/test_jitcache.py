"""The package build compiles the kernels into the package (ahrs_viz.jitcache): a first run with an
empty numba cache loads them instead of compiling, and a changed source is compiled anew, never
loaded stale."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytest.importorskip("numba")

KERNEL = '''
import numba
from ahrs_viz.jitcache import files_stamp, use_cache


def _stamp(py_file):
    return files_stamp((py_file,))


def scale(x):
    return x * 3.0


scale = use_cache(numba.njit(scale), _stamp)
'''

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
