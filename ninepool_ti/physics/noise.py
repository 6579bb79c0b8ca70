"""Execution-noise models: Gaussian perturbations of a shot's (V0, phi, theta, a, b).

Draws are a counter-based hash of (seed, shot index, draw), never a stateful generator, so a
shot's noise is the same whether it is simulated alone or in a batch of any size, and on any
number of threads.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ninepool_ti.errors import ConfigError
from ninepool_ti.physics.action import (
    NOISE_MISCUE_MARGIN,
    THETA_MAX_NOISY,
    V0_MAX,
    V0_MIN_NOISY,
    inside_miscue,
)
from ninepool_ti.physics.params import DEFAULT

SEED_MAX = 2**64 - 1  # seeds are unsigned 64-bit integers (the hash's key)
# "fastfiz*S" scales every sigma by S in [0, SCALE_MAX]; at the maximum the aim's sigma is
# 125 degrees, already as good as uniform, so a larger scale says nothing more.
SCALE_MAX = 1000.0


def _splitmix64(x: np.ndarray) -> np.ndarray:
    # Steele, Lea & Flood, "Fast splittable pseudorandom number generators" (OOPSLA 2014).
    # uint64 array arithmetic is already modulo 2**64.
    z = x + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@functools.lru_cache(maxsize=64)
def _seed_key(seed: int) -> np.ndarray:
    key = _splitmix64(np.full(1, seed, dtype=np.uint64))
    key.flags.writeable = False
    return key


def uniforms(seed: int, shot_index: np.ndarray, n_draws: int) -> np.ndarray:
    """[N, n_draws] uniforms in (0, 1) from (seed, shot index, draw number)."""
    idx = np.asarray(shot_index, dtype=np.uint64)[:, None]
    k = np.arange(n_draws, dtype=np.uint64)[None, :]
    # Array arithmetic wraps modulo 2**64 without a warning (numpy warns only on scalars), so
    # no errstate is needed; the seed's key is the same for every call with that seed.
    h = _splitmix64(_seed_key(int(seed)) ^ _splitmix64(idx * np.uint64(0x100000001B3) + k))
    # 53 random bits -> (0, 1), never exactly 0.
    return ((h >> np.uint64(11)).astype(np.float64) + 0.5) / float(1 << 53)


def box_muller(u: np.ndarray) -> np.ndarray:
    """[N, 2m] standard normals from [N, 2m] uniforms in (0, 1): the first m columns give the
    radii, the last m the angles (Box & Muller 1958); cosines first, then sines."""
    m = u.shape[1] // 2
    r = np.sqrt(-2.0 * np.log(u[:, :m]))
    a = 2.0 * np.pi * u[:, m:]
    return np.concatenate([r * np.cos(a), r * np.sin(a)], axis=1)


def normals(seed: int, shot_index: np.ndarray, n: int) -> np.ndarray:
    """[N, n] standard normals (Box-Muller on the hashed uniforms)."""
    m = (n + 1) // 2
    return box_muller(uniforms(seed, shot_index, 2 * m))[:, :n]


@dataclass(frozen=True)
class NoiseModel:
    """Independent Gaussian noise on each shot parameter; sigmas in the action's units."""

    name: str
    sigma_V0: float  # m/s
    sigma_phi: float  # degrees
    sigma_theta: float  # degrees
    sigma_a: float  # fraction of R
    sigma_b: float  # fraction of R
    scale: float = 1.0

    @property
    def sigmas(self) -> np.ndarray:
        s = [self.sigma_V0, self.sigma_phi, self.sigma_theta, self.sigma_a, self.sigma_b]
        return self.scale * np.array(s)

    def scaled(self, scale: float) -> "NoiseModel":
        return NoiseModel(self.name, *self.sigmas / self.scale, scale=scale)

    def apply(self, actions, seed=0, shot_index=None, params=None) -> np.ndarray:
        """Perturbed copy of ``actions`` [N, 5], kept inside the valid ranges."""
        actions = np.asarray(actions, dtype=np.float64)
        n = actions.shape[0]
        idx = np.arange(n) if shot_index is None else np.asarray(shot_index)
        out = actions + normals(seed, idx, 5) * self.sigmas
        params = params or DEFAULT
        out[:, 0] = np.clip(out[:, 0], V0_MIN_NOISY, V0_MAX)
        out[:, 2] = np.clip(out[:, 2], 0.0, THETA_MAX_NOISY)
        inside_miscue(out[:, 3:5], params.miscue_radius, NOISE_MISCUE_MARGIN)
        return out


NONE = NoiseModel("none", 0.0, 0.0, 0.0, 0.0, 0.0)
# The Computational Pool Tournament's noise (Greenspan et al., ICGA Journal 2008): sigma of
# 0.125 deg on phi, 0.1 deg on theta, 0.075 m/s on V0 and 0.5 mm on a and b.
FASTFIZ = NoiseModel("fastfiz", 0.075, 0.125, 0.1, 0.5e-3 / 0.028575, 0.5e-3 / 0.028575)
MODELS = {"none": NONE, "fastfiz": FASTFIZ}


def get_noise(noise) -> NoiseModel:
    """A NoiseModel from a name ("none", "fastfiz", "fastfiz*0.5") or a model."""
    if isinstance(noise, NoiseModel):
        return noise
    if isinstance(noise, str):
        name, star, scale = noise.partition("*")
        if name not in MODELS:
            raise ConfigError(f"unknown noise model {name[:40]!r}; choose one of {sorted(MODELS)}")
        model = MODELS[name]
        if star and model is NONE:  # no noise scaled is no noise, yet would count as noisy
            raise ConfigError(f"'none' takes no scale, not {noise[:40]!r}: give none or fastfiz*S")
        if star:
            model = model.scaled(_scale(scale))
        return model
    raise ConfigError(f"noise must be a model name or NoiseModel, not {type(noise).__name__}")


def _scale(text: str) -> float:
    try:
        s = float(text)
    except ValueError:
        s = math.nan
    if not (math.isfinite(s) and 0.0 <= s <= SCALE_MAX) or text != text.strip():
        raise ConfigError(f"noise scale must be a number in (0, {SCALE_MAX:g}], not {text[:40]!r}")
    if s == 0.0:  # zero spreads, yet a model: the planners would play by their noisy defaults
        raise ConfigError(f"noise scale 0 is no noise: give none, not fastfiz*{text[:40]}")
    return s


def is_noisy(noise) -> bool:
    """Whether ``noise`` (None, a name or a model) perturbs shots: None and "none" do not."""
    return noise not in (None, "none")


def noise_or_none(noise) -> NoiseModel | None:
    """The model ``noise`` names, or None where it does not perturb shots (None, "none")."""
    return get_noise(noise) if is_noisy(noise) else None
