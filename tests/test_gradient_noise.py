"""The gradient learner's motor noise ([noise], Harris & Wolpert's signal-dependent noise) and its
squared distance (gradient.distance): the torch plant's noise is the core's, by hand and draw for
draw; training draws it from its seeded stream."""
import numpy as np
import pytest

torch = pytest.importorskip("torch")

from handreach.config import Config  # noqa: E402
from handreach.core import rng as rng_core  # noqa: E402
from handreach.core import task as task_core  # noqa: E402
from handreach.errors import HandreachError  # noqa: E402
from handreach.gradient import controller  # noqa: E402

NOISY = Config().replace(noise={"signal_dependent": 0.2, "constant": 0.01})
TINY = dict(steps=3, batch=4, hidden="8", horizon=0.1, hold=0.03, curve_rows=0)


def test_the_noise_sd_by_hand():
    """tau = (2, -1) N m, xi = (1, 2): k = 0.2 alone gives sd = 0.2 |tau| = (0.4, 0.2), so
    tau + sd xi = (2.4, -0.6); with the floor c = 0.01 of tau_max, sd = sqrt((k tau)^2 + (c tau_max)^2)."""
    tau, xi = torch.tensor([[2.0, -1.0]], dtype=torch.float64), torch.tensor([[1.0, 2.0]], dtype=torch.float64)
    plant = controller.TorchPlant(Config().replace(noise={"signal_dependent": 0.2}), 0.01)
    np.testing.assert_allclose(plant.noisy_torque(tau, xi).numpy(), [[2.4, -0.6]], rtol=1e-15)
    plant = controller.TorchPlant(NOISY, 0.01)
    tau_max = np.array([plant.p.tau_max1, plant.p.tau_max2])
    sd = np.sqrt((0.2 * np.array([2.0, -1.0])) ** 2 + (0.01 * tau_max) ** 2)
    np.testing.assert_allclose(plant.noisy_torque(tau, xi).numpy()[0], [2.0, -1.0] + sd * [1.0, 2.0], rtol=1e-15)


def test_the_torch_noise_is_the_cores_for_the_same_draw():
    """core.task.noisy_torque draws its xi from a xoshiro stream; the same draw (from a copy of
    the stream, core.task.standard_normal) through the torch plant gives the same torque."""
    params = NOISY.params()
    plant = controller.TorchPlant(NOISY, 0.01)
    for tau in (0.0, 1.5, -3.0):
        stream = rng_core.seed_state(7)
        copy = stream.copy()
        core = task_core.call_noisy_torque(tau, NOISY.arm_params().tau_max1, params.noise, stream)
        xi = task_core.standard_normal(copy)
        ours = plant.noisy_torque(torch.tensor([[tau, 0.0]], dtype=torch.float64),
                                  torch.tensor([[xi, 0.0]], dtype=torch.float64))[0, 0].item()
        assert ours == pytest.approx(core, rel=1e-14, abs=1e-14)


def test_no_noise_draws_nothing_and_the_gradient_at_zero_torque_is_finite():
    assert controller.draw_noise(controller.TorchPlant(Config(), 0.01), 5, 3) is None
    plant = controller.TorchPlant(Config().replace(noise={"signal_dependent": 0.2}), 0.01)
    tau = torch.zeros(1, 2, dtype=torch.float64, requires_grad=True)
    plant.noisy_torque(tau, torch.ones(1, 2, dtype=torch.float64)).sum().backward()
    assert torch.isfinite(tau.grad).all()


def test_training_with_noise_is_its_own_run_and_the_same_twice():
    def losses(config):
        t = controller.new_trainer(config.replace(training={"learner": "gradient", "seed": 1}, gradient=TINY))
        controller.advance(t, 3)
        return t.losses
    noisy = losses(NOISY)
    assert noisy == losses(NOISY)
    assert noisy != losses(Config())


def test_the_squared_distance_by_hand():
    """A hand held 3 cm and 4 cm from two targets over 10 steps, position 1, no hold: linear
    mean 0.035 m; squared mean (0.03^2 + 0.04^2) / 2 = 1.25e-3 m^2."""
    plant = controller.TorchPlant(Config(), 0.01)
    hands = torch.zeros(11, 2, 2, dtype=torch.float64)
    hands[:, 0, 0], hands[:, 1, 1] = 0.03, 0.04
    target = torch.zeros(2, 2, dtype=torch.float64)
    states = torch.full((11, 2, 4), 1.0, dtype=torch.float64)
    actions = torch.zeros(10, 2, 2, dtype=torch.float64)
    base = dict(horizon=0.1, hold=0.0, position=1.0)
    linear = controller.loss_terms(plant, controller.Settings(**base), states, actions, hands, target)
    squared = controller.loss_terms(plant, controller.Settings(distance="squared", **base), states, actions, hands,
                                    target)
    assert linear["position"].item() == pytest.approx(0.035, rel=1e-9)
    assert squared["position"].item() == pytest.approx(1.25e-3, rel=1e-12)


def test_the_optimum_takes_noise_with_the_squared_distance_and_solves_it():
    pytest.importorskip("casadi")
    from handreach.human import loss_optimum as lo
    from handreach.model.pairs import fig3_pairs
    settings = controller.settings_from(horizon=0.2, hold=0.05, distance="squared", hidden="8")
    # under noise, the squared distance's expectation (tests/test_loss_optimum_noise.py); the linear one refused
    assert lo.Problem.of(NOISY, settings).noisy
    with pytest.raises(HandreachError, match=r"^\[noise\] on with gradient.distance = 'linear': .*allowed: "
                                             r"gradient.distance = 'squared'$"):
        lo.Problem.of(NOISY, controller.settings_from(horizon=0.2, hold=0.05, hidden="8"))
    problem = lo.Problem.of(Config(), settings)
    pair = fig3_pairs()[0]
    best = lo.solve_pair(problem, pair)
    assert best.ok, best.status
    ours = problem.loss_terms(pair, best.actions)
    theirs, _ = lo.torch_loss_terms(problem, pair, best.actions)
    assert abs(ours["loss"] - theirs["loss"]) <= 1e-9 * theirs["loss"]
    rest = problem.loss_terms(pair, np.zeros((problem.n_steps, 2)))["loss"]
    assert best.loss < rest
