"""numba's cache checks only the file of the function it compiled, so the core's
cache lives in a folder named after a digest of every compiled module: an edit
of a callee in another module must start a fresh cache, not load stale code."""
import os
import subprocess
import sys

import pytest

from handreach.core import compile as compile_core


def _package(tmp_path):
    (tmp_path / "core").mkdir()
    (tmp_path / "core" / "callee.py").write_text("def f():\n    return 1\n")
    (tmp_path / "core" / "caller.py").write_text("from .callee import f\n")
    (tmp_path / "figures.py").write_text("# not compiled\n")
    return tmp_path


def test_an_edit_of_any_compiled_module_changes_the_digest(tmp_path):
    package = _package(tmp_path)
    before = compile_core.source_digest(package)
    (package / "core" / "callee.py").write_text("def f():\n    return 2\n")
    assert compile_core.source_digest(package) != before


def test_an_edit_elsewhere_keeps_the_cache(tmp_path):
    package = _package(tmp_path)
    before = compile_core.source_digest(package)
    (package / "figures.py").write_text("# still not compiled\n")
    assert compile_core.source_digest(package) == before


def test_numba_uses_the_digest_folder_under_numba_cache_dir(tmp_path):
    code = ("import numba, handreach.core.rng as r; print(numba.config.CACHE_DIR); "
            "s = r.seed_state(3); r.uniform(s)")
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path)),
                         capture_output=True, text=True, check=True).stdout.strip()
    assert out == str(tmp_path), "numba's own setting is left as the user gave it"
    ours = tmp_path / f"numba-{compile_core.numba.__version__}-{compile_core.source_digest()}"
    assert any(p.suffix == ".nbi" for p in ours.rglob("*")), "the compiled function was cached there"


