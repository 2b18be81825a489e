"""The open-loop optimum of the loss's first-order expectation under [noise]'s motor noise
(human/loss_optimum.py: ``covariance_step``, ``variance_function``, ``expected_loss_terms``)."""
import numpy as np
import pytest

pytest.importorskip("casadi")
torch = pytest.importorskip("torch")

from handreach.config import Config  # noqa: E402
from handreach.errors import HandreachError  # noqa: E402
from handreach.gradient import controller  # noqa: E402
from handreach.human import loss_optimum as lo  # noqa: E402
from handreach.model.pairs import fig3_pairs  # noqa: E402

# the second-order actuator (30 ms activation, then the 40 ms force lag), its torques seen, no clip:
# configs/gru-torque-change-cascade.toml's plant
CASCADE = Config().replace("actuator", activation_time_constant=0.03, time_constant=0.04, seen=True) \
    .replace("task", velocity_clip=False)
# a short reach (0.2 s, then a 0.1 s hold): few steps, so that each solve takes seconds
SHORT = dict(horizon=0.3, hold=0.1, distance="squared", position=0.0, hold_position=1000.0, effort=1e-3,
             torque_change=0.0, hold_speed=100.0)
PAIR = np.array([0.10, 0.15, 0.13, 0.17])   # 3.6 cm apart: reachable in 0.2 s through the cascade


def noisy(k=0.0, c=0.0, config=CASCADE):
    return config.replace("noise", signal_dependent=k, constant=c)


def monte_carlo(problem, pair, actions, draws=4000, batches=40, seed=0):
    """(mean, standard error) of the torch loss (``controller.loss_terms``, weighted as ``_train``)
    over ``draws`` noisy rollouts of the fixed actions: ``batches`` batch means, the SE from them."""
    plant = controller.TorchPlant(problem.config, problem.dt)
    per = draws // batches
    pairs = np.repeat(np.asarray(pair, float)[None], per, axis=0)
    target = torch.tensor(pairs[:, 2:], dtype=controller.DTYPE)
    fixed = torch.tensor(np.asarray(actions, float), dtype=controller.DTYPE)
    torch.manual_seed(seed)
    means = []
    with torch.no_grad():
        for _ in range(batches):
            steps = iter(fixed[:, None, :].expand(-1, per, -1))
            noise = torch.randn(problem.n_steps, per, 2, dtype=controller.DTYPE)
            states, acts, hands = controller.simulate(plant, lambda _x: next(steps), pairs, problem.config,
                                                      problem.n_steps, noise=noise)
            terms = controller.loss_terms(plant, problem.settings, states, acts, hands, target)
            means.append(sum(problem.weights[k] * float(v) for k, v in terms.items()))
    means = np.array(means)
    return means.mean(), means.std(ddof=1) / np.sqrt(batches)


@pytest.fixture(scope="module")
def noise_free():
    """The noise-free optimum of the short loss on PAIR (its hand on the target in the hold)."""
    problem = lo.Problem.of(CASCADE, controller.settings_from(**SHORT))
    return problem, lo.solve(problem, PAIR)


def test_the_first_order_expectation_is_the_monte_carlo_mean(noise_free):
    # On the noise-free optimum the hand's mean is on the target and still in the hold, so the
    # first order's neglected terms (the mean's shift, O(sd^2), times the bias; the O(sd^4) rest)
    # are far below the variance part; k = 0.02 keeps the step near linear over the noise's spread.
    base, best = noise_free
    assert best.ok, best.status
    problem = lo.Problem.of(noisy(k=0.02), base.settings)
    ours = lo.expected_loss_terms(problem, PAIR, best.actions)
    mean, se = monte_carlo(problem, PAIR, best.actions)
    variance = (problem.weights["position"] * ours["position_variance"]
                + problem.weights["hold_speed"] * ours["hold_speed_variance"])
    noise_free_loss = base.loss_terms(PAIR, best.actions)["loss"]
    assert ours["loss"] == pytest.approx(noise_free_loss + variance, rel=1e-12)
    assert variance > 20 * se                            # the check sees the variance, not only the mean
    assert abs(mean - ours["loss"]) <= 5 * se + 0.02 * variance, (mean, se, ours["loss"], variance)


