"""A differentiable float64 torch copy of one physical step of the core, batched over reaches.

It mirrors, operation for operation where it matters, ``core.arm`` (the two-link
dynamics and RK4), ``core.task.actuate`` (the first-order actuator lag, or with
actuator.activation_time_constant > 0 the second-order actuator, ``core.task.actuate_cascade``:
each exact for a command held over the step, sampled at the RK4 stage times), the
joint-speed clip, ``core.task.action_torque`` and ``core.sensor.encode_inputs`` (visual cells
or oracle coordinates, localised joint angles and speeds, and the actuator's torques on the
joints when [actuator] is seen), and [noise]'s motor noise given its draws (``noisy_torque``).
Effort cost and the trial's outcome are not here: the trainer has its own loss, and the
reaches it is judged by are run by the core.

Shapes: states (B, 4) = (theta1, theta2, dtheta1, dtheta2); torques, commands,
actions, hands and targets (B, 2); the actuator's state ``applied`` (B, ``n_applied``): its
torques on the joints, then, for the second-order actuator, its two activations (the core's
``applied[:N_ACTUATOR]``). Everything is torch.float64.
"""
from __future__ import annotations

import math

import torch

from ..core import sensor as sensor_core
from ..errors import HandreachError

DTYPE = torch.float64


def _cascade_coefficients(s: float, ta: float, tm: float):
    """(exp(-s / ta), exp(-s / tm), g(s)) of ``core.task.lag_cascade``, in its form, for ta > 0:
    g(s) = ta / (ta - tm) (exp(-s / ta) - exp(-s / tm)) written as ta / |ta - tm|
    exp(-s / max(ta, tm)) (1 - exp(-s |ta - tm| / (ta tm))), and its limit (s / tm) exp(-s / tm)
    for equal constants; tm = 0 (no force stage): (exp(-s / ta), nan, nan), unread."""
    e_act = math.exp(-s / ta)
    if tm <= 0.0:
        return e_act, math.nan, math.nan
    e_force = math.exp(-s / tm)
    if ta == tm:
        g = s / tm * e_force
    else:
        g = ta / abs(ta - tm) * (e_act if ta > tm else e_force) * -math.expm1(-s * abs(ta - tm) / (ta * tm))
    return e_act, e_force, g


