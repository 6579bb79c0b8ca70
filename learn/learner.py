"""The parameter update of the paper (SIII-C "Parameters update", "Training details").

For a batch of tuples (s_t, A_t, a_t, r_t, s_{t+1}, terminal):

  y    = r_t + gamma * max_{A' in Omega(s_{t+1})} Q_target(s_{t+1}, A')   (y = r_t at a terminal)
  l_A  = mean_b (Q(s_t, A_t) - y)^2
  l_a  = mean_b sum_d ((pi_d(s_t, A_t) - a_d) / (high_d - low_d))^2
  l_total = (l_A + l_a) / 2, one Adam step (lr 1e-4, betas (0.9, 0.999), eps 1e-8).

The paper's target maximises over (a_t, A_{t+1}); the micro a_t is the planner's chosen one,
already played, so only the next macro is maximised here. Omega(s_{t+1}) is recomputed with
``macros_batch`` on the sampled next states (at most ``max_next_macros`` each, the easiest); a
non-terminal next state without any macro (no ball on) gets no bootstrap either.

Normalised l_a: the micro dimensions have different units and ranges (dpsi in [-3, 3] deg, V0
in [0.3, 7] m/s, theta in [0, 20] deg, tip offsets in [-0.5, 0.5]); dividing each difference
by its range makes every dimension weigh alike and keeps l_a in [0, 5] like l_A in [0, 4].
The unnormalised ||pi - a||^2 of the paper is reported as ``loss_pi_raw``. Targets a_t are
clipped into the box first (pi cannot leave it).

Target network: a frozen copy of the online net gives the bootstrap values and is refreshed
every ``target_update`` steps (0: bootstrap from the online net, as the paper writes it).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import hashlib
import io
import os
import tempfile
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
import torch

from learn.nets import QPiNet, build_net, prior_q, repeatable_on
from learn.replay_buffer import Batch
from ninepool_ti import ConfigError
from ninepool_ti.game import macros_batch
from ninepool_ti.game.features import N_PLANES, P_PATH, H, W, features, pair_planes
from ninepool_ti.game.value import load_value
from ninepool_ti.physics import Table, make_table

CHECKPOINT_FORMAT = "ninepool-learner-1"
BOOTSTRAPS = ("net", "prior", "value")


@dataclass
class LearnerConfig:
    """Optimisation settings; the defaults are the paper's where it gives them."""

    lr: float = 1e-4
    """Adam learning rate (paper: 1e-4)."""
    betas: Tuple[float, float] = (0.9, 0.999)
    """Adam (beta1, beta2) (paper: 0.9, 0.999)."""
    eps: float = 1e-8
    """Adam epsilon (paper: 1e-8)."""
    batch: int = 32
    """Tuples per update (paper: 32); used by callers that sample the replay."""
    gamma: float = 0.95
    """Discount of the bootstrap term (paper: 0.95)."""
    target_update: int = 500
    """Steps between refreshes of the target network; 0 = no target network (bootstrap from
    the online net). Not in the paper (a standard stabiliser)."""
    grad_clip: Optional[float] = None
    """Max global L2 norm of the gradients, None = no clipping (the paper clips nothing)."""
    max_next_macros: int = 8
    """Size cap of Omega(s_{t+1}) in the bootstrap max (the easiest macros are kept)."""
    bootstrap: str = "net"
    """What values s_{t+1}: "net" max_A' Q_boot(s_{t+1}, A') (the paper); "prior" max_A' of
    the heuristic prior (``net.q_prior_sigma_deg``), a fixed value that does not pass
    through the net, so Q learns the one-step lookahead r + gamma max prior(s') and cannot
    drift with its own bootstrap (docs/learning.md: under noise the "net" bootstrap drifts
    down to Q ~ -1 on every macro); "value" 2 V(s_{t+1}) - 1 of the run-out value ``value``
    (``ninepool_ti.game.value``: the value the search gives next states with
    ``selfplay.value``), which needs no pass through a net either."""
    value: str = "runout"
    """The run-out value of ``bootstrap: value``: "runout" (the shipped model) or a model file
    written by ``ninepool fit-value``."""

    def __post_init__(self) -> None:
        self.betas = tuple(self.betas)
        if self.bootstrap not in BOOTSTRAPS:
            raise ValueError(
                f"LearnerConfig.bootstrap must be one of {list(BOOTSTRAPS)}, not {self.bootstrap!r}"
            )
        if self.target_update < 0:
            raise ValueError("LearnerConfig.target_update must be >= 0")
        if self.max_next_macros < 1:
            raise ValueError("LearnerConfig.max_next_macros must be >= 1")


