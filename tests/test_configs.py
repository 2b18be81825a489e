"""The shipped configs: they load, and each experiment that measured one ran it key for key."""
from pathlib import Path

import pytest

from handreach.config import Config
from handreach.experiment.plan import load_plan

ROOT = Path(__file__).resolve().parents[1]


def test_the_human_like_config_is_what_e8_confirmed():
    """configs/human-like.toml equals E8's human_like condition at seed 0 (the plan's budget
    is the config's training.trials), so the numbers in docs/findings.md are this config's."""
    shipped = Config.load(ROOT / "configs" / "human-like.toml")
    plan = load_plan(ROOT / "experiments" / "e8_human_like.toml")
    run = next(r for r in plan.runs if r.condition == "human_like" and r.seed == 0)
    assert run.config == shipped.replace("training", seed=0)
    assert plan.trials == shipped.training.trials == 2_000_000


def test_the_human_like_config_changes_only_the_levers_it_names():
    shipped, paper = Config.load(ROOT / "configs" / "human-like.toml"), Config()
    changed = {(section, key) for section in ("task", "actuator", "stopping", "training", "learner", "sensor",
                                              "critic", "effort", "noise", "curriculum", "arm")
               for key, value in vars(getattr(shipped, section)).items() if getattr(getattr(paper, section), key) != value}
    assert changed == {("actuator", "time_constant"), ("task", "velocity_clip"), ("stopping", "dwell"),
                       ("stopping", "speed"), ("stopping", "from_trial"), ("stopping", "ramp_trials"),
                       ("training", "trials")}


def test_every_committed_plan_loads_and_e10_controls_with_the_human_like_config():
    """A plan left for a later session to run must load as it is; E10's control is the
    human-like config (its base), so its screen is read against E8's numbers."""
    plans = sorted((ROOT / "experiments").glob("*.toml"))
    assert len(plans) >= 10
    for path in plans:
        assert load_plan(path).runs, path.name
    e10 = load_plan(ROOT / "experiments" / "e10_learnable_stop.toml")
    control = next(r for r in e10.runs if r.condition == "human_like" and r.seed == 0)
    shipped = Config.load(ROOT / "configs" / "human-like.toml")
    assert control.config == shipped.replace("training", seed=0)


def test_the_converged_gru_config_is_its_confirmation_and_its_screens_fixed_time_condition():
    """configs/gru-hand-jerk-converged.toml is gru-hand-jerk.toml trained to a plateau (4,000 steps at
    most, blocks of 400), and equals every run of experiments/gru_goal1_converged.toml and the
    fixed_time condition of the screen it was chosen on, so their numbers are this config's."""
    shipped = Config.load(ROOT / "configs" / "gru-hand-jerk-converged.toml")
    assert shipped == Config.load(ROOT / "configs" / "gru-hand-jerk.toml").replace(
        "gradient", steps=4000, plateau_steps=400)
    plan = load_plan(ROOT / "experiments" / "gru_goal1_converged.toml")
    assert [r.seed for r in plan.runs] == list(range(20, 30))
    assert all(r.config == shipped.replace("training", seed=r.seed) for r in plan.runs)
    screen = load_plan(ROOT / "experiments" / "gru_convergence_screen.toml")
    run = next(r for r in screen.runs if r.condition == "fixed_time" and r.seed == 0)
    assert run.config == shipped.replace("training", seed=0)


def test_the_gru_config_is_the_goal_1_confirmations_fixed_time_condition():
    """configs/gru-hand-jerk.toml equals experiments/gru_goal1.toml's fixed_time condition at
    seed 10, so docs/results/gradient/goal1's numbers are this config's."""
    shipped = Config.load(ROOT / "configs" / "gru-hand-jerk.toml")
    plan = load_plan(ROOT / "experiments" / "gru_goal1.toml")
    run = next(r for r in plan.runs if r.condition == "fixed_time" and r.seed == 10)
    assert run.config == shipped.replace("training", seed=10)


def test_the_effort_cascade_config_is_the_gru_config_with_the_cascade_and_effort_alone():
    """configs/gru-effort-cascade.toml (goal 2's first try) is configs/gru-hand-jerk.toml with the
    30 ms activation before its 40 ms lag and the hand-jerk term off: the same GRU-64, fixed time,
    hold and stop at rest, the effort the only term priced during the reach."""
    shipped = Config.load(ROOT / "configs" / "gru-effort-cascade.toml")
    jerk = Config.load(ROOT / "configs" / "gru-hand-jerk.toml")
    assert shipped == jerk.replace("actuator", activation_time_constant=0.03).replace("gradient", hand_jerk=0.0)
    a, g = shipped.actuator, shipped.gradient
    assert (a.activation_time_constant, a.time_constant, a.seen) == (0.03, 0.04, True)
    assert (shipped.training.learner, g.policy, g.gru_size, g.clock) == ("gradient", "gru", 64, "none")
    assert (g.position, g.hold_position, g.hold_speed, g.hand_jerk, g.torque_change, g.effort) == \
        (0.0, 3.0, 100.0, 0.0, 0.0, 1e-3)
    assert (g.horizon, g.hold, g.fitts_slope) == (0.9, 0.3, 0.0)
    assert shipped.n_inputs == 85


