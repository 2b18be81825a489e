"""The controller trained through the arm: deterministic training, its folder read back as a
baseline (algo 'gradient') and evaluated by the core, and bad input."""
import functools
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


def test_a_controller_trained_through_the_second_order_actuator_is_evaluated_on_it(tmp_path, capsys):
    """``handreach train --config configs/gru-hand-jerk.toml --set actuator.activation_time_constant=0.03``
    (the 30 + 40 ms cascade, its torques seen; a tiny eager budget): trained, saved with the cascade
    in config.toml, evaluated by the core. The core's reach of the saved GRU acts step for step as
    the torch rollout of its weights through ``TorchPlant`` does (to float32 rounding), and not as
    the same weights do on the first-order plant: the evaluation runs the plant it was trained on."""
    from handreach.cli import main
    from handreach.rl.baseline_folder import reach_pairs
    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "cascade"
    tiny = dict(steps=2, batch=4, gru_size=8, horizon=0.1, hold=0.05, curve_rows=1, curve_pairs=2, plateau_steps=0,
                compile="false")
    assert main(["train", "--config", str(root / "configs" / "gru-hand-jerk.toml"), "--out", str(out), "--seed", "1",
                 "--set", "actuator.activation_time_constant=0.03", *sum((["--set", f"gradient.{k}={v}"]
                                                                           for k, v in tiny.items()), []),
                 "--n-eval", "2", "--quiet"]) == 0
    assert "trained the gradient learner: 2 gradient steps" in capsys.readouterr().out
    reacher = load_any(out)
    a = reacher.config.actuator
    assert (a.activation_time_constant, a.time_constant, a.seen) == (0.03, 0.04, True)
    assert reacher.config.gradient.policy == "gru" and reacher.config.n_inputs == 85
    assert json.loads((out / "evaluation.json").read_text())["n"] == 2
    with np.load(out / "policy.npz") as saved:
        weights = {k: saved[k] for k in saved.files}
    config, s = reacher.config, reacher.config.gradient
    plant = controller.TorchPlant(config, config.task.eval_dt)
    policy = controller.load_weights(controller.make_policy(s, plant), weights)
    pairs = np.array([[0.05, 0.2, 0.2, 0.1], [0.2, 0.05, 0.1, 0.25]])
    with torch.no_grad():
        _, actions, _ = controller.simulate(plant, policy, pairs, config, 8)
    tau_max = np.array([config.arm.tau_max1, config.arm.tau_max2])
    reaches = reach_pairs(reacher.policy, config, pairs, config.task.eval_dt, 8)
    first_order = reach_pairs(NumpyPolicy("gradient", weights, n_inputs=85),
                              config.replace("actuator", activation_time_constant=0.0), pairs, config.task.eval_dt, 8)
    for i, (reach, other) in enumerate(zip(reaches, first_order)):
        assert len(reach.torques) == 8
        np.testing.assert_allclose(reach.torques / tau_max, actions[:, i].numpy(), rtol=0, atol=1e-5)
        assert np.abs(other.torques / tau_max - actions[:, i].numpy()).max() > 1e-3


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
    ("clock=phase", "gradient.clock phase is not allowed; allowed: none, elapsed, elapsed\\+left"),
    ("policy=lstm", "gradient.policy lstm is not allowed; allowed: mlp, gru"),
    ("gru_size=0", r"gradient.gru_size 0 is out of range; allowed: 1..4096"),
    ("plateau_steps=200", r"gradient.plateau_steps \(200\) .* needs gradient.steps >= 400 \(now 300\); "
                          r"allowed: 0 \(off\) to 150"),
    ("plateau_tol=2", r"gradient.plateau_tol 2.0 is out of range; allowed: 0.0..1.0"),
])
def test_bad_settings_are_one_line_errors(assignment, message):
    with pytest.raises(HandreachError, match=message) as info:
        controller.settings_from([assignment])
    assert "\n" not in str(info.value)


def test_time_to_go_needs_a_reach_time_before_the_hold():
    with pytest.raises(HandreachError, match=r"gradient.clock = 'elapsed\+left' needs gradient.hold \(0.4 s\) "
                                             r"below gradient.horizon \(0.4 s\)") as info:
        controller.settings_from(["horizon=0.4", "clock=elapsed+left"])
    assert "\n" not in str(info.value)
    assert controller.settings_from(["horizon=0.4", "clock=elapsed"]).clock == "elapsed"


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


