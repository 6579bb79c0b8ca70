"""``NetEvaluator``: the paper's Q(s, A) and pi(s, A) from the CNN, as a ``search.Evaluator``.

Every call batches all (state, macro) pairs into one ``features`` call (state planes drawn
once per state) and one forward pass (in chunks of ``max_batch`` pairs). Micro means come back
in the adapter's units (dpsi deg, V0 m/s, theta deg, a, b). Where the net's Q is exactly the
prior (``QPiNet.q_is_prior``: the shipped weights), the next states' values skip the net.
"""

from __future__ import annotations

import numpy as np
import torch

from learn.nets import QPiNet, default_micros, prior_q
from ninepool_ti.game.features import P_PATH, pair_planes
from ninepool_ti.physics import Table, make_table


class NetEvaluator:
    """The inputs go where the net's weights are (``device``, read at every call): a net moved
    to CUDA after its player was made (the training run's learner moves it) is fed there."""

    def __init__(self, net: QPiNet, table: Table | None = None, max_batch: int = 256):
        self.net = net
        self.table = table or make_table("9ft")
        self.max_batch = max_batch
        self.images = 0  # (state, macro) images evaluated, for throughput figures
        self.prior_only = 0  # (state, macro) pairs valued by the prior alone (q_is_prior)
        # The search asks q([s], [macros]) and then policy(s, macros) of the root: the one
        # forward pass gives both (used once, then dropped).
        self._root = None

    @property
    def device(self) -> torch.device:
        return next(self.net.parameters()).device

    @torch.no_grad()
    def forward(self, balls, on_table, macros_per_state):
        """(q [M], pi [M, 5], state_index [M]) for every pair of the given states."""
        # Each state's planes once, each pair's path plane once (QPiNet.trunk_pairs).
        planes, paths, rows, idx = pair_planes(
            np.asarray(balls), np.asarray(on_table), macros_per_state, self.table
        )
        flat = [m for ms in macros_per_state for m in ms]
        if not flat:
            return np.zeros(0), np.zeros((0, 5)), idx
        dev = self.device
        dm = torch.from_numpy(default_micros(flat)).to(dev)
        qp = torch.from_numpy(prior_q(flat, self.net.cfg.q_prior_sigma_deg)).to(dev)
        sp = torch.from_numpy(planes).to(dev)
        pp = torch.from_numpy(paths).to(dev)
        rows_t = torch.from_numpy(rows).to(dev)
        self.net.eval()
        qs, pis = [], []
        # Chunks of whole states (pairs come state by state), about max_batch pairs each, so
        # each state's planes are convolved once.
        ends = np.cumsum(np.bincount(rows, minlength=len(planes)))
        s0 = 0
        while s0 < len(planes):
            p0 = int(ends[s0 - 1]) if s0 else 0
            s1 = max(int(np.searchsorted(ends, p0 + self.max_batch, side="right")), s0 + 1)
            p1 = int(ends[s1 - 1])
            h = self.net.trunk_pairs(sp[s0:s1], pp[p0:p1], rows_t[p0:p1] - s0, P_PATH)
            qs.append(self.net.q_from(h, qp[p0:p1]).float().cpu().numpy())
            pis.append(self.net.pi_from(h, dm[p0:p1]).float().cpu().numpy())
            s0 = s1
        self.images += len(flat)
        return np.concatenate(qs).astype(np.float64), np.concatenate(pis).astype(np.float64), idx

    @torch.no_grad()
    def q(self, states, macros_per_state):
        live = [i for i, ms in enumerate(macros_per_state) if len(ms)]
        out = [np.zeros(len(ms)) for ms in macros_per_state]
        if not live:
            return out
        if len(live) > 1 and self.net.q_is_prior():
            # Next states (the root comes alone, and its pi is asked next): Q is the prior
            # whatever the planes, so no planes and no trunk (the same values, bit for bit).
            flat = [m for i in live for m in macros_per_state[i]]
            prior = torch.from_numpy(prior_q(flat, self.net.cfg.q_prior_sigma_deg))
            q = self.net.q_of_prior(prior.to(self.device)).float().cpu().numpy()
            ends = np.cumsum([len(macros_per_state[i]) for i in live])
            for i, part in zip(live, np.split(q.astype(np.float64), ends[:-1])):
                out[i] = part
            self.prior_only += len(flat)
            self._root = None
            return out
        balls = np.stack([states[i].balls for i in live])
        on = np.stack([states[i].on_table for i in live])
        q, pi, idx = self.forward(balls, on, [macros_per_state[i] for i in live])
        for j, i in enumerate(live):
            out[i] = q[idx == j]
        self._root = (states[live[0]], macros_per_state[live[0]], pi) if len(live) == 1 else None
        return out

    def policy(self, state, macros):
        root, self._root = self._root, None
        if root is not None and root[0] is state and root[1] is macros:
            return root[2]
        _, pi, _ = self.forward(state.balls[None], state.on_table[None], [list(macros)])
        return pi
