"""ninepool/NineBallRunOut-v0: Gymnasium's checker, seeding, the vector env against N single
envs, one launch per vector step, autoreset modes, masks, rendering and option errors."""

import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import ninepool_ti.envs as envs  # noqa: E402
from ninepool_ti.envs import core  # noqa: E402
from ninepool_ti.envs.runout import NineBallRunOutEnv, NineBallRunOutVectorEnv  # noqa: E402
from ninepool_ti.errors import ConfigError, InputError  # noqa: E402
from ninepool_ti.io.render import BALL_COLOURS, Canvas  # noqa: E402

ID = envs.ENV_ID
# check_env's advice for Box actions outside [-1, 1]: ours are in physical units, as
# documented (gymnasium.wrappers.RescaleAction normalises them).
NORMALISE_ADVICE = "symmetric and normalized"


@pytest.fixture
def launches(monkeypatch):
    """Counts simulate_shots launches made by the environments."""
    calls = []
    real = core.simulate_shots

    def counting(balls, *a, **kw):
        calls.append(len(balls))
        return real(balls, *a, **kw)

    monkeypatch.setattr(core, "simulate_shots", counting)
    return calls


@pytest.mark.parametrize("observation,action", [("balls", "shot"), ("planes", "macro")])
def test_gymnasium_env_checker_passes(observation, action):
    env = NineBallRunOutEnv(observation=observation, action=action)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    other = [str(w.message) for w in caught if NORMALISE_ADVICE not in str(w.message)]
    assert other == []


def test_make_works_after_a_plain_import_and_with_the_module_prefix():
    env = gym.make(ID, noise="none")
    assert isinstance(env.unwrapped, NineBallRunOutEnv)
    assert gym.spec(ID).vector_entry_point.endswith(":NineBallRunOutVectorEnv")
    env2 = gym.make("ninepool_ti.envs:" + ID, table="7ft")
    assert env2.unwrapped.options.table.name == "7ft"
    vec = gym.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(vec, NineBallRunOutVectorEnv) and vec.observation_space.shape == (3, 10, 3)


def _play(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, info["pocketed"])]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        assert not trunc
        out.append((obs, r, term, info["pocketed"]))
        if term:
            break
    return out


def _random_shots(k):
    rng = np.random.default_rng(0)
    return [np.array([rng.uniform(2, 4), rng.uniform(0, 360), 0, 0, 0]) for _ in range(k)]


def test_reset_with_a_seed_replays_the_episode_noise_included():
    env = NineBallRunOutEnv(noise="fastfiz")
    acts = _random_shots(9)
    a, b = _play(env, 7, acts), _play(env, 7, acts)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:] == y[1:]
    other = _play(env, 8, acts)
    assert not np.array_equal(other[0][0], a[0][0])  # another seed, another break
    # The noise acts (the same break and shot without it end elsewhere) and is replayed.
    exact = _play(NineBallRunOutEnv(noise="none"), 7, acts)
    np.testing.assert_array_equal(exact[0][0], a[0][0])
    assert not np.array_equal(exact[1][0], a[1][0])


def _singles_next_step(singles, seed, actions_per_step, split):
    """What SyncVectorEnv does (next-step autoreset), by hand: table i seeded seed + i."""
    n = len(singles)
    outs = [env.reset(seed=seed + i) for i, env in enumerate(singles)]
    obs = [[o] for o, _ in outs]
    infos = [[i] for _, i in outs]
    rewards, terms = [[] for _ in range(n)], [[] for _ in range(n)]
    ended = [False] * n
    for acts in actions_per_step:
        for i, env in enumerate(singles):
            if ended[i]:
                o, info = env.reset()
                r, t = 0.0, False
            else:
                o, r, t, _, info = env.step(split(acts, i))
            ended[i] = t
            obs[i].append(o)
            infos[i].append(info)
            rewards[i].append(r)
            terms[i].append(t)
    return obs, infos, rewards, terms


