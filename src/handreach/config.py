"""One typed config, from TOML or the CLI to the compiled core, saved beside every run.

Every field carries its unit, its allowed range and a line of doc. Defaults are
the paper's values (Table 1, §2.1, §2.3) and, where the paper is silent, values
found to learn (docs/tuning.md). ``Config.params()`` builds the named records
the numba core takes (one per section, field names as in the config, see
``_record``); ``Config.task_params()`` is its [task] group alone and
``Config.arm_params()`` the arm's record.
"""
from __future__ import annotations

import collections
import dataclasses
import functools
import math
import numbers
import os
import stat
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .core import arm as arm_core
from .core import learner as learner_core
from .core import sensor as sensor_core
from .core import task as task_core
from .errors import HandreachError

# Who learns (``training.learner``): the paper's actor-critic, Stable-Baselines3's PPO and SAC,
# and a controller trained by gradient through the arm; each has its own section of settings.
LEARNERS = ("paper", "ppo", "sac", "gradient")


def setting(default, unit, low=None, high=None, doc="", choices=None, over=None, env=True, added=False,
            check=None):
    """A config field with its unit, inclusive bounds (or choices) and doc.

    ``over(value)``: why a value above ``high`` is refused, said in the error (e.g. the
    memory it would take). ``env``: the Gymnasium environment simulates the setting
    (or it does not concern it); false: an environment refuses a config that moves it
    off its default (``Config.refuse_in_env``). ``added``: the setting came after runs
    were saved: a run's config.toml without it holds its default, the behaviour from
    before it existed, and the checkpoint's fingerprint leaves it out while it is at
    its default, so those runs still load and resume.

    ``check(value)``: a further rule the bounds cannot say (a text setting's form, a
    number's excluded band); it returns None for a good value, else the allowed values
    in words, which the error gives.

    The compiled core reads a section as a record of the same fields
    (``core_record``): a new setting reaches every kernel without another edit.
    """
    return field(default=default, metadata=dict(unit=unit, low=low, high=high, doc=doc, choices=choices, over=over,
                                                env=env, added=added, check=check))


# Memory one evaluated pair takes until evaluate returns (its row, the per-reach CSV's
# text, the summary's columns): 2.7 KiB measured as the growth of evaluate_run's peak
# RSS from 20,000 to 80,000 random pairs (CPython 3, 2-core box), rounded up.
PAIR_BYTES = 3 * 1024
MAX_PAIRS = 1_000_000   # pairs one evaluation takes: about 2.9 GiB at PAIR_BYTES


def pairs_memory(n: int) -> str:
    """What ``n`` pairs would take in memory, in words, against the limit (``MAX_PAIRS``)."""
    return f"{n:,} pairs would need about {_gib(n * PAIR_BYTES)} of memory; {pairs_limit()}"


def pairs_limit() -> str:
    """The limit on pairs, in words, with the memory it stands for."""
    return (f"the limit is {MAX_PAIRS:,} pairs, about {_gib(MAX_PAIRS * PAIR_BYTES)} "
            f"at about {PAIR_BYTES // 1024} KiB a pair")


TOML_LIMIT = 2**20        # bytes: the most a TOML file read here may hold (configs, plans, run configs)
JSON_LIMIT = 64 * 2**20   # bytes: the most a JSON file read back may hold (summaries, results)


def read_limited(path, what: str, limit: int = TOML_LIMIT, source: str | None = None) -> bytes:
    """The bytes of the regular file ``path``, refused in one line when it is anything else
    (a device such as /dev/zero, a pipe, a folder) or holds more than ``limit`` bytes: an
    unbounded read of those never ends or fills memory. ``what`` names the file in errors
    ("config", "plan"); ``source`` is what errors name as its origin (default: the path)."""
    source = source or str(path)
    try:
        # Non-blocking: opening a pipe that has no writer would otherwise wait forever.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise HandreachError(f"{source}: cannot read {what} ({exc.strerror or exc})") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = "a folder" if stat.S_ISDIR(mode) else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) \
            else "a pipe" if stat.S_ISFIFO(mode) else "a socket"
        raise HandreachError(f"{source}: is {kind}, not a regular file; the {what} must be a file")
    with os.fdopen(fd, "rb") as f:
        try:
            data = f.read(limit + 1)
        except OSError as exc:
            raise HandreachError(f"{source}: cannot read {what} ({exc.strerror or exc})") from None
    if len(data) > limit:
        size = f"{limit / 2**20:g} MiB" if limit >= 2**20 else f"{limit:,} bytes"
        raise HandreachError(f"{source}: larger than {size}, the most a {what} file may hold")
    return data


def _gib(size: float) -> str:
    gib = size / 2**30
    if gib < 1:
        return f"{size / 2**20:.1f} MiB"
    return f"{gib:,.0f} GiB" if gib >= 10 else f"{gib:.1f} GiB"


@dataclass(frozen=True)
class ArmConfig:
    """Table 1. Inertias are those of uniform rods about their joints (I = M l^2 / 3)."""
    mass1: float = setting(2.0, "kg", 0.01, 100.0, "mass of link 1")
    mass2: float = setting(2.0, "kg", 0.01, 100.0, "mass of link 2")
    length1: float = setting(0.3, "m", 0.05, 2.0, "length of link 1")
    length2: float = setting(0.3, "m", 0.05, 2.0, "length of link 2")
    friction1: float = setting(0.4, "N m s", 0.0, 10.0, "viscous friction B1 at the shoulder")
    friction2: float = setting(0.2, "N m s", 0.0, 10.0, "viscous friction B2 at the elbow")
    tau_max1: float = setting(8.0, "N m", 0.01, 1000.0, "torque limit of joint 1")
    tau_max2: float = setting(4.0, "N m", 0.01, 1000.0, "torque limit of joint 2")
    base_x: float = setting(-0.12, "m", -1.0, 1.0, "shoulder x in sensor coordinates")
    base_y: float = setting(0.0, "m", -1.0, 1.0, "shoulder y in sensor coordinates")