# ---- the clock, the GRU and the plateau rule ---------------------------------------
def test_the_clock_codes_the_time_since_the_start_and_the_time_to_go_by_hand():
    """horizon 0.9 s, hold 0.3 s: the reach's time is 0.6 s. At t = 0.15 s the time since the start,
    over [0, 0.9] (fields 0.1 s apart), is 1.5 fields: 0.5 in fields 1 and 2; the time to go, 0.45 s
    over [0, 0.6] (0.6 / 9 s apart), is 6.75 fields: 0.25 in field 6, 0.75 in field 7. At t = 0.7 s:
    7 fields, all of field 7; the time to go is past (-0.1 s, clipped to 0): all of field 0."""
    from handreach.core import sensor
    from handreach.rl.baseline_folder import localize_rows
    config = Config()
    plant = controller.TorchPlant(config, 0.01)
    clock = controller.Clock.of(controller.Settings(clock="elapsed+left", horizon=0.9, hold=0.3), plant)
    assert (clock.mode, clock.horizon, clock.width) == ("elapsed+left", 0.9, 20)
    assert clock.reach_time == pytest.approx(0.6, abs=1e-15)
    want = np.zeros((2, 20))
    want[0, [1, 2]] = 0.5
    want[0, 10 + 6], want[0, 10 + 7] = 0.25, 0.75
    want[1, 7], want[1, 10] = 1.0, 1.0
    torch_codes = torch.cat([clock.inputs(plant, t, 1) for t in (0.15, 0.7)]).numpy()
    np.testing.assert_allclose(torch_codes, want, atol=1e-12)
    numpy_policy = NumpyPolicy("gradient", controller.Controller(85, [4], clock).weights())
    assert np.array_equal(numpy_policy.clock_inputs(np.array([0.15, 0.7])), torch_codes)
    # the numpy coding is the sensor's own, to the bit, Gaussian fields too
    for shape in (sensor.TRIANGLE, sensor.GAUSSIAN):
        values = np.array([-0.2, 0.0, 0.137, 0.45, 0.6, 0.9])
        core = np.zeros((len(values), 10))
        for i, v in enumerate(values):
            sensor.localize_into(v, 0.0, 0.6, 10, shape, core[i], 0)
        assert np.array_equal(localize_rows(values, 0.0, 0.6, shape), core)
    assert controller.Clock.of(controller.Settings(clock="elapsed"), plant).width == 10
    assert controller.Clock.of(controller.Settings(), plant) is None


def test_the_clock_choices_are_the_configs():
    from dataclasses import fields
    from handreach.rl.baseline_folder import CLOCKS
    clock = next(f for f in fields(controller.Settings) if f.name == "clock")
    assert clock.metadata["choices"] == CLOCKS and controller.Settings().clock == "none"
    assert controller.Settings().policy == "mlp" and controller.Settings().plateau_steps == 0


def test_the_numpy_gru_is_torchs_gru_cell_over_several_steps():
    """Random inputs, 8 steps from a zero state: the numpy GRU on the float32 weights follows torch's
    GRUCell (float64, the same float32 numbers) to 1e-6."""
    torch.manual_seed(2)
    policy = controller.RecurrentController(85, 64)
    weights = policy.weights()
    assert {"gru/weight_ih", "gru/weight_hh", "gru/bias_ih", "gru/bias_hh"} <= weights.keys()
    assert weights["gru/weight_ih"].shape == (192, 85) and weights["gru/weight_ih"].dtype == np.float32
    numpy_policy = NumpyPolicy("gradient", weights, n_inputs=85)
    cell = torch.nn.GRUCell(85, 64, dtype=torch.float64)
    with torch.no_grad():
        for name in controller.GRU_NAMES:
            getattr(cell, name).copy_(torch.from_numpy(weights[f"gru/{name}"].astype(np.float64)))
    rng = np.random.default_rng(0)
    h_torch, h_numpy = torch.zeros(6, 64, dtype=torch.float64), np.zeros((6, 64), np.float32)
    for _ in range(8):
        x = rng.uniform(-2.0, 2.0, (6, 85)).astype(np.float32)
        with torch.no_grad():
            h_torch = cell(torch.from_numpy(x.astype(np.float64)), h_torch)
        h_numpy = numpy_policy.gru_step(x, h_numpy)
        np.testing.assert_allclose(h_numpy, h_torch.numpy(), rtol=0, atol=1e-6)
    assert np.abs(h_numpy).max() > 0.1   # a state that moved, not one near zero throughout


