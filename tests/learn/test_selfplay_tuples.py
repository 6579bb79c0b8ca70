"""Self-play's tuples beyond the shot played: the search's noisy replays and its own values."""

import numpy as np
import torch

from learn.agent import RLAgent
from learn.config import load
from learn.learner import Learner
from learn.nets import build_net
from learn.replay_buffer import Batch
from learn.selfplay import play_game, replay_transitions, value_transitions
from ninepool_ti import make_table
from ninepool_ti.game.runout import random_break


def _decision():
    cfg = load("configs/smoke.yaml")
    torch.manual_seed(0)
    net = build_net(cfg.net).eval()
    agent = RLAgent.from_config(net, cfg, noise="fastfiz")
    table = make_table("9ft")
    rng = np.random.default_rng([3, 1])
    state, _ = random_break(rng, table, False)
    for _ in range(20):  # a state with a ball on and replays to learn from
        if state.ball_on >= 0 and not state.ball_in_hand:
            dec = agent.decide(state, table, rng)
            d = dec.info["decision"]
            if d.robust_replays is not None and len(d.robust_children):
                return cfg, net, state, d
        state, _ = random_break(rng, table, False)
    raise AssertionError("no decision with replays")


def test_replay_and_value_tuples_come_from_each_tried_macros_best_candidate():
    cfg, net, state, d = _decision()
    owners = d.tree.sub_macro_index[d.tree.child_sub[d.robust_children]]
    best = {}
    for k in np.unique(owners):
        cands = np.flatnonzero(owners == k)
        best[int(k)] = int(cands[np.argmax(d.robust_values[cands])])
    reps = replay_transitions(d, state, 0, 2)
    vals = value_transitions(d, state, 0)
    assert len(vals) == len(best) and len(reps) <= 2 * len(best)
    rep = d.robust_replays
    for t in vals:
        k = next(i for i, m in enumerate(d.state.omega) if m is t.macro)
        c = best[k]
        assert t.terminal and np.isclose(t.reward, d.robust_values[c])
        assert np.array_equal(t.micro, d.tree.child_micro[d.robust_children[c]].astype(np.float32))
        assert np.array_equal(t.next_balls, t.balls)
        # The value is the mean over the candidate's replays of r + gamma * max Q(s').
        assert np.isclose(t.reward, rep.value[rep.candidate == c].mean())
    for t in reps:
        k = next(i for i, m in enumerate(d.state.omega) if m is t.macro)
        rows = np.flatnonzero(rep.candidate == best[k])[:2]
        assert any(np.isclose(t.reward, rep.reward[r]) for r in rows)


def test_the_learner_takes_a_value_tuples_value_as_its_target():
    cfg, net, state, d = _decision()
    vals = value_transitions(d, state, 0)
    learner = Learner(net, cfg.learner, make_table("9ft"))
    y = learner.compute_targets(Batch.from_transitions(vals))
    assert np.allclose(y.numpy(), [t.reward for t in vals], atol=1e-6)


def test_play_game_adds_value_tuples_only_when_asked():
    cfg, net, state, d = _decision()
    agent = RLAgent.from_config(net, cfg, noise="fastfiz")
    plain = play_game(agent, 5, 9, "fastfiz", max_shots=3)
    more = play_game(agent, 5, 9, "fastfiz", max_shots=3, value_targets=True)
    assert len(plain.transitions) == len(plain.shots)  # the shots played only
    assert len(more.transitions) > len(plain.transitions)
    assert [s["dpsi"] for s in more.shots] == [s["dpsi"] for s in plain.shots]  # same game
    # Each tuple is tagged with where it came from, one tag per tuple, a "played" per shot.
    assert plain.sources == ["played"] * len(plain.shots)
    assert len(more.sources) == len(more.transitions)
    assert more.sources.count("played") == len(more.shots) and "value" in more.sources
    for src, t in zip(more.sources, more.transitions):
        if src == "value":  # a search value: terminal, next state = the state
            assert t.terminal and np.array_equal(t.next_balls, t.balls)
    played = [t for src, t in zip(more.sources, more.transitions) if src == "played"]
    assert [t.micro[0] for t in played] == [np.float32(s["dpsi"]) for s in more.shots]


def test_with_selfplay_value_the_net_values_the_roots_only(monkeypatch):
    """``selfplay.value: runout``: the search values next states by the run-out value
    (``best_q``), so the net's Q runs on the roots' states alone; without it, on every next
    state too."""
    import dataclasses

    from learn.net_evaluator import NetEvaluator

    cfg = load("configs/smoke.yaml")
    torch.manual_seed(0)
    net = build_net(cfg.net).eval()
    valued = dataclasses.replace(cfg, selfplay=dataclasses.replace(cfg.selfplay, value="runout"))
    sizes = []
    real_q = NetEvaluator.q

    def counting_q(self, states, macros_per_state):
        sizes.append(len(states))
        return real_q(self, states, macros_per_state)

    monkeypatch.setattr(NetEvaluator, "q", counting_q)
    asked = {}
    for name, c in (("plain", cfg), ("valued", valued)):
        agent = RLAgent.from_config(net, c, noise="fastfiz")
        assert (agent.value is not None) == (name == "valued")
        sizes.clear()
        log = play_game(agent, 5, 9, "fastfiz", max_shots=3)
        assert log.shots and log.transitions
        asked[name] = list(sizes)
    assert asked["valued"] == [1] * len(asked["valued"])  # one root state a call
    assert sum(asked["plain"]) > 3 * sum(asked["valued"])  # next states too, without it
