"""Agent specs ``name:key=value,...`` (ninepool_ti.agents.parse_spec / make_agent) and the CLI
that takes them."""

import os

import pytest

from ninepool_ti.agents import make_agent, parse_spec
from ninepool_ti.cli import main
from ninepool_ti.errors import ConfigError


def test_specs_parse_json_values_and_keep_strings():
    assert parse_spec("mcts") == ("mcts", {})
    assert parse_spec("greedy:sweep=true,top=8") == ("greedy", {"sweep": True, "top": 8})
    assert parse_spec("mcts:noise=fastfiz,sigma_deg=0.2") == (
        "mcts",
        {"noise": "fastfiz", "sigma_deg": 0.2},
    )
    with pytest.raises(ConfigError, match="key=value"):
        parse_spec("greedy:sweep")
    with pytest.raises(ConfigError, match="'sweep' is given twice"):
        parse_spec("greedy:sweep=true,sweep=false")
    for spec in ("mcts:", "mcts:,", "mcts: "):  # a colon with nothing after it: a cut spec
        with pytest.raises(ConfigError, match="no options after ':'"):
            parse_spec(spec)


def test_make_agent_applies_options_and_defaults():
    a = make_agent("greedy:sweep=true,top=3", noise="fastfiz")
    assert a.sweep is True and a.top == 3 and a.noise is not None
    b = make_agent("greedy:noise=none", noise="fastfiz")  # the spec wins over a default
    assert b.noise is None
    # Only the planners take the noise their shots will meet; the others ignore it.
    assert make_agent("random", noise="fastfiz").name == "random"
    assert make_agent("mcts", noise="fastfiz").game_noise is not None
    assert make_agent("mcts", noise="none").game_noise is None
    with pytest.raises(ConfigError, match="no option 'speed'.*n_macros"):
        make_agent("greedy:speed=3")
    with pytest.raises(ConfigError, match="unknown agent"):
        make_agent("grredy")
    # A mistyped value is an error, not a truthy string or a float where a count goes.
    with pytest.raises(ConfigError, match="'sweep' must be true or false, not 'flase'"):
        make_agent("mcts:sweep=flase")
    with pytest.raises(ConfigError, match="'top' must be an integer"):
        make_agent("greedy:top=2.5")
    with pytest.raises(ConfigError, match="'top' must be an integer, not false$"):
        make_agent("greedy:top=false")
    assert make_agent("mcts:sigma_deg=1").evaluator.sigma_deg == 1  # an int is a number