def test_the_goal_2_screen_is_the_effort_cascade_config_trained_to_a_plateau():
    """experiments/gru_goal2_screen.toml's runs are configs/gru-effort-cascade.toml trained as
    gru-hand-jerk-converged.toml is (4,000 steps at most, plateau blocks of 400)."""
    shipped = Config.load(ROOT / "configs" / "gru-effort-cascade.toml")
    plan = load_plan(ROOT / "experiments" / "gru_goal2_screen.toml")
    assert [r.seed for r in plan.runs] == [0, 1, 2]
    assert all(r.config == shipped.replace("gradient", steps=4000, plateau_steps=400).replace("training", seed=r.seed)
               for r in plan.runs)


def test_the_goal_2_torque_change_screen_is_the_effort_cascade_config_with_the_command_change_priced():
    """experiments/gru_goal2_torque_change_screen.toml's runs are configs/gru-effort-cascade.toml
    with the effort off and the torque change (the change of the command) priced at 1 or 10,
    trained as the first goal-2 screen is: the same GRU, plant, fixed time, hold and stop."""
    shipped = Config.load(ROOT / "configs" / "gru-effort-cascade.toml")
    plan = load_plan(ROOT / "experiments" / "gru_goal2_torque_change_screen.toml")
    weights = {"torque_change_1": 1.0, "torque_change_10": 10.0}
    assert sorted((r.condition, r.seed) for r in plan.runs) == sorted((c, s) for c in weights for s in (0, 1, 2))
    for r in plan.runs:
        assert r.config == shipped.replace("gradient", steps=4000, plateau_steps=400, effort=0.0,
                                           torque_change=weights[r.condition]).replace("training", seed=r.seed)


@pytest.mark.parametrize("name, change", [("gru_goal2_long_screen.toml", dict(steps=12000)),
                                          ("gru_goal2_w100_screen.toml", dict(torque_change=100.0))])
def test_the_later_goal_2_screens_are_the_torque_change_screens_weight_10_with_one_change(name, change):
    """The 12,000-step screen and the weight-100 screen each change one setting of the torque
    change screen's weight-10 condition, seed for seed."""
    screen = load_plan(ROOT / "experiments" / "gru_goal2_torque_change_screen.toml")
    later = load_plan(ROOT / "experiments" / name)
    assert [r.seed for r in later.runs] == [0, 1, 2]
    for r in later.runs:
        base = next(s for s in screen.runs if s.condition == "torque_change_10" and s.seed == r.seed)
        assert r.config == base.config.replace("gradient", **change)


def test_the_torque_change_config_is_its_screens_condition_and_its_confirmation():
    """configs/gru-torque-change-cascade.toml (goal 2's candidate) equals every run of
    experiments/gru_goal2_w100_screen.toml (the tuning seeds) and of experiments/gru_goal2_confirm.toml
    (seeds 40-49, untouched), so their numbers are this config's; a loss that names no shape."""
    shipped = Config.load(ROOT / "configs" / "gru-torque-change-cascade.toml")
    g = shipped.gradient
    assert (g.hand_jerk, g.effort, g.torque_change) == (0.0, 0.0, 100.0)
    for name, seeds in (("gru_goal2_w100_screen.toml", [0, 1, 2]), ("gru_goal2_confirm.toml", list(range(40, 50)))):
        plan = load_plan(ROOT / "experiments" / name)
        assert [r.seed for r in plan.runs] == seeds
        assert all(r.config == shipped.replace("training", seed=r.seed) for r in plan.runs)


@pytest.mark.parametrize("name, changes", [
    ("gru_goal2_precision_screen.toml", {"lr_final_2e-5": dict(lr_final=2e-5), "batch_128": dict(batch=128)}),
    ("gru_goal2_precision2_screen.toml", {"gru_128": dict(gru_size=128), "plateau_2e-3": dict(plateau_tol=2e-3)})])