class _Planes:
    """A growable float32 [rows, H, W, 10] buffer for ``features(out=..., channels_last=True)``
    (the layout the net's convolutions take without a copy)."""

    def __init__(self):
        self.buf = np.empty((0, H, W, N_PLANES), np.float32)

    def get(self, rows: int) -> np.ndarray:
        if len(self.buf) < rows:
            self.buf = np.empty((max(rows, 2 * len(self.buf)), H, W, N_PLANES), np.float32)
        return self.buf


class Learner:
    """The online Q/pi net, its target copy and the Adam optimizer; ``step(batch)`` updates."""

    def __init__(
        self,
        net: QPiNet,
        cfg: Optional[LearnerConfig] = None,
        table: Optional[Table] = None,
        device="cpu",
    ):
        self.cfg = cfg or LearnerConfig()
        self.table = table or make_table("9ft")
        self.device = torch.device(device)
        repeatable_on(self.device)
        self.net = net.to(self.device)
        self.target: Optional[QPiNet] = None
        if self.cfg.target_update > 0:
            self.target = copy.deepcopy(self.net)
            self.target.requires_grad_(False)
        self.opt = torch.optim.Adam(
            self.net.parameters(), lr=self.cfg.lr, betas=self.cfg.betas, eps=self.cfg.eps
        )
        self.steps = 0  # Adam steps taken
        ncfg = self.net.cfg
        low = torch.tensor(ncfg.micro_low, dtype=torch.float32, device=self.device)
        high = torch.tensor(ncfg.micro_high, dtype=torch.float32, device=self.device)
        self._low, self._high, self._span = low, high, (high - low).clamp_min(1e-12)
        self._cur = _Planes()
        # The run-out value of bootstrap "value" (a missing or bad file: a one-line error).
        self.value = load_value(self.cfg.value) if self.cfg.bootstrap == "value" else None

    # ----- inputs ------------------------------------------------------------------------------
    def _tensor(self, a) -> torch.Tensor:
        return torch.as_tensor(np.asarray(a, np.float32)).to(self.device)

    def planes(self, batch: Batch) -> torch.Tensor:
        """x [B, 10, H, W] of the pairs (s_t, A_t), one ``features`` call."""
        ms = [[m] for m in batch.macros()]
        out = self._cur.get(len(ms))
        x, _ = features(batch.balls, batch.on_table, ms, self.table, out=out, channels_last=True)
        return torch.from_numpy(x).to(self.device)

    # ----- targets -----------------------------------------------------------------------------
    def bootstrap_net(self) -> QPiNet:
        """The net whose Q values the targets use (the target copy, or the online net)."""
        return self.target if self.target is not None else self.net

    @torch.no_grad()
    def next_values(self, batch: Batch) -> Tuple[torch.Tensor, torch.Tensor]:
        """(v [B], boot bool [B]): v = max_{A' in Omega(s_{t+1})} Q_boot(s_{t+1}, A') where
        boot (not terminal and Omega(s_{t+1}) not empty), else 0. One forward pass for all
        (s', A') pairs."""
        B = len(batch)
        v = torch.zeros(B, dtype=torch.float32, device=self.device)
        boot = np.zeros(B, bool)
        live = np.nonzero(~np.asarray(batch.terminal, bool))[0]
        if len(live) == 0:
            return v, torch.from_numpy(boot).to(self.device)
        omega = macros_batch(
            batch.next_balls[live],
            batch.next_on_table[live],
            self.table,
            max_per_state=self.cfg.max_next_macros,
        )
        counts = np.array([len(o) for o in omega])
        boot[live[counts > 0]] = True
        if self.value is not None:
            # 2 V(s') - 1 from position features: no planes, no pass through a net.
            rows = np.flatnonzero(counts > 0)
            if len(rows):
                best = self.value.best_q(
                    batch.next_balls[live[rows]],
                    batch.next_on_table[live[rows]],
                    [omega[i] for i in rows],
                )
                v[torch.from_numpy(live[rows]).to(self.device)] = torch.from_numpy(
                    best.astype(np.float32)
                ).to(self.device)
            return v, torch.from_numpy(boot).to(self.device)
        if counts.sum() > 0:
            flat = [m for o in omega for m in o]
            sigma = self.net.cfg.q_prior_sigma_deg
            prior = None
            if self.net.cfg.q_residual or self.cfg.bootstrap == "prior":
                prior = torch.from_numpy(prior_q(flat, sigma)).to(self.device)
            boot_net = self.bootstrap_net()
            if self.cfg.bootstrap == "prior" or boot_net.q_is_prior():
                # No planes, no forward pass: the prior itself, or a net whose Q is the
                # prior's whatever the planes.
                q = prior if self.cfg.bootstrap == "prior" else boot_net.q_of_prior(prior)
                si = np.repeat(np.arange(len(omega)), counts)
            else:
                # Each next state's planes once, each (s', A') pair's path plane once.
                planes, paths, prow, si = pair_planes(
                    batch.next_balls[live], batch.next_on_table[live], omega, self.table
                )
                h = boot_net.trunk_pairs(
                    torch.from_numpy(planes).to(self.device),
                    torch.from_numpy(paths).to(self.device),
                    torch.from_numpy(prow).to(self.device),
                    P_PATH,
                )
                q = boot_net.q_from(h, prior)
            rows = torch.from_numpy(live[si]).to(self.device)
            best = torch.full((B,), -torch.inf, dtype=q.dtype, device=self.device)
            best = best.scatter_reduce(0, rows, q, reduce="amax")
            mask = torch.from_numpy(boot).to(self.device)
            v = torch.where(mask, best.to(v.dtype), v)
        return v, torch.from_numpy(boot).to(self.device)

    @torch.no_grad()
    def compute_targets(self, batch: Batch) -> torch.Tensor:
        """y [B] = r + gamma * max_A' Q_boot(s', A') (just r where there is no bootstrap)."""
        v, _ = self.next_values(batch)
        return self._tensor(batch.reward) + self.cfg.gamma * v

    # ----- update ------------------------------------------------------------------------------
    def step(self, batch: Batch) -> dict:
        """One Adam step on l_total = (l_A + l_a) / 2; returns the losses as floats:
        loss_total, loss_q (l_A), loss_pi (normalised l_a), loss_pi_raw, q_mean, target_mean."""
        y = self.compute_targets(batch)
        x = self.planes(batch)
        default = self._tensor(batch.default_micro)
        a_star = torch.minimum(torch.maximum(self._tensor(batch.micro), self._low), self._high)
        self.net.train()
        prior = None
        if self.net.cfg.q_residual:
            prior = self._tensor(prior_q(batch.macros(), self.net.cfg.q_prior_sigma_deg))
        q, pi = self.net(x, default, prior)
        loss_q = ((q - y) ** 2).mean()
        diff = pi - a_star
        loss_pi = ((diff / self._span) ** 2).sum(1).mean()
        loss = 0.5 * (loss_q + loss_pi)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        if self.cfg.grad_clip is not None:
            torch.nn.utils.clip_grad_norm_(self.net.parameters(), self.cfg.grad_clip)
        self.opt.step()
        self.steps += 1
        if self.target is not None and self.steps % self.cfg.target_update == 0:
            self.refresh_target()
        return {
            "loss_total": float(loss.detach()),
            "loss_q": float(loss_q.detach()),
            "loss_pi": float(loss_pi.detach()),
            "loss_pi_raw": float((diff.detach() ** 2).sum(1).mean()),
            "q_mean": float(q.detach().mean()),
            "target_mean": float(y.mean()),
        }

    def refresh_target(self) -> None:
        """Copy the online weights into the target net (no-op without a target net)."""
        if self.target is not None:
            self.target.load_state_dict(self.net.state_dict())

    # ----- state -------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """A snapshot (copied tensors): online net, target net (or None), optimizer, steps."""
        return copy.deepcopy(
            {
                "net": self.net.state_dict(),
                "target": None if self.target is None else self.target.state_dict(),
                "optimizer": self.opt.state_dict(),
                "steps": self.steps,
            }
        )

    def load_state_dict(self, d: dict) -> None:
        """Restore ``state_dict`` output (a missing target copy is taken from the online net)."""
        self.net.load_state_dict(d["net"])
        if self.target is not None:
            if d.get("target") is not None:
                self.target.load_state_dict(d["target"])
            else:
                self.refresh_target()
        self.opt.load_state_dict(d["optimizer"])
        self.steps = int(d["steps"])

    def save_checkpoint(self, path, extra: Optional[dict] = None) -> None:
        """Write nets, optimizer, counters, both configs and ``extra`` (the caller's replay
        state, RNG states, counters ...) with ``write_checkpoint`` (checksummed, atomic)."""
        payload = {
            "format": CHECKPOINT_FORMAT,
            "learner": self.state_dict(),
            "net_config": self.net.cfg.to_dict(),
            "learner_config": dataclasses.asdict(self.cfg),
            "extra": extra if extra is not None else {},
        }
        write_checkpoint(path, payload)

    def load_checkpoint(self, path) -> dict:
        """Restore a ``save_checkpoint`` file into this learner; returns its ``extra``."""
        payload = read_checkpoint(path, map_location=self.device)
        self.load_state_dict(payload["learner"])
        return payload["extra"]


