"""The compiled learning step against the plain-numpy oracle (handreach.model.reference).

Both are fed the same starts, targets and random draws for 1,000 consecutive
steps from a partly trained network, so that trials end by reaching, by the
joint-limit penalty and by time, and N_max (eq. 4) changes along the way.

Two correct implementations differ in the last bits (sums in another order,
a linear solve against a hand-inverted 2x2), and the closed loop amplifies
such differences: the gain dV / dV_ideal divides by dV_ideal ~ 0.005, and a
partly trained network drives the arm bang-bang. The core against itself with
one weight changed by one ulp drifts by up to ~1e-8 over 1,000 steps. So:

- per step: after each step the oracle is handed the core's state, weights and
  learner state (each keeps its own memory of the previous step), and every
  step must agree to 1e-12;
- free running: the two run apart for 1,000 steps with identical outcomes at
  every step and agree to 1e-6.
"""
import numpy as np
import pytest

from handreach.model import arm, reference
from handreach.config import Config
from handreach.core import learner, network, task
from handreach.core import rng as rng_core
from handreach.core.learner import HAS_PREV, N_MAX

STEP_TOL = 1e-12
FREE_TOL = 1e-6
KEYS = ("state", "w_in", "w_out", "ls")
RNG = np.zeros(4, np.uint64)   # motor noise is off: never drawn from


def partly_trained(cfg, trials):
    hp, p = cfg.params(), cfg.arm_params()
    rng = rng_core.seed_state(11)
    w_in, w_out = network.init_weights(65, cfg.learner.hidden, cfg.learner.init_range, rng)
    ls = learner.initial_learner_state(cfg.learner.n_max_start, cfg.curriculum.radius_start)
    learner.run_trials(trials, w_in, w_out, ls, rng, hp, p, np.zeros(learner.N_STATS))
    return w_in, w_out, ls


def new_trial(g, p):
    """A target in the target range; the start at rest within 0.1 of it, joints inside (0, pi),
    or, one trial in four, the elbow heading fast toward its limit theta2 = 0."""
    tx, ty = g.uniform(0.03, 0.27, 2)
    if g.random() < 0.25:
        return tx, ty, np.array([g.uniform(0.8, 2.0), g.uniform(0.005, 0.02), 0.0, -np.pi])
    while True:
        th1, th2 = arm.joint_angles(tx + g.uniform(-0.1, 0.1), ty + g.uniform(-0.1, 0.1), p)
        if 0.0 < th1 < np.pi and 0.0 < th2 < np.pi:
            return tx, ty, np.array([th1, th2, 0.0, 0.0])


def run_both(cfg, n_steps, resync, tol):
    """Step core and oracle side by side; returns the trial outcome counts and the N_max values seen."""
    hp, p = cfg.params(), cfg.arm_params()
    w_in, w_out, ls = partly_trained(cfg, 3000)
    core = dict(w_in=w_in.copy(), w_out=w_out.copy(), ls=ls.copy(), state=np.zeros(4))
    ref = dict(w_in=w_in.copy(), w_out=w_out.copy(), ls=ls.copy(), state=np.zeros(4))
    buf = learner.make_buffers(65, cfg.learner.hidden)
    memory = reference.Memory()
    g = np.random.default_rng(2024)
    counts = np.zeros(4, int)
    n_max_seen = {ls[N_MAX]}

    def start():
        tx, ty, s0 = new_trial(g, p)
        core["state"][:] = s0
        ref["state"][:] = s0
        buf.flags[HAS_PREV] = 0
        memory.clear()
        return tx, ty

    tx, ty = start()
    steps = 0
    for i in range(n_steps):
        u1, u2 = g.random(2)
        got = learner.call_learning_step(core["state"], tx, ty, u1, u2, core["w_in"], core["w_out"],
                                    core["ls"], hp, p, buf, RNG)
        want = reference.learning_step(ref["state"], tx, ty, u1, u2, ref["w_in"], ref["w_out"],
                                       ref["ls"], hp, p, memory)
        assert got[0] == want[0], f"step {i}: outcome {got[0]} != {want[0]}"
        assert abs(got[1] - want[1]) <= tol, f"step {i}: amplitude"
        for key in KEYS:
            err = np.abs(core[key] - ref[key]).max()
            assert err <= tol, f"step {i}: {key} differs by {err:.3g}"
            if resync:
                ref[key][:] = core[key]
        steps += 1
        if got[0] != task.CONTINUE or steps == hp.task.max_steps:
            outcome = got[0] if got[0] != task.CONTINUE else task.TIMEOUT
            counts[outcome] += 1
            # Eq. (4) changes N_max, and so dV_ideal, for the following trials.
            learner.finish_trial(outcome, steps, core["ls"], hp)
            learner.finish_trial(outcome, steps, ref["ls"], hp)
            n_max_seen.add(core["ls"][N_MAX])
            tx, ty = start()
            steps = 0
    # The weights did move: this is not a comparison of two frozen networks.
    assert np.abs(core["w_out"] - w_out).max() > 1e-3
    return counts, n_max_seen


@pytest.mark.parametrize("rule, shape, clip", [("printed", "triangle", True), ("td", "triangle", True),
                                               ("printed", "gaussian", False), ("td", "gaussian", True)])
def test_every_step_matches_the_oracle(rule, shape, clip):
    cfg = (Config().replace("learner", actor_rule=rule, clip_value_signal=clip)
           .replace("task", localization=shape))
    counts, n_max_seen = run_both(cfg, 1000, resync=True, tol=STEP_TOL)
    assert counts[task.REACHED] >= 1 and counts[task.PENALTY] >= 1, counts
    assert len(n_max_seen) > 1


def test_free_running_oracle_stays_together():
    counts, _ = run_both(Config(), 1000, resync=False, tol=FREE_TOL)
    assert counts[task.REACHED] >= 1 and counts[task.PENALTY] >= 1, counts
