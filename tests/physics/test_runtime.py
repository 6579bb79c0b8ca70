"""The Taichi runtime says when it compiles (one line on stderr, before the wait) and counts the
seconds of first launches, so that timings can leave compilation out."""

import os
import sys
import time

import numpy as np

from ninepool_ti import make_table, new_game, simulate_shots
from ninepool_ti.physics import runtime


def _launch(key, seconds=0.0):
    with runtime.first_launch(key, simulate_shots):
        time.sleep(seconds)


def test_a_first_compilation_is_said_once_on_stderr_and_marked(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("NINEPOOL_TI_CACHE", str(tmp_path))
    monkeypatch.setitem(runtime._FIRST, "noticed", False)
    _launch(("test-kernel", 1))
    _launch(("test-kernel", 2))  # another compilation in the same process: said once
    _launch(("test-kernel", 1))
    out, err = capsys.readouterr()
    assert out == "" and err == runtime.COMPILE_NOTICE + "\n"
    assert len(list((tmp_path / "ninepool-compiled").iterdir())) == 2
    # A later process finds the marks (the kernels are in the offline cache): no line.
    monkeypatch.setitem(runtime._FIRST, "noticed", False)
    monkeypatch.setattr(runtime, "_LAUNCHED", set())
    _launch(("test-kernel", 1))
    assert capsys.readouterr().err == ""
    # The kernel's sources are part of the mark: edited, it compiles again, and says so.
    monkeypatch.setattr(runtime, "_LAUNCHED", set())
    folder = os.path.dirname(sys.modules[simulate_shots.__module__].__file__)
    monkeypatch.setitem(runtime._SOURCES, folder, "edited")
    _launch(("test-kernel", 1))
    assert capsys.readouterr().err == runtime.COMPILE_NOTICE + "\n"


def test_only_first_launches_count_as_compilation(tmp_path, monkeypatch):
    monkeypatch.setenv("NINEPOOL_TI_CACHE", str(tmp_path))
    before = runtime.compile_seconds()
    _launch(("test-slow", 0), 0.2)
    first = runtime.compile_seconds() - before
    _launch(("test-slow", 0), 0.2)
    assert 0.2 <= first < 1.0 and runtime.compile_seconds() - before == first


def test_the_physics_kernel_launches_through_first_launch():
    table = make_table("9ft")
    st = new_game(np.random.default_rng(0), table)
    simulate_shots(st.balls[None], st.on_table[None], [[3.0, 90.0, 0.0, 0.0, 0.0]], table=table)
    on_cpu = runtime.current()["arch"] == "cpu"
    assert ("simulate", on_cpu) in runtime._LAUNCHED  # one shot runs serialised on the CPU


# --- Taichi's front end, made lighter (runtime._lighten_frontend) ---------------------------

import taichi as ti  # noqa: E402


@ti.kernel
def _kernel_with_an_undefined_name(x: ti.types.ndarray()):
    for i in range(x.shape[0]):
        x[i] = _no_such_name_here  # noqa: F821 (the error under test)


def test_the_cpu_skips_taichis_ir_passes_and_the_frontend_is_lightened(monkeypatch):
    monkeypatch.delenv("NINEPOOL_TI_FULL_ERRORS", raising=False)
    runtime.init()
    if runtime.current()["arch"] != "cpu":
        return  # CUDA keeps Taichi's defaults
    assert ti.lang.impl.current_cfg().advanced_optimization is False
    # Both front-end changes apply to this Taichi (a newer one without them fails here).
    assert runtime._lighten_frontend() is True


def test_a_kernel_error_still_names_its_file_line_and_function():
    runtime.init()
    with open(__file__) as f:
        line = 1 + next(i for i, t in enumerate(f) if "= _no_such_name_here" in t)
    try:
        _kernel_with_an_undefined_name(np.zeros(3))
    except Exception as e:  # Taichi's own error type for a name it cannot resolve
        msg = str(e)
    else:
        raise AssertionError("the kernel compiled")
    assert "_no_such_name_here" in msg
    assert f'test_runtime.py", line {line}, in _kernel_with_an_undefined_name' in msg


def test_source_lines_read_once_are_those_inspect_reads():
    import inspect

    from taichi.lang import kernel_impl

    runtime.init()
    got = kernel_impl.getsourcelines(_kernel_with_an_undefined_name.__wrapped__)
    again = kernel_impl.getsourcelines(_kernel_with_an_undefined_name.__wrapped__)
    assert got == inspect.getsourcelines(_kernel_with_an_undefined_name.__wrapped__)
    assert again == got and again[0] is not got[0]  # a fresh list each call


def test_bad_thread_counts_and_cache_folders_are_one_line_before_taichi_starts(tmp_path):
    """NINEPOOL_THREADS=abc was a ValueError traceback and -1 a Taichi one; a kernel cache
    folder that cannot be written crashed the process at exit (status 139), after its
    output. Both are now checked before ti.init, in one line."""
    import pytest

    from ninepool_ti.errors import ConfigError

    assert runtime._env_threads("3") == 3
    for bad in ("abc", "-1", "0", "1.5"):
        with pytest.raises(ConfigError, match="NINEPOOL_THREADS must be a whole number"):
            runtime._env_threads(bad)
    assert runtime._env_pin("0") is False and runtime._env_pin("1") is True
    for bad in ("yes", "", "2", "off"):
        with pytest.raises(ConfigError, match="NINEPOOL_PIN_THREADS must be 0 or 1"):
            runtime._env_pin(bad)
    good = tmp_path / "new" / "cache"
    assert runtime._writable_cache(str(good)) == str(good) and good.is_dir()
    assert list(good.iterdir()) == []  # the probe leaves nothing behind
    (tmp_path / "file").write_text("")
    with pytest.raises(ConfigError, match="NINEPOOL_TI_CACHE=.*cannot write the kernel cache"):
        runtime._writable_cache(str(tmp_path / "file" / "cache"))