@dataclass(frozen=True)
class TaskConfig:
    """§2.1: sensor, reward, penalty, limits, ranges."""
    dt: float = setting(0.02, "s", 0.001, 0.1, "RK4 step while learning")
    eval_dt: float = setting(0.01, "s", 0.001, 0.1, "RK4 step when evaluating after learning")
    max_time: float = setting(4.0, "s", 0.1, 60.0, "a trial that has not reached by then times out (paper: 'many' steps)")
    touch_size: float = setting(0.06, "m", 0.0, sensor_core.FIELD_SIZE, "hand and target squares touch when |dx| and |dy| are below this")
    speed_limit: float = setting(0.06 * math.sqrt(8.0), "m/s", 0.0, 10.0, "hand speed below which touching is rewarded")
    velocity_limit: float = setting(math.pi, "rad/s", 0.1, 100.0, "joint velocities are clipped to +-this and "
                                    "coded over +-this")
    velocity_clip: bool = setting(True, "-", doc="clip joint velocities at task.velocity_limit (the paper); false: no "
                                  "limit (the coding range stays +-velocity_limit)")
    reward: float = setting(0.4, "value", 0.0, 0.5, "reward on reaching, and V_max")
    penalty: float = setting(-0.4, "value", -0.5, 0.0, "penalty at a joint limit, and V_min")
    target_low: float = setting(0.03, "m", 0.0, sensor_core.FIELD_SIZE, "targets are uniform in (target_low, target_high)^2")
    target_high: float = setting(0.27, "m", 0.0, sensor_core.FIELD_SIZE, "see target_low")
    start_low: float = setting(-0.09, "m", -0.5, 0.5, "widest start range: [start_low, start_high]^2 within reach")
    start_high: float = setting(0.39, "m", -0.5, 0.8, "see start_low")
    localization: str = setting("triangle", "-", doc="receptive-field shape coding angles and velocities",
                                choices=("triangle", "gaussian"))
    clock_seen: bool = setting(False, "-", doc="the network also sees the time since the trial's start as a "
                               "fraction of task.max_time, clipped to [0, 1] and localised over [0, 1] after every "
                               "other input (10 more), in learning, evaluation and HandReach-v0 alike; false: not "
                               "seen (the paper's inputs)", added=True)


@dataclass(frozen=True)
class LearnerConfig:
    """§2.3: the network and Temporal-Smoothing learning with the Adaptive Slope Method."""
    hidden: int = setting(20, "neurons", 1, 1000, "hidden neurons")
    learning_rate: float = setting(0.5, "-", 1e-6, 10.0, "back-propagation rate")
    eta: float = setting(1.0, "-", 0.0, 10.0, "critic training constant of eq. (5)")
    zeta: float = setting(1.0, "-", 0.0, 1000.0, "actor training constant of eq. (6)")
    beta: float = setting(0.9996, "-", 0.0, 1.0, "attenuation of N_max in eq. (4)")
    actor_rule: str = setting("printed", "-", doc="m_s = m + zeta rnd dV ('printed') or zeta rnd (dV - dV_ideal) ('td')",
                              choices=("printed", "td"))
    clip_value_signal: bool = setting(True, "-", doc="keep the critic's training signal inside [penalty, reward] "
                                      "(V_min, V_max: 'the limits of the value'; docs/readings.md)")
    n_max_start: float = setting(100.0, "steps", 1.0, 1e6, "N_max before the first success")
    init_range: float = setting(1.0, "-", 0.0, 10.0, "input->hidden weights start uniform in +-this; hidden->output at 0")
    amplitude_max: float = setting(1.0, "-", 0.0, 10.0, "exploration amplitude A while the relative gain is <= 0")
    amplitude_min: float = setting(0.05, "-", 0.0, 10.0, "floor of A; A = clip(A_max (1 - gain), A_min, A_max)")
    gain_rate: float = setting(0.01, "1/step", 0.0, 1.0, "rate of the running mean of dV / dV_ideal")
    fixed_amplitude_from: int = setting(0, "trials", 0, 1_000_000_000, "from this trial on, the exploration "
                                        "amplitude stays at learner.amplitude_min instead of following the relative "
                                        "gain (a schedule, e.g. from stopping.from_trial, once a stop is taught); "
                                        "0: off, the gain rule throughout (the paper)", added=True)


@dataclass(frozen=True)
class CurriculumConfig:
    """§2.1: the start range widens with progress; after a timeout the target moves toward the hand."""
    radius_start: float = setting(0.1, "m", 0.07, 1.0, "first half-width of the start square around the target (> touch_size)")
    radius_max: float = setting(0.36, "m", 0.07, 1.0, "half-width at which the start range is the full range")
    radius_growth: float = setting(1.05, "-", 1.0, 10.0, "factor applied to the half-width at each widening")
    block: int = setting(100, "trials", 1, 1_000_000, "fresh trials per curriculum decision")
    threshold: float = setting(0.8, "-", 0.0, 1.0, "success fraction over a block that widens the range")
    target_pull: float = setting(0.25, "-", 0.0, 1.0, "after a timeout, the retried target moves this fraction toward the start")


@dataclass(frozen=True)
class SensorConfig:
    """A variant: the sensor's resolution, or exact coordinates in place of the image."""
    cells: int = setting(5, "cells", 1, 30, "cells per side of the visual field (the paper: 5)")
    field_size: float = setting(sensor_core.FIELD_SIZE, "m", 0.06, 1.0, "side of the square visual field; the hand "
                                "and target squares keep their 0.06 m")
    input: str = setting("visual", "-", doc="'visual': the cells; 'oracle': hand and target x, y each localised "
                         "over 0..field_size (10 fields, like the joint angles)", choices=("visual", "oracle"))


@dataclass(frozen=True)
class CriticConfig:
    """A variant: the critic. Defaults are the paper's (Temporal Smoothing, Adaptive Slope)."""
    rule: str = setting("ts", "-", doc="'ts': Temporal Smoothing, eq. (5); 'td0': TD(0), target gamma V(t) - cost "
                        "(docs/readings.md)", choices=("ts", "td0"))
    gamma: float = setting(0.98, "1/step", 0.0, 1.0, "TD(0) discount per step (critic.rule = 'td0' only)")
    adaptive_slope: bool = setting(True, "-", doc="eq. (4) shrinks N_max with faster successes; false: N_max stays "
                                   "learner.n_max_start")


@dataclass(frozen=True)
class EffortConfig:
    """A variant: an effort cost per step of commanded torque and of its change (0: none, the paper)."""
    weight: float = setting(0.0, "value/s", 0.0, 100.0, "cost w sum_i (tau_i / tau_max_i)^2 dt per step, "
                            "subtracted from the value's rise (docs/readings.md)")
    change_weight: float = setting(0.0, "value s", 0.0, 100.0, "torque-change cost w_c sum_i (d tau_i / "
                                   "tau_max_i)^2 / dt per step, d tau the change of the commanded torque since "
                                   "the previous step (from 0 at a start), paid as the effort cost is; 0: off",
                                   added=True)
    charged_on: str = setting("command", "-", doc="the torque both costs are charged on: 'command', the "
                              "command the plant is sent, the learner's exploration noise included; 'mean', "
                              "the network's command without that noise, so that the cost prices the "
                              "policy's movement, not its exploration (docs/readings.md). Evaluation acts "
                              "without that noise, so there the two are the same; the Gymnasium environment "
                              "cannot tell an agent's noise from its action and charges the action it is sent",
                              choices=("command", "mean"), env=False, added=True)


@dataclass(frozen=True)
class ActuatorConfig:
    """A variant: actuator dynamics, first or second order (0: the torque is the command, the paper)."""
    time_constant: float = setting(0.0, "s", 0.0, 1.0, "low-pass from command to joint torque, exact per step; "
                                   "reset to 0 at each trial start")
    activation_time_constant: float = setting(0.0, "s", 0.0, 1.0, "second-order actuator: the command first "
                                              "drives an activation through a low-pass of this time constant "
                                              "(e.g. 0.03-0.04), which drives the torque through "
                                              "actuator.time_constant (activation, then force); exact per step, "
                                              "equal constants included; 0: off", added=True)
    seen: bool = setting(False, "-", doc="the network also sees the torque the actuator applies: each joint's "
                         "localised over +-its tau_max after the joint speeds (20 more inputs); needs "
                         "actuator.time_constant or activation_time_constant > 0; false: not seen (the state is "
                         "then partly hidden)")


