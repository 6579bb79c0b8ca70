"""The one place that calls ``ti.init``.

Rules (docs/physics.md, "Taichi"): ask for CUDA and fall back to the CPU; never ``ti.gpu``
(its OpenGL probe segfaults on headless machines); f64 physics by default; offline cache on;
fast_math off (on CUDA it makes f64 sqrt f32-precise).
Environment: ``NINEPOOL_ARCH=cpu|cuda`` overrides the backend, ``NINEPOOL_FP=f32`` selects
single precision for the whole process (benchmarks only), ``NINEPOOL_THREADS`` caps CPU
threads, ``NINEPOOL_TI_CACHE`` moves the kernel cache and ``NINEPOOL_PIN_THREADS=0`` leaves
Taichi's CPU workers unpinned (``pinning``).

Taichi compiles a kernel on its first launch in a process: a few seconds for the physics on a
cold offline cache (Taichi's own IR passes are off on the CPU, ``init``), about a second from
the cache, most of it Taichi's Python front end re-reading the kernel's source
(``_lighten_frontend``). Launches go through ``first_launch``,
which says so on stderr before a compilation and counts the seconds of first launches
(``compile_seconds``), so that timings can leave them out. Later launches of a hot kernel can
go through ``DirectLaunch``, which skips Taichi's per-call argument handling.
"""

from __future__ import annotations

import contextlib
import glob
import hashlib
import io
import math
import os
import sys
import tempfile
import time
import warnings

# Before taichi is imported: no network version check, no OpenGL probe (it segfaults on
# headless machines), no banner on stdout (stdout carries our JSON and tables).
os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
os.environ.setdefault("TI_ENABLE_OPENGL", "0")
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")

import taichi as ti  # noqa: E402

from ninepool_ti.errors import ConfigError  # noqa: E402
from ninepool_ti.physics import pinning  # noqa: E402
from ninepool_ti.physics.kernels import layout  # noqa: E402

_STATE = {"arch": None, "fp": None, "threads": None, "pinned": {}}

COMPILE_NOTICE = "ninepool: compiling the Taichi kernels on first use (a few seconds, then cached)"
_LAUNCHED = set()  # kernel variants launched in this process
_FIRST = {"s": 0.0, "noticed": False}
_SOURCES = {}  # folder -> hash of its .py files


def _lighten_frontend() -> bool:
    """Make Taichi 1.7's Python front end cheaper; it runs on every first launch in a process,
    offline cache or not. Two changes, each skipped where this Taichi lacks what it replaces:
    - the position Taichi attaches to each AST node (for its compile-error messages) is
      ``File "…", line N, in func`` without the wrapped source excerpt and caret lines, which
      cost ~0.4 s a launch of the physics kernel (one ``TextWrapper`` per name referenced);
    - each ``ti.func``'s source lines are read once per process, not at every call site (the
      physics kernel inlines ~290 calls; ``inspect`` re-tokenises the file for each).
    ``NINEPOOL_TI_FULL_ERRORS=1`` keeps Taichi's own messages. True when both applied."""
    if os.environ.get("NINEPOOL_TI_FULL_ERRORS") == "1":
        return False
    try:  # Taichi internals of the pinned 1.7 series (imported by ``import taichi``)
        kernel_impl = ti.lang.kernel_impl
        ctx_cls = ti.lang.ast.ast_transformer_utils.ASTTransformerContext
        get_lines = kernel_impl.getsourcelines
        ctx_cls.get_pos_info  # noqa: B018 (present in this Taichi)
    except AttributeError:  # another Taichi: its front end is left as it is
        return False
    if getattr(get_lines, "_ninepool", False):
        return True

    def get_pos_info(self, node):
        line = node.lineno + self.lineno_offset
        return f'File "{self.file}", line {line}, in {self.func.func.__name__}:\n'

    cache = {}

    def getsourcelines(obj):
        key = id(obj)
        if key not in cache or cache[key][0] is not obj:
            cache[key] = (obj, get_lines(obj))
        lines, start = cache[key][1]
        return list(lines), start

    getsourcelines._ninepool = True
    ctx_cls.get_pos_info = get_pos_info
    kernel_impl.getsourcelines = getsourcelines
    return True


