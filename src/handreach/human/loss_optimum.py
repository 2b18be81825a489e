"""The open-loop optimum of the gradient controller's own loss, through its own plant, per pair.

The controller of ``handreach.gradient.controller`` is trained by backprop through the torch
copy of the arm on a MotorNet-style loss (its module docstring). Here the same loss is
minimised over an open-loop action sequence instead of a policy's weights:

    minimise   L(a_0 .. a_{T-1}) = exactly ``controller.loss_terms`` for a batch of one pair,
                                    weighted as ``controller._train`` weights them
    over       a_t in [-1, 1]^2    (the controller's action; torque = a_t * tau_max,
                                    ``core.task.action_torque``), T = step_count(horizon, dt)
    with       the hold (position weighted position + hold_position, and hold_speed) from step
               horizon - hold, or under gradient.fitts_slope from the pair's own time
               (``Problem.hold_start``: ``controller.fitts_hold_from`` of its start-to-target distance)
    subject to x_{t+1} = the plant's step (``TorchPlant.step`` = ``core.task.actuate``: the
               first-order actuator lag, or the second-order actuator (activation then force,
               ``core.task.actuate_cascade``), sampled at the RK4 stage times, RK4, the joint-speed
               clip where the config clips), x_0 at rest at the pair's start, the actuator at rest.

Every term in the same units and normalisation as the torch loss (means over the T steps;
hold_speed a mean over the hold's steps), so ``result.loss`` and the learner's loss on the
same pair (``learner_rollout``) are directly comparable: a learner cannot do better than the
global optimum on any pair, because its closed-loop rollout is one open-loop sequence.

Direct multiple shooting (the states are variables, each step an equality constraint), the
symbolic arm of ``human.symbolic``, IPOPT through CasADi with its exact Hessian. IPOPT finds a
local optimum; ``solve_pair`` starts it from zero actions and, when given, from the learner's
own actions, and keeps the better. Each solution is re-simulated by the core
(``trajectory.simulate_commands``: ``core.task.actuate``) under the same commands, and
``resim_error`` is the largest difference from the solver's states (tests: below 1e-9; about
1e-8 where an action presses against +-1, IPOPT's bounds being relaxed by 1e-8: the loss is
always that of the clipped actions' own rollout).

Under [noise] (``noise.signal_dependent`` k or ``noise.constant`` c > 0, with gradient.distance =
'squared'), the loss minimised is its expectation over the motor noise to first order, Harris &
Wolpert's (1998) minimum endpoint variance: the mean trajectory is the noise-free step's, the
state covariance propagates along it (Sigma_0 = 0, Sigma_{t+1} = A_t Sigma_t A_t^T + G_t S_t G_t^T,
``Problem.covariance_step``: A and G the step's Jacobians in the state and the commanded torque,
S_t the noise's variances of ``TorchPlant.noisy_torque`` at the commanded torque), and
E|h - target|^2 = |h(mean) - target|^2 + tr(Hp Sigma Hp^T), E|v|^2 likewise for hold_speed's
finite-difference velocity with the steps' cross-covariance (``Problem.variance_function``).
First order: the mean's own shift under noise (O(sd^2) times the mean's distance from the target)
and the O(sd^4) rest are neglected. Effort and torque change are of the commanded actions, not
noisy; the joint-limit term is charged on the mean trajectory only. The covariances (their lower
triangles) are solver variables, each step's propagation a constraint, as the states are.
``expected_loss_terms`` scores any open-loop sequence so. Refused under noise: the linear distance
(E|d| has no closed form), gradient.hand_jerk > 0 (not built), and the torch loss of one
noise-free rollout (``torch_loss_terms``), which is not the expectation.

``measure`` scores the optimum's reach by the movement rule (``analysis.metrics``, 'human_like')
twice: 'trial', the way the project measures the gradient controller (``rl.baseline_folder
.reach_pairs``: the actions replayed through the environment at the evaluation step, the trial
ending on the task's touch below the speed limit, or its dwell; action 0 after the horizon), and
'horizon', the whole open-ended horizon the loss is computed over.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields

import numpy as np

from ..analysis.evaluation import reach_row
from ..config import Config
from ..core import arm as arm_core
from ..core import task as task_core
from ..errors import HandreachError
from . import symbolic
from .trajectory import simulate_commands

TERMS = ("position", "effort", "torque_change", "joint_limit", "hand_jerk", "hold_speed")
EPS = 1e-12   # inside the distance's square root, as loss_terms has it
CM = 100.0    # the solver's distance variables are in cm (better scaled than m)
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")   # IPOPT's return statuses of a solution


def _controller():
    try:
        from ..gradient import controller
    except ImportError as exc:   # torch missing
        raise HandreachError(f"the gradient controller's loss needs torch ({exc}); pip install 'handreach[sb3]'") \
            from None
    return controller


@dataclass(frozen=True)
class Problem:
    """The loss of ``settings`` (``controller.Settings``) on the plant of ``config``, at its step.
    ``hold_from``: the step at which the hold begins, horizon - hold; under gradient.fitts_slope
    each pair's hold begins at its own step (``hold_start``), at most this one."""
    config: Config
    settings: object
    dt: float
    n_steps: int
    hold_steps: int
    hold_from: int

    @classmethod
    def of(cls, config: Config, settings) -> "Problem":
        if config.noise.signal_dependent > 0 or config.noise.constant > 0:
            # the first-order expectation (``covariance_step``) is closed-form for the squared distance
            # only: E|d| of a Gaussian d has none; the jerk's covariance of three steps is not built
            if settings.distance != "squared":
                raise HandreachError(f"[noise] on with gradient.distance = {settings.distance!r}: the expected "
                                     "loss has no closed form; allowed: gradient.distance = 'squared'")
            if settings.hand_jerk > 0:
                raise HandreachError(f"[noise] on with gradient.hand_jerk = {settings.hand_jerk:g}: its expected "
                                     "value is not built; allowed: gradient.hand_jerk = 0")
        dt = float(settings.dt or config.task.eval_dt)
        n_steps = task_core.step_count(settings.horizon, dt)
        hold_steps = int(round(settings.hold / dt))
        return cls(config, settings, dt, n_steps, hold_steps, n_steps - min(hold_steps, n_steps))

    @property
    def weights(self) -> dict:
        """Each term's weight, as ``controller._train`` sums them (position carries its own)."""
        s = self.settings
        return dict(position=1.0, effort=s.effort, torque_change=s.torque_change, joint_limit=s.joint_limit,
                    hand_jerk=s.hand_jerk, hold_speed=s.hold_speed)

    @property
    def own_time(self) -> bool:
        """gradient.fitts_slope > 0: each pair's hold begins at its own time (``hold_start``)."""
        return self.settings.fitts_slope > 0

    @property
    def active(self) -> tuple:
        """The terms ``loss_terms`` computes for these settings (under an own time, hold_speed
        whenever its weight is on: 0 where a pair's hold is empty)."""
        s = self.settings
        hold_speed = s.hold_speed > 0 and (self.own_time or self.hold_steps > 0)
        return tuple(k for k in TERMS if not ((k == "hand_jerk" and s.hand_jerk <= 0)
                                             or (k == "hold_speed" and not hold_speed)))

    def hold_start(self, pair=None) -> int:
        """The step at which the pair's hold begins: ``hold_from`` (horizon - hold), or under
        gradient.fitts_slope the pair's own, ``controller.fitts_hold_from`` (T = fitts_intercept +
        fitts_slope * log2(1 + D / W) in steps of dt, at most ``hold_from``) of the distance D from
        the hand of the pair's start state to its target, as ``loss_terms`` takes it from hands[0]."""
        if not self.own_time:
            return self.hold_from
        if pair is None:
            raise HandreachError("gradient.fitts_slope > 0: each pair's hold begins at its own time; "
                                 "allowed: the hold's start of a given pair")
        c = _controller()   # a one-line error where torch is missing
        import torch
        plant = c.TorchPlant(self.config, self.dt)
        pair = np.asarray(pair, float)
        state = torch.tensor(self.start_state(pair)[None, :4], dtype=c.DTYPE)
        target = torch.tensor(pair[None, 2:], dtype=c.DTYPE)
        distance = torch.sqrt(((plant.hand(state) - target) ** 2).sum(-1))
        return int(c.fitts_hold_from(plant, self.settings, distance)[0])

    def position_weights(self, pair=None) -> np.ndarray:
        """(T,) w_t: position, plus hold_position from the pair's hold start (``hold_start``: the
        last ``hold`` s, or under gradient.fitts_slope from the pair's own time), as loss_terms."""
        return self._position_weights(self.hold_start(pair))

    def _position_weights(self, hold_from: int) -> np.ndarray:
        """``position_weights`` of a hold that begins at step ``hold_from``."""
        w = np.full(self.n_steps, float(self.settings.position))
        if self.own_time or self.hold_steps > 0:
            w[hold_from:] += float(self.settings.hold_position)
        return w

    @property
    def time_constant(self) -> float:
        return float(self.config.params().actuator.time_constant)

    @property
    def activation_time_constant(self) -> float:
        return float(self.config.params().actuator.activation_time_constant)

    @property
    def nx(self) -> int:
        """The arm's 4 floats, then the actuator's state as the core keeps it: its two torques
        (the first-order lag), then its two activations (the second-order actuator)."""
        return 8 if self.activation_time_constant > 0 else 6 if self.time_constant > 0 else 4

    def start_state(self, pair) -> np.ndarray:
        """(nx,) at rest with the hand at the pair's start, the actuator at rest."""
        th = arm_core.joint_angles(float(pair[0]), float(pair[1]), self.config.arm_params())
        if np.isnan(th).any():
            raise HandreachError(f"start {tuple(pair[:2])}: out of the arm's reach")
        return np.r_[th, np.zeros(self.nx - 2)]

    # ---- the symbolic plant and loss ---------------------------------------------------
    def step_function(self):
        """CasADi Function (x (nx), action (2)) -> x after one step of dt."""
        ca = symbolic.casadi()
        p = self.config.arm_params()
        pv = type(p)(*(float(v) for v in p))
        tau_max = ca.DM([p.tau_max1, p.tau_max2])
        x = ca.SX.sym("x", self.nx)
        a = ca.SX.sym("a", 2)

        def f(xx, uu):
            a1, a2 = symbolic.accelerations(xx[1], xx[2], xx[3], uu[0], uu[1], pv)
            return ca.vertcat(xx[2], xx[3], a1, a2)

        command = a * tau_max
        if self.activation_time_constant > 0:
            new = symbolic.cascade_interval(f, x, command, self.dt, 1, self.activation_time_constant,
                                            self.time_constant)
        elif self.time_constant > 0:
            new = symbolic.lagged_interval(f, x, command, self.dt, 1, self.time_constant)
        else:
            new = symbolic.rk4_interval(f, x, command, self.dt, 1)
        v = float(self.config.task_params().velocity_limit)
        if math.isfinite(v):   # the core clips the joint speeds after the step (not smooth there)
            new = ca.vertcat(new[:2], ca.fmin(ca.fmax(new[2:4], -v), v), new[4:])
        return ca.Function("step", [x, a], [new])

    @property
    def noisy(self) -> bool:
        """[noise] on: the loss is its first-order expectation under the motor noise (``covariance_step``)."""
        return self.config.noise.signal_dependent > 0 or self.config.noise.constant > 0

    @property
    def n_cov(self) -> int:
        """The state covariance's free entries, its lower triangle (row by row)."""
        return self.nx * (self.nx + 1) // 2

    def _unvech(self, v):
        """The symmetric (nx, nx) matrix of its lower triangle ``v`` (n_cov): a covariance kept by its
        free entries only, so that the solver's constraints on it are independent."""
        ca = symbolic.casadi()
        m = ca.SX(self.nx, self.nx)
        k = 0
        for i in range(self.nx):
            for j in range(i + 1):
                m[i, j] = v[k]
                m[j, i] = v[k]
                k += 1
        return m

    def _vech(self, m):
        """The lower triangle (n_cov) of a symmetric (nx, nx) matrix, ``_unvech``'s order (np.tril_indices')."""
        ca = symbolic.casadi()
        return ca.vertcat(*[m[i, j] for i in range(self.nx) for j in range(i + 1)])

    def covariance_step(self):
        """CasADi Function (x (nx), action (2), Sigma (n_cov, lower triangle)) -> (Sigma after the step,
        A = d step / d x): the linearised propagation of [noise]'s motor noise (Harris & Wolpert 1998),
        Sigma' = A Sigma A^T + G S G^T along the mean (noise-free) trajectory, G = d step / d command
        (= d step / d action / tau_max: the noise adds to the commanded torque a tau_max before the
        actuator, ``TorchPlant.noisy_torque``) and S = diag(sd^2), sd^2 = (k a tau_max)^2 + (c tau_max)^2
        of the commanded torque, as ``noisy_torque`` draws it. The step is ``step_function``'s."""
        ca = symbolic.casadi()
        p = self.config.arm_params()
        tau_max = np.array([p.tau_max1, p.tau_max2], float)
        k, c = float(self.config.noise.signal_dependent), float(self.config.noise.constant)
        x = ca.SX.sym("x", self.nx)
        a = ca.SX.sym("a", 2)
        v = ca.SX.sym("sigma", self.n_cov)
        new = self.step_function()(x, a)
        jx = ca.jacobian(new, x)
        g = ca.jacobian(new, a) @ ca.diag(ca.DM(1.0 / tau_max))
        sd2 = (k * a * ca.DM(tau_max)) ** 2 + (c * ca.DM(tau_max)) ** 2
        sigma = self._unvech(v)
        out = jx @ sigma @ jx.T + g @ ca.diag(sd2) @ g.T
        return ca.Function("covariance_step", [x, a, v], [self._vech(out), jx])

    def variance_function(self, pair):
        """CasADi Function (X (nx, T+1), A (2, T), P (n_cov, T): Sigma_1 .. Sigma_T) -> the variance
        parts of the expected position and hold_speed terms, unweighted and normalised as
        ``terms_function``'s (to first order, E|h - target|^2 = |h(mean) - target|^2 + tr(Hp Sigma Hp^T),
        Hp = d hand / d state). hold_speed's velocity is the loss's finite difference (h_{t+1} - h_t) / dt,
        so its covariance is Hp' Sigma' Hp'^T + Hp Sigma Hp^T - Hp' A_t Sigma Hp^T - (its transpose): the
        noise of step t is independent of x_t, so Cov(x_{t+1}, x_t) = A_t Sigma_t, exact to first order."""
        ca = symbolic.casadi()
        pair = np.asarray(pair, float)
        dt, n, nx = self.dt, self.n_steps, self.nx
        hold_from = self.hold_start(pair)
        p = self.config.arm_params()
        pv = type(p)(*(float(v) for v in p))
        X = ca.SX.sym("X", nx, n + 1)
        A = ca.SX.sym("A", 2, n)
        P = ca.SX.sym("P", self.n_cov, n)
        x = ca.SX.sym("x", nx)
        hand = ca.vertcat(*symbolic.hand_position(x[0], x[1], pv))
        jac_hand = ca.Function("jac_hand", [x], [ca.jacobian(hand, x)])
        cov = self.covariance_step()
        sig = [ca.SX.zeros(nx, nx)] + [self._unvech(P[:, t]) for t in range(n)]
        hp = [jac_hand(X[:, t]) for t in range(n + 1)]
        w = self._position_weights(hold_from)
        position = sum(float(w[t]) * ca.trace(hp[t + 1] @ sig[t + 1] @ hp[t + 1].T) for t in range(n) if w[t] != 0)
        out = dict(position_variance=position / n if not isinstance(position, int) else ca.SX(0))
        if "hold_speed" in self.active:
            total = ca.SX(0)
            for t in range(hold_from, n):
                jx = cov(X[:, t], A[:, t], ca.SX.zeros(self.n_cov))[1]
                cross = hp[t + 1] @ jx @ sig[t] @ hp[t].T
                total = total + ca.trace(hp[t + 1] @ sig[t + 1] @ hp[t + 1].T + hp[t] @ sig[t] @ hp[t].T
                                         - cross - cross.T)
            out["hold_speed_variance"] = total / dt ** 2 / max(n - hold_from, 1)
        names = list(out)
        return ca.Function("variances", [X, A, P], [out[k] for k in names], ["X", "A", "P"], names)

    def covariances(self, pair, actions, states=None) -> np.ndarray:
        """(T+1, nx, nx) the state covariances Sigma_0 = 0 .. Sigma_T of an action sequence (T, 2)
        along its noise-free rollout (``covariance_step``); ``states``: that rollout where the
        caller has it (``rollout``'s), so that it is not simulated twice."""
        xs = self.rollout(pair, actions) if states is None else states
        cov = self.covariance_step()
        v = np.zeros(self.n_cov)
        out = [np.zeros((self.nx, self.nx))]
        rows, cols = np.tril_indices(self.nx)
        for t, a in enumerate(np.asarray(actions, float)):
            v = np.array(cov(xs[t], a, v)[0]).ravel()
            m = np.zeros((self.nx, self.nx))
            m[rows, cols] = v
            m[cols, rows] = v
            out.append(m)
        return np.array(out)

    def terms_function(self, pair):
        """CasADi Function (X (nx, T+1), A (2, T)) -> the unweighted terms of ``active`` on the
        pair (start x, y, target x, y), each as ``controller.loss_terms`` computes it for a batch
        of that pair alone (position with its weights over time; hold_speed the mean over the
        pair's hold steps, from ``hold_start``)."""
        ca = symbolic.casadi()
        pair = np.asarray(pair, float)
        if pair.shape != (4,):
            raise HandreachError(f"a pair of shape {pair.shape}: expected (4,), start x, y then target x, y")
        target = pair[2:]
        dt, n = self.dt, self.n_steps
        hold_from = self.hold_start(pair)
        p = self.config.arm_params()
        pv = type(p)(*(float(v) for v in p))
        X = ca.SX.sym("X", self.nx, n + 1)
        A = ca.SX.sym("A", 2, n)
        hx, hy = symbolic.hand_position(X[0, :], X[1, :], pv)
        H = ca.vertcat(hx, hy)                                                   # (2, T+1)
        gap2 = (hx[1:] - float(target[0])) ** 2 + (hy[1:] - float(target[1])) ** 2
        distance = ca.sqrt(gap2 + EPS) if self.settings.distance == "linear" else gap2
        w = self._position_weights(hold_from)   # the pair's hold start, found once above
        previous = ca.horzcat(ca.DM.zeros(2, 1), A[:, :-1])
        change = (A - previous) * (0.01 / dt)
        th = X[:2, 1:]
        beyond = ca.fmax(-th, 0.0) + ca.fmax(th - math.pi, 0.0)
        out = dict(position=ca.dot(ca.DM(w).T, distance) / n, effort=ca.sumsqr(A) / n,
                   torque_change=ca.sumsqr(change) / n, joint_limit=ca.sumsqr(beyond) / n)
        if "hand_jerk" in self.active:
            h = ca.horzcat(H[:, :1], H[:, :1], H)                                 # at rest before the reach
            jerk = (h[:, 3:] - 3.0 * h[:, 2:-1] + 3.0 * h[:, 1:-2] - h[:, :-3]) / dt ** 3
            out["hand_jerk"] = ca.sumsqr(jerk) / n
        if "hold_speed" in self.active:
            velocity = (H[:, 1:] - H[:, :-1])[:, hold_from:] / dt
            out["hold_speed"] = ca.sumsqr(velocity) / max(n - hold_from, 1)   # an empty hold: 0, as loss_terms
        names = list(self.active)
        return ca.Function("terms", [X, A], [out[k] for k in names], ["X", "A"], names)

    def rollout(self, pair, actions) -> np.ndarray:
        """(T+1, nx) states of the symbolic step under actions (T, 2), from rest at the start."""
        step = self.step_function()
        x = self.start_state(pair)
        xs = [x]
        for a in np.asarray(actions, float):
            x = np.array(step(x, a)).ravel()
            xs.append(x)
        return np.array(xs)

    def loss_terms(self, pair, actions) -> dict:
        """The terms (unweighted, as ``controller.loss_terms``) and 'loss' (weighted sum) of an
        action sequence (T, 2) on one pair, by the CasADi step and loss. Under [noise], the loss's
        first-order expectation (``expected_loss_terms``): position and hold_speed each the mean
        trajectory's plus its variance part, which is also given alone ('position_variance',
        'hold_speed_variance', unweighted)."""
        actions = np.asarray(actions, float)
        if actions.shape != (self.n_steps, 2):
            raise HandreachError(f"actions of shape {actions.shape}: expected ({self.n_steps}, 2)")
        xs = self.rollout(pair, actions)
        values = self.terms_function(pair)(X=xs.T, A=actions.T)
        terms = {k: float(values[k]) for k in self.active}
        if self.noisy:
            rows, cols = np.tril_indices(self.nx)
            sig = self.covariances(pair, actions, xs)
            var = self.variance_function(pair)(X=xs.T, A=actions.T, P=sig[1:, rows, cols].T)
            for name in ("position", "hold_speed"):
                if f"{name}_variance" in var.keys():
                    terms[f"{name}_variance"] = float(var[f"{name}_variance"])
                    terms[name] += terms[f"{name}_variance"]
        terms["loss"] = sum(self.weights[k] * terms[k] for k in self.active)
        return terms