@dataclass(frozen=True)
class NoiseConfig:
    """A variant: motor noise while learning, optionally in evaluation (both 0: none, the paper)."""
    signal_dependent: float = setting(0.0, "-", 0.0, 2.0, "torque noise SD per unit of |commanded torque|")
    constant: float = setting(0.0, "-", 0.0, 1.0, "constant torque noise SD as a fraction of the joint's tau_max")
    in_evaluation: bool = setting(False, "-", doc="the same noise in evaluation's reaches too, drawn from a stream "
                                  "seeded by evaluation.seed and the pair (the same noisy reach for the same pair); "
                                  "false: evaluation reaches without noise")


@dataclass(frozen=True)
class StoppingConfig:
    """A variant: the reward needs the hand at rest on the target (dwell 0: the paper's rule)."""
    dwell: float = setting(0.0, "s", 0.0, 2.0, "time the hand must stay touching the target below stopping.speed "
                           "before the reward; 0: off (touch below task.speed_limit)")
    speed: float = setting(0.05, "m/s", 0.0, 10.0, "hand speed under which a touching step counts toward the dwell")
    from_trial: int = setting(0, "trials", 0, 1_000_000_000, "learning uses the paper's rule before this trial "
                              "and the dwell from it on (a stopping curriculum); evaluation always uses the dwell")
    ramp_trials: int = setting(0, "trials", 0, 1_000_000_000, "from stopping.from_trial, the dwell's speed falls "
                               "linearly from task.speed_limit to stopping.speed over this many trials; 0: at once")
    hold_learning: str = setting("ts", "-", doc="how the learner trains a step from one hold state to the next "
                                 "(both touching below the dwell's speed, the dwell counting): 'ts' as every step "
                                 "(the critic asks the value to rise by dV_ideal); 'none': no critic, actor or gain "
                                 "update on those steps; 'td0': the TD(0) target gamma V(t) - cost with "
                                 "critic.gamma there (docs/readings.md)", choices=("ts", "none", "td0"),
                                 added=True)
    seen: bool = setting(False, "-", doc="the network also sees the time held so far: the dwell's count as a "
                         "fraction of stopping.dwell, localised over [0, 1] after the joint speeds and any "
                         "torques (10 more inputs), so that the hold's states differ; needs stopping.dwell > 0; "
                         "false: not seen (the paper's inputs)", added=True)


@dataclass(frozen=True)
class TrainingConfig:
    """The run: which learner, its seed; the paper's learner's budget, logging and checkpoints."""
    learner: str = setting("paper", "-", doc="who learns: 'paper', the paper's actor-critic ([learner], its budget "
                           "training.trials); 'ppo' or 'sac', Stable-Baselines3 on HandReach-v0 ([ppo], [sac]; "
                           "ppo.policy = 'lstm': sb3-contrib's RecurrentPPO); "
                           "'gradient', a controller trained by gradient through a torch copy of the arm "
                           "([gradient]); the last three need the sb3 extra", choices=LEARNERS, added=True)
    trials: int = setting(1_000_000, "trials", 1, 10**9, "learning budget (paper: 1,000,000)")
    seed: int = setting(0, "-", 0, 2**63 - 1, "seeds initial weights, targets, starts and exploration")
    log_block: int = setting(10_000, "trials", 1, 10**9, "trials per row of learning.csv")
    checkpoint_every: int = setting(100_000, "trials", 1, 10**9, "trials between periodic checkpoints")


@dataclass(frozen=True)
class EvaluationConfig:
    """Evaluation of the learned policy without exploration."""
    n: int = setting(1000, "pairs", 1, MAX_PAIRS, "random start/target pairs when no pairs file is given",
                     over=pairs_memory)
    seed: int = setting(12345, "-", 0, 2**63 - 1, "seed of the random evaluation pairs")


def _hidden_widths(value) -> str | None:
    """None for comma-separated widths of 1 to 4096 ('64,64'), else the allowed form."""
    parts = str(value).split(",")
    if all(p.strip().isascii() and p.strip().isdigit() and 1 <= int(p) <= 4096 for p in parts) and len(parts) <= 8:
        return None
    return "1 to 8 comma-separated widths, each a whole number from 1 to 4096, e.g. '64,64'"


# The gradient trainer's step: 0 means task.eval_dt. Below 1 ms a 1.2 s reach is over 1,200
# steps of a batch kept for backpropagation (memory grows as 1 / dt): 1 ms is the core's own floor.
def _gradient_dt(value) -> str | None:
    return None if value == 0.0 or value >= 0.001 else "0 (task.eval_dt) or 0.001..0.1 s (the core's smallest step)"


