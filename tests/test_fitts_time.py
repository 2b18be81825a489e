"""The gradient controller's reach time by Fitts's law (gradient.fitts_slope): each reach's hold,
and so its deadline, from T = a + b log2(1 + D / W), checked by hand."""
import numpy as np
import pytest

torch = pytest.importorskip("torch")

from handreach.config import Config  # noqa: E402
from handreach.errors import HandreachError  # noqa: E402
from handreach.gradient import controller  # noqa: E402

W = 2 * Config().task.touch_size   # 0.12 m: the target's width


def test_the_hold_begins_at_each_reachs_own_time_by_hand():
    """a = 0.3 s, b = 0.2 s/bit, dt 0.01 s: D = 0 -> 0 bits, 0.3 s, step 30; D = W -> 1 bit, 0.5 s,
    step 50; D = 3 W -> 2 bits, 0.7 s, capped at horizon - hold = 0.6 s, step 60."""
    plant = controller.TorchPlant(Config(), 0.01)
    s = controller.Settings(horizon=0.9, hold=0.3, fitts_slope=0.2, fitts_intercept=0.3)
    distance = torch.tensor([0.0, W, 3 * W], dtype=torch.float64)
    assert controller.fitts_hold_from(plant, s, distance).tolist() == [30, 50, 60]


def still_hands(distances, n_steps):
    """Hands at rest (n_steps + 1 steps) at ``distances`` [m] to the right of targets at 0."""
    d = torch.tensor(distances, dtype=torch.float64)
    hands = torch.zeros(n_steps + 1, len(d), 2, dtype=torch.float64)
    hands[..., 0] = d
    return hands, torch.zeros(len(d), 2, dtype=torch.float64)


def test_the_position_term_weights_each_reachs_own_hold():
    """Two reaches held still at D = W and D = 3 W over a 0.9 s horizon (90 steps): holds from
    step 50 (40 steps) and 60 (30 steps); position 1, hold_position 3, so the mean weighted
    distance is (W (90 + 3 * 40) + 3 W (90 + 3 * 30)) / (90 * 2); hold_speed is 0 (no motion)."""
    plant = controller.TorchPlant(Config(), 0.01)
    s = controller.Settings(horizon=0.9, hold=0.3, position=1.0, hold_position=3.0, hold_speed=5.0,
                            fitts_slope=0.2, fitts_intercept=0.3)
    hands, target = still_hands([W, 3 * W], 90)
    states = torch.full((91, 2, 4), 1.0, dtype=torch.float64)
    actions = torch.zeros(90, 2, 2, dtype=torch.float64)
    terms = controller.loss_terms(plant, s, states, actions, hands, target)
    expected = (W * (90 + 3 * 40) + 3 * W * (90 + 3 * 30)) / 180
    assert terms["position"].item() == pytest.approx(expected, rel=1e-9)
    assert terms["hold_speed"].item() == 0.0


def test_hold_speed_is_the_mean_squared_speed_over_every_reachs_own_hold():
    """Reach 0 (D = 0: hold from step 0 with a = 0) moves 1 mm per 0.1 s step (0.01 m/s) over 3
    steps; reach 1 (D = 3 W, 2 bits, 0.2 s: hold from step 2) moves 2 mm per step (0.02 m/s).
    Hold steps: 3 of reach 0 at 1e-4, 1 of reach 1 at 4e-4: mean (3e-4 + 4e-4) / 4 = 1.75e-4."""
    plant = controller.TorchPlant(Config(), 0.1)
    s = controller.Settings(horizon=0.3, hold=0.0, hold_speed=1.0, fitts_slope=0.1, fitts_intercept=0.0)
    k = torch.arange(4, dtype=torch.float64)
    hands = torch.zeros(4, 2, 2, dtype=torch.float64)
    target = torch.tensor([[0.0, 0.0], [3 * W, 0.0]], dtype=torch.float64)
    hands[:, 0, 0] = 1e-3 * k
    hands[:, 1, 1] = 2e-3 * k
    states = torch.full((4, 2, 4), 1.0, dtype=torch.float64)
    actions = torch.zeros(3, 2, 2, dtype=torch.float64)
    start = torch.sqrt(((hands[0] - target) ** 2).sum(-1))
    assert controller.fitts_hold_from(plant, s, start).tolist() == [0, 2]
    terms = controller.loss_terms(plant, s, states, actions, hands, target)
    assert terms["hold_speed"].item() == pytest.approx(1.75e-4, rel=1e-9)


def test_a_law_that_gives_every_reach_the_fixed_time_is_the_fixed_loss():
    """fitts_intercept = horizon - hold and a slope too small to move any reach a step: every
    term equals the fixed-time loss's on a random rollout (to rounding)."""
    config = Config().replace("actuator", time_constant=0.04)
    plant = controller.TorchPlant(config, 0.01)
    base = dict(horizon=0.3, hold=0.1, position=0.0, hold_position=3.0, hand_jerk=1e-4, hold_speed=100.0,
                hidden="8", batch=5)
    fixed = controller.Settings(**base)
    own = controller.Settings(**base, fitts_slope=1e-9, fitts_intercept=0.2)
    torch.manual_seed(0)
    policy = controller.make_policy(fixed, plant)
    pairs = controller.sample_pairs(config, 5, controller.rng_core.seed_state(3))
    states, actions, hands = controller.simulate(plant, policy, pairs, config, 30)
    target = torch.tensor(pairs[:, 2:], dtype=torch.float64)
    a = controller.loss_terms(plant, fixed, states, actions, hands, target)
    b = controller.loss_terms(plant, own, states, actions, hands, target)
    assert list(a) == list(b)
    for name in a:
        assert b[name].item() == pytest.approx(a[name].item(), rel=1e-12, abs=1e-15), name


def test_a_fitts_run_trains_and_saves_its_law(tmp_path):
    config = Config().replace("training", learner="gradient").replace(gradient=dict(
        steps=4, batch=8, hidden="8", horizon=0.4, hold=0.1, curve_rows=0, fitts_slope=0.1, fitts_intercept=0.1))
    record, _ = controller.train_folder(tmp_path / "run", config, n_eval=0, progress=False)
    assert record["settings"]["fitts_slope"] == 0.1
    assert (tmp_path / "run" / "policy.npz").exists()


def test_the_time_to_go_clock_is_refused_with_an_own_time():
    with pytest.raises(HandreachError, match=r"gradient.fitts_slope > 0 gives every reach its own time.*"
                                             r"allowed clocks with it: 'none', 'elapsed'") as info:
        controller.settings_from(["fitts_slope=0.1", "clock=elapsed+left"])
    assert "\n" not in str(info.value)
    assert controller.settings_from(["fitts_slope=0.1", "clock=elapsed"]).clock == "elapsed"
