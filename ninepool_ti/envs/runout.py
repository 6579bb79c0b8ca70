"""``ninepool/NineBallRunOut-v0``: the paper's run-out protocol as a Gymnasium environment, and
its vector twin that plays N tables in one ``simulate_shots`` launch per step.

Observation (``observation=``):
  "balls"   float32 [10, 3]: per ball (cue, 1..9) its centre x, y (m, table frame) and 1.0 when
            it is on the table (pocketed balls read 0, 0, 0);
  "planes"  float32 [10, 125, 62]: the paper's feature planes (``game.features``) with plane 6,
            a macro's aiming path, left empty (``features.macro_planes`` draws a macro's).
Action (``action=``):
  "shot"    float64 [5] Box: V0 in [0.01, 10] m/s, phi in [0, 360] deg, theta in [0, 89] deg,
            a and b in [-0.6, 0.6] (tip offsets pulled inside the miscue disc a^2 + b^2 <= 0.36);
  "macro"   Dict(macro=Discrete(max_macros), micro=Box [5]): an index into Omega(s), easiest
            first, and the micro adjustment (dpsi deg, V0 m/s, theta deg, a, b) within
            ``search_game.MICRO_LOW``/``MICRO_HIGH``. ``info["action_mask"]`` [max_macros]
            int8 marks the offered indices (``action_space["macro"].sample(mask=...)``);
            ``info["macro_phi"]`` and ``info["macro_difficulty"]`` describe them.
An action outside the space is an error (``gymnasium.wrappers.ClipAction`` keeps actions
inside; ``RescaleAction`` gives a [-1, 1] Box). Rewards, ball in hand and masked indices: see
``envs/core.py``. ``info["pocketed"]``: object balls pocketed in this run (the protocol's score).
An episode is a break and at most nine shots: it always terminates, never truncates.

Seeding follows Gymnasium: ``reset(seed=s)`` replays the episode exactly, noise included; the
vector env seeds table i with s + i, so its tables play what N single envs seeded s, s + 1, ...
play. Autoreset (vector): ``autoreset_mode`` "NextStep" (Gymnasium's default: the step after an
episode ends resets that table and ignores its action, reward 0; the break rides in the same
launch as the other tables' shots), "SameStep" (a second launch for the breaks; ``final_obs`` and
``final_info`` in info) or "Disabled" (``reset(options={"reset_mask": mask})``). ``copy``
(vector, True): reset and step return a copy of the observations, as Gymnasium's
``SyncVectorEnv`` does by default; ``copy=False`` returns the env's own array, which the next
reset or step overwrites (with "planes" at N = 1024 that saves copying 317 MB a step).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ninepool_ti.envs.core import (
    KEY_BITS,
    RENDER_MODES,
    SHOT_HIGH,
    SHOT_LOW,
    Engine,
    Options,
    ball_bounds,
    float_rows,
    parse_options,
)
from ninepool_ti.errors import ConfigError, InputError, is_whole
from ninepool_ti.game import features
from ninepool_ti.game.search_game import MICRO_HIGH, MICRO_LOW

METADATA = {"render_modes": list(RENDER_MODES), "render_fps": 2}


def observation_space(o: Options) -> spaces.Box:
    if o.observation == "planes":
        shape = (features.N_PLANES, features.H, features.W)
        return spaces.Box(0.0, 1.0, shape, np.float32)
    low, high = ball_bounds(o.table)
    lo = np.tile(np.append(low, 0.0), (10, 1)).astype(np.float32)
    hi = np.tile(np.append(high, 1.0), (10, 1)).astype(np.float32)
    return spaces.Box(lo, hi, (10, 3), np.float32)


def action_space(o: Options) -> spaces.Space:
    if o.action == "shot":
        return spaces.Box(SHOT_LOW, SHOT_HIGH, (5,), np.float64)
    return spaces.Dict(
        macro=spaces.Discrete(o.max_macros),
        micro=spaces.Box(MICRO_LOW, MICRO_HIGH, (5,), np.float64),
    )


def _episode_key(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**KEY_BITS))


def _check_display(render_mode):
    if render_mode != "human":
        return
    if sys.platform in ("darwin", "win32") or os.environ.get("DISPLAY"):
        return
    if os.environ.get("WAYLAND_DISPLAY"):
        return
    raise ConfigError(
        "NineBallRunOut: render_mode 'human' needs a display (DISPLAY is not set); "
        "use render_mode='rgb_array'"
    )


class _Window:
    """A matplotlib window for render_mode "human"."""

    def __init__(self):
        import matplotlib.pyplot as plt  # optional heavy dependency: only with a display

        self.plt = plt
        self.fig, self.ax = plt.subplots()
        self.ax.axis("off")
        self.im = None

    def show(self, img):
        if self.im is None:
            self.im = self.ax.imshow(img)
        else:
            self.im.set_data(img)
        self.plt.pause(1.0 / METADATA["render_fps"])

    def close(self):
        self.plt.close(self.fig)


def _reset_options(options) -> None:
    if options:
        raise ConfigError(f"NineBallRunOut: reset takes no options, got {sorted(options)}")


class NineBallRunOutEnv(gym.Env):
    """One table of the run-out protocol (see the module docstring for spaces and rewards).

    Options: ``noise`` ("fastfiz"), ``table`` ("9ft"), ``observation`` ("balls"), ``action``
    ("shot"), ``max_macros`` (8), ``render_mode`` (None, "rgb_array", "human").
    """

    metadata = METADATA

    def __init__(
        self,
        noise="fastfiz",
        table="9ft",
        observation="balls",
        action="shot",
        max_macros=8,
        render_mode=None,
    ):
        self.options = parse_options(noise, table, observation, action, max_macros, render_mode)
        _check_display(render_mode)
        self.render_mode = render_mode
        self.observation_space = observation_space(self.options)
        self.action_space = action_space(self.options)
        self.engine = Engine(1, self.options, trace=render_mode is not None)
        self._window = None

    @property
    def macros(self) -> Sequence:
        """Omega(s) of the current state (action="macro"): the Macro behind each index, easiest
        first, as a read-only sequence (``omega.MacroSet``, or a list for safeties) whose
        objects are built when read; ``list(env.macros)`` for a list."""
        return self.engine.macros[0]

    def _info(self) -> dict:
        info = {k: v[0] for k, v in self.engine.info().items()}
        info["pocketed"] = int(info["pocketed"])
        if "illegal_action" in info:
            info["illegal_action"] = bool(info["illegal_action"])
        return info

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        _reset_options(options)
        self.engine.advance([0], [_episode_key(self.np_random)], [], None)
        if self.render_mode == "human":
            self.render()
        return self.engine.obs[0].copy(), self._info()

    def step(self, action):
        # One table's action as given: the engine checks it and says what it must be.
        rewards, terminated = self.engine.advance([], [], [0], action)
        if self.render_mode == "human":
            self.render()
        obs = self.engine.obs[0].copy()
        return obs, float(rewards[0]), bool(terminated[0]), False, self._info()

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() needs render_mode='rgb_array' or 'human' in make()")
            return None
        img = self.engine.picture(0)
        if self.render_mode == "rgb_array":
            return img
        if self._window is None:
            self._window = _Window()
        self._window.show(img)
        return None

    def close(self):
        if self._window is not None:
            self._window.close()
            self._window = None


class NineBallRunOutVectorEnv(VectorEnv):
    """``num_envs`` tables of the run-out protocol, stepped in one launch (module docstring).

    The options are the single env's, plus ``autoreset_mode`` and ``copy`` (module
    docstring); ``render()`` returns one
    picture per table of its balls as they lie (no paths: tracing every table would cost
    hundreds of MB at N = 1024)."""

    def __init__(
        self,
        num_envs: int = 1,
        noise="fastfiz",
        table="9ft",
        observation="balls",
        action="shot",
        max_macros=8,
        render_mode=None,
        autoreset_mode=AutoresetMode.NEXT_STEP,
        copy=True,
    ):
        if not isinstance(copy, (bool, np.bool_)):
            raise ConfigError(f"NineBallRunOut: option copy must be True or False, not {copy!r}")
        if not is_whole(num_envs) or num_envs < 1:
            raise ConfigError(
                f"NineBallRunOut: num_envs must be a whole number >= 1, not {num_envs!r}"
            )
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            modes = [m.value for m in AutoresetMode]
            raise ConfigError(
                f"NineBallRunOut: option autoreset_mode must be one of {modes}, "
                f"not {autoreset_mode!r}"
            ) from None
        self.options = parse_options(noise, table, observation, action, max_macros, render_mode)
        _check_display(render_mode)
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.autoreset_mode = mode
        self.metadata = {**METADATA, "autoreset_mode": mode}
        self.single_observation_space = observation_space(self.options)
        self.single_action_space = action_space(self.options)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.engine = Engine(self.num_envs, self.options)
        self._rngs = None  # one generator per table, as a single env holds one
        self._autoreset = np.zeros(self.num_envs, bool)
        self._window = None
        self.copy = bool(copy)

    def _obs(self):
        return self.engine.obs.copy() if self.copy else self.engine.obs

    @property
    def macros(self) -> list:
        """Omega(s) per table (action="macro"): one read-only sequence of Macro per table (as
        the single env's ``macros``)."""
        return self.engine.macros

    def _info(self) -> dict:
        n = self.num_envs
        out = {}
        for k, v in self.engine.info().items():
            out[k], out[f"_{k}"] = v, np.ones(n, bool)
        return out

    def _seed(self, seed):
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif is_whole(seed):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ConfigError(f"NineBallRunOut: reset got {len(seeds)} seeds for {n} tables")
        if self._rngs is None:
            self._rngs = [None] * n
        for i, s in enumerate(seeds):
            if s is not None or self._rngs[i] is None:
                self._rngs[i] = seeding.np_random(s)[0]

    def _start(self, rows):
        return [_episode_key(self._rngs[r]) for r in rows]

    def reset(self, *, seed=None, options=None):
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        _reset_options(options)
        self._seed(seed)
        if mask is None:
            rows = np.arange(self.num_envs)
        else:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ConfigError(
                    f"NineBallRunOut: reset_mask must be a bool array of shape "
                    f"({self.num_envs},), got {mask.dtype} {mask.shape}"
                )
            rows = np.nonzero(mask)[0]
        self.engine.advance(rows, self._start(rows), [], None)
        self._autoreset[rows] = False
        return self._obs(), self._info()

    def _actions(self, actions, rows):
        n = self.num_envs
        if self.options.action == "shot":
            return float_rows(actions, n, "actions", "(V0, phi, theta, a, b)")[rows]
        if not isinstance(actions, dict):
            return actions  # the engine says what a macro action must be
        out = {}
        for k, v in actions.items():
            v = np.asarray(v)
            if v.ndim == 0 or len(v) != n:
                raise InputError(f"action {k} must have one entry per table ({n}), got {v.shape}")
            out[k] = v[rows]
        return out

    def step(self, actions):
        n = self.num_envs
        rewards = np.zeros(n)
        terminated = np.zeros(n, bool)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            starts = np.nonzero(self._autoreset)[0]
            rows = np.nonzero(~self._autoreset)[0]
        else:
            starts, rows = np.zeros(0, np.int64), np.arange(n)
        rw, term = self.engine.advance(
            starts, self._start(starts), rows, self._actions(actions, rows)
        )
        rewards[rows], terminated[rows] = rw, term
        info = self._info()
        if self.autoreset_mode == AutoresetMode.SAME_STEP and terminated.any():
            ended = np.nonzero(terminated)[0]
            final_obs = np.full(n, None, dtype=object)
            for r in ended.tolist():
                final_obs[r] = self.engine.obs[r].copy()
            final_info = {k: v.copy() for k, v in info.items()}
            for k in final_info:
                if k.startswith("_"):
                    final_info[k] = terminated.copy()
            self.engine.advance(ended, self._start(ended), [], None)
            info = self._info()
            info.update(final_obs=final_obs, _final_obs=terminated.copy())
            info.update(final_info=final_info, _final_info=terminated.copy())
        self._autoreset = terminated.copy()
        truncated = np.zeros(n, bool)
        return self._obs(), rewards, terminated, truncated, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() needs render_mode='rgb_array' or 'human' in make_vec()")
            return None
        frames = tuple(self.engine.picture(r) for r in range(self.num_envs))
        if self.render_mode == "rgb_array":
            return frames
        if self._window is None:
            self._window = _Window()
        self._window.show(frames[0])
        return None

    def close_extras(self, **kwargs):
        if self._window is not None:
            self._window.close()
            self._window = None
