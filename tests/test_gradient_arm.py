"""The torch copy of the arm, actuator, speed clip and sensor against the core's own code."""
import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from handreach.config import Config  # noqa: E402
from handreach.core import arm as arm_core  # noqa: E402
from handreach.core import sensor as sensor_core  # noqa: E402
from handreach.core import task as task_core  # noqa: E402
from handreach.gradient.arm import DTYPE, TorchPlant  # noqa: E402

LAG = Config().replace("actuator", time_constant=0.04)
CASCADE = Config().replace("actuator", activation_time_constant=0.03, time_constant=0.04)   # 30 + 40 ms
CONFIGS = {"paper": Config(), "lag": LAG, "lag-unclipped": LAG.replace("task", velocity_clip=False),
           "lag-seen": LAG.replace("actuator", seen=True),
           "oracle-gaussian": Config().replace("sensor", input="oracle").replace("task", localization="gaussian"),
           # the second-order actuator: activation 30 ms then force 40 ms; the constants the other
           # way round; equal ones (the limit's branch); close ones (the form that keeps their
           # digits); no force stage (the torque is the activation); seen; unclipped
           "cascade": CASCADE,
           "cascade-reversed": CASCADE.replace("actuator", activation_time_constant=0.04, time_constant=0.03),
           "cascade-equal": CASCADE.replace("actuator", time_constant=0.03),
           "cascade-close": CASCADE.replace("actuator", time_constant=0.03 * (1 + 1e-9)),
           "cascade-no-force": CASCADE.replace("actuator", time_constant=0.0),
           "cascade-seen": CASCADE.replace("actuator", seen=True),
           "cascade-unclipped": CASCADE.replace("task", velocity_clip=False)}
CASCADES = [name for name in CONFIGS if name.startswith("cascade")]


def random_states(rng, n):
    # Speeds up to twice the clip, so that the clip acts on many of them; angles a little
    # beyond [0, pi], where the localisation clips.
    return np.column_stack([rng.uniform(-0.2, math.pi + 0.2, n), rng.uniform(-0.2, math.pi + 0.2, n),
                            rng.uniform(-2 * math.pi, 2 * math.pi, n), rng.uniform(-2 * math.pi, 2 * math.pi, n)])