def _env_threads(text: str) -> int:
    """NINEPOOL_THREADS as a thread count (a whole number, 1 or more), else one line."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise ConfigError(
            f"NINEPOOL_THREADS must be a whole number of threads, 1 or more, not {text[:40]!r}"
        )
    return n


def _env_pin(text: str) -> bool:
    """NINEPOOL_PIN_THREADS as a switch (1: pin Taichi's CPU workers, 0: leave them), else one
    line."""
    if text not in ("0", "1"):
        raise ConfigError(f"NINEPOOL_PIN_THREADS must be 0 or 1, not {text[:40]!r}")
    return text == "1"


def _writable_cache(path: str) -> str:
    """NINEPOOL_TI_CACHE where a file can be written in it (made if missing), else one line:
    Taichi itself finds out only when it writes the cache at exit, and crashes there."""
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path):
            pass
    except OSError as e:
        raise ConfigError(
            f"NINEPOOL_TI_CACHE={path[:80]}: cannot write the kernel cache there ({e.strerror})"
        ) from None
    return path


def init(arch: str | None = None, fp: str | None = None, threads: int | None = None) -> str:
    """Initialise Taichi once per process and return the arch actually in use ("cpu"/"cuda").

    Later calls return the arch already chosen; asking for a different one then is an error,
    because Taichi cannot be re-initialised safely while kernels are cached. (A later call
    without arguments returns at once: every kernel call makes one.)
    """
    if _STATE["arch"] is not None and arch is None and fp is None and threads is None:
        return _STATE["arch"]
    want = (arch or os.environ.get("NINEPOOL_ARCH") or "auto").lower()
    want_fp = (fp or os.environ.get("NINEPOOL_FP") or "f64").lower()
    if want not in ("auto", "cpu", "cuda"):
        raise ConfigError(f"arch must be cpu, cuda or auto, not {want!r} (NINEPOOL_ARCH)")
    if want_fp not in ("f32", "f64"):
        raise ConfigError(f"fp must be f32 or f64, not {want_fp!r} (NINEPOOL_FP)")
    if _STATE["arch"] is not None:
        if want not in ("auto", _STATE["arch"]) or want_fp != _STATE["fp"]:
            raise ConfigError(
                f"Taichi already runs on {_STATE['arch']}/{_STATE['fp']} in this process; "
                f"cannot switch to {want}/{want_fp}"
            )
        return _STATE["arch"]
    if threads is None and os.environ.get("NINEPOOL_THREADS"):
        threads = _env_threads(os.environ["NINEPOOL_THREADS"])
    pin = _env_pin(os.environ.get("NINEPOOL_PIN_THREADS") or "1")
    kwargs = dict(
        default_fp=ti.f64 if want_fp == "f64" else ti.f32,
        default_ip=ti.i32,
        offline_cache=True,
        fast_math=False,
        log_level=ti.ERROR,
    )
    if threads:
        kwargs["cpu_max_num_threads"] = int(threads)
    if os.environ.get("NINEPOOL_TI_CACHE"):
        # A separate kernel cache (the benchmark's cold-compile measurement uses an empty one).
        kwargs["offline_cache_file_path"] = _writable_cache(os.environ["NINEPOOL_TI_CACHE"])
    before = pinning.threads_now()
    # ti.init prints a banner on stdout; keep stdout for our own output (JSON, tables).
    with contextlib.redirect_stdout(io.StringIO()):
        if want == "cpu":
            ti.init(arch=ti.cpu, **kwargs)
        else:
            # Asking for cuda falls back to the CPU where there is no GPU.
            ti.init(arch=ti.cuda, **kwargs)
    cfg = ti.lang.impl.current_cfg()
    got = cfg.arch
    name = "cuda" if got == ti.cuda else "cpu"
    if name == "cpu":
        # Taichi's own IR optimisation passes take ~85% of a cold compile of the event-loop
        # kernel on the CPU (2.6 s against 16.6 s here); LLVM still optimises the code, the
        # kernels run as fast, and every result is bit-identical (docs/physics.md, "Compile
        # time"). Left on for CUDA, where it is not measured.
        cfg.advanced_optimization = False
    if want == "cuda" and name != "cuda":
        # The user insisted on CUDA; say so rather than run silently on the CPU.
        warnings.warn(
            "cuda was asked for (--arch cuda or NINEPOOL_ARCH=cuda) but there is no CUDA device: "
            "running on the CPU",
            stacklevel=2,
        )
    _lighten_frontend()
    layout.set_precision(want_fp)
    _STATE["arch"] = name
    _STATE["fp"] = want_fp
    _STATE["threads"] = int(ti.lang.impl.current_cfg().cpu_max_num_threads)
    pin = pin and name == "cpu"
    _STATE["pinned"] = pinning.pin_workers(before, _STATE["threads"], TASK_ITEMS) if pin else {}
    return name


# Where Taichi's CPU workers are not pinned (pinning.py), batches of up to this many items run
# serialised whatever a kernel's own bound: two unpinned workers often share one CPU, and a
# parallel launch then lost to a serial one up to 12 shots or more (docs/physics.md).
UNPINNED_SERIAL_MAX = 12


def serial_max(max_serial: int, now: dict) -> int:
    """The most items a CPU launch runs serialised: a kernel's own ``max_serial`` (measured
    with the workers pinned), at least ``UNPINNED_SERIAL_MAX`` where they are not."""
    return max_serial if now.get("pinned") else max(max_serial, UNPINNED_SERIAL_MAX)


def serial_launch(n: int, now: dict, max_serial: int = 1) -> bool:
    """Whether a kernel launch over ``n`` items (shots, states) runs serialised on the calling
    thread: on the CPU, for up to ``serial_max(max_serial, now)`` items (each kernel passes its
    own bound), or for any number where Taichi has one thread. ``now`` is ``current()``. A
    parallel CPU launch costs more than a serial one and slows the Python after it (figures in
    docs/search.md). The serial variant is a second compiled instance of the same kernel body,
    so results do not depend on which ran (tests/physics/test_determinism.py)."""
    return now["arch"] == "cpu" and (n <= serial_max(max_serial, now) or now["threads"] == 1)


TASK_ITEMS = 512  # iterations per task of Taichi 1.7's CPU range-for over a runtime bound


def task_stride(n: int, now: dict) -> int:
    """How many loop iterations a kernel's outer ``for`` gives each of its ``n`` items (shots,
    states), only the first doing work, so that Taichi's CPU thread pool shares small batches.

    Taichi 1.7 splits a CPU range-for whose bound is only known at launch (an ndarray's shape)
    into tasks of ``TASK_ITEMS`` iterations, whatever ``ti.loop_config(block_dim=…)`` or
    ``ti.init(default_cpu_block_dim=…)`` say: a batch of up to 512 shots ran on one thread
    (docs/physics.md, "Small batches"). With a stride of s, a task holds 512 / s items: the
    stride is chosen (a power of two) for about 32 tasks per thread, one item a task at most.
    1 on CUDA (idle GPU threads would waste the device) and for serial launches."""
    if now["arch"] != "cpu" or n <= 0:
        return 1
    per_task = max(1, n // (32 * max(1, now["threads"] or 1)))
    stride = TASK_ITEMS
    while stride > 1 and per_task >= 2:
        stride //= 2
        per_task //= 2
    return stride


def task_spread(n: int, now: dict) -> int:
    """The multiplier p that deals a CPU kernel's ``n`` items out to its threads: the k-th item
    worked on is item ``k p mod n`` (p coprime to n, so every item once).

    Taichi 1.7's CPU threads behave as if each took a contiguous share of the loop, so a batch
    whose costly items lie together (a vector env's breaks, launched first, at ~78 events
    against ~17 for a shot) took 1.7x the time of the same batch mixed (docs/physics.md,
    "Costly shots together"). With p near n times the golden ratio's fractional part, any
    contiguous range of k meets items from all over the batch. Results do not depend on the
    order (each item is simulated alone). 1 on CUDA and below 3 items."""
    if now["arch"] != "cpu" or n < 3:
        return 1
    p = max(1, round(n * 0.6180339887498949))
    while math.gcd(p, n) != 1:
        p += 1
    return p


def current() -> dict:
    """The arch, precision and CPU thread count in use (``arch``, ``fp``, ``threads``), or
    Nones before ``init``, and ``pinned``: {worker thread id: its CPUs} of Taichi's CPU
    workers (``pinning``; empty where none was pinned)."""
    return dict(_STATE)


@contextlib.contextmanager
def first_launch(key, kernel=None):
    """Wrap a kernel launch; ``key`` names the kernel variant (the kernel and its template
    arguments), ``kernel`` is the kernel. The first launch of ``key`` in a process compiles it
    or loads it from the offline cache; its seconds are added to ``compile_seconds()``. Where
    no earlier process left a mark of it beside the offline cache (a stamp of the key, the
    Taichi version, arch, precision and the kernel's sources), it compiles: one line on stderr
    (``COMPILE_NOTICE``, once per process) says so before the wait. Taichi holds the GIL while
    it compiles, so the line cannot wait to see that the launch is slow."""
    if key in _LAUNCHED:
        yield
        return
    stamp = _stamp(key, kernel)
    if stamp is not None and not os.path.exists(stamp) and not _FIRST["noticed"]:
        _FIRST["noticed"] = True
        print(COMPILE_NOTICE, file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    try:
        yield
    finally:
        _LAUNCHED.add(key)
        _FIRST["s"] += time.perf_counter() - t0
    if stamp is not None:
        with contextlib.suppress(OSError):  # a read-only cache: the line shows again next time
            os.makedirs(os.path.dirname(stamp), exist_ok=True)
            open(stamp, "w").close()


class DirectLaunch:
    """Launch one compiled instance of a kernel without Taichi's Python argument handling.

    ``Kernel.__call__`` works out the instance from every argument, and reads each numpy
    array's address, on every launch: on this 2-core CPU about 45 us a launch plus 12 us an
    ndarray argument (docs/physics.md, "Throughput"), most of a small batch's time. A
    DirectLaunch is built after an ordinary launch with the same kinds of arguments (so the
    instance is compiled); a call passes, in the kernel's argument order without its template
    arguments, ``(address, nbytes, shape)`` for each ndarray argument, then the ints. The caller
    vouches that dtypes and numbers of dimensions are those of the ordinary launch, and keeps
    the arrays alive during the call. CPU only: ``build`` returns None elsewhere, or where this
    Taichi lacks the internals used (callers then launch the ordinary way). The launch
    context of each distinct argument list is kept and reused (up to 64 of them): a call with
    the kept buffers' addresses and the same batch size sets no argument at all."""

    def __init__(self, compiled, prog):
        self._kernel = compiled
        self._prog = prog
        self._handle = prog.compile_kernel(prog.config(), prog.get_device_caps(), compiled)
        self._ctx = {}

    @classmethod
    def build(cls, kernel, args):
        if _STATE["arch"] != "cpu":
            return None
        try:
            primal = kernel._primal
            key = primal.ensure_compiled(*args)
            return cls(primal.compiled_kernels[key], ti.lang.impl.get_runtime().prog)
        except (AttributeError, KeyError, TypeError):
            return None

    def __call__(self, arrays, ints=()):
        key = (tuple(arrays), tuple(ints))
        ctx = self._ctx.get(key)
        if ctx is None:
            ctx = self._kernel.make_launch_context()
            for i, (ptr, nbytes, shape) in enumerate(arrays):
                ctx.set_arg_external_array_with_shape((i,), ptr, nbytes, shape, 0)
            k = len(arrays)
            for i, v in enumerate(ints):
                ctx.set_arg_int((k + i,), int(v))
            if len(self._ctx) >= 64:
                self._ctx.clear()
            self._ctx[key] = ctx
        self._prog.launch_kernel(self._handle, ctx)


def launched(key) -> bool:
    """Whether kernel variant ``key`` has had its first launch in this process."""
    return key in _LAUNCHED


def _stamp(key, kernel):
    """The mark file of a compiled kernel variant, or None where it cannot be named."""
    try:
        cache = os.environ.get("NINEPOOL_TI_CACHE")
        cache = cache or ti.lang.impl.current_cfg().offline_cache_file_path
        h = hashlib.sha1(repr((key, ti.__version__, _STATE["arch"], _STATE["fp"])).encode())
        if kernel is not None:
            folder = os.path.dirname(sys.modules[kernel.__module__].__file__)
            if folder not in _SOURCES:
                src = hashlib.sha1()
                for f in sorted(glob.glob(os.path.join(folder, "*.py"))):
                    with open(f, "rb") as fh:
                        src.update(fh.read())
                _SOURCES[folder] = src.hexdigest()
            h.update(_SOURCES[folder].encode())
        return os.path.join(cache, "ninepool-compiled", h.hexdigest())
    except Exception:  # no cache path, a module without a file: no notice
        return None


def compile_seconds() -> float:
    """Seconds this process spent in first kernel launches (compilation, or loading from the
    offline cache); a timing subtracts the growth of this number over its span."""
    return _FIRST["s"]