@pytest.mark.parametrize("observation,action", [("balls", "shot"), ("planes", "macro")])
def test_vector_env_plays_what_n_single_envs_play(observation, action, launches):
    n, steps, seed = 5, 8, 11
    kw = dict(observation=observation, action=action, noise="fastfiz", max_macros=4)
    vec = gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", **kw)
    vec.action_space.seed(3)
    actions = [vec.action_space.sample() for _ in range(steps)]
    if action == "macro":
        for a in actions:  # mostly offered macros, sometimes a masked one (an illegal move)
            a["macro"] = np.where(a["macro"] < 3, 0, a["macro"])

        def split(a, i):
            return {"macro": a["macro"][i], "micro": a["micro"][i]}
    else:

        def split(a, i):
            return a[i]

    launches.clear()
    o, info = vec.reset(seed=seed)
    v_obs, v_info, v_rew, v_term = [o], [info], [], []
    for a in actions:
        o, r, t, tr, info = vec.step(a)
        assert not tr.any()
        v_obs.append(o)
        v_info.append(info)
        v_rew.append(r)
        v_term.append(t)
    assert len(launches) <= 1 + steps  # the reset, then at most one launch per step
    assert sum(launches) == n + sum(
        int((~np.asarray(v_info[k + 1].get("illegal_action", np.zeros(n, bool)))).sum())
        for k in range(steps)
    )

    singles = [NineBallRunOutEnv(**kw) for _ in range(n)]
    s_obs, s_info, s_rew, s_term = _singles_next_step(singles, seed, actions, split)
    for i in range(n):
        for k in range(steps + 1):
            np.testing.assert_array_equal(v_obs[k][i], s_obs[i][k], err_msg=f"table {i} step {k}")
            for key, val in s_info[i][k].items():
                np.testing.assert_array_equal(v_info[k][key][i], val)
        assert [float(v_rew[k][i]) for k in range(steps)] == s_rew[i]
        assert [bool(v_term[k][i]) for k in range(steps)] == s_term[i]
    assert np.concatenate(v_term).any() and not np.concatenate(v_term).all()


def test_one_launch_per_vector_step_with_breaks_and_shots_together(launches):
    vec = NineBallRunOutVectorEnv(num_envs=6, noise="none")
    vec.reset(seed=0)
    vec.action_space.seed(0)
    for _ in range(4):
        launches.clear()
        resetting = vec._autoreset.sum()
        vec.step(vec.action_space.sample())
        assert launches == [6]  # one launch: the breaks of resetting tables and the shots
    assert resetting > 0


def test_same_step_autoreset_matches_next_step():
    kw = dict(num_envs=4, noise="fastfiz")
    nxt = NineBallRunOutVectorEnv(**kw)
    same = NineBallRunOutVectorEnv(autoreset_mode="SameStep", **kw)
    assert same.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    on, _ = nxt.reset(seed=2)
    os_, _ = same.reset(seed=2)
    np.testing.assert_array_equal(on, os_)
    rng = np.random.default_rng(1)
    for _ in range(3):
        a = np.array([[rng.uniform(1, 5), rng.uniform(0, 360), 0, 0, 0] for _ in range(4)])
        on, rn, tn, _, _ = nxt.step(a)
        os_, rs, ts, _, info = same.step(a)
        np.testing.assert_array_equal(rn, rs)
        np.testing.assert_array_equal(tn, ts)
        for i in np.nonzero(ts)[0]:
            np.testing.assert_array_equal(info["final_obs"][i], on[i])
        # Next-step resets those tables now, with the same keys: same-step's new breaks.
        if tn.any():
            on, rn, _, _, _ = nxt.step(a)
            assert (rn[tn] == 0).all()
            np.testing.assert_array_equal(on[tn], os_[tn])
            break
    else:
        pytest.fail("no episode ended")


