"""The controller trained through the arm: deterministic training, its folder read back as a
baseline (algo 'gradient') and evaluated by the core, and bad input."""
import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from handreach.rl.baseline_folder import BaselineReacher, NumpyPolicy  # noqa: E402
from handreach.config import Config  # noqa: E402
from handreach.errors import HandreachError  # noqa: E402
from handreach.gradient import controller  # noqa: E402
from handreach.reachers import load_any  # noqa: E402

TINY = dict(steps=3, batch=4, hidden="8,8", horizon=0.1, hold=0.05, curve_rows=1, curve_pairs=2)


def tiny_settings(**changes):
    return controller.settings_from(**{**TINY, **changes})


def test_training_twice_gives_the_same_bits():
    config = Config()
    a, rows_a, _ = controller.train(config, 5, tiny_settings())
    b, rows_b, _ = controller.train(config, 5, tiny_settings())
    wa, wb = a.weights(), b.weights()
    assert wa.keys() == wb.keys()
    assert all(np.array_equal(wa[k], wb[k]) for k in wa)
    assert rows_a[-1]["loss"] == rows_b[-1]["loss"]
    c, _, _ = controller.train(config, 6, tiny_settings())
    assert not np.array_equal(c.weights()["action/weight"], wa["action/weight"])


def test_training_lowers_the_loss_terms_it_weights():
    """Gradient steps on one fixed batch lower its loss (the gradient points downhill)."""
    config = Config()
    s = tiny_settings(horizon=0.3, hold=0.1)
    torch.manual_seed(0)
    plant = controller.TorchPlant(config, 0.01)
    policy = controller.Controller(plant.n_inputs, s.widths())
    pairs = np.array([[0.05, 0.2, 0.2, 0.1], [0.2, 0.05, 0.1, 0.25]])
    target = torch.tensor(pairs[:, 2:])
    optimiser = torch.optim.Adam(policy.parameters(), lr=1e-2)
    losses = []
    for _ in range(5):
        terms = controller.loss_terms(plant, s, *controller.simulate(plant, policy, pairs, config, 30), target)
        loss = terms["position"] + 1e-3 * terms["effort"]
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0]


def test_hand_jerk_is_the_third_backward_difference_from_rest():
    """x = 0, 1, 1, 1 mm at dt 0.1 s, the hand at rest at 0 before: third differences 1, -2, 1 mm,
    over dt^3 = 1e-3 s^3: jerks 1, -2, 1 m/s^3; y moves twice as far."""
    x = torch.tensor([0.0, 1e-3, 1e-3, 1e-3], dtype=torch.float64)
    hands = torch.stack([x, 2 * x], -1)[:, None, :]
    jerk = controller.hand_jerk(hands, 0.1)
    assert jerk.shape == (3, 1, 2)
    np.testing.assert_allclose(jerk[:, 0, 0].numpy(), [1.0, -2.0, 1.0], rtol=1e-12)
    np.testing.assert_allclose(jerk[:, 0, 1].numpy(), [2.0, -4.0, 2.0], rtol=1e-12)


def test_hand_jerk_term_is_the_mean_squared_jerk_and_off_by_default():
    """The same hand: |jerk|^2 = 5, 20, 5 (m/s^3)^2, mean 10; the default loss has no such term."""
    plant = controller.TorchPlant(Config(), 0.1)
    x = torch.tensor([0.0, 1e-3, 1e-3, 1e-3], dtype=torch.float64)
    hands = torch.stack([x, 2 * x], -1)[:, None, :]
    states = torch.full((4, 1, 4), 1.0, dtype=torch.float64)
    actions = torch.zeros(3, 1, 2, dtype=torch.float64)
    target = torch.zeros(1, 2, dtype=torch.float64)
    assert "hand_jerk" not in controller.loss_terms(plant, controller.Settings(), states, actions, hands, target)
    terms = controller.loss_terms(plant, controller.Settings(hand_jerk=1.0), states, actions, hands, target)
    assert terms["hand_jerk"].item() == pytest.approx(10.0, rel=1e-12)


def test_hold_speed_term_is_the_mean_squared_hand_speed_over_the_hold():
    """Hand x = 0, 1, 3, 6 mm at dt 0.1 s: speeds 0.01, 0.02, 0.03 m/s over the three steps; a
    0.2 s hold is the last two, mean of 0.02^2 and 0.03^2 = 6.5e-4 (m/s)^2; off by default."""
    plant = controller.TorchPlant(Config(), 0.1)
    x = torch.tensor([0.0, 1e-3, 3e-3, 6e-3], dtype=torch.float64)
    hands = torch.stack([x, torch.zeros_like(x)], -1)[:, None, :]
    states = torch.full((4, 1, 4), 1.0, dtype=torch.float64)
    actions = torch.zeros(3, 1, 2, dtype=torch.float64)
    target = torch.zeros(1, 2, dtype=torch.float64)
    base = dict(horizon=0.3, hold=0.2)
    assert "hold_speed" not in controller.loss_terms(plant, controller.Settings(**base), states, actions, hands, target)
    terms = controller.loss_terms(plant, controller.Settings(hold_speed=1.0, **base), states, actions, hands, target)
    assert terms["hold_speed"].item() == pytest.approx(6.5e-4, rel=1e-12)