def test_another_librarys_cached_functions_stay_out_of_handreachs_folder(tmp_path):
    """handreach redirects only its own functions' cache: one of another module compiled
    after ``import handreach`` caches where numba would put it without handreach."""
    other = tmp_path / "otherlib"
    other.mkdir()
    (other / "mod.py").write_text("from numba import njit\n\n@njit(cache=True)\ndef twice(x):\n    return 2 * x\n")
    code = "import sys; sys.path.insert(0, sys.argv[1]); import handreach.core.rng, mod; print(mod.twice(2))"
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    out = subprocess.run([sys.executable, "-c", code, str(other)], env=env, capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "4"
    assert any(p.suffix == ".nbi" for p in (other / "__pycache__").glob("*")), "cached beside its own source"
    assert not any("mod.twice" in p.name or p.name.startswith("mod.") for p in (tmp_path / "xdg").rglob("*"))


@pytest.mark.skipif(not hasattr(compile_core.numba.core.cpu.CPUTargetOptions, "_nrt"),
                    reason="this numba has no _nrt option: kernels compile with reference counting (slower, same bits)")
def test_the_learning_step_is_compiled_without_reference_counting():
    """compile.kernel: the learner's hot loop and each function it calls with an
    array argument without inlining it skip numba's reference counting (an atomic
    increment and decrement per array handed around). The step's small blocks are
    inlined into their caller at numba's level (they take its settings); the step
    itself and the localisation are compiled once each and inlined by LLVM
    (``kernel_inline``), so that their bodies are neither copied nor typed again per
    call site. A callee left a plain ``compiled`` would bring the counting back
    whenever it is compiled first from elsewhere."""
    from handreach.core import arm, learner, network, rng, sensor, task

    for f in (learner.trials, learner.learning_step, sensor._localize_active, task.noisy_torque,
              task.actuate_cascade, arm.rk4_step_varying, rng.uniform_once):
        assert f.targetoptions.get("_nrt") is False, f.py_func.__name__
    for f in (learner.learning_step, sensor._localize_active, rng.uniform_once):
        assert f.targetoptions.get("forceinline") is True, f.py_func.__name__
    for f in (learner.trial_steps, learner.choose_trial, learner.finish_trial, task.plant_step, task.act,
              task.actuate, task.advance, task.clip_velocities, task.outcome_with_stopping, task.outcome_at,
              task.standard_normal, sensor.encode_active, sensor._visual_active, network.forward_active,
              network.backprop, arm.rk4_step, arm.accelerations, rng.uniform, rng.uniform_range):
        assert f.targetoptions.get("inline") == "always", f.py_func.__name__


def test_what_only_compiled_code_calls_has_no_python_wrapper():
    """The cold compile lowers no code it never runs: the kernels only compiled code calls
    have no CPython wrapper (Python calls them through a ``compiled`` twin), no core
    function has a C-callable (first-class function) wrapper, and the hot loop, which
    Python calls, keeps its CPython wrapper."""
    import numba

    from handreach.core import (
        arm,
        env_step,
        learner,
        metrics,
        network,
        rng,
        rollout,
        sensor,
        task,
    )

    for f in (learner.learning_step, sensor._localize_active, task.noisy_torque, task.actuate_cascade,
              arm.rk4_step_varying, rng.uniform_once):
        assert f.targetoptions.get("no_cpython_wrapper") is True, f.py_func.__name__
    assert not learner.trials.targetoptions.get("no_cpython_wrapper")
    dispatchers = [f for m in (arm, env_step, learner, metrics, network, rng, rollout, sensor, task)
                   for f in vars(m).values() if isinstance(f, numba.core.registry.CPUDispatcher)]
    assert len(dispatchers) > 50
    for f in dispatchers:
        assert f.targetoptions.get("no_cfunc_wrapper") is True, f.py_func.__name__


def test_the_learning_loop_compiles_one_specialisation_of_each_kernel(tmp_path):
    """The cold compile of ``handreach train`` stays small: each function the learning
    loop compiles on its own is compiled for one type signature (a constant argument
    would add a literal specialisation, a second compile of the same code)."""
    code = """
import numpy as np
from handreach.config import Config
from handreach.core import arm, learner, network, sensor, task, rng as rng_core
cfg = Config(); hp, p = cfg.params(), cfg.arm_params()
rng = rng_core.seed_state(0)
w_in, w_out = network.init_weights(65, cfg.learner.hidden, cfg.learner.init_range, rng)
ls = learner.initial_learner_state(cfg.learner.n_max_start, cfg.curriculum.radius_start)
learner.run_trials(2, w_in, w_out, ls, rng, hp, p, np.zeros(learner.N_STATS))
for f in (learner.trials, learner.learning_step, sensor._localize_active, task.noisy_torque, task.actuate_cascade,
          arm.rk4_step_varying, rng_core.uniform_once):
    print(f.py_func.__name__, len(f.signatures))
"""
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path)),
                         capture_output=True, text=True, check=True).stdout.split()
    counts = dict(zip(out[::2], map(int, out[1::2])))
    assert counts == dict.fromkeys(counts, 1), counts


def test_no_compiled_function_assigns_an_array_to_a_slice():
    """numba checks the shapes of an array assigned to a slice (``a[1:-1] = b``, ``a[i, :] = b``)
    and compiles the mismatch's error message with it: unicode formatting, ~3 s of CPU in the
    first function of a cold compile that has one (the evaluation's rollout and peak finder
    had them: benchmarks/README.md, "first_compiles.py"). The compiled code copies element by
    element; a constant assigned to a slice checks no shape."""
    import ast
    offenders = []
    for pattern in compile_core.KERNEL_MODULES:
        for path in sorted(compile_core.PACKAGE.glob(pattern)):
            for function in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if not (isinstance(function, ast.FunctionDef) and function.decorator_list):
                    continue
                for node in ast.walk(function):
                    if isinstance(node, ast.Assign):
                        targets = node.targets
                    elif isinstance(node, ast.AugAssign):
                        targets = [node.target]
                    else:
                        continue
                    sliced = any(isinstance(part, ast.Slice) for target in targets for sub in ast.walk(target)
                                 if isinstance(sub, ast.Subscript) for part in ast.walk(sub.slice))
                    if sliced and not isinstance(node.value, ast.Constant):
                        offenders.append(f"{path.relative_to(compile_core.PACKAGE)}:{node.lineno} ({function.name})")
    assert offenders == [], offenders