def test_disabled_autoreset_resets_only_the_masked_tables():
    vec = NineBallRunOutVectorEnv(num_envs=3, noise="none", autoreset_mode="Disabled")
    o, _ = vec.reset(seed=4)
    a = np.array([[0.5, 0.0, 0.0, 0.0, 0.0]] * 3)  # soft shots that pot nothing: all miss
    _, r, t, _, _ = vec.step(a)
    assert t.all() and (r == -1).all()
    with pytest.raises(InputError, match="episode is over"):
        vec.step(a)
    o2, _ = vec.reset(options={"reset_mask": np.array([True, False, False])})
    assert not np.array_equal(o2[0], o[0]) and np.array_equal(o2[1:], vec.engine.obs[1:])
    with pytest.raises(InputError, match="table 1"):
        vec.step(a)


def test_a_masked_macro_is_an_illegal_move_without_a_shot(launches):
    env = NineBallRunOutEnv(action="macro", max_macros=64, noise="none")
    _, info = env.reset(seed=1)
    mask = info["action_mask"]
    assert mask.dtype == np.int8 and 0 < mask.sum() < 64
    assert len(env.macros) == mask.sum() and mask[: mask.sum()].all()
    sample = env.action_space["macro"].sample(mask=mask)
    assert mask[sample] == 1
    launches.clear()
    bad = int(np.nonzero(mask == 0)[0][0])
    _, r, term, _, info = env.step({"macro": bad, "micro": np.array([0, 2.0, 0, 0, 0])})
    assert (r, term, info["illegal_action"], launches) == (-1.0, True, True, [])
    assert info["action_mask"].sum() == 0


def test_render_rgb_array_draws_the_balls_where_they_lie():
    env = NineBallRunOutEnv(render_mode="rgb_array", noise="none")
    env.reset(seed=3)
    env.step(np.array([2.0, 90.0, 0.0, 0.0, 0.0]))
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    canvas = Canvas(env.options.table, core.RENDER_PX_PER_M, header_rows=2)
    for b in np.nonzero(env.engine.on[0])[0]:
        col, row = canvas.px(env.engine.balls[0, b])
        want = np.array(BALL_COLOURS[b][::-1])  # BGR -> RGB
        got = img[row - 2 : row + 3, col - 2 : col + 3].reshape(-1, 3).astype(int)
        if b in (0, 9):  # the cue ball is white; the 9's centre is its white stripe band
            want = np.array([235, 235, 235]) if b == 0 else np.array([245, 245, 245])
        # Some pixel near the centre has the ball's colour (its number covers the rest).
        assert np.abs(got - want).max(axis=1).min() <= 40, f"ball {b}"


def test_human_render_without_a_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    with pytest.raises(ConfigError, match="needs a display"):
        NineBallRunOutEnv(render_mode="human")


@pytest.mark.parametrize(
    "kwargs,option",
    [
        (dict(noise="loud"), "noise"),
        (dict(noise=-1.0), "noise"),
        (dict(table="12ft"), "table"),
        (dict(observation="pixels"), "observation"),
        (dict(action="push"), "action"),
        (dict(max_macros=0), "max_macros"),
        (dict(render_mode="video"), "render_mode"),
    ],
)
# gymnasium.make warns of a render_mode outside the spec's before our env refuses it.
@pytest.mark.filterwarnings("ignore:.*render_mode.*:UserWarning")
def test_bad_options_are_one_line_errors_naming_the_option(kwargs, option):
    for make in (
        lambda: gym.make(ID, **kwargs),
        lambda: gym.make_vec(ID, num_envs=2, vectorization_mode="vector_entry_point", **kwargs),
    ):
        with pytest.raises(ConfigError) as e:
            make()
        msg = str(e.value)
        assert "\n" not in msg and f"option {option}" in msg


