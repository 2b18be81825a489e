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
CONFIGS = {"paper": Config(), "lag": LAG, "lag-unclipped": LAG.replace("task", velocity_clip=False),
           "lag-seen": LAG.replace("actuator", seen=True),
           "oracle-gaussian": Config().replace("sensor", input="oracle").replace("task", localization="gaussian")}


def random_states(rng, n):
    # Speeds up to twice the clip, so that the clip acts on many of them; angles a little
    # beyond [0, pi], where the localisation clips.
    return np.column_stack([rng.uniform(-0.2, math.pi + 0.2, n), rng.uniform(-0.2, math.pi + 0.2, n),
                            rng.uniform(-2 * math.pi, 2 * math.pi, n), rng.uniform(-2 * math.pi, 2 * math.pi, n)])


@pytest.mark.parametrize("name", ["paper", "lag", "lag-unclipped"])
def test_step_equals_core_actuate(name):
    config = CONFIGS[name]
    dt = 0.01
    plant = TorchPlant(config, dt)
    rng = np.random.default_rng(1)
    n = 200
    states = random_states(rng, n)
    tau_max = np.array([config.arm.tau_max1, config.arm.tau_max2])
    commands = rng.uniform(-1, 1, (n, 2)) * tau_max
    applied = rng.uniform(-1, 1, (n, 2)) * tau_max if config.actuator.time_constant > 0 else np.zeros((n, 2))
    new, new_applied = plant.step(torch.tensor(states), torch.tensor(applied), torch.tensor(commands))
    hp, ap, p = config.task_params(), config.params().actuator, config.arm_params()
    clipped = 0
    for i in range(n):
        state, a = states[i].copy(), applied[i].copy()
        task_core.actuate(state, commands[i, 0], commands[i, 1], dt, hp, ap, p, a, np.zeros(4))
        np.testing.assert_allclose(new[i].numpy(), state, rtol=0, atol=1e-9)
        if config.actuator.time_constant > 0:
            np.testing.assert_allclose(new_applied[i].numpy(), a, rtol=0, atol=1e-9)
        clipped += np.any(np.abs(state[2:]) == hp.velocity_limit)
    assert (clipped > 0) == config.task.velocity_clip


def test_action_torque_equals_core():
    plant = TorchPlant(Config(), 0.01)
    actions = np.array([[-1.5, 2.0], [0.3, -0.7], [1.0, -1.0]])
    torques = plant.action_torque(torch.tensor(actions)).numpy()
    p = Config().arm_params()
    for (a1, a2), (t1, t2) in zip(actions, torques):
        assert (t1, t2) == (task_core.action_torque(a1, p.tau_max1), task_core.action_torque(a2, p.tau_max2))


@pytest.mark.parametrize("name", ["paper", "lag-seen", "oracle-gaussian"])
def test_inputs_equal_core_encode_inputs(name):
    config = CONFIGS[name]
    plant = TorchPlant(config, 0.01)
    sp, p = config.sensor_params(), config.arm_params()
    rng = np.random.default_rng(2)
    n = 300
    states = random_states(rng, n)
    targets = rng.uniform(-0.02, 0.32, (n, 2))   # some at and past the field's edges
    applied = rng.uniform(-1.2, 1.2, (n, 2)) * [p.tau_max1, p.tau_max2]
    got = plant.inputs(torch.tensor(states), torch.tensor(targets), torch.tensor(applied)).numpy()
    assert got.shape == (n, config.n_inputs)
    for i in range(n):
        hx, hy = arm_core.hand_position(states[i, 0], states[i, 1], p)
        want = np.zeros(config.n_inputs)
        sensor_core.encode_inputs(states[i], hx, hy, targets[i, 0], targets[i, 1], sp, want, applied[i])
        np.testing.assert_allclose(got[i], want, rtol=0, atol=1e-9)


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


@pytest.mark.parametrize("name", ["paper", "lag"])
def test_state_gradient_matches_finite_differences(name):
    """d(next state)/d(command) by autograd against central differences, away from the clip."""
    config = CONFIGS[name]
    plant = TorchPlant(config, 0.01)
    state = torch.tensor([[1.0, 1.2, 0.5, -0.8]], dtype=DTYPE)
    applied = torch.tensor([[0.5, -0.3]], dtype=DTYPE)
    command = torch.tensor([[2.0, -1.0]], dtype=DTYPE)

    def f(c):
        return plant.step(state, applied, c.reshape(1, 2))[0].reshape(4)

    jac = torch.autograd.functional.jacobian(f, command.reshape(2))
    assert torch.all(torch.isfinite(jac)) and torch.any(jac != 0)
    h = 1e-6
    for j in range(2):
        e = torch.zeros(2, dtype=DTYPE)
        e[j] = h
        fd = (f(command.reshape(2) + e) - f(command.reshape(2) - e)) / (2 * h)
        np.testing.assert_allclose(jac[:, j].numpy(), fd.numpy(), rtol=1e-6, atol=1e-10)


def test_gradients_through_many_steps_are_finite():
    config = LAG
    plant = TorchPlant(config, 0.01)
    rng = np.random.default_rng(4)
    commands = torch.tensor(rng.uniform(-3, 3, (30, 8, 2)), dtype=DTYPE, requires_grad=True)
    state = torch.tensor(random_states(rng, 8)[:, :2].tolist(), dtype=DTYPE)
    state = torch.cat([state.clamp(0.2, 2.9), torch.zeros(8, 2, dtype=DTYPE)], dim=-1)
    applied = torch.zeros(8, 2, dtype=DTYPE)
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


def test_a_plant_the_torch_copy_does_not_step_is_refused():
    from handreach.errors import HandreachError
    with pytest.raises(HandreachError, match="activation_time_constant = 0.03.*allowed: 0"):
        TorchPlant(Config().replace("actuator", activation_time_constant=0.03, time_constant=0.04), 0.01)


def test_a_config_whose_inputs_the_torch_copy_cannot_feed_is_refused():
    from handreach.errors import HandreachError
    with pytest.raises(HandreachError, match=r"^stopping.seen = true: .*allowed: false$"):
        TorchPlant(Config().replace("stopping", dwell=0.1, seen=True), 0.01)
