"""simulate_shots' arguments: a mistake is one InputError naming the argument, never a raw
numpy error or a silently coerced value."""

import numpy as np
import pytest

from ninepool_ti import make_table, simulate_shots
from ninepool_ti.errors import InputError


def _one_shot():
    b = np.zeros((1, 10, 2))
    on = np.zeros((1, 10), bool)
    b[0, 0], b[0, 1] = (0.81, 0.93), (0.96, 1.47)
    on[0, :2] = True
    return b, on, np.array([[1.5, 74.5, 0.0, 0.0, 0.0]])


@pytest.mark.parametrize(
    "change, field, message",
    [
        (dict(noise="fastfiz", seed=-1), "seed", "whole number in"),
        (dict(noise="fastfiz", seed=2**64), "seed", "whole number in"),
        (dict(noise="fastfiz", seed=1.5), "seed", "whole number in"),
        (dict(noise="fastfiz", seed=True), "seed", "whole number in"),
        (dict(noise="fastfiz", shot_index=[0, 1, 2]), "shot_index", "1 whole numbers"),
        (dict(noise="fastfiz", shot_index=[0.7]), "shot_index", "whole numbers >= 0"),
        (dict(noise="fastfiz", shot_index=[-3]), "shot_index", "whole numbers >= 0"),
        (dict(trace=True, trace_len=float("nan")), "trace_len", "whole number in"),
        (dict(trace=True, trace_len=10**12), "trace_len", "whole number in"),
        (dict(trace=True, trace_len=0), "trace_len", "whole number in"),
        (dict(table="6ft"), "table", "unknown table"),
        (dict(table=3), "table", "must be a Table"),
        (dict(params="x"), "params", "must be a PhysicsParams"),
        (dict(ids=[]), "ids", "must name the 1 shots"),
        (dict(actions=[[1.5 + 1j, 74.5, 0, 0, 0]]), "action", "real numbers"),
        (dict(actions=[["1.5", 74.5, 0, 0, 0]]), "action", "real numbers"),
        (dict(actions=[[1.5, 74.5], [0]]), "action", "real numbers"),
        (dict(balls=[[["a", 0]] * 10]), "balls", "real numbers"),
    ],
)
def test_a_bad_argument_is_one_error_naming_it(change, field, message):
    b, on, a = _one_shot()
    args = dict(balls=b, on_table=on, actions=a)
    for k in ("balls", "actions"):
        args[k] = change.pop(k, args[k])
    with pytest.raises(InputError, match=message) as e:
        simulate_shots(args["balls"], args["on_table"], args["actions"], **change)
    assert e.value.field == field


def test_a_table_by_name_is_the_preset_and_integer_seeds_of_any_kind_agree():
    b, on, a = _one_shot()
    by_name = simulate_shots(b, on, a, table="7ft")
    preset = simulate_shots(b, on, a, table=make_table("7ft"))
    assert np.array_equal(by_name.final_xy, preset.final_xy)
    plain = simulate_shots(b, on, a, noise="fastfiz", seed=2**63 + 5, shot_index=[4])
    numpy = simulate_shots(
        b, on, a, noise="fastfiz", seed=np.uint64(2**63 + 5), shot_index=np.array([4], np.int32)
    )
    assert np.array_equal(plain.final_xy, numpy.final_xy)
    assert not np.array_equal(plain.final_xy, simulate_shots(b, on, a).final_xy)
