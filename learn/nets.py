"""The shared Q / pi network of the paper (SIII-B).

One CNN trunk reads the ten feature planes of a (state, macro) pair (``ninepool_ti.game.features``)
and feeds two heads:

* Q(s, A): one value, ``tanh`` into [-1, 1] (the rewards' scale: 1 legal 9, 0 other legal pot,
  -1 miss or foul).
* pi(s, A): the micro action (dpsi deg, V0 m/s, theta deg, a, b), inside the adapter's box
  ``[MICRO_LOW, MICRO_HIGH]``. Two parametrisations:

  - absolute (the paper): ``low + sigmoid(z) * (high - low)``;
  - residual (``policy_residual=True``): ``clip(default + tanh(z) * residual_scale, low,
    high)``, a bounded correction of a physics default micro given per row (e.g. zero dpsi
    and the macro's natural speed). An untrained residual net thus plays the default.

The paper's trunk: two 7x7 convolutions of 64 kernels with stride 3, two 5x5 of 128 with
stride 1, two 3x3 of 256 with stride 1, then a dense layer of 512; ReLU after each. Padding is
``k // 2`` ('same' for stride 1), so 125 x 62 planes become 42 x 21, then 14 x 7, which the
stride-1 layers keep: the dense layer reads 256 * 14 * 7 = 25088 values.

The heads' last layers start small (``head_init_scale`` times PyTorch's default init, zero
bias), so an untrained net outputs q ~ 0, an absolute pi ~ the middle of the box and a
residual pi ~ its default micro.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from ninepool_ti import ConfigError
from ninepool_ti.game import MICRO_HIGH, MICRO_LOW, heuristic_q
from ninepool_ti.game import default_micros as _default_micros

N_MICRO = 5

Q_RESIDUAL_FORMS = ("clamp", "logit")
# The parameters that belong to Q alone (name prefixes in a state dict).
Q_PARAMS = ("q_head.", "q_prior_scale")
# The logit form's prior is kept off +-1, where atanh is infinite: atanh(0.999) = 3.8.
_PRIOR_MAX = 0.999

_TUPLE_FIELDS = ("channels", "kernels", "strides", "micro_low", "micro_high", "residual_scale")


@dataclass
class NetConfig:
    """Sizes of ``QPiNet``; the defaults are the paper's network."""

    channels: Tuple[int, ...] = (64, 64, 128, 128, 256, 256)
    """Output channels of each convolution, input side first."""
    kernels: Tuple[int, ...] = (7, 7, 5, 5, 3, 3)
    """Square kernel size of each convolution (padding is ``k // 2``)."""
    strides: Tuple[int, ...] = (3, 3, 1, 1, 1, 1)
    """Stride of each convolution."""
    dense: int = 512
    """Width of the dense layer after the flattened convolutions."""
    in_planes: int = 10
    """Input planes (``ninepool_ti.game.features.N_PLANES``)."""
    height: int = 125
    """Plane rows (``ninepool_ti.game.features.H``)."""
    width: int = 62
    """Plane columns (``ninepool_ti.game.features.W``)."""
    micro_low: Tuple[float, ...] = tuple(float(v) for v in MICRO_LOW)
    """Lower bound of each micro dimension (dpsi deg, V0 m/s, theta deg, a, b)."""
    micro_high: Tuple[float, ...] = tuple(float(v) for v in MICRO_HIGH)
    """Upper bound of each micro dimension."""
    policy_residual: bool = False
    """False: pi is an absolute micro in the box. True: pi = clip(default + tanh(z) *
    residual_scale, low, high) around a default micro passed to ``forward``."""
    residual_scale: Tuple[float, ...] = (1.5, 2.0, 5.0, 0.3, 0.4)
    """Residual mode: the largest correction of each micro dimension (same units)."""
    q_residual: bool = False
    """False: Q is the head's value (the paper). True: Q = clip(prior + tanh(z) *
    q_residual_scale, -1, 1) around a physics prior passed to ``forward`` (``q_prior``: the
    pure-search player's heuristic, 2 erf(tol / (sigma sqrt 2)) - 1); the net learns the
    correction (our addition: an untrained net plays like ``mcts``)."""
    q_residual_scale: float = 1.0
    """Residual mode: the largest correction of Q ("clamp"), the factor on z ("logit")."""
    q_residual_form: str = "clamp"
    """Residual mode's form. "clamp" (the first, kept for the files written with it): Q =
    clip(prior + tanh(z) * scale, -1, 1). "logit": Q = tanh(w atanh(prior) + z * scale),
    the prior clipped to +-0.999 first, w a learned scalar starting at 1. Under noise the
    targets sit near -0.8 while the prior spans [-1, 1]: the clamp form then learns
    tanh(z) -> -1, where tanh and the clip both pass no gradient, and Q is the prior minus 1
    clipped at -1 for ever (docs/learning.md); the logit form keeps a gradient everywhere
    inside (-1, 1), and w lets it shrink the prior, which is far surer than noisy outcomes."""
    q_prior_sigma_deg: float = 0.15
    """Aim spread (deg) of the heuristic prior (0.1 exact, 0.3 under fastfiz noise)."""
    head_init_scale: float = 1e-3
    """Factor on PyTorch's default init of the Q and pi output layers (biases start at 0)."""

    def __post_init__(self) -> None:
        for name in _TUPLE_FIELDS:
            setattr(self, name, tuple(getattr(self, name)))
        n = len(self.channels)
        if n == 0 or len(self.kernels) != n or len(self.strides) != n:
            raise ValueError(
                "NetConfig: channels, kernels and strides need one entry per convolution, got "
                f"{len(self.channels)}, {len(self.kernels)}, {len(self.strides)}"
            )
        for name in ("micro_low", "micro_high", "residual_scale"):
            if len(getattr(self, name)) != N_MICRO:
                raise ValueError(f"NetConfig.{name} needs {N_MICRO} values")
        if any(h < lo for lo, h in zip(self.micro_low, self.micro_high)):
            raise ValueError("NetConfig.micro_high must be >= micro_low in every dimension")
        if any(s < 0 for s in self.residual_scale):
            raise ValueError("NetConfig.residual_scale must be >= 0")
        if self.q_residual_form not in Q_RESIDUAL_FORMS:
            raise ValueError(
                f"NetConfig.q_residual_form must be one of {list(Q_RESIDUAL_FORMS)}, "
                f"not {self.q_residual_form!r}"
            )

    def to_dict(self) -> dict:
        """Plain dict (lists for tuples), e.g. for a checkpoint or a YAML file."""
        d = dataclasses.asdict(self)
        for name in _TUPLE_FIELDS:
            d[name] = list(d[name])
        return d

    def conv_shapes(self) -> list:
        """(channels, rows, columns) after each convolution: n -> (n + 2 (k//2) - k) // s + 1."""
        h, w, out = self.height, self.width, []
        for c, k, s in zip(self.channels, self.kernels, self.strides):
            p = k // 2
            h = (h + 2 * p - k) // s + 1
            w = (w + 2 * p - k) // s + 1
            out.append((c, h, w))
        return out

    @property
    def flat_size(self) -> int:
        """Inputs of the dense layer: the last convolution's channels x rows x columns."""
        c, h, w = self.conv_shapes()[-1]
        return c * h * w


