"""``NetEvaluator``: the paper's Q(s, A) and pi(s, A) from the CNN, as a ``search.Evaluator``.

Every call batches all (state, macro) pairs into one ``features`` call (state planes drawn
once per state) and one forward pass (in chunks of ``max_batch`` pairs). Micro means come back
in the adapter's units (dpsi deg, V0 m/s, theta deg, a, b).
"""

from __future__ import annotations

import numpy as np
import torch

from learn.nets import QPiNet, default_micros, prior_q
from ninepool_ti.game.features import features
from ninepool_ti.physics import Table, make_table


class NetEvaluator:
    def __init__(self, net: QPiNet, table: Table | None = None, device="cpu", max_batch: int = 256):
        self.net = net
        self.table = table or make_table("9ft")
        self.device = torch.device(device)
        self.max_batch = max_batch
        self.images = 0  # (state, macro) images evaluated, for throughput figures

    @torch.no_grad()
    def forward(self, balls, on_table, macros_per_state):
        """(q [M], pi [M, 5], state_index [M]) for every pair of the given states."""
        x, idx = features(np.asarray(balls), np.asarray(on_table), macros_per_state, self.table)
        flat = [m for ms in macros_per_state for m in ms]
        dm = default_micros(flat)
        qp = prior_q(flat, self.net.cfg.q_prior_sigma_deg)
        self.net.eval()
        qs, pis = [], []
        for a in range(0, len(x), self.max_batch):
            xb = torch.from_numpy(x[a : a + self.max_batch]).to(self.device)
            db = torch.from_numpy(dm[a : a + self.max_batch]).to(self.device)
            qb = torch.from_numpy(qp[a : a + self.max_batch]).to(self.device)
            q, pi = self.net(xb, db, qb)
            qs.append(q.float().cpu().numpy())
            pis.append(pi.float().cpu().numpy())
        self.images += len(x)
        if not qs:
            return np.zeros(0), np.zeros((0, 5)), idx
        return np.concatenate(qs).astype(np.float64), np.concatenate(pis).astype(np.float64), idx

    def q(self, states, macros_per_state):
        live = [i for i, ms in enumerate(macros_per_state) if len(ms)]
        out = [np.zeros(len(ms)) for ms in macros_per_state]
        if not live:
            return out
        balls = np.stack([states[i].balls for i in live])
        on = np.stack([states[i].on_table for i in live])
        q, _, idx = self.forward(balls, on, [macros_per_state[i] for i in live])
        for j, i in enumerate(live):
            out[i] = q[idx == j]
        return out

    def policy(self, state, macros):
        _, pi, _ = self.forward(state.balls[None], state.on_table[None], [list(macros)])
        return pi
