"""The one way the core is compiled.

- cached on disk (``cache=True``): a warm start loads instead of compiling;
- no fastmath: IEEE arithmetic in the order written, so one seed gives the same
  bits on every machine;
- numpy's error model: a division is a plain division (inf or NaN on a zero
  divisor) instead of a zero test and a Python exception on each of the ~60
  divisions of a learning step. Validated settings never divide by zero
  (``Config`` refuses task.reward == task.penalty, the only setting that could).

numba's cache checks only the source file of the function it compiled, not the
files of the functions it calls, so after an edit (or an upgrade) of a callee in
another module it would load stale machine code. The cache therefore lives in a
folder named after a digest of every module that holds compiled code
(``KERNEL_MODULES``): any change to any of them starts a fresh cache. The folder
is under ``NUMBA_CACHE_DIR`` when that is set, else under the user's cache
(``$XDG_CACHE_HOME`` or ``~/.cache``)/handreach.
"""
import hashlib
import os
from pathlib import Path

import numba
import numba.core.cpu
from numba import njit

PACKAGE = Path(__file__).resolve().parent.parent
# config.py makes the records the kernels read (``config.core_record``): their layout is compiled in.
KERNEL_MODULES = ("core/*.py", "config.py", "human/trajectory.py")


def source_digest(package: Path = PACKAGE, patterns=KERNEL_MODULES) -> str:
    """A digest of the compiled modules' names and bytes."""
    digest = hashlib.sha256()
    for pattern in patterns:
        for path in sorted(package.glob(pattern)):
            digest.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def cache_dir() -> Path:
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "handreach")
    return Path(base) / f"numba-{numba.__version__}-{source_digest()}"


def _cached(**options):
    """``njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, **options)`` whose
    disk cache is ``cache_dir()``. numba fixes a function's cache folder when it is
    decorated, from ``numba.config.CACHE_DIR``; that setting is changed only for the
    decoration, so that other libraries' cached functions stay where their users
    expect them.

    ``no_cfunc_wrapper``: numba otherwise adds to every compiled function a C-callable
    wrapper, used only where a compiled function is handed to compiled code as a
    first-class function value, which the core never does; without it each function
    has less code to lower, optimise and emit on a cold start."""
    jit = njit(cache=True, error_model="numpy", no_cfunc_wrapper=True, **options)

    def decorate(func):
        saved = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = str(CACHE_DIR)
        try:
            return jit(func)
        finally:
            numba.config.CACHE_DIR = saved

    return decorate


CACHE_DIR = cache_dir()

compiled = _cached()

# For the small blocks of the learner's step (the sensor, the network's forward and
# backward passes, the plant step, the actuator, the random stream, the arm's
# kinematics...): inlined into their caller at numba's level, so that a variant
# switched off costs a branch and not a call that hands over every setting and
# array (7 words an array), and so that they are not compiled on their own (each
# function numba compiles separately costs some 0.1-0.3 s of a cold start: its
# pipeline, CPython wrapper, LLVM module, machine code and cache entry). An inlined
# function is compiled again in each caller, and numba copies its IR per call site
# at a cost of (blocks x variables): fine for small functions, not for big ones,
# which are ``kernel_inline`` instead.
compiled_inline = _cached(inline="always")

# For the learner's hot loop (``learner.trials``) and every function it calls
# with an array argument that is not inlined into it at numba's level (the step,
# the RK4 step, the motor noise, the second-order actuator: ``kernel_callee``,
# ``kernel_inline``): compiled without numba's reference counting (NRT). With it,
# every array handed to an inlined helper or read from a record of arrays
# (``LearnerBuffers``) costs an atomic increment and decrement, some 70 a learning
# step, which numba's pruning pass cannot remove across the step's branches: about
# a sixth of the step's time. Arrays are only borrowed here (the caller owns them),
# and numba refuses to compile an array allocation in such a function, which keeps
# the step allocation-free.
#
# A function called from a kernel would inherit the setting only when that call
# compiles it first; compiled first from Python or other code (a test, the
# environment) it keeps its reference counting, also in the disk cache, and the
# step would link that version. Hence the explicit ``kernel`` on each such callee.
#
# ``_nrt`` is an underscore option of numba (0.59-0.68 at least), not public API:
# where a numba no longer knows it, kernels compile as ``compiled`` (same results,
# slower), rather than failing at import.
#
# ``kernel_inline``: a ``kernel`` that LLVM inlines into its callers (``forceinline``),
# for big functions called from the hot loop (the learning step) and for helpers
# called at several places (the localisation, the random draws outside the step):
# compiled once, in one signature, and not copied at numba's level, which costs more
# than LLVM's inlining.
#
# ``kernel_callee`` and ``kernel_inline`` are called by compiled code only: they have
# no CPython wrapper (``no_cpython_wrapper``), the code that unboxes every argument
# from Python objects (for the step: each array of ``LearnerBuffers`` and each field
# of the ``Params`` records), which a cold start would otherwise lower, optimise and
# emit for nothing. Python (a test) calls them through a ``compiled`` twin that
# forwards its arguments (``learner.call_learning_step``, ``task.call_noisy_torque``),
# compiled only where it is called.
if hasattr(numba.core.cpu.CPUTargetOptions, "_nrt"):
    kernel = _cached(_nrt=False)
    kernel_callee = _cached(_nrt=False, no_cpython_wrapper=True)
    kernel_inline = _cached(_nrt=False, forceinline=True, no_cpython_wrapper=True)
else:  # pragma: no cover - a numba without the option
    kernel = compiled
    kernel_callee = _cached(no_cpython_wrapper=True)
    kernel_inline = _cached(forceinline=True, no_cpython_wrapper=True)
