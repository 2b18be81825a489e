"""The open-loop optimum of the gradient controller's loss (human/loss_optimum.py)."""
import numpy as np
import pytest

pytest.importorskip("casadi")
torch = pytest.importorskip("torch")

from handreach.config import Config  # noqa: E402
from handreach.gradient import controller  # noqa: E402
from handreach.human import loss_optimum as lo  # noqa: E402
from handreach.model.pairs import fig3_pairs  # noqa: E402

HUMAN_LIKE = Config().replace("actuator", time_constant=0.04).replace("task", velocity_clip=False)
PAPER = Config()   # no lag, joint speeds clipped at pi rad/s
# the second-order actuator (30 ms activation, then the 40 ms force lag) of the human-like plant;
# and with equal constants (the response's limit) on the paper's clipped plant
CASCADE = HUMAN_LIKE.replace("actuator", activation_time_constant=0.03)
CASCADE_EQUAL_CLIPPED = PAPER.replace("actuator", activation_time_constant=0.04, time_constant=0.04)
EVERY_TERM = dict(horizon=0.3, hold=0.1, hand_jerk=1e-5, hold_speed=10.0)


def random_actions(n, seed=0):
    """Random actions leaning to +1 on both joints: on pair 0 they push the arm past a joint
    limit (so the joint-limit term is on) and, on the paper's plant, into the speed clip."""
    rng = np.random.default_rng(seed)
    return np.clip(0.5 * rng.uniform(-1, 1, (n, 2)) + 0.8, -1.0, 1.0)


@pytest.mark.parametrize("config", [HUMAN_LIKE, PAPER, CASCADE, CASCADE_EQUAL_CLIPPED],
                         ids=["lag", "clip", "cascade", "cascade-equal-clip"])
def test_the_casadi_loss_is_the_torch_loss(config):
    # through the cascade the arm takes longer to pass a joint limit: a longer horizon
    cascade = config.actuator.activation_time_constant > 0
    problem = lo.Problem.of(config, controller.settings_from(**EVERY_TERM | (dict(horizon=0.5) if cascade else {})))
    assert problem.active == lo.TERMS
    assert problem.nx == (8 if config.actuator.activation_time_constant > 0 else 6 if config.actuator.time_constant
                          else 4)
    pair = fig3_pairs()[0]
    actions = random_actions(problem.n_steps)
    ours = problem.loss_terms(pair, actions)
    theirs, replayed = lo.torch_loss_terms(problem, pair, actions)
    np.testing.assert_array_equal(replayed, actions)
    assert set(ours) == set(theirs) == {*lo.TERMS, "loss"}
    for name in ours:
        assert ours[name] > 0, name                                   # every term on
        assert abs(ours[name] - theirs[name]) <= 1e-9 * max(1.0, abs(theirs[name])), name
    # the symbolic step's states are the core's, clip and lag included
    states, _ = lo.resimulate(problem, pair, actions)
    np.testing.assert_allclose(problem.rollout(pair, actions), states, rtol=0, atol=1e-9)
    if config is PAPER:
        assert np.max(np.abs(states[:, 2:4])) == pytest.approx(np.pi)   # the clip was reached


@pytest.fixture(scope="module")
def position_only():
    """Only the distance (position 1, hold_position 2): at rest the loss is D * mean(w_t)."""
    settings = controller.settings_from(horizon=0.3, hold=0.1, effort=0.0, torque_change=0.0, joint_limit=0.0,
                                        steps=5, batch=4, hidden="8", curve_rows=0)
    problem = lo.Problem.of(HUMAN_LIKE, settings)
    pair = np.array([0.12, 0.15, 0.15, 0.15])   # 3 cm apart
    policy, _, _ = controller.train(HUMAN_LIKE, 3, settings)
    learner, learner_actions = lo.torch_loss_terms(problem, pair, policy=policy)
    return problem, pair, learner, learner_actions, lo.solve_pair(problem, pair, learner_actions)


