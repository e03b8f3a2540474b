"""The compiled kernels' on-disk cache is keyed by their sources: an edit of any file whose code ends
up in a kernel makes a new key, so a stale compiled function is never loaded (a stale one crashed
the interpreter once: a function recompiled with a Python wrapper was loaded without it)."""

from pathlib import Path

from ahrs_viz import jit


def test_the_cache_key_follows_the_kernel_sources_and_the_functions_own_file(tmp_path):
    own = tmp_path / "some_kernel.py"
    own.write_text("x = 1\n")
    before = jit.sources_stamp(str(own))
    assert jit.sources_stamp(str(own)) == before  # the same files: the same key
    own.write_text("x = 2  # an edit of the module outside fusion/\n")
    assert jit.sources_stamp(str(own)) != before
    # every fusion kernel source is in the key, whichever module the function lives in
    assert jit.sources_stamp(None) != jit.sources_stamp(str(own))
    assert set(jit.KERNEL_SOURCES) >= {
        "jit.py",
        "fusion/quat.py",
        "fusion/rules.py",
        "fusion/kernels.py",
        "fusion/decoupled_kernel.py",
    }


def test_every_fusion_module_with_compiled_code_is_in_the_cache_key():
    # a kernel module added without its line in KERNEL_SOURCES would be cached on its own file only
    fusion = Path(jit.HERE) / "fusion"
    compiled = {f"fusion/{p.name}" for p in fusion.glob("*.py") if "decorator(_PLAIN)" in p.read_text(encoding="utf-8")}
    assert compiled >= {f"fusion/{n}.py" for n in ("kernels", "dcm_kernel", "ekf_kernel", "mag_check", "quat", "rules")}
    assert compiled <= set(jit.KERNEL_SOURCES)
