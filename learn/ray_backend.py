"""Self-play on a Ray cluster (``train.backend: ray``; ``pip install ninepool[ray]``).

The same run as the local backend, on Ray actors:

- Each self-play worker is an actor (``num_cpus = selfplay.worker_cpus``, ``num_gpus =
  selfplay.worker_gpus``) that calls ``ti.init`` itself, with ``cpu_max_num_threads`` equal
  to its CPUs and CUDA when Ray gave it a GPU. It plays one game at a time.
- The learner (``Run``: replay, Adam, checkpoints, metrics) is an actor too, and holds a GPU
  when the cluster has one and ``train.device`` allows it. It owns the workers. Self-play and
  updates alternate, so the learner reserves no CPU of its own.
- Weights reach the workers through the object store: one ``ray.put`` per iteration, fetched
  by a worker only when their version changes. Each game's tuples come back as one batch.

Faults. Game g is a pure function of (seed, g, weights) and results are keyed by game id, so

- a worker killed mid-game loses that game only: Ray restarts the actor
  (``max_restarts=-1``) and the game is played again from its start, identically; a result
  that arrives twice is kept once;
- a learner killed at any moment is recreated by the driver with ``resume`` from the
  checkpoint on disk (which must be on storage the new learner's node can read); the games
  after the checkpoint are replayed, as in ``ninepool train --resume``.

No tuple is counted twice in either case (tests/learn/test_ray.py kills both).
"""

from __future__ import annotations

import collections
import os
import socket

from learn import config as C
from learn.run import Run, finish, loop, nothing_left, read_saved
from learn.selfplay import Worker
from ninepool_ti import ConfigError

_RAY_HINT = "the ray backend needs Ray: pip install 'ninepool[ray]'"


def _ray():
    try:
        import ray  # optional: the [ray] extra
    except ImportError:
        raise ConfigError(_RAY_HINT) from None
    return ray


def connect(address: str = "", num_cpus: int | None = None):
    """Join the cluster at ``address`` ("auto", "ray://host:port"), or start a local Ray
    instance (``num_cpus``: its CPU count, default all cores). Idempotent."""
    ray = _ray()
    if ray.is_initialized():
        return ray
    kw = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
    os.environ.setdefault("RAY_AUTH_MODE", "disabled")  # a local instance; no token files
    try:
        if address:
            _check_reachable(address)
            ray.init(address=address, **kw)
        else:
            ray.init(num_cpus=num_cpus, **kw)
    except ConnectionError as e:
        raise ConfigError(f"cannot reach the Ray cluster at {address!r}: {e}") from None
    return ray


PROBE_TIMEOUT_S = 5.0  # s: how long the cluster's port may take to accept a connection


def _check_reachable(address: str, timeout: float = PROBE_TIMEOUT_S) -> None:
    """A ConfigError, in one line, unless ``address`` ("host:port" or "ray://host:port";
    "auto" and "local" are Ray's to resolve) accepts a TCP connection: ``ray.init`` would
    retry an unreachable one for minutes, printing only its own warnings."""
    if address in ("auto", "local"):
        return
    where = address[len("ray://") :] if address.startswith("ray://") else address
    host, colon, port = where.rpartition(":")
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(
            f"--address (train.address) {address!r}: give host:port, ray://host:port or auto "
            "(a cluster started with 'ray start --head')"
        )
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as e:
        why = "timed out" if isinstance(e, TimeoutError) else (e.strerror or str(e))
        raise ConfigError(
            f"cannot reach the Ray cluster at {address!r} ({why}): is it running "
            "('ray start --head' prints its address)?"
        ) from None


def _dead_errors(ray):
    ex = ray.exceptions
    return tuple(
        getattr(ex, n)
        for n in ("RayActorError", "ActorDiedError", "ActorUnavailableError", "WorkerCrashedError")
        if hasattr(ex, n)
    )


_CLASSES = {}