def test_the_optimum_beats_rest_and_the_learner(position_only):
    problem, pair, learner, _, best = position_only
    assert best.ok, best.status
    rest = problem.loss_terms(pair, np.zeros((problem.n_steps, 2)))["loss"]
    # hand-derived: the arm stays at rest, 3 cm from the target, weight 1 throughout and 3 in the hold
    w = np.r_[np.ones(problem.n_steps - problem.hold_steps), np.full(problem.hold_steps, 3.0)]
    assert rest == pytest.approx(0.03 * w.mean(), rel=1e-9)
    assert best.loss < 0.7 * rest
    assert best.loss <= learner["loss"] + 1e-12
    assert best.loss <= best.start_loss + 1e-12
    assert best.loss == pytest.approx(lo.torch_loss_terms(problem, pair, best.actions)[0]["loss"], abs=1e-9)
    assert [start for start, _, _ in best.others] == (["learner"] if best.start == "zero" else ["zero"])
    assert np.all(np.abs(best.actions) <= 1.0)


def test_the_core_reproduces_the_solver_trajectory(position_only):
    problem, pair, _, _, best = position_only
    assert best.resim_error < 1e-9
    states, _ = lo.resimulate(problem, pair, best.actions)
    np.testing.assert_allclose(states, best.states, rtol=0, atol=1e-9)
    measured = lo.measure(problem, pair[None], best.actions[:, None, :])[0]
    assert measured["horizon"]["outcome"] == "horizon"
    assert measured["trial"]["outcome"] in ("reached", "penalty", "timeout")
    assert measured["horizon"]["endpoint_error_m"] < 0.03


def test_replay_returns_the_actions_then_zero():
    actions = np.arange(12.0).reshape(3, 2, 2)
    predict = lo.replay_predictor(actions)
    obs = np.zeros((2, 65))
    for k in range(3):
        np.testing.assert_array_equal(predict(obs), actions[k])
    np.testing.assert_array_equal(predict(obs), np.zeros((2, 2)))


def pd_actions(problem, pair, kp=1.0, kd=0.3):
    """A feasible open-loop sequence that moves the arm toward the target: joint-space PD on the
    target's joint angles, a = clip(kp (theta* - theta) - kd dtheta, -1, 1), rolled out in the core."""
    from handreach.core import arm as arm_core
    from handreach.core import task as task_core
    config = problem.config
    p, hp, ap = config.arm_params(), config.task_params(), config.params().actuator
    goal = np.array(arm_core.joint_angles(pair[2], pair[3], p))
    state, applied = problem.start_state(pair)[:4].copy(), np.zeros(task_core.N_APPLIED)
    actions = []
    for _ in range(problem.n_steps):
        a = np.clip(kp * (goal - state[:2]) - kd * state[2:], -1.0, 1.0)
        actions.append(a)
        task_core.actuate(state, a[0] * p.tau_max1, a[1] * p.tau_max2, problem.dt, hp, ap, p, applied, np.zeros(4))
    return np.array(actions)


def _core_loss(config, problem, settings, pair, states, actions) -> float:
    """``controller.loss_terms`` (weighted, summed) of the core's re-simulated states of one pair:
    the loss the learner would be charged for the optimum's reach."""
    plant = controller.TorchPlant(config, problem.dt)
    core_states = torch.tensor(states[:, None, :4])
    hands = plant.hand(core_states.reshape(-1, 4)).reshape(-1, 1, 2)
    terms = controller.loss_terms(plant, settings, core_states, torch.tensor(actions[:, None, :]), hands,
                                  torch.tensor(pair[None, 2:]))
    assert set(terms) == set(problem.active)
    return sum(problem.weights[k] * float(v) for k, v in terms.items())