def test_a_gru_with_a_clock_trains_saves_and_acts_in_numpy_as_in_torch(tmp_path):
    from handreach.rl.baseline_folder import reach_pairs
    config = Config().replace("actuator", time_constant=0.04, seen=True)
    settings = tiny_settings(policy="gru", gru_size=8, clock="elapsed+left")
    out = tmp_path / "gru"
    _, summary = controller.run_gradient(out, config, 3, settings, n_eval=3)
    with np.load(out / "policy.npz") as saved:
        assert sorted(saved.files) == ["action/bias", "action/weight", "clock/horizon", "clock/mode",
                                       "clock/reach_time", "clock/shape", "gru/bias_hh", "gru/bias_ih",
                                       "gru/weight_hh", "gru/weight_ih"]
        assert saved["gru/weight_ih"].shape == (24, 85 + 20) and int(saved["clock/mode"]) == 2
    reacher = load_any(out)
    assert reacher.policy.gru[-1] == 8 and reacher.policy.clock == (2, 0.1, pytest.approx(0.05), 0)
    with pytest.raises(HandreachError, match="has a clock or a GRU") as info:
        reacher.policy(np.zeros((1, 85)))
    assert "\n" not in str(info.value)
    # step by step, from a zero state and step 0, as the trained torch policy acts at the same dt
    policy, _, _ = controller.train(config, 3, settings)
    plant = controller.TorchPlant(config, 0.02)
    obs = np.random.default_rng(1).uniform(0, 1, (6, 3, 85))
    episode, h = reacher.policy.begin(3, 0.02), policy.initial(3)
    for k in range(6):
        x = torch.cat([torch.tensor(obs[k]), policy.clock.inputs(plant, k * 0.02, 3)], dim=-1)
        with torch.no_grad():
            want, h = policy.act(x, h)
        np.testing.assert_allclose(episode(obs[k]), want.numpy(), atol=1e-5)
    again = reacher.policy.begin(3, 0.02)   # a new reach: step 0, state zero
    np.testing.assert_array_equal(again(obs[0]), reacher.policy.begin(3, 0.02)(obs[0]))
    episode.reset([1])
    assert episode.steps.tolist() == [6, 0, 6] and not episode.hidden[1].any() and episode.hidden[0].any()
    # each arm's step and memory are its own: a pair reaches alike alone and among others
    pairs = np.array([[0.05, 0.2, 0.2, 0.1], [0.2, 0.05, 0.1, 0.25], [0.1, 0.1, 0.2, 0.2]])
    together = reach_pairs(reacher.policy, reacher.config, pairs, 0.01)
    alone = reach_pairs(reacher.policy, reacher.config, pairs[1:2], 0.01)[0]
    assert np.array_equal(together[1].torques, alone.torques)
    assert reacher.evaluate(n=3).summary["success_rate"] == summary["success_rate"]


def test_corrupt_clock_or_gru_arrays_are_one_line_errors():
    from handreach.rl.baseline_folder import NumpyPolicy as Numpy
    plant = controller.TorchPlant(Config(), 0.01)
    clock = controller.Clock.of(controller.Settings(clock="elapsed"), plant)
    weights = controller.RecurrentController(75, 4, clock).weights()
    cases = [({k: v for k, v in weights.items() if k != "clock/shape"}, "corrupt clock .*no 'clock/shape'"),
             ({**weights, "clock/mode": np.array(7)}, r"'clock/mode' is 7, expected 0 \(none\), 1 \(elapsed\)"),
             ({**weights, "clock/tick": np.array(1.0)}, "unknown array 'clock/tick'"),
             ({**weights, "gru/weight_hh": np.zeros((12, 5), np.float32)}, r"corrupt GRU \('gru/weight_ih' is "
                                                                            r"\[12, 75\], expected \[15, 75\]"),
             ({**weights, "gru/weight_ih": np.zeros((12, 65), np.float32)}, r"expected \[12, 75\]"),
             ({k: v for k, v in weights.items() if k != "gru/bias_hh"}, "no 'gru/bias_hh'"),
             ({**weights, "policy/0/weight": np.zeros((4, 75), np.float32), "policy/0/bias": np.zeros(4, np.float32)},
              "expected a GRU or hidden layers, not both")]
    for arrays, message in cases:
        with pytest.raises(HandreachError, match=message) as info:
            Numpy("gradient", arrays)
        assert "\n" not in str(info.value)
    Numpy("gradient", weights)