@pytest.mark.parametrize("n", [100, 500])
def test_hand_jerk_of_a_minimum_jerk_reach_is_flash_and_hogans_integral(n):
    """A minimum-jerk reach of D m in T s, then rest for T s: the mean over the 2T horizon
    estimates 720 D^2 / T^5 / (2T) (Flash & Hogan 1985), its error shrinking as dt (the jerk
    steps at both ends)."""
    d, t_move = 0.2, 0.5
    dt = t_move / n
    s = np.clip(np.arange(2 * n + 1) * dt / t_move, 0.0, 1.0)
    x = d * (10 * s**3 - 15 * s**4 + 6 * s**5)
    hands = torch.tensor(np.stack([x, np.zeros_like(x)], -1)[:, None, :])
    mean = (controller.hand_jerk(hands, dt) ** 2).sum(-1).mean().item()
    assert mean == pytest.approx(720 * d**2 / t_move**5 / (2 * t_move), rel=3.0 / n)


def test_folder_round_trip_and_core_evaluation(tmp_path):
    config = Config().replace("actuator", time_constant=0.04)
    out = tmp_path / "g"
    record, summary = controller.run_gradient(out, config, 3, tiny_settings(), n_eval=2)
    assert {p.name for p in out.iterdir()} >= {"policy.npz", "config.toml", "learning.csv", "baseline.json",
                                               "evaluation.json", "evaluation.reaches.csv"}
    assert json.loads((out / "baseline.json").read_text())["algo"] == "gradient" == record["algo"]
    reacher = load_any(out)
    assert isinstance(reacher, BaselineReacher) and reacher.algo == "gradient" and not reacher.has_value
    assert reacher.config.actuator.time_constant == 0.04
    # The saved float32 policy acts as the trained float64 one, to float32 rounding.
    policy, _, _ = controller.train(config, 3, tiny_settings())
    obs = np.random.default_rng(0).uniform(0, 1, (5, config.n_inputs))
    with torch.no_grad():
        want = policy(torch.tensor(obs)).numpy()
    np.testing.assert_allclose(reacher.policy(obs), want, atol=1e-5)
    again = reacher.evaluate(n=2)
    assert again.summary["success_rate"] == summary["success_rate"]
    assert again.summary["n"] == 2


def test_seen_actuator_is_read_with_its_85_inputs(tmp_path):
    config = Config().replace("actuator", time_constant=0.04, seen=True)
    out = tmp_path / "seen"
    controller.run_gradient(out, config, 0, tiny_settings(steps=1), n_eval=0)
    reacher = load_any(out)
    assert reacher.policy.layers[0][0].shape[0] == 85
    assert reacher.reach((0.05, 0.2), (0.2, 0.1)).outcome in ("reached", "penalty", "timeout")


def test_missing_or_corrupt_policy_is_a_one_line_error(tmp_path):
    out = tmp_path / "g"
    controller.run_gradient(out, Config(), 0, tiny_settings(steps=1), n_eval=0)
    (out / "policy.npz").write_bytes(b"not a zip")
    with pytest.raises(HandreachError, match="policy.npz: corrupt weights") as info:
        load_any(out)
    assert "\n" not in str(info.value)
    weights = {k: v for k, v in controller.Controller(65, [8]).weights().items() if k != "action/bias"}
    np.savez(out / "policy.npz", **weights)
    with pytest.raises(HandreachError, match="no 'action/bias' array") as info:
        load_any(out)
    assert "\n" not in str(info.value)
    (out / "policy.npz").unlink()
    with pytest.raises(HandreachError, match="policy.npz: missing") as info:
        load_any(out)
    assert "\n" not in str(info.value)


def test_numpy_policy_refuses_a_wrong_width():
    weights = controller.Controller(65, [8]).weights()
    with pytest.raises(HandreachError, match=r"expected a 2-D weight \[outputs, 85\]"):
        NumpyPolicy("gradient", weights, n_inputs=85)


@pytest.mark.parametrize("assignment, message", [
    ("steps=0", r"gradient.steps 0 is out of range; allowed: 1..10000000"),
    ("hidden=64,x", "gradient.hidden 64,x is not allowed; allowed: 1 to 8 comma-separated widths"),
    ("hidden=²", "gradient.hidden ² is not allowed; allowed: 1 to 8 comma-separated widths"),
    ("lr=abc", "gradient.lr abc is not a number"),
    ("colour=red", "unknown key gradient.colour; allowed in \\[gradient\\]: steps, batch"),
    ("hold=5", r"gradient.hold \(5.0 s\) must not exceed gradient.horizon"),
    ("hand_jerk=-1", r"gradient.hand_jerk -1.0 is out of range; allowed: 0.0..1000000.0"),
    ("hold_speed=-1", r"gradient.hold_speed -1.0 is out of range"),
    ("dt=1e-6", r"gradient.dt 1e-06 is out of range; allowed: 0 \(task.eval_dt\) or 0.001..0.1 s"),
])
def test_bad_settings_are_one_line_errors(assignment, message):
    with pytest.raises(HandreachError, match=message) as info:
        controller.settings_from([assignment])
    assert "\n" not in str(info.value)


def test_out_must_be_new_or_empty(tmp_path, capsys):
    import importlib.util
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(HandreachError, match="is not empty"):
        controller.run_gradient(tmp_path / "full", Config(), 0, tiny_settings(steps=1), n_eval=0)
    spec = importlib.util.spec_from_file_location("gc", Path(__file__).parents[1] / "experiments" / "gradient_controller.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main(["--out", str(tmp_path / "full"), "--steps", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is not empty" in err


def test_the_torque_seen_variant_is_the_human_like_config_with_the_torque_seen():
    root = Path(__file__).resolve().parents[1]
    seen = Config.load(root / "configs" / "gradient-torque-seen.toml")
    assert seen.training.learner == "gradient"
    assert seen == Config.load(root / "configs" / "human-like.toml").replace("actuator", seen=True).replace(
        "training", learner="gradient")