def test_eval_takes_a_spec_and_says_what_is_wrong(tmp_path, capsys):
    out = tmp_path / "e.json"
    code = main(["eval", "--agent", "greedy:top=2", "--games", "2", "--quiet", "--json", str(out)])
    assert code == 0 and out.exists()
    assert "greedy:top=2 (fastfiz): run-out" in capsys.readouterr().out  # the default noise
    assert main(["eval", "--agent", "greedy:bogus=1", "--games", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no option 'bogus'" in err and "Traceback" not in err


@pytest.mark.parametrize(
    "spec, says",
    [
        ("mcts:robust=-5", "agent 'mcts': robust must be >= 0, got -5"),
        ("mcts:batch_size=0", "agent 'mcts': batch_size must be >= 1"),
        ("mcts:robust_halving=-1", "agent 'mcts': robust_halving must be >= 0"),
        ("random:sweep=true", "agent 'random' has no option 'sweep'; it takes none"),
        ("mcts:sigma_deg=abc", "'sigma_deg' must be a number above 0, not 'abc'"),
        ("mcts:sigma_deg=-1", "'sigma_deg' must be a number above 0, not -1"),
        ("greedy:top=0", "'top' must be >= 1, not 0"),
        ("greedy:n_macros=-1", "'n_macros' must be >= 1, not -1"),
        ("greedy:robust=-1", "'robust' must be >= 0, not -1"),
        ("rl:net=foo", "option 'net' takes a Python object"),
        ("rl:search=foo", "option 'search' takes a Python object"),
        ("rl:robust_halving=-2", "'robust_halving' must be >= 0, not -2"),
        ("rl:device=foo", "'device' must be cpu or cuda[:N], not 'foo'"),
    ],
)
def test_a_bad_option_value_is_one_line_before_any_game(spec, says, capsys):
    """Values the option checks used to let through failed later with a traceback (a
    ValueError of the search's config, a TypeError of a class without options, an argmax of
    nothing): each is now one line, exit status 2."""
    with pytest.raises(ConfigError) as e:
        make_agent(spec, noise="fastfiz")
    assert says in str(e.value)
    assert main(["eval", "--agent", spec, "--games", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_planners_rerank_by_noisy_replays_only_under_noise():
    from ninepool_ti.agents import for_noise
    from search import SearchConfig

    noisy = for_noise(SearchConfig(max_steps=40), "fastfiz")
    assert (noisy.robust, noisy.robust_across_macros, noisy.max_steps) == (32, True, 40)
    assert for_noise(SearchConfig(robust=5), "fastfiz").robust == 5  # an explicit choice holds
    assert for_noise(SearchConfig(robust=5), None).robust == 0  # replays of an exact shot
    assert for_noise(SearchConfig(robust=5), "none").robust == 0


def test_explore_scales_the_trials_spread_around_the_policy():
    """``explore`` (mcts and rl) narrows or widens the micro trials around pi(s, A): the
    spread of the tried cut-angle offsets follows it; 0 or a negative is one line."""
    import numpy as np

    from ninepool_ti.game.racks import rack_nine
    from ninepool_ti.game.state import GameState
    from ninepool_ti.physics import make_table

    table = make_table("9ft")
    balls = rack_nine(np.random.default_rng(1), table)
    balls[1:] += np.array([0.0, -0.5])  # the rack, loosened toward the middle
    balls[1:] += np.random.default_rng(2).uniform(-0.08, 0.08, (9, 2)) * np.arange(9)[:, None]
    state = GameState(balls=balls, on_table=np.ones(10, bool), is_break=False)
    spread = {}
    for explore in (1.0, 0.25):
        agent = make_agent(f"mcts:explore={explore},max_steps=60", noise="none")
        d, game = agent.plan(state, table, np.random.default_rng(0))
        micro = d.tree.child_micro
        assert len(micro) > 30
        spread[explore] = float(np.std(micro[:, 0]))  # dpsi, degrees
    assert 0.15 < spread[0.25] / spread[1.0] < 0.4
    for bad in ("0", "-1", "1e308", "inf"):
        with pytest.raises(ConfigError, match=r"'explore' must be a number in \(0, 100\]"):
            make_agent(f"mcts:explore={bad}")
    make_agent("mcts:explore=100")


def test_planners_explore_wider_under_noise_unless_told():
    """The measured default (``NOISY_EXPLORE``) under noise, the paper's 1 without, and an
    explicit ``explore`` always wins; the game the planner searches gets that spread."""
    import numpy as np

    from learn.agent import RLAgent
    from learn.config import from_dict
    from learn.nets import SMALL, build_net
    from ninepool_ti.agents.planner import NOISY_EXPLORE
    from ninepool_ti.game.search_game import MICRO_SIGMA
    from ninepool_ti.game.state import GameState
    from ninepool_ti.physics import make_table

    assert NOISY_EXPLORE > 1
    for spec in ("mcts", "rl"):
        assert make_agent(spec, noise="fastfiz").explore == NOISY_EXPLORE
        assert make_agent(spec, noise="fastfiz*0.6").explore == NOISY_EXPLORE
        assert make_agent(spec, noise="none").explore == 1.0
        assert make_agent(f"{spec}:explore=0.5", noise="fastfiz").explore == 0.5
    net = build_net(SMALL, q_residual=True, policy_residual=True)
    for explore, noise, want in (
        (0, "fastfiz", NOISY_EXPLORE),
        (0, "none", 1.0),
        (3, "fastfiz", 3.0),
    ):
        cfg = from_dict({"selfplay": {"explore": explore, "noise": noise}}, "test")
        agent = RLAgent.from_config(net, cfg, noise=noise)
        assert agent.explore == want
    table = make_table("9ft")
    balls = np.random.default_rng(3).uniform([0.2, 0.2], [1.0, 2.2], (10, 2))
    state = GameState(balls=balls, on_table=np.ones(10, bool), is_break=False)
    agent = make_agent("mcts:max_steps=2,batch_size=4", noise="fastfiz")
    _, game = agent.plan(state, table, np.random.default_rng(0))
    np.testing.assert_allclose(game.micro_space.sigma, MICRO_SIGMA * NOISY_EXPLORE)
    with pytest.raises(ConfigError, match="selfplay.explore"):
        from_dict({"selfplay": {"explore": -1}}, "test")


def test_planners_halve_their_replays_under_noise_unless_told():
    """mcts (and rl, searching with mcts's budget) spend the noisy replays in
    ``NOISY_HALVING`` rounds of successive halving under noise, none without; an explicit
    ``robust_halving`` wins, 0 included; self-play keeps its config's; a non-integer is one
    line."""
    from learn.agent import RLAgent
    from learn.config import from_dict
    from learn.nets import SMALL, build_net
    from ninepool_ti.agents import NOISY_HALVING

    assert NOISY_HALVING > 0
    for spec in ("mcts", "rl"):
        assert make_agent(spec, noise="fastfiz").config.robust_halving == NOISY_HALVING
        assert make_agent(spec, noise="none").config.robust_halving == 0
        assert make_agent(f"{spec}:robust_halving=0", noise="fastfiz").config.robust_halving == 0
        assert make_agent(f"{spec}:robust_halving=2", noise="fastfiz").config.robust_halving == 2
        with pytest.raises(ConfigError, match="'robust_halving' must be an integer, not 2.5"):
            make_agent(f"{spec}:robust_halving=2.5", noise="fastfiz")
        with pytest.raises(ConfigError, match="'robust_halving' must be an integer, not true$"):
            make_agent(f"{spec}:robust_halving=true", noise="fastfiz")
    # The budget it was trained with: that config's halving (cpu.yaml's, none).
    assert make_agent("rl:budget=checkpoint", noise="fastfiz").config.robust_halving == 0
    net = build_net(SMALL, q_residual=True, policy_residual=True)
    for halving in (0, 2):
        cfg = from_dict({"search": {"robust_halving": halving}, "selfplay": {"noise": "fastfiz"}})
        agent = RLAgent.from_config(net, cfg, noise="fastfiz")
        assert agent.config.robust_halving == halving


def test_a_value_file_of_the_wrong_size_is_named(tmp_path):
    import json

    from ninepool_ti.game.value import DEFAULT

    doc = json.loads(open(DEFAULT).read())
    doc["weights"] = doc["weights"][:3]
    bad = tmp_path / "vbad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match=r"vbad\.json: a run-out value needs 20 weights, got 3"):
        make_agent(f"mcts:value={bad}", noise="fastfiz")


@pytest.mark.parametrize(
    "weight, says",
    [
        ("NaN", "weight 4 (.*) is nan: a run-out value's weights are finite"),
        ("1e308", "weight 4 (.*) is 1e.308"),
        ("-Infinity", "is -inf"),
        ("true", "'weights' must be a list of 20 numbers"),
        ('"0.5"', "'weights' must be a list of 20 numbers"),
    ],
)
def test_a_value_file_with_a_weight_no_fit_makes_is_one_line(tmp_path, capsys, weight, says):
    """NaN or huge weights (valid JSON to Python) made the search's Q non-finite: a 40-line
    traceback at the first decision, exit status 1."""
    import json

    from ninepool_ti.game.value import DEFAULT

    doc = json.loads(open(DEFAULT).read())
    doc["weights"][4] = "@"
    bad = tmp_path / "v.json"
    bad.write_text(json.dumps(doc).replace('"@"', weight))
    with pytest.raises(ConfigError, match=says):
        make_agent(f"mcts:value={bad}", noise="fastfiz")
    assert main(["eval", "--agent", f"mcts:value={bad}", "--games", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "v.json" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("command", ["eval", "play", "fit-value"])
def test_a_checkpoint_for_an_agent_without_weights_names_the_option(tmp_path, capsys, command):
    """It said "agent 'random' has no option 'checkpoint'", an option the user never gave."""
    out = {"eval": [], "play": ["--output", str(tmp_path / "g.gif")]}.get(
        command, ["--out", str(tmp_path / "v.json")]
    )
    argv = [command, "--agent", "greedy:top=2", "--checkpoint", "x.pt", *out]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "option '--checkpoint': applies to --agent rl only (agent 'greedy'" in err
    assert len(err.splitlines()) == 1 and os.listdir(tmp_path) == []


def test_which_agents_take_a_checkpoint():
    from ninepool_ti.agents.registry import takes

    assert takes("rl", "checkpoint")  # from learn, through the entry point
    assert not takes("greedy", "checkpoint") and not takes("random", "checkpoint")
    assert takes("mcts", "robust_halving") and not takes("mcts", "checkpoint")
    assert takes("nosuchagent", "checkpoint")  # left to make_agent to refuse by name


def test_an_unknown_argument_names_its_command(capsys):
    """argparse leaves a subcommand's unknown arguments to the top parser, which said
    "ninepool: error" and pointed to ninepool --help; now it names the command."""
    with pytest.raises(SystemExit) as e:
        main(["eval", "--bogus", "1"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert (
        err == "ninepool eval: error: unrecognized arguments: --bogus 1 (see ninepool eval --help)"
    )