def test_the_plateau_rule_on_a_loss_sequence_by_hand():
    """Blocks of 2 steps, tolerance 0.25: means 4 then 3 fell by 1 = 0.25 x 4 (a plateau); 4 then 2
    fell by half (not); only at a whole number of blocks, two at least; rising is a plateau; 0 is off."""
    rule = controller.plateaued
    assert rule([4.0, 4.0, 3.5, 2.5], 2, 0.25)
    assert not rule([4.0, 4.0, 2.5, 1.5], 2, 0.25)
    assert not rule([4.0, 4.0, 3.5], 2, 0.25) and not rule([4.0, 4.0], 2, 0.25)
    assert not rule([9.0, 4.0, 4.0, 2.0, 2.0], 2, 0.25)          # 5 steps: between two checks
    assert rule([9.0, 9.0, 4.0, 4.0, 3.0, 3.5], 2, 0.25)          # the last two blocks: 4, then 3.25
    assert rule([1.0, 1.0, 1.5, 1.0], 2, 0.0)
    assert not rule([4.0, 4.0, 3.5, 2.5], 0, 0.25)


def test_a_training_stopped_by_the_plateau_rule_says_so(tmp_path):
    """Tolerance 1 (any fall, or none, is a plateau): blocks of 2 steps stop it at step 4 of 6."""
    record, _ = controller.run_gradient(tmp_path / "p", Config(), 0, tiny_settings(steps=6, plateau_steps=2,
                                                                                     plateau_tol=1.0), n_eval=0)
    assert (record["stopped_at"], record["reason"], record["gradient_steps"]) == (4, "plateau", 4)
    saved = json.loads((tmp_path / "p" / "baseline.json").read_text())
    assert saved["reason"] == "plateau" and saved["train_cpu_seconds"] > 0
    record, _ = controller.run_gradient(tmp_path / "b", Config(), 0, tiny_settings(), n_eval=0)
    assert (record["stopped_at"], record["reason"]) == (3, "budget")


# ---- gradient.compile: the rollout step through torch.compile ---------------------------------
def _trainer_losses(config, until, compile_, state_at=None, tmp_path=None):
    """(losses, weights) of a trainer advanced to ``until``; with ``state_at`` saved there and
    resumed from the file (a fresh trainer) on to ``until``."""
    @controller.deterministic
    def run():
        c = config.replace(gradient={"compile": compile_})
        t = controller.new_trainer(c)
        if state_at is not None:
            controller.advance(t, state_at)
            controller.save_state(tmp_path / "state.npz", t, "fp")
            t = controller.load_state(tmp_path / "state.npz", c, "fp")
        controller.advance(t, until)
        return t.losses, {k: v.detach().clone() for k, v in t.policy.state_dict().items()}
    return run()


# The GRU's own inductor compile is ~20 s of a core on an empty cache (eight more C++ kernels):
# in the default run it goes through aot_eager, the same capture (dynamo's whole graph, AOT
# autograd's forward and backward) of every branch it takes, run by eager kernels; inductor's
# C++ is the MLP's case there, and the GRU's under `-m slow`.
@pytest.mark.parametrize("kind, backend", [("mlp", "inductor"), ("gru", "aot_eager"),
                                           pytest.param("gru", "inductor", marks=pytest.mark.slow)])