# A checkpoint file is one header line, then the ``torch.save`` bytes of the payload:
#   ninepool-checkpoint 1 sha256=<hex digest of the payload bytes> bytes=<their number>
# so that a flipped bit, a truncated copy or a foreign file is refused instead of loaded.
_MAGIC = b"ninepool-checkpoint"


def write_checkpoint(path, payload: dict) -> None:
    """``payload`` into ``path`` with its SHA-256 and length in a header line, atomically
    (``atomic_write``): a failed write leaves the previous checkpoint as it was."""
    buf = io.BytesIO()
    torch.save(payload, buf)
    data = buf.getbuffer()
    head = b"%s 1 sha256=%s bytes=%d\n" % (
        _MAGIC,
        hashlib.sha256(data).hexdigest().encode(),
        len(data),
    )
    atomic_write(path, head, data)


def read_checkpoint(path, map_location="cpu") -> dict:
    """The raw payload of a checkpoint: {"format", "learner", "net_config", "learner_config",
    "extra"}, after checking its length and checksum; a missing, truncated, damaged or foreign
    file is a one-line ConfigError. (A checkpoint written before checksums, a bare
    ``torch.save`` file, is read unchecked.) Uses ``torch.load(weights_only=False)`` (the
    extra holds numpy arrays): load only files you wrote."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        raise ConfigError(f"no such checkpoint: {path}") from None
    except OSError as e:
        raise ConfigError(f"cannot read checkpoint {path}: {e.strerror or e}") from None
    if data.startswith(_MAGIC + b" "):
        head, _, body = data.partition(b"\n")
        fields = dict(x.split(b"=", 1) for x in head.split()[2:] if b"=" in x)
        try:
            digest, size = fields[b"sha256"].decode(), int(fields[b"bytes"])
        except (KeyError, ValueError, UnicodeDecodeError):
            raise ConfigError(f"checkpoint {path} is damaged: its header is unreadable") from None
        if len(body) != size:
            raise ConfigError(
                f"checkpoint {path} is damaged: {len(body)} bytes where it wrote {size} "
                "(truncated or appended to)"
            )
        if hashlib.sha256(body).hexdigest() != digest:
            raise ConfigError(
                f"checkpoint {path} is damaged: its SHA-256 does not match the one written "
                "with it (a changed byte); it is not loaded"
            )
    elif data.startswith(b"PK"):
        body = data  # a zip file of torch.save, from before checksums
    else:
        raise ConfigError(f"{path} is not a ninepool checkpoint")
    try:
        payload = torch.load(io.BytesIO(body), map_location=map_location, weights_only=False)
    except Exception as e:  # a file from before checksums, damaged: torch says how
        why = (str(e).strip().splitlines() or [""])[0].split(". ")[0][:160]  # its first sentence
        raise ConfigError(
            f"cannot read checkpoint {path} (damaged?): {type(e).__name__}"
            + (f": {why}" if why else "")
        ) from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise ConfigError(f"{path} is not a {CHECKPOINT_FORMAT} checkpoint")
    return payload


def atomic_write(path, *chunks) -> None:
    """Write the bytes ``chunks`` to ``path`` atomically: a temporary file in the same folder,
    flushed to disk, readable as the umask allows (not only by its owner), then
    ``os.replace``. On any failure (a full or read-only disk) the temporary file is removed and
    ``path`` keeps its previous content."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}-", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            for c in chunks:
                f.write(c)
            f.flush()
            os.fsync(f.fileno())
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise


def load_net(path, device="cpu", which: str = "net") -> QPiNet:
    """The online (``which="net"``) or target (``"target"``) network of a checkpoint, built from
    its stored ``NetConfig``, in eval mode."""
    payload = read_checkpoint(path, map_location=device)
    net = build_net(payload["net_config"])
    sd = payload["learner"][which]
    if sd is None:
        raise ValueError(f"{path} holds no {which} network")
    net.load_state_dict(sd)
    return net.to(device).eval()