def _classes():
    """The actor classes, defined on first use so that importing this module needs no Ray."""
    if _CLASSES:
        return _CLASSES["worker"], _CLASSES["learner"]
    ray = _ray()

    @ray.remote(max_restarts=-1, max_task_retries=0)
    class SelfPlayWorker:
        def __init__(self, cfg, threads):
            arch = "cuda" if ray.get_gpu_ids() else "cpu"
            self.worker = Worker(cfg, threads, arch)

        def pid(self):
            return os.getpid()

        def play(self, version, weights_box, game_id, seed, noise, max_shots, eps):
            # The ref travels inside a list so that Ray does not fetch the weights for every
            # game: only when they changed.
            return self.worker.play(
                version, lambda: ray.get(weights_box[0]), game_id, seed, noise, max_shots, eps
            )

    @ray.remote(max_restarts=0)
    class Learner:
        def __init__(self, cfg_dict, run_dir, resume, restarts):
            cfg = C.from_dict(cfg_dict, "ray learner")
            self.run = Run(cfg, run_dir, resume)  # a finished run: refused by train_ray
            self.sp = RaySelfPlay(cfg, self.run.net)
            self.restarts = restarts

        def pid(self):
            return os.getpid()

        def counters(self):
            return self.run.iteration, self.run.games, self.run.run_outs

        def iterate(self):
            return self.run.step(self.sp, self._faults)

        def _faults(self):
            return {
                "faults/worker_restarts": self.sp.restarts,
                "faults/learner_restarts": self.restarts,
            }

        def finish(self, final_eval, extra):
            self.sp.close()
            return finish(self.run, final_eval, extra)

    _CLASSES.update(worker=SelfPlayWorker, learner=Learner)
    return SelfPlayWorker, Learner