def test_vanishing_noise_gives_the_noise_free_optimum(noise_free):
    base, best = noise_free
    tiny = lo.solve(lo.Problem.of(noisy(k=1e-6), base.settings), PAIR)
    assert tiny.ok, tiny.status
    assert tiny.terms["position_variance"] < 1e-9
    assert tiny.loss == pytest.approx(best.loss, rel=1e-4, abs=1e-9)


def test_signal_dependent_noise_moves_the_optimum(noise_free):
    base, best = noise_free
    problem = lo.Problem.of(noisy(k=0.1), base.settings)
    opt = lo.solve(problem, PAIR)
    assert opt.ok, opt.status
    assert opt.terms["position_variance"] > 0 and opt.terms["hold_speed_variance"] > 0
    assert np.max(np.abs(opt.actions - best.actions)) > 0.05
    # the noisy optimum beats the noise-free one's actions on the expected loss, and its loss is
    # that of its own clipped actions
    assert opt.loss <= lo.expected_loss_terms(problem, PAIR, best.actions)["loss"] + 1e-12
    assert opt.loss == pytest.approx(lo.expected_loss_terms(problem, PAIR, opt.actions)["loss"], rel=1e-12)
    assert opt.resim_error < 1e-6


def test_the_covariance_of_one_and_two_steps_by_hand():
    # Sigma_1 = G_0 S_0 G_0^T and Sigma_2 = A_1 Sigma_1 A_1^T + G_1 S_1 G_1^T, with A and G the
    # step's Jacobians by central differences and S = diag((k a tau_max)^2 + (c tau_max)^2)
    config = noisy(k=0.1, c=0.01)
    problem = lo.Problem.of(config, controller.settings_from(**SHORT))
    step = problem.step_function()
    p = config.arm_params()
    tau_max = np.array([p.tau_max1, p.tau_max2])
    actions = np.zeros((problem.n_steps, 2))
    actions[:2] = [[0.6, -0.3], [0.2, 0.5]]
    xs = problem.rollout(PAIR, actions)

    def jac(fun, z, h=1e-6):
        cols = []
        for i in range(len(z)):
            e = np.zeros(len(z))
            e[i] = h
            cols.append((np.array(fun(z + e)).ravel() - np.array(fun(z - e)).ravel()) / (2 * h))
        return np.column_stack(cols)

    expected = np.zeros((problem.nx, problem.nx))
    for t in range(2):
        a_t = jac(lambda x: step(x, actions[t]), xs[t])
        g_t = jac(lambda a: step(xs[t], a), actions[t]) / tau_max
        s_t = np.diag((0.1 * actions[t] * tau_max) ** 2 + (0.01 * tau_max) ** 2)
        expected = a_t @ expected @ a_t.T + g_t @ s_t @ g_t.T
        np.testing.assert_allclose(problem.covariances(PAIR, actions)[t + 1], expected, rtol=1e-6,
                                   atol=1e-9 * np.abs(expected).max())
    assert np.all(problem.covariances(PAIR, actions)[0] == 0)


def test_what_the_noisy_optimum_does_not_solve_is_refused():
    with pytest.raises(HandreachError, match=r"^\[noise\] on with gradient.distance = 'linear': the expected loss "
                                             r"has no closed form; allowed: gradient.distance = 'squared'$"):
        lo.Problem.of(noisy(k=0.1), controller.settings_from(distance="linear"))
    with pytest.raises(HandreachError, match=r"^\[noise\] on with gradient.hand_jerk = 1e-05: its expected value "
                                             r"is not built; allowed: gradient.hand_jerk = 0$"):
        lo.Problem.of(noisy(c=0.1), controller.settings_from(distance="squared", hand_jerk=1e-5))
    problem = lo.Problem.of(noisy(k=0.1), controller.settings_from(**SHORT))
    with pytest.raises(HandreachError, match=r"^\[noise\] on: the torch loss of one noise-free rollout is not the "
                                             r"expected loss; allowed: expected_loss_terms"):
        lo.torch_loss_terms(problem, PAIR, np.zeros((problem.n_steps, 2)))
