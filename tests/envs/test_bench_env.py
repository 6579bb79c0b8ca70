"""benchmarks/bench_env.py: the kernel clock and the ceiling it gives the ratio."""

import sys
from pathlib import Path

import pytest

pytest.importorskip("gymnasium")
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import bench_env  # noqa: E402

from ninepool_ti.game.omega import kernel as omega  # noqa: E402
from ninepool_ti.physics import shots  # noqa: E402


@pytest.mark.parametrize("action", ["shot", "macro"])
def test_the_kernel_time_is_charged_to_the_env_stepping(monkeypatch, tmp_path, action):
    monkeypatch.setattr(shots, "_launch", shots._launch)  # put back after the test
    monkeypatch.setattr(omega, "omega_kernel", omega.omega_kernel)
    monkeypatch.setattr(bench_env, "CLOCK", None)
    out = tmp_path / "env.json"
    argv = ["--sizes", "4", "--min-time", "0.2", "--action", action, "--json", str(out)]
    (row,) = bench_env.main(argv)
    assert out.exists()
    # One physics launch per vector step; with macros, Omega(s)'s launches are counted too.
    if action == "shot":
        assert row["vector_launches"] == row["vector_steps"]
    else:
        assert row["vector_launches"] > row["vector_steps"]
    assert row["sync_launches"] >= 4 * row["sync_steps"]
    # Every step launches the kernel once, so both envs spent time in it; a sync step also does
    # the single env's host work, so its kernel time is a part of its step's.
    assert 0.0 < row["sync_kernel_us_per_step"] < row["sync_us_per_step"]
    assert row["vector_kernel_us_per_table"] > 0.0
    # The vector env's whole step includes its launches: it can be no faster than its kernel.
    vector_us_per_table = 1e6 / row["vector"]
    assert row["vector_kernel_us_per_table"] < vector_us_per_table
    ceiling = row["sync_us_per_step"] / row["vector_kernel_us_per_table"]
    assert row["ceiling"] == pytest.approx(ceiling)