def default_workers(cfg, resources: dict) -> int:
    """``selfplay.workers``, or (0) as many workers as the cluster's ``resources`` hold."""
    sp = cfg.selfplay
    if sp.workers > 0:
        return sp.workers
    return max(1, int(resources.get("CPU", 1)) // max(sp.worker_cpus, 1))


class RaySelfPlay:
    """``SelfPlay`` on Ray actors: ``play(game_ids, seed)`` returns one ``GameLog`` per id, in
    id order, whatever the workers did meanwhile (see the module's "Faults")."""

    def __init__(self, cfg, net, workers: int | None = None):
        ray = connect(cfg.train.address)
        self.ray = ray
        self.cfg = cfg
        self.net = net
        self.version = 0
        self.restarts = 0
        sp = cfg.selfplay
        res = ray.cluster_resources()
        n = workers or default_workers(cfg, res)
        Worker, _ = _classes()
        opts = dict(num_cpus=max(sp.worker_cpus, 1), num_gpus=float(sp.worker_gpus))
        need_cpu = opts["num_cpus"] * n
        if need_cpu > res.get("CPU", 0.0) + 1e-9:
            # Ray would wait for the CPUs forever; say so instead.
            raise ConfigError(
                f"{n} self-play workers of {opts['num_cpus']} CPU(s) need {need_cpu} CPUs; "
                f"the Ray cluster has {res.get('CPU', 0.0):g} (use --workers 0 for one per CPU)"
            )
        need_gpu = sp.worker_gpus * n
        have_gpu = res.get("GPU", 0.0)
        if need_gpu > have_gpu + 1e-9:
            raise ConfigError(
                f"selfplay.worker_gpus={sp.worker_gpus} for {n} workers needs {need_gpu:g} "
                f"GPUs; the Ray cluster has {have_gpu:g}"
            )
        self.workers = [Worker.options(**opts).remote(cfg, sp.worker_cpus) for _ in range(n)]
        self.busy = {}  # worker index -> game id in flight
        # Waits for every actor to start (ti.init, the net); kept up to date on restarts, so
        # reading them never queues behind a game.
        self._pids = ray.get([w.pid.remote() for w in self.workers])

    def pids(self) -> list:
        """The workers' process ids (for fault injection and monitoring)."""
        return list(self._pids)

    def play(self, game_ids, seed, on_result=None) -> list:
        """Play ``game_ids``; ``on_result(self, log)`` is called as each game comes back
        (after its worker has been given the next game)."""
        ray, sp = self.ray, self.cfg.selfplay
        self.version += 1
        weights = {k: v.detach().cpu() for k, v in self.net.state_dict().items()}
        box = [ray.put(weights)]
        todo = collections.deque(game_ids)
        done = {}
        pending = {}  # ObjectRef -> (worker index, game id)
        dead = _dead_errors(ray)

        def submit(i):
            while todo and todo[0] in done:
                todo.popleft()
            if not todo:
                self.busy.pop(i, None)
                return
            g = todo.popleft()
            ref = self.workers[i].play.remote(
                self.version, box, g, seed, sp.noise, sp.max_shots, sp.exploration_macro_eps
            )
            pending[ref] = (i, g)
            self.busy[i] = g

        for i in range(len(self.workers)):
            submit(i)
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            ref = ready[0]
            i, g = pending.pop(ref)
            try:
                out = ray.get(ref)
            except dead:
                if g is not None:
                    # The worker died mid-game: the game goes back to the queue, and the
                    # worker gets new work once Ray has restarted it (a probe answers).
                    self.restarts += 1
                    todo.appendleft(g)
                    self.busy.pop(i, None)
                pending[self.workers[i].pid.remote()] = (i, None)
                continue
            if g is None:  # a probe answered: the restarted worker is up
                self._pids[i] = out
                submit(i)
                continue
            fresh = g not in done
            done.setdefault(g, out)
            submit(i)
            if fresh and on_result is not None:
                on_result(self, out)
        return [done[g] for g in game_ids]

    def close(self):
        for w in self.workers:
            try:
                self.ray.kill(w)
            except Exception:
                pass
        self.workers = []


class RayTrainer:
    """The driver of a Ray run: creates the learner actor, steps it, recreates it from its
    checkpoint when it dies."""

    def __init__(self, cfg, run_dir: str, resume: bool):
        self.ray = connect(cfg.train.address)
        self.cfg, self.dir = cfg, run_dir
        self.learner_restarts = 0
        self._start(resume)

    def _start(self, resume: bool):
        _, Learner = _classes()
        tc = self.cfg.train
        gpus = self.ray.cluster_resources().get("GPU", 0.0)
        if tc.device == "cuda" and gpus < 1:
            raise ConfigError("train.device is cuda but the Ray cluster has no GPU")
        num_gpus = 1 if (tc.device in ("auto", "cuda") and gpus >= 1) else 0
        # Prefer the driver's node, so that the run directory is the one the user named;
        # elsewhere it must be on storage every node shares (README, "On a cluster").
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy  # optional: ray

        here = NodeAffinitySchedulingStrategy(
            node_id=self.ray.get_runtime_context().get_node_id(), soft=True
        )
        self.learner = Learner.options(
            num_cpus=0, num_gpus=num_gpus, scheduling_strategy=here
        ).remote(self.cfg.to_dict(), self.dir, resume, self.learner_restarts)
        self.ray.get(self.learner.pid.remote())  # surface set-up errors here

    def learner_pid(self) -> int:
        return self.ray.get(self.learner.pid.remote())

    def call(self, method: str, *args):
        """``learner.method(*args)``, restarting a dead learner from its checkpoint (the
        call is then repeated on the new learner)."""
        dead = _dead_errors(self.ray)
        while True:
            try:
                return self.ray.get(getattr(self.learner, method).remote(*args))
            except dead:
                self.learner_restarts += 1
                if self.learner_restarts > self.cfg.train.max_learner_restarts:
                    raise
                has_ckpt = os.path.exists(os.path.join(self.dir, "ckpt.pt"))
                self._start(resume=has_ckpt)


def train_ray(cfg, run_dir, resume, progress, final_eval, on_iteration):
    """``learn.train.train`` on the ray backend (same arguments, same summary)."""
    if resume and not os.path.exists(os.path.join(run_dir, "ckpt.pt")):
        raise ConfigError(f"--resume: no checkpoint in {run_dir}")  # before any actor starts
    if resume:  # a finished run: refused here, where the error is one line
        nothing_left(read_saved(run_dir)["extra"]["counters"]["iteration"], cfg, run_dir)
    t = RayTrainer(cfg, run_dir, resume)
    iteration, _, _ = t.call("counters")
    loop(cfg, iteration, lambda: t.call("iterate"), progress, on_iteration, t)
    return t.call("finish", final_eval, {"backend": "ray", "learner_restarts": t.learner_restarts})