def test_the_compiled_rollout_gives_the_eager_loss_and_resumes_to_its_own_bits(kind, backend, tmp_path, monkeypatch):
    """gradient.compile: the same losses as the eager rollout's to 1e-9 (relative) over 3 Adam steps,
    and the same weights to close tolerance; run twice, or saved and resumed, the same bits. The MLP
    on the default plant (the speed clip) with motor noise and its floor; the GRU with both clocks on
    the torque-seen actuator, signal-dependent noise alone and the squared distance.
    Most of its time is inductor's compile (a minute or so of CPU with an empty cache, seconds warm)."""
    if backend != "inductor":
        monkeypatch.setattr(torch, "compile", functools.partial(torch.compile, backend=backend))
    gradient = dict(steps=3, batch=4, hidden="8,8", horizon=0.08, hold=0.03, curve_rows=0)
    config = Config().replace(training={"seed": 2, "learner": "gradient"},
                              noise={"signal_dependent": 0.2, "constant": 0.01})
    if kind == "gru":
        gradient.update(policy="gru", gru_size=8, clock="elapsed+left", hand_jerk=1e-4, hold_speed=1.0,
                        distance="squared")
        config = config.replace(actuator={"time_constant": 0.04, "seen": True}, task={"velocity_clip": False},
                                noise={"signal_dependent": 0.2, "constant": 0.0})
    config = config.replace(gradient=gradient)
    eager, w_eager = _trainer_losses(config, 3, False)
    compiled, w_compiled = _trainer_losses(config, 3, True)
    assert len(eager) == len(compiled) == 3
    assert max(abs(a - b) / abs(a) for a, b in zip(eager, compiled)) < 1e-9
    for k in w_eager:
        torch.testing.assert_close(w_compiled[k], w_eager[k], rtol=1e-7, atol=1e-9)
    again, w_again = _trainer_losses(config, 3, True)
    resumed, w_resumed = _trainer_losses(config, 3, True, state_at=1, tmp_path=tmp_path)
    assert again == compiled == resumed
    assert all(torch.equal(w_again[k], w_compiled[k]) and torch.equal(w_resumed[k], w_compiled[k]) for k in w_eager)


def test_compile_without_a_compiler_is_a_one_line_error(monkeypatch):
    from torch._inductor import cpp_builder

    def missing():
        raise RuntimeError("no C++ compiler found\nmore")
    monkeypatch.setattr(cpp_builder, "get_cpp_compiler", missing)
    config = Config().replace(training={"learner": "gradient"}, gradient=dict(TINY, compile=True))
    with pytest.raises(HandreachError, match=r"^gradient.compile = true: no C\+\+ compiler .*gradient.compile = "
                                             r"false$"):
        controller.new_trainer(config)


def test_the_learning_curve_reaches_at_the_step_the_policy_is_trained_and_evaluated_at(tmp_path):
    """A GRU counts steps, so its learning curve must run it at its own step (the plant's,
    task.eval_dt here), not at task.dt (0.02 s, the paper's learner's): the curve's last row,
    taken with the final weights, is the saved policy reaching the curve's pairs at eval_dt,
    and differs from the same reaches at task.dt."""
    import csv
    from handreach.analysis.evaluation import random_pairs
    from handreach.rl.baseline_folder import reach_pairs
    config = Config.load(Path(__file__).resolve().parents[1] / "configs" / "gru-hand-jerk.toml")
    settings = dict(steps=40, batch=8, gru_size=8, horizon=0.3, hold=0.1, curve_rows=1, curve_pairs=6,
                    plateau_steps=0, compile=False, lr=3e-2, lr_final=3e-2)
    config = config.replace("gradient", **settings)
    out = tmp_path / "g"
    controller.run_gradient(out, config, 3, config.gradient, n_eval=0)
    with open(out / "learning.csv") as f:
        last = list(csv.DictReader(f))[-1]
    reacher = load_any(out)
    pairs = random_pairs(reacher.config, 6, reacher.config.evaluation.seed)
    own = reach_pairs(reacher.policy, reacher.config, pairs, config.task.eval_dt)
    coarse = reach_pairs(reacher.policy, reacher.config, pairs, config.task.dt)
    assert float(last["mean_steps"]) == pytest.approx(np.mean([len(r.torques) for r in own]), abs=0)
    assert float(last["success"]) == sum(r.outcome == "reached" for r in own) / 6
    assert [len(r.torques) for r in own] != [len(r.torques) for r in coarse]
