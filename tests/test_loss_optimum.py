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
    plant = controller.TorchPlant(CASCADE, problem.dt)
    core_states = torch.tensor(states[:, None, :4])
    hands = plant.hand(core_states.reshape(-1, 4)).reshape(-1, 1, 2)
    terms = controller.loss_terms(plant, settings, core_states, torch.tensor(best.actions[:, None, :]), hands,
                                  torch.tensor(pair[None, 2:]))
    assert set(terms) == set(problem.active)
    core_loss = sum(problem.weights[k] * float(v) for k, v in terms.items())
    assert abs(core_loss - best.loss) <= 1e-9
    assert abs(lo.torch_loss_terms(problem, pair, best.actions)[0]["loss"] - best.loss) <= 1e-9
    first_order = lo.solve(lo.Problem.of(HUMAN_LIKE, settings), pair)
    rivals = dict(rest=np.zeros((problem.n_steps, 2)), pd=pd_actions(problem, pair), first_order=first_order.actions)
    for name, actions in rivals.items():
        assert best.loss <= problem.loss_terms(pair, actions)["loss"] + 1e-12, name
    measured = lo.measure(problem, pair[None], best.actions[:, None, :])[0]
    assert measured["horizon"]["outcome"] == "horizon" and measured["horizon"]["endpoint_error_m"] < 0.02


def test_a_loss_the_optimum_does_not_solve_is_refused():
    from handreach.errors import HandreachError
    with pytest.raises(HandreachError, match=r"^\[noise\] on: .*allowed: noise.signal_dependent = noise.constant = 0$"):
        lo.Problem.of(HUMAN_LIKE.replace("noise", signal_dependent=0.1), controller.Settings())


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