class TorchPlant:
    """The arm, actuator, speed clip and sensor of a ``Config``, at step ``dt`` [s]."""

    def __init__(self, config, dt: float):
        self.p = config.arm_params()
        tp = config.task_params()
        self.sp = tp.sensor
        self.dt = float(dt)
        self.velocity_limit = float(tp.velocity_limit)
        self.touch_size = float(tp.touch_size)
        ap = config.params().actuator
        self.time_constant = float(ap.time_constant)
        self.activation_time_constant = float(ap.activation_time_constant)
        # The second-order actuator (``core.task.actuate_cascade``): its state is the torques,
        # then the activations; the first-order lag's (or none's) the torques alone.
        self.cascade = self.activation_time_constant > 0.0
        self.n_applied = 4 if self.cascade else 2
        if self.cascade:
            # The response's coefficients at the RK4 stage times dt / 2 and dt, each computed as
            # ``core.task.lag_cascade`` computes it (the same floats): (e_act, e_force, g).
            self._mid = _cascade_coefficients(0.5 * self.dt, self.activation_time_constant, self.time_constant)
            self._end = _cascade_coefficients(self.dt, self.activation_time_constant, self.time_constant)
        if config.stopping.seen:
            # its reaches run open-ended, with no dwell counted: there is no time held to feed it
            raise HandreachError("stopping.seen = true: the gradient controller's reaches count no dwell, so "
                                 "they cannot feed the time held; allowed: false")
        if config.task.clock_seen:
            # its reaches run for gradient.horizon, not task.max_time, and its own clock is gradient.clock
            raise HandreachError("task.clock_seen = true: the gradient controller's plant does not code the "
                                 "trial's clock (its reaches run for gradient.horizon; its time input is "
                                 "gradient.clock); allowed: false")
        self.tau_max = torch.tensor([self.p.tau_max1, self.p.tau_max2], dtype=DTYPE)
        # [noise]: drawn in training rollouts as the paper's learner draws it (core.task.noisy_torque)
        self.signal_dependent = float(config.noise.signal_dependent)
        self.constant_noise = float(config.noise.constant)
        self.noisy = self.signal_dependent > 0.0 or self.constant_noise > 0.0
        self.n_inputs = sensor_core.n_inputs(self.sp)

    # ---- arm ---------------------------------------------------------------------
    def accelerations(self, th2, w1, w2, tau1, tau2):
        """``core.arm.accelerations``: (ddtheta1, ddtheta2) from the equations of motion."""
        p = self.p
        k = p.m2 * p.l1 * p.s2
        c = torch.cos(th2)
        m11 = p.i1 + p.i2 + p.m2 * p.l1 * p.l1 + 2.0 * k * c
        m12 = p.i2 + k * c
        m22 = p.i2
        s_phi = -torch.sin(th2)
        dphi = -w2
        h = k * s_phi
        r1 = tau1 + h * (2.0 * w1 * dphi + dphi * dphi) - p.b1 * w1
        r2 = -tau2 - h * w1 * w1 - p.b2 * dphi
        det = m11 * m22 - m12 * m12
        return (m22 * r1 - m12 * r2) / det, -((m11 * r2 - m12 * r1) / det)

    def rk4(self, state, tau_start, tau_mid, tau_end):
        """``core.arm.rk4_step_varying``: one RK4 step under torques (B, 2) at the stage times."""
        dt = self.dt
        th1, th2, w1, w2 = state.unbind(-1)
        a1, b1 = self.accelerations(th2, w1, w2, tau_start[:, 0], tau_start[:, 1])
        k1 = (w1, w2, a1, b1)
        h = 0.5 * dt
        a2, b2 = self.accelerations(th2 + h * k1[1], w1 + h * k1[2], w2 + h * k1[3], tau_mid[:, 0], tau_mid[:, 1])
        k2 = (w1 + h * k1[2], w2 + h * k1[3], a2, b2)
        a3, b3 = self.accelerations(th2 + h * k2[1], w1 + h * k2[2], w2 + h * k2[3], tau_mid[:, 0], tau_mid[:, 1])
        k3 = (w1 + h * k2[2], w2 + h * k2[3], a3, b3)
        a4, b4 = self.accelerations(th2 + dt * k3[1], w1 + dt * k3[2], w2 + dt * k3[3], tau_end[:, 0], tau_end[:, 1])
        k4 = (w1 + dt * k3[2], w2 + dt * k3[3], a4, b4)
        sixth = dt / 6.0
        return torch.stack([th1 + sixth * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
                            th2 + sixth * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
                            w1 + sixth * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
                            w2 + sixth * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])], dim=-1)

    def rest(self, n: int):
        """(n, n_applied) the actuator at rest, as a reach starts (``core.task.start_reach``)."""
        return torch.zeros(n, self.n_applied, dtype=DTYPE)

    def step(self, state, applied, command):
        """``core.task.actuate``: the command (B, 2) [N m] held for dt through the actuator
        (``applied``, its state (B, n_applied)), RK4, then the joint speeds clipped.
        Returns (state, applied) after the step; without an actuator ``applied`` is the command."""
        if self.cascade:
            new, applied = self._cascade_step(state, applied, command)
        elif self.time_constant <= 0.0:
            new = self.rk4(state, command, command, command)
            applied = command
        else:
            e_mid = math.exp(-0.5 * self.dt / self.time_constant)
            e_end = math.exp(-self.dt / self.time_constant)
            d = applied - command
            end = command + d * e_end
            new = self.rk4(state, applied, command + d * e_mid, end)
            applied = end
        v = self.velocity_limit
        if math.isinf(v):
            return new, applied
        return torch.cat([new[:, :2], new[:, 2:].clamp(-v, v)], dim=-1), applied

    def _cascade_step(self, state, applied, command):
        """``core.task.actuate_cascade`` before its clip: the cascade's exact response
        (``core.task.lag_cascade``) at the RK4 stage times, the RK4 step under it.
        Returns (the RK4 result, the actuator's state (torques, activations) at dt)."""
        torque, activation = applied[:, :2], applied[:, 2:]
        mid, _ = self._lag_cascade(torque, activation, command, self._mid)
        end, activation = self._lag_cascade(torque, activation, command, self._end)
        return self.rk4(state, torque, mid, end), torch.cat([end, activation], dim=-1)

    def _lag_cascade(self, torque, activation, command, coefficients):
        """``core.task.lag_cascade``'s (torque, activation) a time s after (torque, activation)
        under the command held, its coefficients at s given (``_cascade_coefficients``)."""
        e_act, e_force, g = coefficients
        e = activation - command
        if self.time_constant <= 0.0:   # no force stage: the torque is the activation
            a = command + e * e_act
            return a, a
        return command + (torque - command) * e_force + e * g, command + e * e_act

    def noisy_torque(self, torque, xi):
        """``core.task.noisy_torque`` with its N(0, 1) draws ``xi`` (B, 2) given: tau + sd xi,
        sd = sqrt((signal_dependent tau)^2 + (constant tau_max)^2), the motor noise of Harris &
        Wolpert (1998) plus a floor. Without the floor, sd is written signal_dependent |tau|, the
        same number, so that its gradient at tau = 0 is 0 and not sqrt's 0 / 0."""
        if self.constant_noise > 0.0:
            sd = torch.sqrt((self.signal_dependent * torque) ** 2 + (self.constant_noise * self.tau_max) ** 2)
        else:
            sd = self.signal_dependent * torque.abs()
        return torque + sd * xi

    def action_torque(self, action):
        """``core.task.action_torque``: actions (B, 2) in [-1, 1] onto +-tau_max [N m]."""
        return action.clamp(-1.0, 1.0) * self.tau_max

    # ---- kinematics ------------------------------------------------------------------
    def hand(self, state):
        """``core.arm.hand_position`` (B, 2) [m]."""
        p = self.p
        th1, th2 = state[:, 0], state[:, 1]
        return torch.stack([p.base_x + p.l1 * torch.cos(th1) + p.l2 * torch.cos(th1 - th2),
                            p.base_y + p.l1 * torch.sin(th1) + p.l2 * torch.sin(th1 - th2)], dim=-1)

    def hand_velocity(self, state):
        """``core.arm.hand_velocity`` (B, 2) [m/s]."""
        p = self.p
        th1, th2, w1, w2 = state.unbind(-1)
        d12 = w1 - w2
        return torch.stack([-p.l1 * torch.sin(th1) * w1 - p.l2 * torch.sin(th1 - th2) * d12,
                            p.l1 * torch.cos(th1) * w1 + p.l2 * torch.cos(th1 - th2) * d12], dim=-1)

    # ---- sensor --------------------------------------------------------------------
    def _localize(self, value, low, high):
        """``core.sensor.localize_into`` for (B,) values: (B, N_LOCAL)."""
        n = sensor_core.N_LOCAL
        spacing = (high - low) / (n - 1)
        v = value.clamp(low, high)
        centres = low + torch.arange(n, dtype=DTYPE) * spacing
        d = (v[:, None] - centres) / spacing
        if self.sp.localization == sensor_core.TRIANGLE:
            return (1.0 - d.abs()).clamp(min=0.0)
        return torch.exp(-0.5 * d * d)

    def _visual(self, hand, target):
        """``core.sensor.visual_cells``: (B, n * n), index ix * n + iy."""
        sp = self.sp
        n, cell = sp.n_cells, sp.cell_size
        half = 0.5 * sp.object_size
        lo = torch.arange(n, dtype=DTYPE) * cell
        hi = lo + cell

        def overlap(c):   # (B,) centres -> (B, n) overlaps with the cells along one axis
            return (torch.minimum(hi, c[:, None] + half) - torch.maximum(lo, c[:, None] - half)).clamp(min=0.0)

        covered = (overlap(hand[:, 0])[:, :, None] * overlap(hand[:, 1])[:, None, :]
                   + overlap(target[:, 0])[:, :, None] * overlap(target[:, 1])[:, None, :])
        return (covered / (cell * cell)).clamp(max=1.0).reshape(len(hand), n * n)

    def inputs(self, state, target, applied=None):
        """``core.sensor.encode_inputs``: the network inputs (B, n_inputs) for states (B, 4),
        targets (B, 2) [m] and the actuator's state (B, n_applied) (default: at rest), of which
        its torques on the joints [N m], the first two columns, are seen with [actuator] seen:
        the second-order actuator's activations are not, as in the core."""
        sp = self.sp
        hand = self.hand(state)
        if sp.input_mode == sensor_core.VISUAL:
            parts = [self._visual(hand, target)]
        else:
            f = sp.field_size
            parts = [self._localize(hand[:, 0], 0.0, f), self._localize(hand[:, 1], 0.0, f),
                     self._localize(target[:, 0], 0.0, f), self._localize(target[:, 1], 0.0, f)]
        v = sp.velocity_range
        parts += [self._localize(state[:, 0], sensor_core.ANGLE_LOW, sensor_core.ANGLE_HIGH),
                  self._localize(state[:, 1], sensor_core.ANGLE_LOW, sensor_core.ANGLE_HIGH),
                  self._localize(state[:, 2], -v, v), self._localize(state[:, 3], -v, v)]
        if sp.torque_input:
            if applied is None:
                applied = torch.zeros_like(target)
            parts += [self._localize(applied[:, 0], -sp.torque_range1, sp.torque_range1),
                      self._localize(applied[:, 1], -sp.torque_range2, sp.torque_range2)]
        return torch.cat(parts, dim=-1)