@pytest.mark.parametrize("autoreset_mode", ["NextStep", "SameStep"])
def test_copy_false_returns_the_envs_own_planes_drawn_as_a_copying_env_draws_them(autoreset_mode):
    kw = dict(observation="planes", autoreset_mode=autoreset_mode)
    own = gym.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point", copy=False, **kw)
    copied = gym.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point", **kw)
    a, _ = own.reset(seed=4)
    b, _ = copied.reset(seed=4)
    np.testing.assert_array_equal(a, b)
    first = b.copy()
    shots = np.tile([0.5, 90.0, 0.0, 0.0, 0.0], (3, 1))  # slow shots: the balls barely move
    ended = 0
    for _ in range(4):
        x, _, term, _, info = own.step(shots)
        y, *_ = copied.step(shots)
        assert x is a  # the same array every time, redrawn in place
        np.testing.assert_array_equal(x, y)
        assert not np.shares_memory(y, b)  # a copying env hands out a new array each time
        for r in np.nonzero(info.get("_final_obs", np.zeros(3, bool)))[0]:
            assert not np.shares_memory(info["final_obs"][r], x)  # kept from the redraw
            ended += 1
    assert ended > 0 or autoreset_mode == "NextStep"
    assert not np.array_equal(a, first)  # the steps moved something
    with pytest.raises(ConfigError, match="option copy must be True or False") as e:
        NineBallRunOutVectorEnv(num_envs=2, copy="no")
    assert "\n" not in str(e.value)


def test_bad_vector_options_and_actions_are_one_line_errors():
    with pytest.raises(ConfigError, match="option autoreset_mode"):
        NineBallRunOutVectorEnv(num_envs=2, autoreset_mode="Sometimes")
    with pytest.raises(ConfigError, match="num_envs"):
        NineBallRunOutVectorEnv(num_envs=0)
    env = NineBallRunOutEnv(noise="none")
    env.reset(seed=0)
    with pytest.raises(InputError, match=r"V0 must lie in \[0.01, 10\]") as e:
        env.step(np.array([12.0, 0.0, 0.0, 0.0, 0.0]))
    assert "\n" not in str(e.value)
    with pytest.raises(InputError, match="phi must be a finite number"):
        env.step(np.array([2.0, np.nan, 0.0, 0.0, 0.0]))
    env.step(np.array([0.5, 0.0, 0.0, 0.0, 0.0]))  # a miss ends the episode
    with pytest.raises(InputError, match="reset it"):
        env.step(np.array([0.5, 0.0, 0.0, 0.0, 0.0]))


def test_malformed_actions_are_one_line_errors_saying_what_is_expected():
    """Wrong lengths, strings, complex numbers and dicts in a shot env, a short micro in a
    macro env, and the wrong number of rows (or one flat row) for a vector env: each an
    InputError that says what an action is, where numpy's reshape errors came through; the
    episode is untouched and plays on."""
    env = NineBallRunOutEnv(noise="none")
    env.reset(seed=0)
    for action, message in [
        ([1, 2, 3], r"action must be 5 numbers \(V0, phi, theta, a, b\), got shape \(3,\)"),
        ("abc", "action must be numbers"),
        ([1 + 1j, 90, 0, 0, 0], "action must be numbers"),
        ({"V0": 1}, "action must be numbers"),
    ]:
        with pytest.raises(InputError, match=message) as e:
            env.step(action)
        assert "\n" not in str(e.value)
    env.step([2.0, 90.0, 0.0, 0.0, 0.0])  # the same episode: nothing was half-stepped
    menv = NineBallRunOutEnv(noise="none", action="macro")
    menv.reset(seed=0)
    with pytest.raises(InputError, match=r"action micro must be 5 numbers .* got shape \(3,\)"):
        menv.step({"macro": 0, "micro": [0, 1, 0]})
    with pytest.raises(InputError, match=r"action macro must be 1 whole number"):
        menv.step({"macro": [0, 1], "micro": [0, 0, 0, 0, 0]})
    venv = NineBallRunOutVectorEnv(num_envs=3, noise="none")
    venv.reset(seed=0)
    row = [2.0, 90.0, 0.0, 0.0, 0.0]
    for actions in (np.tile(row, (2, 1)), np.tile(row, 3)):
        with pytest.raises(InputError, match=r"actions must be 3 rows of 5 numbers"):
            venv.step(actions)
    mvenv = NineBallRunOutVectorEnv(num_envs=3, noise="none", action="macro")
    mvenv.reset(seed=0)
    with pytest.raises(InputError, match=r"action micro must have one entry per table \(3\)"):
        mvenv.step({"macro": np.zeros(3, int), "micro": np.zeros((2, 5))})
    venv.step(np.tile(row, (3, 1)))