@dataclass(frozen=True)
class GradientConfig:
    """training.learner = 'gradient': a controller trained by backpropagation through time through the
    torch copy of the arm (``handreach.gradient.controller``, its loss in its docstring). The plant
    and task are the config's other sections."""
    steps: int = setting(300, "gradient steps", 1, 10**7, "training budget: batches of reaches", added=True)
    batch: int = setting(64, "reaches", 1, 4096, "reaches per batch", added=True)
    hidden: str = setting("64,64", "neurons", doc="widths of the tanh hidden layers, comma-separated",
                          check=_hidden_widths, added=True)
    lr: float = setting(5e-3, "-", 0.0, 1.0, "Adam's step size", added=True)
    lr_final: float = setting(5e-4, "-", 0.0, 1.0, "the step size falls geometrically to this by the last step "
                              "(at most gradient.lr)", added=True)
    grad_clip: float = setting(1.0, "-", 0.0, 1e6, "largest gradient norm (0: no clip)", added=True)
    horizon: float = setting(1.2, "s", 0.01, 60.0, "each training reach's length", added=True)
    dt: float = setting(0.0, "s", 0.0, 0.1, "the training step; 0: task.eval_dt, the evaluation's step",
                        check=_gradient_dt, added=True)
    hold: float = setting(0.4, "s", 0.0, 60.0, "the end of the horizon, weighted more: the hand should stay "
                          "(at most gradient.horizon)", added=True)
    position: float = setting(1.0, "1/m", 0.0, 1e6, "weight of the hand-to-target distance over the whole horizon",
                              added=True)
    hold_position: float = setting(2.0, "1/m", 0.0, 1e6, "added to the distance's weight during the hold "
                                   "(position 0: only the end counts)", added=True)
    distance: str = setting("linear", "-", doc="the distance term's form: 'linear', |hand - target| [m] "
                            "(MotorNet's); 'squared', |hand - target|^2 [m^2] (position and hold_position then "
                            "per m^2): under [noise]'s motor noise its mean over the hold is the endpoint's "
                            "variance plus its squared bias (Harris & Wolpert 1998)",
                            choices=("linear", "squared"), added=True)
    effort: float = setting(1e-3, "-", 0.0, 1e6, "weight of sum_i a_i^2, a = tau / tau_max", added=True)
    torque_change: float = setting(30.0, "-", 0.0, 1e6, "weight of sum_i (change of a_i per 10 ms)^2", added=True)
    joint_limit: float = setting(100.0, "1/rad^2", 0.0, 1e6, "weight of the squared angle beyond [0, pi]",
                                 added=True)
    hand_jerk: float = setting(0.0, "(s^3/m)^2", 0.0, 1e6, "weight of the hand's squared jerk (Flash & Hogan); "
                               "0: off", added=True)
    hold_speed: float = setting(0.0, "(s/m)^2", 0.0, 1e6, "weight of the hand's squared speed in the hold; 0: off",
                                added=True)
    fitts_slope: float = setting(0.0, "s/bit", 0.0, 10.0, "each reach's own time, Fitts's law in its Shannon form "
                                 "(Fitts 1954; MacKenzie 1992): T = gradient.fitts_intercept + fitts_slope * "
                                 "log2(1 + D / W), D its start-to-target distance, W = 2 task.touch_size the "
                                 "target's width; its hold (distance weighted more, hold_speed) runs from T to the "
                                 "horizon's end, T at most horizon - hold; 0: off, every reach's time is "
                                 "gradient.horizon - gradient.hold", added=True)
    fitts_intercept: float = setting(0.0, "s", 0.0, 60.0, "the time law's intercept (gradient.fitts_slope > 0)",
                                     added=True)
    policy: str = setting("mlp", "-", doc="the policy network: 'mlp', tanh hidden layers (gradient.hidden) and a "
                          "tanh head, no memory; 'gru', a GRU cell of gradient.gru_size units (its hidden state zero "
                          "at each reach's start, not learned) and a tanh head, gradient.hidden unused (MotorNet's "
                          "default)", choices=("mlp", "gru"), added=True)
    gru_size: int = setting(64, "units", 1, 4096, "the GRU's hidden units (gradient.policy = 'gru')", added=True)
    clock: str = setting("none", "-", doc="time inputs of the policy, localised like the joint angles (10 fields "
                         "each, after the sensor's inputs): 'none'; 'elapsed', the time since the reach began over "
                         "[0, gradient.horizon]; 'elapsed+left', also the time to go, gradient.horizon - "
                         "gradient.hold - t, over [0, horizon - hold] (0 from then on: a fixed-time reach's "
                         "deadline)", choices=("none", "elapsed", "elapsed+left"), added=True)
    plateau_steps: int = setting(0, "gradient steps", 0, 10**6, "stop once the mean training loss over the last "
                                 "this many steps has fallen by no more than gradient.plateau_tol against the "
                                 "block before (checked every this many steps); 0: off, train all gradient.steps",
                                 added=True)
    plateau_tol: float = setting(0.01, "-", 0.0, 1.0, "the plateau rule's smallest relative fall of the block mean "
                                 "that keeps training (gradient.plateau_steps > 0)", added=True)
    curve_rows: int = setting(10, "rows", 0, 1000, "learning-curve rows (core reaches of curve_pairs pairs)",
                              added=True)
    curve_pairs: int = setting(100, "pairs", 1, 10**5, "pairs per learning-curve row", added=True)
    checkpoint_seconds: float = setting(15.0, "s", 0.1, 86400.0, "wall time between checkpoints of the "
                                        "training state (a kill loses at most this much work)", added=True)
    compile: bool = setting(False, "-", doc="roll out each step of policy and plant through torch.compile "
                            "(inductor; needs a C++ compiler): several times less CPU per gradient step, after a "
                            "compile at the trainer's start (about a minute of CPU on first use, seconds once "
                            "inductor's disk cache holds it). Its float64 loss matches the eager rollout's to "
                            "about 1e-15, not bit for bit: a run's bits depend on this setting, and one seed "
                            "with it fixed still fixes a run (resume included); false: the eager rollout",
                            added=True)

    def widths(self) -> list[int]:
        return [int(w) for w in self.hidden.split(",")]


@dataclass(frozen=True)
class PPOConfig:
    """training.learner = 'ppo': Stable-Baselines3's PPO on HandReach-v0 (``handreach.rl.baselines``):
    8 environments x 256 steps per update, otherwise SB3's defaults (docs/baselines.md)."""
    steps: int = setting(1_000_000, "environment steps", 1, 10**10, "training budget", added=True)
    n_envs: int = setting(8, "environments", 1, 1024, "environments stepped together", added=True)
    n_steps: int = setting(256, "steps", 1, 10**7, "steps per environment per update", added=True)
    batch_size: int = setting(256, "steps", 1, 10**7, "minibatch size", added=True)
    n_epochs: int = setting(10, "epochs", 1, 1000, "passes over each rollout", added=True)
    learning_rate: float = setting(3e-4, "-", 0.0, 1.0, "Adam's step size", added=True)
    gamma: float = setting(0.99, "1/step", 0.0, 1.0, "discount per step", added=True)
    gae_lambda: float = setting(0.95, "-", 0.0, 1.0, "GAE's lambda", added=True)
    clip_range: float = setting(0.2, "-", 0.0, 10.0, "PPO's clip of the probability ratio", added=True)
    ent_coef: float = setting(0.0, "-", 0.0, 10.0, "entropy bonus", added=True)
    vf_coef: float = setting(0.5, "-", 0.0, 100.0, "value loss weight", added=True)
    max_grad_norm: float = setting(0.5, "-", 0.0, 1e6, "largest gradient norm", added=True)
    start_radius: float = setting(0.0, "m", 0.0, 1.0, "training starts within this half-width around the target; "
                                  "0: curriculum.radius_max, the full range", added=True)
    eval_every: int = setting(0, "environment steps", 0, 10**10, "steps between learning-curve rows; 0: a "
                              "twentieth of the budget, at least one rollout", added=True)
    curve_pairs: int = setting(100, "pairs", 1, 10**5, "pairs per learning-curve row", added=True)
    checkpoint_seconds: float = setting(15.0, "s", 0.1, 86400.0, "wall time between checkpoints of the "
                                        "training state, taken between two rollouts (a kill loses at most "
                                        "this much work and a rollout)", added=True)
    policy: str = setting("mlp", "-", doc="the policy network: 'mlp', SB3's MlpPolicy (tanh hidden layers, no "
                          "memory); 'lstm', sb3-contrib's RecurrentPPO with MlpLstmPolicy (an LSTM of "
                          "ppo.lstm_size units before the tanh layers, its state zero at each episode's start; "
                          "the critic has an LSTM of its own)", choices=("mlp", "lstm"), added=True)
    lstm_size: int = setting(256, "units", 1, 4096, "the LSTM's hidden units (ppo.policy = 'lstm'; "
                             "sb3-contrib's default)", added=True)