@pytest.mark.parametrize("loss", ["effort", "torque_change"])
def test_the_optimum_through_the_second_order_actuator_is_the_cores_and_beats_feasible_reaches(loss):
    """A fixed-time loss through the 30 + 40 ms cascade (0.2 s to go 3 cm, then 0.1 s of hold at
    rest; effort alone, as configs/gru-effort-cascade.toml's, or with the torque change), 30
    nodes, IPOPT from zero. The core's re-simulation of its actions, scored by the controller's own
    ``loss_terms``, is the optimum's loss to 1e-9, and so is the torch plant's rollout; the solver's
    states are the core's (to IPOPT's bound relaxation, 1e-8 of an action at +-1). It is no worse
    than staying at rest, than a PD reach, or than the first-order lag's optimum replayed through
    the cascade."""
    settings = controller.settings_from(horizon=0.3, hold=0.1, position=0.0, hold_position=3.0, effort=1e-3,
                                        hold_speed=100.0, torque_change=1.0 if loss == "torque_change" else 0.0)
    problem = lo.Problem.of(CASCADE, settings)
    assert (problem.nx, problem.n_steps, problem.active) == (8, 30, ("position", "effort", "torque_change",
                                                                     "joint_limit", "hold_speed"))
    pair = np.array([0.12, 0.15, 0.15, 0.15])
    best = lo.solve(problem, pair)
    assert best.ok, best.status
    states, applied = lo.resimulate(problem, pair, best.actions)
    assert states.shape == (problem.n_steps + 1, 8) and np.abs(applied).max() > 0.1
    np.testing.assert_array_equal(applied, states[:, 4:6])
    assert best.resim_error < 1e-6
    np.testing.assert_allclose(best.states, states, rtol=0, atol=1e-6)
    assert abs(_core_loss(CASCADE, problem, settings, pair, states, best.actions) - best.loss) <= 1e-9
    assert abs(lo.torch_loss_terms(problem, pair, best.actions)[0]["loss"] - best.loss) <= 1e-9
    first_order = lo.solve(lo.Problem.of(HUMAN_LIKE, settings), pair)
    rivals = dict(rest=np.zeros((problem.n_steps, 2)), pd=pd_actions(problem, pair), first_order=first_order.actions)
    for name, actions in rivals.items():
        assert best.loss <= problem.loss_terms(pair, actions)["loss"] + 1e-12, name
    measured = lo.measure(problem, pair[None], best.actions[:, None, :])[0]
    assert measured["horizon"]["outcome"] == "horizon" and measured["horizon"]["endpoint_error_m"] < 0.02


def test_a_loss_the_optimum_does_not_solve_is_refused():
    from handreach.errors import HandreachError
    # [noise] with the linear distance (tests/test_loss_optimum_noise.py has the others)
    with pytest.raises(HandreachError, match=r"^\[noise\] on with gradient.distance = 'linear': .*allowed: "
                                             r"gradient.distance = 'squared'$"):
        lo.Problem.of(HUMAN_LIKE.replace("noise", signal_dependent=0.1), controller.Settings())
    own_time = lo.Problem.of(HUMAN_LIKE, controller.settings_from(fitts_slope=0.1))
    with pytest.raises(HandreachError, match=r"^gradient.fitts_slope > 0: each pair's hold begins at its own time; "
                                             r"allowed: the hold's start of a given pair$"):
        own_time.position_weights()


def test_a_gru_folder_loads_as_the_policy_it_saved(tmp_path):
    """load_controller rebuilds a GRU with a clock from policy.npz: its torch rollout acts as the
    folder's numpy policy (NumpyPolicy, float32 weights) does on the same reach."""
    from handreach.rl.baseline_folder import load_reacher
    config = HUMAN_LIKE.replace("training", learner="gradient").replace(gradient=dict(
        policy="gru", gru_size=6, clock="elapsed", steps=2, batch=3, horizon=0.2, hold=0.05, curve_rows=0))
    controller.train_folder(tmp_path / "run", config, n_eval=0, progress=False)
    policy, settings = lo.load_controller(tmp_path / "run", config)
    assert (type(policy).__name__, settings.gru_size, policy.clock.mode) == ("RecurrentController", 6, "elapsed")
    saved = np.load(tmp_path / "run" / "policy.npz", allow_pickle=False)
    for name, array in policy.weights().items():
        np.testing.assert_array_equal(array, saved[name], err_msg=name)
    problem = lo.Problem.of(config, settings)
    pair = fig3_pairs()[0]
    _, torch_actions = lo.torch_loss_terms(problem, pair, policy=policy)
    reach = load_reacher(tmp_path / "run").reach(pair[:2], pair[2:], max_time=0.2)
    n = min(len(reach.torques), 5)
    assert n >= 3
    tau_max = np.array([config.arm.tau_max1, config.arm.tau_max2])
    np.testing.assert_allclose(reach.torques[:n] / tau_max, torch_actions[:n], atol=1e-5)