@pytest.mark.parametrize("name", ["paper", "lag", "lag-unclipped", *CASCADES])
def test_step_equals_core_actuate(name):
    """One step from random states (speeds beyond the clip), random commands and a random
    actuator state (torques, and activations for the second-order actuator) is the core's
    ``task.actuate`` to 1e-12: the arm's state and the actuator's."""
    config = CONFIGS[name]
    dt = 0.01
    plant = TorchPlant(config, dt)
    assert plant.n_applied == (4 if config.actuator.activation_time_constant > 0 else 2)
    rng = np.random.default_rng(1)
    n = 400
    states = random_states(rng, n)
    tau_max = np.array([config.arm.tau_max1, config.arm.tau_max2])
    commands = rng.uniform(-1, 1, (n, 2)) * tau_max
    lagged = config.actuator.time_constant > 0 or config.actuator.activation_time_constant > 0
    applied = (rng.uniform(-1, 1, (n, plant.n_applied)) * np.tile(tau_max, plant.n_applied // 2) if lagged
               else np.zeros((n, 2)))
    new, new_applied = plant.step(torch.tensor(states), torch.tensor(applied), torch.tensor(commands))
    assert new_applied.shape == (n, plant.n_applied)
    hp, ap, p = config.task_params(), config.params().actuator, config.arm_params()
    clipped = 0
    for i in range(n):
        state, a = states[i].copy(), np.zeros(task_core.N_APPLIED)
        a[:plant.n_applied] = applied[i]
        task_core.actuate(state, commands[i, 0], commands[i, 1], dt, hp, ap, p, a, np.zeros(4))
        np.testing.assert_allclose(new[i].numpy(), state, rtol=0, atol=1e-12)
        if lagged:
            np.testing.assert_allclose(new_applied[i].numpy(), a[:plant.n_applied], rtol=0, atol=1e-12)
        clipped += np.any(np.abs(state[2:]) == hp.velocity_limit)
    assert (clipped > 0) == config.task.velocity_clip


@pytest.mark.parametrize("name", ["cascade", "cascade-seen", "lag-seen"])
def test_a_closed_loop_rollout_equals_the_cores(name):
    """Forty steps of a fixed random tanh policy on the inputs, from rest at a start, in the torch
    plant and in the core's own functions (``sensor.encode_inputs`` of the actuator's state,
    ``task.action_torque``, ``task.actuate``): states, actuator states and inputs to 1e-12.
    With [actuator] seen the policy reads the torques on the joints, so the actuator's state
    feeds back through the inputs as well as through the arm."""
    config = CONFIGS[name]
    dt, n_steps = 0.01, 40
    plant = TorchPlant(config, dt)
    hp, ap, p, sp = config.task_params(), config.params().actuator, config.arm_params(), config.sensor_params()
    rng = np.random.default_rng(5)
    weights = rng.normal(0.0, 0.5, (config.n_inputs, 2))
    starts = [(0.05, 0.2, 0.2, 0.1), (0.2, 0.05, 0.1, 0.25), (0.15, 0.15, 0.25, 0.2)]
    state = torch.tensor([[*arm_core.joint_angles(sx, sy, p), 0.0, 0.0] for sx, sy, _, _ in starts], dtype=DTYPE)
    target = torch.tensor([pair[2:] for pair in starts], dtype=DTYPE)
    applied = plant.rest(len(starts))
    core_states = state.numpy().copy()
    core_applied = np.zeros((len(starts), task_core.N_APPLIED))
    def policy(inputs):   # one batched op for both, so that only the plants can differ
        return torch.tanh(torch.as_tensor(inputs) @ torch.tensor(weights))

    for _ in range(n_steps):
        x = plant.inputs(state, target, applied)
        state, applied = plant.step(state, applied, plant.action_torque(policy(x)))
        want = np.zeros((len(starts), config.n_inputs))
        for i, (_, _, tx, ty) in enumerate(starts):
            hx, hy = arm_core.hand_position(core_states[i, 0], core_states[i, 1], p)
            sensor_core.encode_inputs(core_states[i], hx, hy, tx, ty, sp, want[i], core_applied[i])
        np.testing.assert_allclose(x.numpy(), want, rtol=0, atol=1e-12)
        for i, (a1, a2) in enumerate(policy(want).numpy()):
            task_core.actuate(core_states[i], task_core.action_torque(a1, p.tau_max1),
                              task_core.action_torque(a2, p.tau_max2), dt, hp, ap, p, core_applied[i], np.zeros(4))
        np.testing.assert_allclose(state.numpy(), core_states, rtol=0, atol=1e-12)
        np.testing.assert_allclose(applied.numpy(), core_applied[:, :plant.n_applied], rtol=0, atol=1e-12)
    assert np.abs(core_states[:, 2:]).max() > 0.5   # the arm moved


def cascade_from_rest(t, c, ta, tm):
    """The second-order actuator's response to a command c held from rest (a = tau = 0 at t = 0):
    da/dt = (c - a) / ta, d tau / dt = (a - tau) / tm, solved by hand: a = c (1 - exp(-t / ta)) and
    tau = c (1 - (ta exp(-t / ta) - tm exp(-t / tm)) / (ta - tm)), or for ta = tm
    c (1 - (1 + t / tm) exp(-t / tm)); tm = 0: tau = a. Returns (tau, a)."""
    a = c * (1.0 - np.exp(-t / ta))
    if tm == 0:
        return a, a
    if ta == tm:
        return c * (1.0 - (1.0 + t / tm) * np.exp(-t / tm)), a
    return c * (1.0 - (ta * np.exp(-t / ta) - tm * np.exp(-t / tm)) / (ta - tm)), a


@pytest.mark.parametrize("ta, tm", [(0.03, 0.04), (0.04, 0.03), (0.03, 0.03), (0.03, 0.0)])
def test_a_command_held_from_rest_follows_the_cascades_closed_form(ta, tm):
    """A constant command from rest through 25 steps of 10 ms: at each step's RK4 stage times 0,
    dt / 2 and dt the torque the arm is driven by is the closed-form response of the two lags in
    series (``cascade_from_rest``), and so are the torque and the activation carried to the next
    step; the torque starts with zero slope (its rate of change is continuous: a second-order
    actuator), unlike the first-order lag's."""
    config = Config().replace("actuator", activation_time_constant=ta, time_constant=tm)
    dt = 0.01
    plant = TorchPlant(config, dt)
    seen = []
    rk4 = plant.rk4
    plant.rk4 = lambda state, start, mid, end: seen.append((start, mid, end)) or rk4(state, start, mid, end)
    command = torch.tensor([[6.0, -3.0]], dtype=DTYPE)
    c = command.numpy()[0]
    state = torch.tensor([[0.8, 1.6, 0.0, 0.0]], dtype=DTYPE)
    applied = plant.rest(1)
    for k in range(25):
        state, applied = plant.step(state, applied, command)
        t = k * dt
        for s, torque in zip((t, t + 0.5 * dt, t + dt), seen[k]):
            np.testing.assert_allclose(torque.numpy()[0], cascade_from_rest(s, c, ta, tm)[0], rtol=1e-13, atol=1e-13)
        tau, a = cascade_from_rest(t + dt, c, ta, tm)
        np.testing.assert_allclose(applied.numpy()[0], np.r_[tau, a], rtol=1e-13, atol=1e-13)
    if tm > 0:   # from rest the torque rises as c t^2 / (2 ta tm) (1 - t (1 / ta + 1 / tm) / 3 + O(t^2)),
        # not as the first-order lag's c t / tm
        s = 0.5 * dt
        np.testing.assert_allclose(seen[0][1].numpy()[0], c * s ** 2 / (2 * ta * tm) * (1 - s * (1 / ta + 1 / tm) / 3),
                                   rtol=0.02)
    assert np.all(np.abs(applied.numpy()[0, :2] - c) < 0.05 * np.abs(c))   # nearly there after 0.25 s


def test_action_torque_equals_core():
    plant = TorchPlant(Config(), 0.01)
    actions = np.array([[-1.5, 2.0], [0.3, -0.7], [1.0, -1.0]])
    torques = plant.action_torque(torch.tensor(actions)).numpy()
    p = Config().arm_params()
    for (a1, a2), (t1, t2) in zip(actions, torques):
        assert (t1, t2) == (task_core.action_torque(a1, p.tau_max1), task_core.action_torque(a2, p.tau_max2))


@pytest.mark.parametrize("name", ["paper", "lag-seen", "oracle-gaussian", "cascade", "cascade-seen"])
def test_inputs_equal_core_encode_inputs(name):
    """The inputs are ``sensor.encode_inputs``'s to 1e-12; with the second-order actuator seen,
    of its state (torques, activations) the torques on the joints are seen, as in the core."""
    config = CONFIGS[name]
    plant = TorchPlant(config, 0.01)
    sp, p = config.sensor_params(), config.arm_params()
    rng = np.random.default_rng(2)
    n = 300
    states = random_states(rng, n)
    targets = rng.uniform(-0.02, 0.32, (n, 2))   # some at and past the field's edges
    applied = rng.uniform(-1.2, 1.2, (n, plant.n_applied)) * np.tile([p.tau_max1, p.tau_max2], plant.n_applied // 2)
    got = plant.inputs(torch.tensor(states), torch.tensor(targets), torch.tensor(applied)).numpy()
    assert got.shape == (n, config.n_inputs)
    assert plant.n_inputs == config.n_inputs
    for i in range(n):
        hx, hy = arm_core.hand_position(states[i, 0], states[i, 1], p)
        want = np.zeros(config.n_inputs)
        core_applied = np.zeros(task_core.N_APPLIED)
        core_applied[:plant.n_applied] = applied[i]
        sensor_core.encode_inputs(states[i], hx, hy, targets[i, 0], targets[i, 1], sp, want, core_applied)
        np.testing.assert_allclose(got[i], want, rtol=0, atol=1e-12)
    if plant.n_applied == 4 and config.actuator.seen:   # the activations are not seen
        other = applied.copy()
        other[:, 2:] = 0.0
        np.testing.assert_array_equal(plant.inputs(torch.tensor(states), torch.tensor(targets),
                                                   torch.tensor(other)).numpy(), got)


def test_hand_position_and_velocity_equal_core():
    config = Config()
    plant = TorchPlant(config, 0.01)
    p = config.arm_params()
    states = random_states(np.random.default_rng(3), 50)
    hands = plant.hand(torch.tensor(states)).numpy()
    speeds = plant.hand_velocity(torch.tensor(states)).numpy()
    for s, h, v in zip(states, hands, speeds):
        np.testing.assert_allclose(h, arm_core.hand_position(s[0], s[1], p), rtol=0, atol=1e-12)
        np.testing.assert_allclose(v, arm_core.hand_velocity(s[0], s[1], s[2], s[3], p), rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["paper", "lag", "cascade", "cascade-equal"])
def test_state_gradient_matches_finite_differences(name):
    """d(next state and actuator state)/d(command) by autograd against central differences,
    away from the clip."""
    config = CONFIGS[name]
    plant = TorchPlant(config, 0.01)
    state = torch.tensor([[1.0, 1.2, 0.5, -0.8]], dtype=DTYPE)
    applied = torch.tensor([[0.5, -0.3, 1.5, -0.9][:plant.n_applied]], dtype=DTYPE)
    command = torch.tensor([[2.0, -1.0]], dtype=DTYPE)

    def f(c):
        new, new_applied = plant.step(state, applied, c.reshape(1, 2))
        return torch.cat([new, new_applied], dim=-1).reshape(-1)

    jac = torch.autograd.functional.jacobian(f, command.reshape(2))
    assert torch.all(torch.isfinite(jac)) and torch.any(jac != 0)
    h = 1e-6
    for j in range(2):
        e = torch.zeros(2, dtype=DTYPE)
        e[j] = h
        fd = (f(command.reshape(2) + e) - f(command.reshape(2) - e)) / (2 * h)
        np.testing.assert_allclose(jac[:, j].numpy(), fd.numpy(), rtol=1e-6, atol=1e-10)


@pytest.mark.parametrize("name", ["lag", "cascade-seen"])
def test_gradients_through_many_steps_are_finite(name):
    config = CONFIGS[name]
    plant = TorchPlant(config, 0.01)
    rng = np.random.default_rng(4)
    commands = torch.tensor(rng.uniform(-3, 3, (30, 8, 2)), dtype=DTYPE, requires_grad=True)
    state = torch.tensor(random_states(rng, 8)[:, :2].tolist(), dtype=DTYPE)
    state = torch.cat([state.clamp(0.2, 2.9), torch.zeros(8, 2, dtype=DTYPE)], dim=-1)
    applied = plant.rest(8)
    target = torch.full((8, 2), 0.15, dtype=DTYPE)
    loss = 0.0
    for k in range(30):
        loss = loss + plant.inputs(state, target, applied).sum() + plant.hand(state).sum()
        state, applied = plant.step(state, applied, commands[k])
    loss.backward()
    assert torch.all(torch.isfinite(commands.grad)) and torch.any(commands.grad != 0)


def test_import_handreach_does_not_import_torch():
    import subprocess
    import sys
    code = "import sys, handreach, handreach.reachers, handreach.rl.baseline_folder; assert 'torch' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_config_whose_inputs_the_torch_copy_cannot_feed_is_refused():
    from handreach.errors import HandreachError
    with pytest.raises(HandreachError, match=r"^stopping.seen = true: .*allowed: false$"):
        TorchPlant(Config().replace("stopping", dwell=0.1, seen=True), 0.01)