@dataclass(frozen=True)
class SACConfig:
    """training.learner = 'sac': Stable-Baselines3's SAC on HandReach-v0 with SB3's defaults
    (one gradient step per environment step)."""
    steps: int = setting(20_000, "environment steps", 1, 10**10, "training budget", added=True)
    n_envs: int = setting(1, "environments", 1, 1024, "environments stepped together", added=True)
    buffer_size: int = setting(1_000_000, "transitions", 1, 10**8, "replay buffer size", added=True)
    learning_starts: int = setting(1000, "steps", 0, 10**10, "steps before learning starts", added=True)
    batch_size: int = setting(256, "transitions", 1, 10**7, "minibatch size", added=True)
    learning_rate: float = setting(3e-4, "-", 0.0, 1.0, "Adam's step size", added=True)
    gamma: float = setting(0.99, "1/step", 0.0, 1.0, "discount per step", added=True)
    tau: float = setting(0.005, "-", 0.0, 1.0, "target network's soft-update rate", added=True)
    train_freq: int = setting(1, "steps", 1, 10**7, "environment steps between updates", added=True)
    gradient_steps: int = setting(1, "steps", 1, 10**5, "gradient steps per update", added=True)
    start_radius: float = setting(0.0, "m", 0.0, 1.0, "training starts within this half-width around the target; "
                                  "0: curriculum.radius_max, the full range", added=True)
    eval_every: int = setting(0, "environment steps", 0, 10**10, "steps between learning-curve rows; 0: a "
                              "twentieth of the budget", added=True)
    curve_pairs: int = setting(100, "pairs", 1, 10**5, "pairs per learning-curve row", added=True)
    checkpoint_seconds: float = setting(15.0, "s", 0.1, 86400.0, "wall time between checkpoints of the "
                                        "training state (the replay buffer's filled rows included), taken "
                                        "between two updates (a kill loses at most this much work)", added=True)


# Load-time geometry check (``Config._check_geometry``): grid sizes and the
# smallest acceptable share of valid starts in a start square.
CHECK_TARGETS = 9            # targets per side of the grid over the target range
CHECK_STARTS = 20            # starts per side of the grid over each start square
MIN_START_FRACTION = 0.02


SECTIONS = dict(arm=ArmConfig, task=TaskConfig, learner=LearnerConfig,
                curriculum=CurriculumConfig, sensor=SensorConfig, critic=CriticConfig, effort=EffortConfig, actuator=ActuatorConfig,
                noise=NoiseConfig, stopping=StoppingConfig, training=TrainingConfig, evaluation=EvaluationConfig,
                gradient=GradientConfig, ppo=PPOConfig, sac=SACConfig)

_KINDS = {"float": float, "int": int, "bool": bool, "str": str}


def _kind(f) -> type:
    """A section field's Python type (annotations are strings here)."""
    return f.type if isinstance(f.type, type) else _KINDS[f.type]


def _coded(f, value, kind):
    """A setting's value as the core reads it: a choice of strings as its index in
    ``choices`` (the core's codes, e.g. ``core.learner.PRINTED``, follow that order),
    anything else converted to the record field's ``kind``."""
    if _kind(f) is str:
        return f.metadata["choices"].index(value)
    return kind(value)


def core_record(name: str, section_cls, types=None, extra=None):
    """The record (a NamedTuple of floats, ints and bools) the compiled core reads for a
    config section: the section's fields in its order, a choice of strings coded as an
    int (``_coded``), each defaulting to the section's default.

    ``types``: {field: type} for a field the core reads as another type (a count as a
    float for float arithmetic); ``extra``: {field: (type, default)} for fields derived
    from the section that ``Config`` fills (a duration in steps). One source of truth:
    a field added to the section is a field of its record."""
    types, extra = types or {}, extra or {}
    kinds, defaults = {}, []
    for f in dataclasses.fields(section_cls):
        kind = types.get(f.name, _kind(f))
        kinds[f.name] = int if kind is str else kind
        defaults.append(_coded(f, f.default, kinds[f.name]))
    for key, (kind, default) in extra.items():
        kinds[key] = kind
        defaults.append(default)
    record = collections.namedtuple(name, list(kinds), defaults=defaults, module=__name__)
    record.__annotations__ = kinds
    record.__doc__ = f"Config section [{_section_name(section_cls)}] as the compiled core reads it (``core_record``)."
    return record


def _section_name(section_cls) -> str:
    return next(key for key, cls in SECTIONS.items() if cls is section_cls)


# The core's records of the sections that map onto it field for field (``Config.params``).
LearnerParams = core_record("LearnerParams", LearnerConfig)
CurriculumParams = core_record("CurriculumParams", CurriculumConfig)
CriticParams = core_record("CriticParams", CriticConfig)
EffortParams = core_record("EffortParams", EffortConfig)
ActuatorParams = core_record("ActuatorParams", ActuatorConfig)
NoiseParams = core_record("NoiseParams", NoiseConfig)
StoppingParams = core_record("StoppingParams", StoppingConfig, types=dict(from_trial=float, ramp_trials=float),
                             extra=dict(dwell_steps=(int, 0)))   # stopping.dwell in steps of dt; 0 = off