def expected_loss_terms(problem: Problem, pair, actions) -> dict:
    """The loss of an open-loop action sequence (T, 2) on one pair under [noise]'s motor noise, to
    first order (``Problem.loss_terms``; without noise, the loss itself): the score of any open-loop
    sequence, an optimum's or a learner's replayed actions, in the units of ``solve``'s."""
    return problem.loss_terms(pair, np.clip(np.asarray(actions, float), -1.0, 1.0))


# ---- the learner's side (torch) ----------------------------------------------------------
def load_controller(run_dir, config: Config):
    """The trained policy of a gradient baseline folder (an MLP or a GRU, with its clock if it has
    one: ``controller.make_policy``; policy.npz's float32 weights in float64 torch), and the
    settings it was trained with (baseline.json)."""
    import json
    from pathlib import Path

    c = _controller()
    run_dir = Path(run_dir)
    try:
        record = json.loads((run_dir / "baseline.json").read_text(encoding="utf-8"))
        with np.load(run_dir / "policy.npz", allow_pickle=False) as data:
            weights = {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise HandreachError(f"{run_dir}: not a gradient controller's folder ({exc})") from None
    if record.get("algo") != c.ALGO:
        raise HandreachError(f"{run_dir}: algo {record.get('algo')!r}, expected {c.ALGO!r}")
    known = {f.name for f in fields(c.Settings)}
    settings = c.check_settings(c.Settings(**{k: v for k, v in record.get("settings", {}).items() if k in known}))
    plant = c.TorchPlant(config, float(settings.dt or config.task.eval_dt))
    policy = c.load_weights(c.make_policy(settings, plant), weights)
    return policy, settings


def torch_loss_terms(problem: Problem, pair, actions=None, policy=None) -> tuple[dict, np.ndarray]:
    """The torch loss (``controller.loss_terms``, weighted as ``_train``) on one pair, of an open-loop
    action sequence (T, 2) or of a policy's closed-loop rollout (``controller.simulate``).
    Returns (terms with 'loss', the actions (T, 2))."""
    if problem.noisy:
        # one noise-free rollout is not the expected loss the optimum minimises under [noise]
        raise HandreachError("[noise] on: the torch loss of one noise-free rollout is not the expected loss; "
                             "allowed: expected_loss_terms (open-loop actions), or noise off")
    import torch
    c = _controller()
    plant = c.TorchPlant(problem.config, problem.dt)
    pairs = np.asarray(pair, float).reshape(1, 4)
    target = torch.tensor(pairs[:, 2:], dtype=c.DTYPE)
    with torch.no_grad():
        if policy is not None:
            states, acts, hands = c.simulate(plant, policy, pairs, problem.config, problem.n_steps)
        else:
            fixed = iter(torch.tensor(np.asarray(actions, float), dtype=c.DTYPE)[:, None, :])
            states, acts, hands = c.simulate(plant, lambda _inputs: next(fixed), pairs, problem.config,
                                             problem.n_steps)
        terms = c.loss_terms(plant, problem.settings, states, acts, hands, target)
    out = {k: float(v) for k, v in terms.items()}
    out["loss"] = sum(problem.weights[k] * out[k] for k in terms)
    return out, acts[:, 0, :].numpy().copy()


# ---- the optimum ---------------------------------------------------------------------------
@dataclass
class Optimum:
    """One local optimum of the loss on one pair."""
    pair: np.ndarray
    start: str                      # 'zero' or 'learner': IPOPT's starting actions
    status: str                     # IPOPT's return status
    loss: float                     # the weighted loss, CasADi's (= torch's)
    terms: dict                     # unweighted terms
    actions: np.ndarray             # (T, 2)
    states: np.ndarray              # (T+1, nx) the solver's
    start_loss: float               # the loss of the starting actions
    iterations: int = 0
    solve_s: float = 0.0
    resim_error: float = float("nan")   # max |core re-simulation - solver states|
    others: list = field(default_factory=list)   # (start, status, loss) of the runs not kept

    @property
    def ok(self) -> bool:
        return self.status in CONVERGED


def solve(problem: Problem, pair, initial=None, start="zero", tol=1e-10, max_iter=3000) -> Optimum:
    """IPOPT from the actions ``initial`` (T, 2; default 0), states started on their rollout."""
    ca = symbolic.casadi()
    pair = np.asarray(pair, float)
    n, nx = problem.n_steps, problem.nx
    a0 = np.zeros((n, 2)) if initial is None else np.clip(np.asarray(initial, float), -1.0, 1.0)
    x_init = problem.rollout(pair, a0)
    X = ca.SX.sym("X", nx, n + 1)
    A = ca.SX.sym("A", 2, n)
    step = problem.step_function().map(n)
    values = problem.terms_function(pair)(X=X, A=A)
    loss = sum(problem.weights[k] * values[k] for k in problem.active if k != "position")
    # The distance term in epigraph form: d_t >= 0, d_t^2 >= |hand_t - target|^2 + EPS (d_t in cm), so that
    # sum w_t d_t / T is smooth (sqrt(r^2 + 1e-12) bends by 1e6 at the target); at the optimum
    # d_t equals loss_terms' distance wherever w_t > 0 (steps with w_t = 0 carry no d_t).
    # gradient.distance = 'squared' is smooth as it is: no epigraph, the squared distance summed.
    weights = problem.position_weights(pair)
    hand_steps = np.flatnonzero(weights > 0)
    p = problem.config.arm_params()
    pv = type(p)(*(float(v) for v in p))
    hx, hy = symbolic.hand_position(X[0, 1 + hand_steps], X[1, 1 + hand_steps], pv)
    r2 = (hx - float(pair[2])) ** 2 + (hy - float(pair[3])) ** 2
    squared = problem.settings.distance == "squared"
    on = hand_steps[:0] if squared else hand_steps     # the steps that carry an epigraph variable d_t
    D = ca.SX.sym("D", len(on))
    if squared:
        loss = loss + ca.dot(ca.DM(weights[hand_steps]), ca.vec(r2)) / n
        r2 = r2[:, :0]
    else:
        loss = loss + ca.dot(ca.DM(weights[on]), D) / (CM * n)
    x0 = problem.start_state(pair)
    # Under [noise], the state covariances Sigma_1 .. Sigma_T (lower triangles) are variables too,
    # each step's propagation an equality constraint, as the states are: the Jacobian and Hessian
    # stay banded in time (Sigma as nested expressions couples every step with every other).
    m = problem.n_cov if problem.noisy else 0
    P = ca.SX.sym("P", m, n if m else 0)
    cov_g = ca.SX(0, 1)
    if m:
        cov = problem.covariance_step().map(n)
        previous = ca.horzcat(ca.SX.zeros(m, 1), P[:, :-1])
        cov_g = ca.vec(P - cov(X[:, :-1], A, previous)[0])
        var = problem.variance_function(pair)(X=X, A=A, P=P)
        loss = loss + sum(problem.weights[k] * var[f"{k}_variance"] for k in ("position", "hold_speed")
                          if f"{k}_variance" in var.keys())
    g = ca.vertcat(ca.vec(X[:, 0] - ca.DM(x0)), ca.vec(X[:, 1:] - step(X[:, :-1], A)), cov_g,
                   D ** 2 - CM ** 2 * (ca.vec(r2) + EPS))
    n_eq = nx * (n + 1) + m * n
    w = ca.vertcat(ca.vec(X), ca.vec(A), ca.vec(P), D)
    nlp = ca.nlpsol("loss_optimum", "ipopt", dict(x=w, f=loss, g=g),
                    {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": tol,
                     "ipopt.max_iter": int(max_iter)})
    lbx = np.r_[np.full(nx * (n + 1), -np.inf), np.full(2 * n, -1.0), np.full(m * n, -np.inf), np.zeros(len(on))]
    ubx = np.r_[np.full(nx * (n + 1), np.inf), np.full(2 * n, 1.0), np.full(m * n, np.inf), np.full(len(on), np.inf)]
    lbg = np.r_[np.zeros(n_eq), np.zeros(len(on))]
    ubg = np.r_[np.zeros(n_eq), np.full(len(on), np.inf)]
    hand0 = np.array([arm_core.hand_position(xx[0], xx[1], p) for xx in x_init[1 + on]]).reshape(-1, 2)
    d_init = CM * np.sqrt(np.sum((hand0 - pair[2:]) ** 2, axis=1) + EPS) * (1.0 + 1e-6) if len(on) else np.zeros(0)
    t0 = time.perf_counter()
    rows, cols = np.tril_indices(nx)
    p_init = problem.covariances(pair, a0, x_init)[1:, rows, cols].T.ravel(order="F") if m else np.zeros(0)
    sol = nlp(x0=np.r_[x_init.ravel(), a0.ravel(), p_init, d_init], lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    solve_s = time.perf_counter() - t0
    stats = nlp.stats()
    wv = np.array(sol["x"]).ravel()
    states = wv[:nx * (n + 1)].reshape(n + 1, nx)
    actions = np.clip(wv[nx * (n + 1):nx * (n + 1) + 2 * n].reshape(n, 2), -1.0, 1.0)
    # The loss of the actions themselves (the states of their rollout, not the solver's nodes).
    terms_out = problem.loss_terms(pair, actions)
    loss_value = terms_out.pop("loss")
    start_terms = problem.loss_terms(pair, a0)
    opt = Optimum(pair=pair, start=start, status=str(stats.get("return_status")), loss=loss_value, terms=terms_out,
                  actions=actions, states=states, start_loss=start_terms["loss"],
                  iterations=int(stats.get("iter_count", 0)), solve_s=solve_s)
    opt.resim_error = float(np.max(np.abs(resimulate(problem, pair, actions)[0] - states[:, :nx])))
    return opt


def solve_pair(problem: Problem, pair, learner_actions=None, **kwargs) -> Optimum:
    """The better of IPOPT from zero actions and (when given) from the learner's actions:
    the lower loss among the runs that converged, or among all if none did."""
    runs = [solve(problem, pair, None, "zero", **kwargs)]
    if learner_actions is not None:
        runs.append(solve(problem, pair, learner_actions, "learner", **kwargs))
    pool = [r for r in runs if r.ok] or runs
    best = min(pool, key=lambda r: r.loss)
    best.others = [(r.start, r.status, r.loss) for r in runs if r is not best]
    return best


# ---- the core's re-simulation and the movement rule ------------------------------------------
def resimulate(problem: Problem, pair, actions):
    """(states (T+1, nx), applied (T+1, 2)) of the core's physical step (``core.task.actuate``,
    the config's actuator and velocity clip) under the commands actions * tau_max: the arm's
    state and the actuator's (torques, then activations for the second-order actuator), and the
    torques on the joints."""
    p = problem.config.arm_params()
    tau_max = np.array([p.tau_max1, p.tau_max2])
    commands = np.ascontiguousarray(np.clip(np.asarray(actions, float), -1.0, 1.0) * tau_max)
    ap = problem.config.params().actuator   # the config's own actuator, as the core's reaches run it
    x0 = problem.start_state(pair)
    states, actuator = simulate_commands(np.ascontiguousarray(x0[:4]), commands, problem.dt,
                                         problem.config.task_params(), ap, p, full=True)
    full = np.column_stack([states, actuator])[:, :problem.nx]
    return full, actuator[:, :2]


def replay_predictor(actions):
    """``predict(obs (n, k)) -> actions (n, 2)`` for ``rl.baseline_folder.reach_pairs``: the
    t-th call returns actions[t] (T, n, 2); after the horizon, 0."""
    actions = np.asarray(actions, float)
    count = [0]

    def predict(obs):
        k = count[0]
        count[0] += 1
        return actions[k] if k < len(actions) else np.zeros((len(obs), 2))
    return predict


def measure(problem: Problem, pairs, actions) -> list:
    """Per pair, {'trial': row, 'horizon': row} of ``analysis.evaluation.reach_row``'s metrics:
    'trial' the actions (T, n, 2) replayed through the environment as ``reach_pairs`` runs the
    gradient controller (ending on the task's trial end; action 0 after the horizon), 'horizon'
    the core's re-simulation over the whole open-ended horizon."""
    from ..analysis.reach import Reach
    from ..rl.baseline_folder import reach_pairs
    pairs = np.asarray(pairs, float).reshape(-1, 4)
    actions = np.asarray(actions, float).reshape(problem.n_steps, len(pairs), 2)
    trial = reach_pairs(replay_predictor(actions), problem.config, pairs, problem.dt)
    p = problem.config.arm_params()
    tau_max = np.array([p.tau_max1, p.tau_max2])
    out = []
    for i, pair in enumerate(pairs):
        states, _ = resimulate(problem, pair, actions[:, i])
        whole = Reach.from_states(pair[:2], pair[2:], problem.dt, "horizon", states[:, :4],
                                  actions[:, i] * tau_max, np.full(problem.n_steps, np.nan), p)
        out.append(dict(trial=reach_row(i, trial[i]), horizon=reach_row(i, whole)))
    return out


def human_like(row) -> bool:
    """The movement rule's flag of a reach row (a reached reach only, as evaluation counts it)."""
    return bool(row.get("human_like")) and row.get("outcome") in ("reached", "horizon")


__all__ = ["CONVERGED", "Problem", "Optimum", "solve", "solve_pair", "resimulate", "measure", "torch_loss_terms", "expected_loss_terms",
           "load_controller", "replay_predictor", "human_like", "TERMS"]