# A CPU-sized network for tests and quick experiments (same layout, fewer kernels).
SMALL = dict(channels=(16, 16, 32, 32, 64, 64), dense=128)


class QPiNet(nn.Module):
    """The shared trunk with the Q and pi heads. ``forward(x, default_micro) -> (q, pi)``."""

    def __init__(self, cfg: Optional[NetConfig] = None):
        super().__init__()
        cfg = cfg or NetConfig()
        self.cfg = cfg
        layers = []
        c_in = cfg.in_planes
        for c, k, s in zip(cfg.channels, cfg.kernels, cfg.strides):
            layers += [nn.Conv2d(c_in, c, k, stride=s, padding=k // 2), nn.ReLU(inplace=True)]
            c_in = c
        # Channels-last convolutions: on the CPU the first one (10 planes, 7x7, stride 3) runs
        # about 4x faster than in the default layout, the whole net 2.4x (benchmarks/
        # bench_learn.py); load_state_dict copies into these tensors and keeps their layout.
        self.convs = nn.Sequential(*layers).to(memory_format=torch.channels_last)
        self.dense = nn.Linear(cfg.flat_size, cfg.dense)
        self.q_head = nn.Linear(cfg.dense, 1)
        self.pi_head = nn.Linear(cfg.dense, N_MICRO)
        if cfg.q_residual and cfg.q_residual_form == "logit":
            # How much of the prior's logit Q keeps (learned; 1 at the start): the prior is
            # far surer than noisy outcomes are, and z alone, read from the planes, cannot
            # shrink it (it does not see the prior).
            self.q_prior_scale = nn.Parameter(torch.ones(()))
        with torch.no_grad():
            for head in (self.q_head, self.pi_head):
                head.weight.mul_(cfg.head_init_scale)
                head.bias.zero_()
        low = torch.tensor(cfg.micro_low, dtype=torch.float32)
        high = torch.tensor(cfg.micro_high, dtype=torch.float32)
        # Not persistent: the bounds belong to the config, stored beside the weights.
        self.register_buffer("micro_low", low, persistent=False)
        self.register_buffer("micro_high", high, persistent=False)
        self.register_buffer(
            "residual_scale",
            torch.tensor(cfg.residual_scale, dtype=torch.float32),
            persistent=False,
        )

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        # Logit-form files written before the prior's scale was learned meant a scale of 1.
        key = prefix + "q_prior_scale"
        if hasattr(self, "q_prior_scale") and key not in state_dict:
            state_dict[key] = torch.ones(())
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def _check(self, x: torch.Tensor) -> None:
        cfg = self.cfg
        if x.dim() != 4 or tuple(x.shape[1:]) != (cfg.in_planes, cfg.height, cfg.width):
            raise ValueError(
                f"QPiNet expects x [B, {cfg.in_planes}, {cfg.height}, {cfg.width}], "
                f"got {tuple(x.shape)}"
            )

    def trunk(self, x: torch.Tensor) -> torch.Tensor:
        """[B, dense] shared features of planes x [B, in_planes, height, width]."""
        self._check(x)
        h = self.convs(x.contiguous(memory_format=torch.channels_last))
        return torch.relu(self.dense(h.flatten(1)))

    def trunk_pairs(
        self,
        state_x: torch.Tensor,
        path: torch.Tensor,
        state_index: torch.Tensor,
        path_plane: int,
    ) -> torch.Tensor:
        """[M, dense] ``trunk`` features of M (state, macro) pairs, from S states' planes
        state_x [S, in_planes, H, W] (plane ``path_plane`` empty), the M pairs' path planes
        path [M, H, W] and each pair's state row state_index [M].

        The first convolution is linear, so it is split: the state's planes are convolved once
        per state and only the path plane once per pair; the sum (then ReLU and the rest) is
        ``trunk`` of the stacked pairs up to float rounding, at a fraction of the first
        layer's work and without copying every state's planes once per macro."""
        cfg = self.cfg
        if state_x.dim() != 4 or tuple(state_x.shape[1:]) != (cfg.in_planes, cfg.height, cfg.width):
            raise ValueError(
                f"QPiNet expects state_x [S, {cfg.in_planes}, {cfg.height}, {cfg.width}], "
                f"got {tuple(state_x.shape)}"
            )
        if path.dim() != 3 or tuple(path.shape[1:]) != (cfg.height, cfg.width):
            raise ValueError(
                f"QPiNet expects path [M, {cfg.height}, {cfg.width}], got {path.shape}"
            )
        first = self.convs[0]
        per_state = first(state_x.contiguous(memory_format=torch.channels_last))
        w = first.weight[:, path_plane : path_plane + 1]
        per_pair = F.conv2d(path[:, None], w, None, first.stride, first.padding)
        h = self.convs[1:](per_state[state_index] + per_pair)
        return torch.relu(self.dense(h.flatten(1)))

    def q_from(self, h: torch.Tensor, q_prior: Optional[torch.Tensor] = None) -> torch.Tensor:
        """[B] Q values in [-1, 1] from trunk features h [B, dense] (and the prior [B] in
        residual mode)."""
        return self._q_of(self.q_head(h).squeeze(1), q_prior)

    def _q_of(self, z: torch.Tensor, q_prior: Optional[torch.Tensor]) -> torch.Tensor:
        if not self.cfg.q_residual:
            return torch.tanh(z)
        if q_prior is None:
            raise ValueError("a q_residual QPiNet needs q_prior [B]")
        prior = q_prior.to(dtype=z.dtype, device=z.device)
        if self.cfg.q_residual_form == "logit":
            base = torch.atanh(torch.clamp(prior, -_PRIOR_MAX, _PRIOR_MAX))
            return torch.tanh(self.q_prior_scale * base + z * self.cfg.q_residual_scale)
        return torch.clamp(prior + torch.tanh(z) * self.cfg.q_residual_scale, -1.0, 1.0)

    def q_is_prior(self) -> bool:
        """True when Q(s, A) is exactly the prior's whatever the planes: a residual Q whose
        correction is zero (``q_residual_scale`` 0, or a Q head of zero weights and bias, as
        ``learn.weights --q-head prior`` writes) and whose prior is kept whole (the logit
        form's scale w = 1). ``NetEvaluator`` then values states without the trunk."""
        cfg = self.cfg
        if not cfg.q_residual:
            return False
        if cfg.q_residual_form == "logit" and float(self.q_prior_scale.detach()) != 1.0:
            return False
        if cfg.q_residual_scale == 0:
            return True
        head = self.q_head
        return not (bool(head.weight.detach().any()) or bool(head.bias.detach().any()))

    def q_of_prior(self, q_prior: torch.Tensor) -> torch.Tensor:
        """[B] ``q_from`` with a zero correction: the Q of a net whose ``q_is_prior()``, the
        same arithmetic without the trunk."""
        return self._q_of(torch.zeros_like(q_prior, dtype=torch.float32), q_prior)

    def pi_from(self, h: torch.Tensor, default_micro: Optional[torch.Tensor]) -> torch.Tensor:
        """[B, 5] micros in the box from trunk features h [B, dense]."""
        z = self.pi_head(h)
        if not self.cfg.policy_residual:
            out = self.micro_low + torch.sigmoid(z) * (self.micro_high - self.micro_low)
            # The clamp only guards float32 rounding at a saturated sigmoid.
            return torch.maximum(torch.minimum(out, self.micro_high), self.micro_low)
        if default_micro is None:
            raise ValueError("a residual QPiNet needs default_micro [B, 5]")
        d = default_micro.to(dtype=z.dtype, device=z.device)
        if tuple(d.shape) != tuple(z.shape):
            raise ValueError(f"default_micro must be [B, 5] = {tuple(z.shape)}, got {d.shape}")
        out = d + torch.tanh(z) * self.residual_scale
        return torch.maximum(torch.minimum(out, self.micro_high), self.micro_low)

    def forward(
        self,
        x: torch.Tensor,
        default_micro: Optional[torch.Tensor] = None,
        q_prior: Optional[torch.Tensor] = None,
    ) -> Tuple[torch.Tensor, torch.Tensor]:
        """x [B, 10, H, W] planes, default_micro [B, 5] (policy_residual; ignored otherwise),
        q_prior [B] (q_residual; ignored otherwise)
        -> (q [B] in [-1, 1], pi [B, 5] in [micro_low, micro_high])."""
        h = self.trunk(x)
        return self.q_from(h, q_prior), self.pi_from(h, default_micro)

    def value(self, x: torch.Tensor, q_prior: Optional[torch.Tensor] = None) -> torch.Tensor:
        """q [B] only (no pi head, no default micro needed): for bootstrap targets."""
        return self.q_from(self.trunk(x), q_prior)

    def count_parameters(self, trainable_only: bool = True) -> int:
        """Number of (trainable) parameters."""
        return sum(p.numel() for p in self.parameters() if p.requires_grad or not trainable_only)


def check_device(name, what: str) -> str:
    """``name`` where the nets may run: a torch device of type cpu or cuda, cuda only where
    torch sees one; else a ConfigError that names the setting ``what``. Returns ``name``."""
    try:
        dev = torch.device(name)
    except (RuntimeError, TypeError):
        dev = None
    if dev is None or dev.type not in ("cpu", "cuda"):
        raise ConfigError(f"{what} must be cpu or cuda[:N], not {name!r}")
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"{what} is {name} but torch sees no CUDA device")
    if dev.type == "cuda" and dev.index is not None and dev.index >= torch.cuda.device_count():
        n = torch.cuda.device_count()
        raise ConfigError(f"{what} is {name} but torch sees {n} CUDA device(s): cuda:0..{n - 1}")
    return name


def repeatable_on(device) -> None:
    """Where the nets run on CUDA, make a run repeat on the same GPU: cuDNN's deterministic
    convolutions (its fastest backward passes add in a varying order), no autotuning, and
    float32 kept float32 (cuDNN's convolutions take TF32 by default). Nothing on the CPU."""
    if torch.device(device).type == "cuda":
        torch.backends.cudnn.deterministic = True
        torch.backends.cudnn.benchmark = False
        torch.backends.cudnn.allow_tf32 = False
        torch.backends.cuda.matmul.allow_tf32 = False


def build_net(cfg: Union[NetConfig, Mapping, None] = None, **overrides) -> QPiNet:
    """A ``QPiNet`` from a ``NetConfig``, a dict of its fields (e.g. ``NetConfig.to_dict()`` or
    a YAML section; unknown keys are an error) or None (the paper's net); ``overrides`` replace
    fields."""
    if cfg is None:
        d = {}
    elif isinstance(cfg, NetConfig):
        d = dataclasses.asdict(cfg)
    elif isinstance(cfg, Mapping):
        d = dict(cfg)
    else:
        raise TypeError(f"build_net takes a NetConfig or a dict, got {type(cfg).__name__}")
    d.update(overrides)
    known = {f.name for f in dataclasses.fields(NetConfig)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ValueError(f"unknown NetConfig fields: {unknown}")
    return QPiNet(NetConfig(**d))


def prior_q(macros: Sequence, sigma_deg: float) -> np.ndarray:
    """float32 [M] the pure-search player's heuristic Q of macros (``heuristic_q``)."""
    return heuristic_q(macros, sigma_deg).astype(np.float32)


def default_micros(macros: Sequence) -> np.ndarray:
    """float32 [M, 5] the physics default micros of macros (``ninepool_ti.game.default_micros``).
    A convenience for callers of the residual policy; the replay stores whatever they chose."""
    return _default_micros(macros, np.float32)


__all__ = ["NetConfig", "QPiNet", "build_net", "default_micros", "prior_q", "SMALL", "N_MICRO"]