@dataclass(frozen=True)
class Config:
    """Every setting of a run, typed and checked: one frozen section per TOML table.

    The defaults are the paper's settings; ``handreach train`` saves the whole
    resolved config as the run's ``config.toml`` (``to_toml``), with each
    setting's unit and allowed values in a comment.

    Parameters
    ----------
    arm, task, learner, curriculum, sensor, critic, effort, actuator, noise, stopping, training, evaluation : section
        The sections (``ArmConfig``, ``TaskConfig``, ...); each defaults to its
        own defaults. Build a config with ``load`` (a TOML file), ``from_dict``
        or ``replace``, which check every value; the constructor does not.

    Examples
    --------
    >>> from handreach import Config
    >>> config = Config().replace(learner={"hidden": 40}, training={"trials": 50_000})
    >>> config.learner.hidden, config.training.trials
    (40, 50000)
    >>> config.replace("learner", zeta=2).learner.zeta
    2.0
    """
    arm: ArmConfig = field(default_factory=ArmConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    critic: CriticConfig = field(default_factory=CriticConfig)
    effort: EffortConfig = field(default_factory=EffortConfig)
    actuator: ActuatorConfig = field(default_factory=ActuatorConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    stopping: StoppingConfig = field(default_factory=StoppingConfig)
    training: TrainingConfig = field(default_factory=TrainingConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)
    gradient: GradientConfig = field(default_factory=GradientConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    sac: SACConfig = field(default_factory=SACConfig)

    # ---- building -------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict, source: str = "config") -> "Config":
        """A config from a nested dict ({section: {key: value}}) over the defaults, every value checked.

        Parameters
        ----------
        data : dict
            Any subset of the sections and their keys.
        source : str
            What errors name as the origin (a file's path, ``"--set"``).

        Returns
        -------
        Config

        Raises
        ------
        HandreachError
            On an unknown section or key, a value of the wrong type or out of its
            range, or settings that contradict each other.
        """
        if not isinstance(data, dict):
            raise HandreachError(f"{source}: expected a table of sections {sorted(SECTIONS)}")
        sections = {}
        for name in data:
            if name not in SECTIONS:
                raise HandreachError(f"{source}: unknown section [{name}]; allowed: {', '.join(SECTIONS)}")
        for name, section_cls in SECTIONS.items():
            values = data.get(name, {})
            if not isinstance(values, dict):
                raise HandreachError(f"{source}: [{name}] must be a table of keys")
            sections[name] = _build_section(section_cls, name, values, source)
        config = cls(**sections)
        config._check_relations(source)
        return config

    @classmethod
    def load(cls, path, source: str | None = None) -> "Config":
        """Read a TOML config file (any subset of the sections; the rest keep their defaults).

        Parameters
        ----------
        path : str or os.PathLike
            The file, UTF-8 (a leading byte-order mark is allowed): e.g. a run's
            ``config.toml`` or one of ``configs/``.
        source : str, optional
            What errors name as the origin (default: the path).

        Returns
        -------
        Config

        Raises
        ------
        HandreachError
            If the file cannot be read, is not a regular file, holds more than
            ``TOML_LIMIT`` bytes (1 MiB), is not UTF-8 or not TOML, or a value is
            refused as by ``from_dict``.

        Examples
        --------
        >>> from handreach import Config
        >>> config = Config.load("runs/demo/config.toml")  # doctest: +SKIP
        """
        path = Path(path)
        source = source or str(path)
        data = read_limited(path, "config", source=source)
        try:
            # utf-8-sig: a leading byte-order mark (Windows editors, Excel) is dropped, not read as TOML.
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise HandreachError(f"{source}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
                                 f"save the config as UTF-8") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise HandreachError(f"{source}: not valid TOML ({exc})") from None
        return cls.from_dict(data, source)

    def replace(self, section=None, name: str | None = None, value=None, **values) -> "Config":
        """A copy with some settings changed, checked like a file.

        Three spellings of the same change::

            config.replace(learner={"zeta": 2}, training={"seed": 3})   # sections, as in a TOML file
            config.replace("learner", zeta=2)                           # one section's keys
            config.replace("learner", "zeta", value=2)                  # one key

        Parameters
        ----------
        section : str or dict, optional
            The section whose keys ``values`` are; or a dict {section: {key: value}}.
            Left out, each keyword is a section and its value a dict of its keys.
        name : str, optional
            One key of ``section``, set to ``value``.
        value : object
            The value of ``name``.
        **values
            Keys of ``section``, or (without ``section``) sections as dicts.

        Returns
        -------
        Config

        Raises
        ------
        HandreachError
            On an unknown section or key, or a value ``from_dict`` refuses.
        """
        if section is None or isinstance(section, dict):
            if name is not None:
                raise HandreachError(f"Config.replace: a key ({name!r}) needs its section first: "
                                     f"replace('learner', {name!r}, value=...)")
            changes = dict(section or {})
            overlap = sorted(set(changes) & set(values))
            if overlap:
                raise HandreachError(f"Config.replace: section(s) {', '.join(overlap)} given twice")
            changes.update(values)
        else:
            if section not in SECTIONS:
                raise HandreachError(f"unknown section '{section}'; allowed: {', '.join(SECTIONS)}")
            if name is not None:
                values[name] = value
            changes = {section: values}
        data = self.to_dict()
        for key, keys in changes.items():
            if key not in SECTIONS:
                raise HandreachError(f"Config.replace: unknown section '{key}'; allowed: {', '.join(SECTIONS)} "
                                     f"(or name the section first: replace('learner', {key}=...))")
            if not isinstance(keys, dict):
                raise HandreachError(f"Config.replace: {key}={keys!r} must be a dict of [{key}] keys, "
                                     f"e.g. {key}={{...}}")
            data[key].update(keys)
        return Config.from_dict(data, source="override")

    def with_overrides(self, assignments, source: str = "--set") -> "Config":
        """Apply 'section.key=value' strings (values parsed as TOML, bare words as strings)."""
        data = self.to_dict()
        for text in assignments:
            key, value = parse_assignment(text, source)
            section, _, name = key.partition(".")
            if section not in SECTIONS:
                raise HandreachError(f"{source} {text}: unknown section '{section}'; allowed: {', '.join(SECTIONS)}")
            data[section][name] = value
        return Config.from_dict(data, source=source)

    # ---- writing --------------------------------------------------------
    def to_dict(self) -> dict:
        """Every setting as a nested dict {section: {key: value}} (``from_dict``'s input)."""
        return {name: dataclasses.asdict(getattr(self, name)) for name in SECTIONS}

    def to_toml(self) -> str:
        """The whole resolved config, with units and allowed ranges as comments."""
        lines = ["# handreach config: every setting, resolved. Units and allowed values in comments.", ""]
        for name, section_cls in SECTIONS.items():
            lines.append(f"[{name}]")
            section = getattr(self, name)
            for f in dataclasses.fields(section_cls):
                value = getattr(section, f.name)
                lines.append(f"{f.name} = {_toml_value(value)}  # {_describe(f)}")
            lines.append("")
        return "\n".join(lines)

    def refuse_in_env(self, what: str):
        """A one-line HandreachError, naming them, if settings that the Gymnasium
        environment does not simulate (``setting``'s ``env`` false) are off their
        defaults; ``what`` names the environment in the message."""
        off = [(f"{name}.{f.name}", getattr(getattr(self, name), f.name), f.default)
               for name, section_cls in SECTIONS.items() for f in dataclasses.fields(section_cls)
               if not f.metadata["env"] and getattr(getattr(self, name), f.name) != f.default]
        if off:
            raise HandreachError(f"{what} does not simulate " + ", ".join(f"{k} = {v!r}" for k, v, _ in off)
                                 + "; allowed: only the default (" + ", ".join(f"{k} = {d!r}" for k, _, d in off) + ")")

    # ---- to the core ----------------------------------------------------
    @property
    def max_steps(self) -> int:
        """Steps before a learning trial times out: task.max_time at task.dt."""
        return task_core.step_count(self.task.max_time, self.task.dt)

    def arm_params(self) -> arm_core.ArmParams:
        a = self.arm
        return arm_core.make_arm_params(a.mass1, a.mass2, a.length1, a.length2, a.friction1, a.friction2,
                                        a.tau_max1, a.tau_max2, a.base_x, a.base_y)

    def task_params(self) -> task_core.TaskParams:
        """The [task] group: what the task's own functions (outcome, samplers) read."""
        t = self.task
        return _record(task_core.TaskParams, t, max_steps=self.max_steps, value_max=t.reward, value_min=t.penalty,
                       velocity_limit=t.velocity_limit if t.velocity_clip else math.inf,
                       sensor=self.sensor_params())

    def sensor_params(self) -> sensor_core.SensorParams:
        """What the network sees (``core.sensor.SensorParams``)."""
        s, t = self.sensor, self.task
        return sensor_core.SensorParams(
            n_cells=s.cells, cell_size=s.field_size / s.cells, field_size=s.field_size,
            object_size=sensor_core.OBJECT_SIZE,
            input_mode=sensor_core.VISUAL if s.input == "visual" else sensor_core.ORACLE,
            localization=sensor_core.TRIANGLE if t.localization == "triangle" else sensor_core.GAUSSIAN,
            velocity_range=t.velocity_limit, torque_input=self.actuator.seen,
            torque_range1=self.arm.tau_max1, torque_range2=self.arm.tau_max2, held_input=self.stopping.seen,
            clock_input=t.clock_seen)

    @property
    def reward_speed_limit(self) -> float:
        """The hand speed [m/s] under which a touch is rewarded at the end of learning (and in
        evaluation): stopping.speed under a [stopping] dwell, else the paper's task.speed_limit."""
        return self.stopping.speed if self.stopping.dwell > 0.0 else self.task.speed_limit

    @property
    def n_inputs(self) -> int:
        """Network inputs of this config (``core.sensor.n_inputs``): 65 for the paper's sensor.
        Its Python body (integer arithmetic on the record): a count needs no compile."""
        return int(sensor_core.n_inputs.py_func(self.sensor_params()))

    def params(self) -> learner_core.Params:
        """Every group the learning loop reads (``core.learner.Params``)."""
        return learner_core.Params(
            task=self.task_params(),
            learner=_record(LearnerParams, self.learner),
            curriculum=_record(CurriculumParams, self.curriculum),
            critic=_record(CriticParams, self.critic),
            effort=_record(EffortParams, self.effort),
            actuator=_record(ActuatorParams, self.actuator),
            noise=_record(NoiseParams, self.noise),
            stopping=self.stopping_params(self.task.dt))

    def stopping_params(self, dt: float, final: bool = False) -> StoppingParams:
        """[stopping] at step ``dt`` (the dwell in whole steps; 0 = off); ``final``:
        the rule at the curriculum's end (no schedule), as evaluation uses it."""
        s = self.stopping
        return _record(StoppingParams, s,
                       dwell_steps=task_core.step_count(s.dwell, dt) if s.dwell > 0.0 else 0,
                       from_trial=0.0 if final else float(s.from_trial),
                       ramp_trials=0.0 if final else float(s.ramp_trials))

    def rollout_params(self, dt: float) -> learner_core.Params:
        """``params()`` for a greedy reach at step ``dt`` (evaluation's eval_dt): the
        stopping dwell counted in steps of ``dt``, at the end of its curriculum."""
        return self.params()._replace(stopping=self.stopping_params(dt, final=True))

    def _check_relations(self, source):
        t, c = self.task, self.curriculum
        a = self.actuator
        if a.seen and a.time_constant <= 0.0 and a.activation_time_constant <= 0.0:
            raise HandreachError(f"{source}: actuator.seen = true needs actuator.time_constant > 0 or "
                                 "actuator.activation_time_constant > 0 (without the filter the torque is the "
                                 "network's own command)")
        if self.stopping.seen and self.stopping.dwell <= 0.0:
            raise HandreachError(f"{source}: stopping.seen = true needs stopping.dwell > 0 (without a dwell "
                                 "there is no time held to see)")
        if not t.target_low < t.target_high:
            raise HandreachError(f"{source}: task.target_low must be below task.target_high")
        if not t.start_low < t.start_high:
            raise HandreachError(f"{source}: task.start_low must be below task.start_high")
        if not c.radius_start <= c.radius_max:
            raise HandreachError(f"{source}: curriculum.radius_start must not exceed curriculum.radius_max")
        if not c.radius_start > t.touch_size:
            raise HandreachError(f"{source}: curriculum.radius_start must exceed task.touch_size "
                                 f"({t.touch_size}), or no start would be apart from the target")
        if not t.target_high <= self.sensor.field_size:
            raise HandreachError(f"{source}: task.target_high ({t.target_high}) must lie inside the visual field "
                                 f"(sensor.field_size = {self.sensor.field_size} m)")
        if not t.reward > t.penalty:
            raise HandreachError(f"{source}: task.reward must exceed task.penalty (both 0 leaves the value no range: "
                                 f"dV_ideal = (reward - penalty) / N_max would be 0)")
        if self.learner.amplitude_min > self.learner.amplitude_max:
            raise HandreachError(f"{source}: learner.amplitude_min must not exceed learner.amplitude_max")
        g = self.gradient
        if g.hold > g.horizon:
            raise HandreachError(f"{source}: gradient.hold ({g.hold} s) must not exceed gradient.horizon "
                                 f"({g.horizon} s)")
        if g.lr_final > g.lr:
            raise HandreachError(f"{source}: gradient.lr_final ({g.lr_final}) must not exceed gradient.lr ({g.lr})")
        if g.fitts_slope > 0 and g.clock == "elapsed+left":
            # the clock's time to go counts down to one deadline, horizon - hold, not to each reach's own
            raise HandreachError(f"{source}: gradient.fitts_slope > 0 gives every reach its own time, which "
                                 f"gradient.clock = 'elapsed+left' cannot count down to; allowed clocks with it: "
                                 f"'none', 'elapsed'")
        if g.clock == "elapsed+left" and not g.hold < g.horizon:
            raise HandreachError(f"{source}: gradient.clock = 'elapsed+left' needs gradient.hold ({g.hold} s) below "
                                 f"gradient.horizon ({g.horizon} s): the time to go counts down to horizon - hold; "
                                 f"allowed with this hold: none, elapsed")
        if g.plateau_steps and 2 * g.plateau_steps > g.steps:
            raise HandreachError(f"{source}: gradient.plateau_steps ({g.plateau_steps}) compares two blocks of "
                                 f"steps, so it needs gradient.steps >= {2 * g.plateau_steps} (now {g.steps}); "
                                 f"allowed: 0 (off) to {g.steps // 2}")
        for name in ("ppo", "sac"):
            radius = getattr(self, name).start_radius
            if radius and not t.touch_size < radius:
                raise HandreachError(f"{source}: {name}.start_radius ({radius} m) must exceed task.touch_size "
                                     f"({t.touch_size} m), or 0 for the full range")
        self._check_geometry(source)

    def _check_geometry(self, source):
        """Refuse an arm and ranges with which no trial can be set up or won:
        every target on a grid over the closed target range must be reachable, and
        around each, the start squares of half-width curriculum.radius_start (the
        first trials) and radius_max (the last, and evaluation) must hold enough
        valid starts for ``core.task.sample_start`` to find one in a few draws
        (a deterministic grid estimate of its acceptance rate, at least
        MIN_START_FRACTION). A few thousand points in numpy (``core.task``'s
        predicates, point for point), once per geometry (``_geometry``)."""
        t, c = self.task, self.curriculum
        (unreachable, x, y), fractions = _geometry(self.task_params(), self.arm_params(),
                                                   (c.radius_start, c.radius_max))
        if unreachable:
            raise HandreachError(
                f"{source}: the target range {t.target_low}..{t.target_high} m is not all within the hand's reach: "
                f"({x:.3f}, {y:.3f}) cannot be reached with both joints in 0..pi; change task.target_low/"
                f"target_high or the arm (arm.base_x/base_y, arm.length1/length2)")
        for key, radius, (fraction, x, y) in zip(("radius_start", "radius_max"), (c.radius_start, c.radius_max),
                                                 fractions):
            if fraction < MIN_START_FRACTION:
                raise HandreachError(
                    f"{source}: around the target ({x:.3f}, {y:.3f}) only {100 * fraction:.1f} % of the start square "
                    f"(half-width curriculum.{key} = {radius} m, within the start range "
                    f"task.start_low..start_high = {t.start_low}..{t.start_high} m) are valid starts "
                    f"(reachable, joints inside 0..pi, not touching the target); at least "
                    f"{100 * MIN_START_FRACTION:.0f} % are needed: widen the start range or move it within reach")


@functools.lru_cache(maxsize=64)
def _geometry(hp, p, radii):
    """The geometry check's grids for the [task] record ``hp``, the arm ``p`` and the start
    radii: (``task.unreachable_target``, one ``task.worst_start_fraction`` per radius).
    Remembered: a config is checked each time one is made from another (``replace``)."""
    unreachable = task_core.unreachable_target(CHECK_TARGETS, hp, p)
    if unreachable[0]:
        return unreachable, ()
    return unreachable, tuple(task_core.worst_start_fraction(radius, CHECK_TARGETS, CHECK_STARTS, hp, p)
                              for radius in radii)


def added_settings() -> dict:
    """{(section, key): default} of the settings marked ``added`` (``setting``): a run's
    config.toml written before one existed lacks it and means its default."""
    return {(name, f.name): f.default for name, cls in SECTIONS.items() for f in dataclasses.fields(cls)
            if f.metadata["added"]}


def _record(record_cls, section, **derived):
    """A core record filled from a config section: each field from the section's
    key of the same name, coded as the core reads it (``_coded``), unless given in
    ``derived`` (renamed, computed or coded)."""
    fields = {f.name: f for f in dataclasses.fields(section)}
    kinds = record_cls.__annotations__
    return record_cls(**{name: derived[name] if name in derived else
                         _coded(fields[name], getattr(section, name), kinds[name])
                         for name in record_cls._fields})


def parse_assignment(text: str, source: str = "--set"):
    """'learner.zeta=2' -> ('learner.zeta', 2.0); the value is read as a TOML value."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or "." not in key:
        raise HandreachError(f"{source} {text!r}: expected section.key=value, e.g. learner.zeta=2")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word such as td or gaussian
    return key, value


def _describe(f) -> str:
    m = f.metadata
    if f.type in ("bool", bool):
        allowed = "true or false"
    elif m["choices"]:
        allowed = f"one of {', '.join(m['choices'])}"
    elif m["check"] and m["low"] is None:
        allowed = m["check"]("")
    else:
        allowed = f"{m['low']}..{m['high']}"
    return f"[{m['unit']}] {allowed}; {m['doc']}"


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)


def _build_section(section_cls, name, values, source):
    fields = {f.name: f for f in dataclasses.fields(section_cls)}
    for key in values:
        if key not in fields:
            raise HandreachError(f"{source}: unknown key {name}.{key}; allowed in [{name}]: {', '.join(fields)}")
    kwargs = {}
    for key, value in values.items():
        kwargs[key] = _check_value(f"{source}: {name}.{key}", fields[key], value)
    return section_cls(**kwargs)


def check_setting(section: str, key: str, value, name: str):
    """``value`` checked and converted as the config's ``section.key`` is, for an argument
    that stands for that setting (``evaluate``'s ``n``, the CLI's ``--n``).

    Parameters
    ----------
    section, key : str
        The setting whose type and range apply (e.g. ``"evaluation"``, ``"n"``).
    value : object
        The argument's value.
    name : str
        The argument as the caller spelled it (``"n"`` from Python, ``"--n"`` from the CLI):
        the error names it.

    Returns
    -------
    int, float, str or bool
        The value, converted as a config file's would be (``1e3`` -> 1000 for an integer).

    Raises
    ------
    HandreachError
        If the value has the wrong type or lies outside the setting's range.
    """
    fields = {f.name: f for f in dataclasses.fields(SECTIONS[section])}
    return _check_value(name, fields[key], value)


def said(name: str, value) -> str:
    """A value as its caller wrote it: ``--n 0`` for a CLI flag, else ``n = 0`` (a Python
    argument, or a config file's ``evaluation.n``)."""
    if name.startswith("-"):
        return f"{name} {value}"
    return f"{name} = {str(value)!r}" if isinstance(value, os.PathLike) else f"{name} = {value!r}"


def _check_value(culprit, f, value):
    """``value`` for field ``f``, checked and converted; errors start with ``culprit``
    ("source: section.key", or an argument's name)."""
    m = f.metadata
    kind = f.type if isinstance(f.type, type) else {"float": float, "int": int, "str": str, "bool": bool}[f.type]
    if kind is bool:
        if not isinstance(value, bool):
            raise HandreachError(f"{said(culprit, value)} is not allowed; allowed: true, false")
        return value
    if kind is str:
        if m["choices"] is None:   # free text of a form ``check`` states
            allowed = m["check"](value) if isinstance(value, str) else m["check"]("")
            if not isinstance(value, str) or allowed:
                raise HandreachError(f"{said(culprit, value)} is not allowed; allowed: {allowed}")
            return value
        if not isinstance(value, str) or value not in m["choices"]:
            raise HandreachError(f"{said(culprit, value)} is not allowed; allowed: {', '.join(m['choices'])}")
        return value
    # numbers.Real, not (int, float): numpy's scalars too, as an argument from Python may be one
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise HandreachError(f"{said(culprit, value)} is not a number; allowed: {m['low']}..{m['high']} [{m['unit']}]")
    if kind is int:
        if not isinstance(value, numbers.Integral) and not float(value).is_integer():
            raise HandreachError(f"{said(culprit, value)} must be a whole number in {m['low']}..{m['high']}")
        value = int(value)
    else:
        value = float(value)
    if not math.isfinite(value) or not (m["low"] <= value <= m["high"]):
        over = f"; {m['over'](value)}" if m["over"] and math.isfinite(value) and value > m["high"] else ""
        raise HandreachError(f"{said(culprit, value)} is out of range; allowed: {m['low']}..{m['high']} "
                             f"[{m['unit']}]{over}")
    allowed = m["check"](value) if m["check"] else None
    if allowed:
        raise HandreachError(f"{said(culprit, value)} is out of range; allowed: {allowed}")
    return value


def as_config(config) -> Config:
    """A Config from a Config, a dict ({section: {key: value}}, as rl_zoo-style
    hyperparameter files give), a TOML path (str or Path), or None (the paper's settings)."""
    if config is None:
        return Config()
    if isinstance(config, Config):
        return config
    if isinstance(config, dict):
        return Config.from_dict(config, source="config")
    if isinstance(config, (str, Path)):
        return Config.load(config)
    raise HandreachError(f"config: expected a handreach.config.Config, a dict {{section: {{key: value}}}} "
                         f"or a TOML path, got {type(config).__name__}")