def test_load_weights_names_a_missing_or_misshapen_array():
    from handreach.errors import HandreachError
    settings = controller.settings_from(policy="gru", gru_size=4)
    plant = controller.TorchPlant(HUMAN_LIKE, 0.01)
    weights = controller.make_policy(settings, plant).weights()
    with pytest.raises(HandreachError, match="no 'gru/weight_hh'"):
        controller.load_weights(controller.make_policy(settings, plant),
                                {k: v for k, v in weights.items() if k != "gru/weight_hh"})
    with pytest.raises(HandreachError, match=r"'action/bias' has shape \(3,\), expected \(2,\)"):
        controller.load_weights(controller.make_policy(settings, plant), weights | {"action/bias": np.zeros(3)})


def test_the_script_reuses_its_optima_for_another_learner_of_the_same_loss(tmp_path):
    """experiments/loss_optimum.py --optima: the optima of an earlier --out folder give the same
    table without IPOPT; another loss, plant or set of pairs is refused in one line."""
    import importlib.util
    import json
    from pathlib import Path
    path = Path(__file__).resolve().parents[1] / "experiments" / "loss_optimum.py"
    spec = importlib.util.spec_from_file_location("loss_optimum_script", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    config = HUMAN_LIKE.replace("training", learner="gradient").replace(gradient=dict(
        steps=2, batch=3, horizon=0.2, hold=0.05, curve_rows=0))
    controller.train_folder(tmp_path / "run", config, n_eval=0, progress=False)
    common = ["--pairs", "fig3", "--n", "1", "--controller", str(tmp_path / "run")]
    assert script.main([*common, "--out", str(tmp_path / "solved")]) == 0
    assert script.main([*common, "--optima", str(tmp_path / "solved"), "--out", str(tmp_path / "reused")]) == 0
    solved, reused = ((tmp_path / d / "pairs.csv").read_text() for d in ("solved", "reused"))
    assert reused == solved
    assert json.loads((tmp_path / "reused" / "run.json").read_text())["plant"]["actuator"]["time_constant"] == 0.04
    assert script.main([*common, "--set", "hand_jerk=1e-5", "--optima", str(tmp_path / "solved")]) == 2
    assert script.main(["--pairs", "fig3", "--n", "2", "--controller", str(tmp_path / "run"),
                        "--optima", str(tmp_path / "solved")]) == 2


# ---- each reach's own time (gradient.fitts_slope) ----------------------------------------------
W = 2 * HUMAN_LIKE.task.touch_size   # 0.12 m: the target's width
FITTS = dict(fitts_slope=0.1, fitts_intercept=0.1)
# 3 cm, 18 cm and 25.5 cm: holds from 0.1 + 0.1 log2(1 + D / W) s = steps 13, 23 and 26 (of at most 30)
FITTS_PAIRS = np.array([[0.12, 0.15, 0.15, 0.15], fig3_pairs()[0], fig3_pairs()[2]])


def test_a_pairs_hold_begins_at_its_own_time_by_hand():
    """a = 0.1 s, b = 0.1 s/bit, dt 0.01 s, horizon 0.4 s, hold 0.1 s (so at most step 30). A 6 cm
    reach: D / W = 0.5, log2(1.5) = 0.58496 bits, T = 0.1 + 0.058496 = 0.158496 s, step 16; a
    25.46 cm one with a = 0.2 s: log2(1 + 2.1213) = 1.6421 bits, T = 0.3642 s, capped at step 30;
    the fixed-time loss: every pair's hold from step 30."""
    settings = controller.settings_from(horizon=0.4, hold=0.1, **FITTS)
    problem = lo.Problem.of(HUMAN_LIKE, settings)
    assert (problem.n_steps, problem.hold_from, problem.own_time) == (40, 30, True)
    six = np.array([0.12, 0.15, 0.18, 0.15])
    assert problem.hold_start(six) == 16
    w = problem.position_weights(six)
    np.testing.assert_array_equal(w, np.r_[np.ones(16), np.full(24, 3.0)])
    far = lo.Problem.of(HUMAN_LIKE, controller.settings_from(horizon=0.4, hold=0.1, fitts_slope=0.1,
                                                             fitts_intercept=0.2))
    assert far.hold_start(fig3_pairs()[2]) == 30
    fixed = lo.Problem.of(HUMAN_LIKE, controller.settings_from(horizon=0.4, hold=0.1))
    assert not fixed.own_time and fixed.hold_start(six) == fixed.hold_start() == 30


@pytest.mark.parametrize("config", [HUMAN_LIKE, CASCADE], ids=["lag", "cascade"])
def test_the_casadi_loss_is_the_torch_loss_with_each_pairs_own_time(config):
    """Every term on, each of three pairs of different distances with its own hold (steps 13, 23,
    26): the CasADi terms are the torch ``loss_terms`` of a batch of that pair alone to 1e-12; and
    the trainer's batch of the three is their mean (position) and their mean weighted by each
    pair's hold steps (hold_speed), so the per-pair loss is the trainer's own, decomposed."""
    settings = controller.settings_from(**EVERY_TERM | dict(horizon=0.4), **FITTS)
    problem = lo.Problem.of(config, settings)
    assert problem.active == lo.TERMS
    starts = [problem.hold_start(pair) for pair in FITTS_PAIRS]
    assert starts == [13, 23, 26]
    actions = random_actions(problem.n_steps)
    ours = [problem.loss_terms(pair, actions) for pair in FITTS_PAIRS]
    worst = 0.0
    for pair, mine in zip(FITTS_PAIRS, ours):
        theirs, replayed = lo.torch_loss_terms(problem, pair, actions)
        np.testing.assert_array_equal(replayed, actions)
        assert set(mine) == set(theirs) == {*lo.TERMS, "loss"}
        for name in mine:
            assert mine[name] > 0, name
            worst = max(worst, abs(mine[name] - theirs[name]) / max(1.0, abs(theirs[name])))
    assert worst <= 1e-12
    assert len({round(o["position"], 12) for o in ours}) == 3
    plant = controller.TorchPlant(config, problem.dt)
    fixed = iter(torch.tensor(np.repeat(actions[:, None, :], 3, axis=1)))
    with torch.no_grad():
        states, acts, hands = controller.simulate(plant, lambda _inputs: next(fixed), FITTS_PAIRS, config,
                                                  problem.n_steps)
        batch = controller.loss_terms(plant, settings, states, acts, hands, torch.tensor(FITTS_PAIRS[:, 2:]))
    holds = np.array([problem.n_steps - k for k in starts], float)
    assert float(batch["position"]) == pytest.approx(np.mean([o["position"] for o in ours]), rel=1e-12)
    assert float(batch["hold_speed"]) == pytest.approx(
        np.dot(holds, [o["hold_speed"] for o in ours]) / holds.sum(), rel=1e-12)


def test_the_optimum_with_its_own_time_is_the_controllers_loss_and_beats_rest():
    """A 3 cm pair in 0.25 s, its hold from its own time (0.1 + 0.1 log2(1.25) s: step 13 of at
    most 20), only the hold's distance and speed and the effort on; IPOPT from zero. The
    controller's ``loss_terms`` of the core's re-simulation of its actions is its loss to 1e-9, and
    it is no worse than rest or than the fixed-time loss's optimum, which is in turn the better
    under its own loss: the hold's start is in the problem."""
    base = dict(horizon=0.25, hold=0.05, position=0.0, hold_position=3.0, effort=1e-3, torque_change=0.0,
                hold_speed=10.0)
    settings = controller.settings_from(**base, **FITTS)
    problem = lo.Problem.of(HUMAN_LIKE, settings)
    pair = FITTS_PAIRS[0]
    assert (problem.n_steps, problem.hold_from, problem.hold_start(pair)) == (25, 20, 13)
    best = lo.solve(problem, pair)
    assert best.ok, best.status
    states, _ = lo.resimulate(problem, pair, best.actions)
    assert abs(_core_loss(HUMAN_LIKE, problem, settings, pair, states, best.actions) - best.loss) <= 1e-9
    assert abs(lo.torch_loss_terms(problem, pair, best.actions)[0]["loss"] - best.loss) <= 1e-9
    rest = problem.loss_terms(pair, np.zeros((problem.n_steps, 2)))["loss"]
    # at rest 3 cm away: weight 3 from step 13, 12 of 25 steps
    assert rest == pytest.approx(0.03 * 3.0 * 12 / 25, rel=1e-6)
    assert best.loss <= rest + 1e-12
    fixed_problem = lo.Problem.of(HUMAN_LIKE, controller.settings_from(**base))
    fixed = lo.solve(fixed_problem, pair)
    assert best.loss <= problem.loss_terms(pair, fixed.actions)["loss"] + 1e-12
    assert fixed.loss <= fixed_problem.loss_terms(pair, best.actions)["loss"] + 1e-12


def test_the_script_solves_a_fitts_timed_learners_loss_and_reuses_it_only_for_the_same_law(tmp_path, capsys):
    """experiments/loss_optimum.py on a folder trained with each reach's own time: the loss is its
    baseline.json's (fitts_slope, fitts_intercept), pairs.csv names the pair's hold start (0.05 +
    0.1 log2(1 + 0.18 / 0.12) s: step 18 of at most 25), and --optima refuses another law in one line."""
    import csv
    import importlib.util
    import json
    from pathlib import Path
    path = Path(__file__).resolve().parents[1] / "experiments" / "loss_optimum.py"
    spec = importlib.util.spec_from_file_location("loss_optimum_script", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    config = HUMAN_LIKE.replace("training", learner="gradient").replace(gradient=dict(
        steps=2, batch=3, horizon=0.3, hold=0.05, curve_rows=0, fitts_slope=0.1, fitts_intercept=0.05))
    controller.train_folder(tmp_path / "run", config, n_eval=0, progress=False)
    common = ["--pairs", "fig3", "--n", "1", "--controller", str(tmp_path / "run")]
    assert script.main([*common, "--out", str(tmp_path / "solved")]) == 0
    run = json.loads((tmp_path / "solved" / "run.json").read_text())
    assert (run["settings"]["fitts_slope"], run["settings"]["fitts_intercept"]) == (0.1, 0.05)
    with open(tmp_path / "solved" / "pairs.csv", newline="") as fh:
        row = next(csv.DictReader(fh))
    assert int(row["hold_from"]) == 18
    assert float(row["optimum_loss"]) <= float(row["learner_loss"]) + 1e-12
    assert "fitts_slope 0.1, fitts_intercept 0.05" in (tmp_path / "solved" / "table.md").read_text()
    assert script.main([*common, "--optima", str(tmp_path / "solved"), "--out", str(tmp_path / "reused")]) == 0
    assert (tmp_path / "reused" / "pairs.csv").read_text() == (tmp_path / "solved" / "pairs.csv").read_text()
    capsys.readouterr()
    for name, value, theirs in (("fitts_slope", 0.2, 0.1), ("fitts_intercept", 0.1, 0.05)):
        assert script.main([*common, "--set", f"{name}={value}", "--optima", str(tmp_path / "solved")]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error: --optima ") and "\n" not in err
        assert err.endswith(f"its loss has {name} = {theirs}, this one {value}; the optima must be of the same loss")