def test_the_end_point_screens_change_one_setting_of_the_torque_change_config(name, changes):
    """Each end-point precision screen's control is configs/gru-torque-change-cascade.toml (so its
    runs are the weight-100 screen's), and each other condition changes one [gradient] setting."""
    shipped = Config.load(ROOT / "configs" / "gru-torque-change-cascade.toml")
    plan = load_plan(ROOT / "experiments" / name)
    assert sorted({r.condition for r in plan.runs}) == sorted(["torque_change_100", *changes])
    for r in plan.runs:
        expected = shipped.replace("gradient", **changes.get(r.condition, {})).replace("training", seed=r.seed)
        assert r.config == expected, (r.condition, r.seed)


@pytest.mark.parametrize("name, parent, change, screen, condition, confirmation, seeds", [
    ("gru128-torque-change-cascade", "gru-torque-change-cascade", dict(gru_size=128),
     "gru_goal2_precision2_screen", "gru_128", "gru_goal2_confirm128", range(50, 60)),
    ("gru128-torque-change-cascade-budget", "gru128-torque-change-cascade", dict(plateau_steps=0),
     "gru_goal2_trained_on", "to_budget", "gru_goal2_confirm128_budget", range(60, 70))])
def test_the_128_unit_configs_are_their_screens_condition_and_their_confirmation(name, parent, change, screen, condition,
                                                                                confirmation, seeds):
    """configs/gru128-torque-change-cascade.toml is the 64-unit candidate with 128 units, and equals
    the gru_128 runs of the second precision screen and every run of its confirmation (seeds 50-59);
    configs/gru128-torque-change-cascade-budget.toml is that config with the plateau rule off, and
    equals the to_budget runs of the trained-on diagnostic and every run of its confirmation plan
    (seeds 60-69, untouched)."""
    shipped = Config.load(ROOT / "configs" / f"{name}.toml")
    assert shipped == Config.load(ROOT / "configs" / f"{parent}.toml").replace("gradient", **change)
    confirm = load_plan(ROOT / "experiments" / f"{confirmation}.toml")
    assert [r.seed for r in confirm.runs] == list(seeds)
    runs = [r for r in load_plan(ROOT / "experiments" / f"{screen}.toml").runs if r.condition == condition]
    assert runs and all(r.config == shipped.replace("training", seed=r.seed) for r in runs + list(confirm.runs))


def test_the_trained_on_diagnostic_is_the_128_unit_confirmation_without_the_plateau_rule():
    """experiments/gru_goal2_trained_on.toml: its control runs are the 128-unit confirmation's runs of
    seeds 54, 56 and 58 (so --reuse-runs copies them in), its other condition the same with the
    plateau rule off, trained to the 4,000-step budget."""
    shipped = Config.load(ROOT / "configs" / "gru128-torque-change-cascade.toml")
    plan = load_plan(ROOT / "experiments" / "gru_goal2_trained_on.toml")
    confirm = {(r.seed, r.config.to_toml()) for r in load_plan(ROOT / "experiments" / "gru_goal2_confirm128.toml").runs}
    assert [(r.condition, r.seed) for r in plan.runs] == [("torque_change_100", s) for s in (54, 56, 58)] \
        + [("to_budget", s) for s in (54, 56, 58)]
    for r in plan.runs:
        if r.condition == "torque_change_100":
            assert (r.seed, r.config.to_toml()) in confirm
        else:
            assert r.config == shipped.replace("gradient", plateau_steps=0).replace("training", seed=r.seed)
            assert r.config.gradient.steps == 4000


def test_the_minimum_variance_screen_is_the_torque_change_config_with_noise_and_the_squared_hold():
    """experiments/gru_goal2_noise_screen.toml: the 64-unit torque-change config with the torque
    change off, signal-dependent noise 0.1 and the hold's squared distance weighted 1000 per m^2,
    the loss of docs/results/loss_optimum/noise-min-variance-cascade-random30 (its config's [gradient])."""
    shipped = Config.load(ROOT / "configs" / "gru-torque-change-cascade.toml")
    plan = load_plan(ROOT / "experiments" / "gru_goal2_noise_screen.toml")
    expected = shipped.replace("gradient", torque_change=0.0, hold_position=1000.0, distance="squared") \
        .replace("noise", signal_dependent=0.1)
    assert [r.seed for r in plan.runs] == [0, 1, 2]
    assert all(r.config == expected.replace("training", seed=r.seed) for r in plan.runs)
    optimum = Config.load(ROOT / "docs" / "results" / "loss_optimum" / "noise-min-variance-cascade-random30" / "config.toml")
    same = ("hold_position", "distance", "effort", "torque_change", "hand_jerk", "hold_speed", "horizon", "hold", "position")
    assert {k: getattr(optimum.gradient, k) for k in same} == {k: getattr(expected.gradient, k) for k in same}
    assert (optimum.noise, optimum.actuator, optimum.arm) == (expected.noise, expected.actuator, expected.arm)
