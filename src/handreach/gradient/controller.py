"""An MLP or GRU policy trained by backprop through time through the torch copy of the arm.

The policy sees what the paper's network sees (``core.sensor.encode_inputs``, the
65 inputs of HandReach-v0's obs_mode 'inputs'; 85 with [actuator] seen: the torques on the
joints, which through the second-order actuator are its output, its activations unseen) and acts
with an action in [-1, 1] per joint (``core.task.action_torque``): tanh hidden
layers, a tanh head. Every reach of a batch starts at rest (actuator at rest too)
at a start/target pair drawn as the paper's learner draws them at the end of its
curriculum (``core.task.sample_target``, then ``sample_start`` within
curriculum.radius_max), from a xoshiro stream seeded by the run's seed; it runs
open-ended (no trial end) for ``horizon`` seconds at step ``dt``, and the loss is
MotorNet's kind (Codol et al. 2024):

    L = mean_{t,b} w_t |hand_t - target|                     (w_t = position, plus
                                                               hold_position in the last ``hold`` s)
      + effort    * mean_{t,b} sum_i a_i^2                    (a = tau / tau_max, the command)
      + torque_change * mean_{t,b} sum_i ((a_i,t - a_i,t-1) * 0.01 s / dt)^2   (a_i,-1 = 0)
      + joint_limit * mean_{t,b} sum_i (relu(-theta_i) + relu(theta_i - pi))^2
      + hand_jerk * mean_{t,b} |d^3 hand_t / dt^3|^2            (hand_-1 = hand_-2 = hand_0: from rest)
      + hold_speed * mean_{t in the hold, b} |(hand_t - hand_t-1) / dt|^2

(the torque-change term is per 10 ms, so that its weight does not depend on dt). The
hand-jerk term is the minimum-jerk objective of Flash & Hogan (1985): the hand's third
backward difference (hand_t - 3 hand_t-1 + 3 hand_t-2 - hand_t-3) / dt^3 in m/s^3, the
hand at rest at its start before the reach, so a mean over the steps estimates
(1 / horizon) * integral |jerk|^2 dt whatever dt is (a minimum-jerk reach of D m in
T s inside the horizon scores 720 D^2 / (T^5 horizon)). Off by default (weight 0). With
``position`` 0 the loss fixes the time of the reach (it must be at the target by
``horizon - hold``) and the hand-jerk or torque-change term shapes it, the fixed-time
problem of minimum jerk or minimum torque change (Uno, Kawato & Suzuki 1989).
One seed fixes a run bit for bit: torch.manual_seed, deterministic algorithms and
one thread.

Optionally (each off by default, docs/gradient.md): time inputs after the sensor's
(gradient.clock, ``Clock``), a GRU cell in place of the hidden layers (gradient.policy,
``RecurrentController``, its state zero at each reach's start), a stop at the loss's
plateau (gradient.plateau_steps, ``plateaued``), a reach time that grows with the
distance by Fitts's law (gradient.fitts_slope, ``fitts_hold_from``: each reach's hold, and so
its deadline, from its own time instead of ``horizon - hold``), and the rollout's steps through
torch.compile (gradient.compile, ``CompiledStep``: several times less CPU per step, the
loss to about 1e-13 but not to the bit, so a run's bits depend on it).

The trained weights are saved as a baseline folder with algo 'gradient'
(``baseline_folder.NumpyPolicy``'s 'gradient' layout: ``policy/<i>/weight`` and
``bias`` for the hidden layers, or ``gru/...`` for the GRU, ``action/weight`` and
``bias`` for the head, ``clock/...`` for the time inputs), so
that ``handreach evaluate``, ``figures`` and ``compare`` read it with no new reader
and its reaches are simulated by the core, not by this copy.
"""
from __future__ import annotations

import math
import platform
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from .._version import __version__
from ..rl.baseline_folder import (CLOCKS, EVALUATION_FILE, GRU_NAMES, GRU_PREFIX, WEIGHTS_FILE, BaselineReacher,
                                 NumpyPolicy, curve_csv_text, reach_pairs, write_folder)
from ..config import Config, GradientConfig
from ..core import arm as arm_core
from ..core import rng as rng_core
from ..core import task as task_core
from ..core.sensor import N_LOCAL
from ..errors import HandreachError
from ..analysis.evaluation import draw_pairs, random_pairs
from ..runtime.files import atomic_savez
from ..learning.runs import BASELINE_FILE, LEARNING_FILE
from .arm import DTYPE, TorchPlant

ALGO = "gradient"
HIDDEN_PREFIX, HEAD_PREFIX = "policy/", "action/"
CURVE_COLUMNS = ("env_steps", "success", "penalty", "timeout", "mean_steps", "train_episodes", "train_success",
                 "train_mean_steps", "train_seconds", "loss")
FOLDER_FILES = (WEIGHTS_FILE, "config.toml", LEARNING_FILE, EVALUATION_FILE, BASELINE_FILE)


# The trainer's settings are the config's [gradient] section (``config.GradientConfig``): one
# source of truth for their units, ranges and docs, saved in every run's config.toml.
Settings = GradientConfig


def check_settings(s: Settings) -> Settings:
    """``s``, checked as a config file's [gradient] would be (a one-line HandreachError naming the
    setting and its allowed values)."""
    return Config().replace(gradient=asdict(s)).gradient


def settings_from(assignments=(), **overrides) -> Settings:
    """Settings from 'name=value' assignments (``gradient.`` may be left out) and keyword overrides,
    checked."""
    values = {k: v for k, v in overrides.items() if v is not None}
    config = Config().replace(gradient=values) if values else Config()
    texts = [t if str(t).startswith("gradient.") else f"gradient.{t}" for t in assignments]
    return config.with_overrides(texts).gradient


# ---- the policy ------------------------------------------------------------------
@dataclass(frozen=True)
class Clock:
    """The policy's time inputs (``gradient.clock``), after the sensor's: the time since the reach
    began localised over [0, horizon] (every training step sees its own code; an evaluation
    longer than the horizon sees the last field, as at the horizon's end), and with 'elapsed+left'
    the time to go, reach_time - t (reach_time = horizon - hold), over [0, reach_time], the
    deadline a fixed-time loss sets, 0 from then on. Localised by the plant's copy of
    ``core.sensor.localize_into`` with the config's shape; ``NumpyPolicy`` codes it the same way
    from its step count at the evaluation's dt (the arrays ``arrays`` names)."""
    mode: str
    horizon: float
    reach_time: float
    shape: int

    @classmethod
    def of(cls, s: Settings, plant: TorchPlant) -> "Clock | None":
        if s.clock == "none":
            return None
        return cls(s.clock, float(s.horizon), float(s.horizon - s.hold), int(plant.sp.localization))

    @property
    def width(self) -> int:
        return N_LOCAL * (2 if self.mode == "elapsed+left" else 1)

    def inputs(self, plant: TorchPlant, t: float, n: int):
        """(n, width) codes of the time ``t`` [s] since the reaches began."""
        parts = [plant._localize(torch.full((n,), t, dtype=DTYPE), 0.0, self.horizon)]
        if self.mode == "elapsed+left":
            parts.append(plant._localize(torch.full((n,), self.reach_time - t, dtype=DTYPE), 0.0, self.reach_time))
        return torch.cat(parts, dim=-1)

    def arrays(self) -> dict:
        """policy.npz's clock arrays (``NumpyPolicy.CLOCK_KEYS``), plain numbers."""
        return {"clock/mode": np.array(CLOCKS.index(self.mode), np.int64), "clock/horizon": np.array(self.horizon),
                "clock/reach_time": np.array(self.reach_time), "clock/shape": np.array(self.shape, np.int64)}


def _head(width: int):
    head = torch.nn.Linear(width, 2, dtype=DTYPE)
    with torch.no_grad():   # start near zero torque: the first reaches do not fling the arm
        head.weight.mul_(0.1)
        head.bias.zero_()
    return head


def _f32(tensor) -> np.ndarray:
    return tensor.detach().numpy().astype(np.float32)


class Controller(torch.nn.Module):
    """inputs -> tanh hidden layers -> tanh action in [-1, 1] (2), float64; no memory. ``clock``:
    its time inputs (``Clock``), the last of its ``n_inputs``, or None."""

    def __init__(self, n_inputs: int, widths, clock: Clock | None = None):
        super().__init__()
        sizes = [n_inputs, *widths]
        self.clock = clock
        self.hidden = torch.nn.ModuleList(torch.nn.Linear(a, b, dtype=DTYPE) for a, b in zip(sizes, sizes[1:]))
        self.head = _head(sizes[-1])

    def forward(self, x):
        for layer in self.hidden:
            x = torch.tanh(layer(x))
        return torch.tanh(self.head(x))

    def initial(self, n: int):
        return None

    def act(self, x, memory):
        """(action, memory) for inputs ``x``: the memory-less policy's is None throughout."""
        return self(x), None

    def parameters_by_name(self) -> dict:
        """policy.npz's names -> the parameters they hold."""
        out = {}
        for i, layer in enumerate(self.hidden):
            out[f"{HIDDEN_PREFIX}{i}/weight"] = layer.weight
            out[f"{HIDDEN_PREFIX}{i}/bias"] = layer.bias
        return out | _head_parameters(self.head)

    def weights(self) -> dict:
        """The weights under policy.npz's names (float32, as ``NumpyPolicy`` runs them)."""
        return _weights(self)


class RecurrentController(torch.nn.Module):
    """inputs -> a GRU cell (``torch.nn.GRUCell``, ``size`` units) -> tanh action in [-1, 1] (2),
    float64: MotorNet's default policy. The hidden state is zero at each reach's start (not
    learned: a reach from rest begins with no memory of the one before)."""

    def __init__(self, n_inputs: int, size: int, clock: Clock | None = None):
        super().__init__()
        self.clock = clock
        self.gru = torch.nn.GRUCell(n_inputs, size, dtype=DTYPE)
        self.head = _head(size)

    def initial(self, n: int):
        return torch.zeros(n, self.gru.hidden_size, dtype=DTYPE)

    def act(self, x, h):
        """(action, next hidden state) for inputs ``x`` and hidden state ``h``."""
        h = self.gru(x, h)
        return torch.tanh(self.head(h)), h

    def parameters_by_name(self) -> dict:
        """policy.npz's names -> the parameters they hold: the GRU's as torch names them (rows
        r, z, n), the head's as the MLP's."""
        return {f"{GRU_PREFIX}{name}": getattr(self.gru, name) for name in GRU_NAMES} | _head_parameters(self.head)

    def weights(self) -> dict:
        """The weights under policy.npz's names (float32, as ``NumpyPolicy`` runs them)."""
        return _weights(self)


def _head_parameters(head) -> dict:
    return {f"{HEAD_PREFIX}weight": head.weight, f"{HEAD_PREFIX}bias": head.bias}


def _weights(policy) -> dict:
    out = {name: _f32(p) for name, p in policy.parameters_by_name().items()}
    return out | (policy.clock.arrays() if policy.clock else {})


def load_weights(policy, arrays: dict):
    """``policy`` with the float32 weights of a policy.npz (``arrays``: name -> array) copied into
    its float64 parameters; a one-line error names a missing array or a wrong shape."""
    with torch.no_grad():
        for name, p in policy.parameters_by_name().items():
            if name not in arrays:
                raise HandreachError(f"policy.npz has no {name!r}: not this policy's weights")
            value = np.asarray(arrays[name])
            if value.shape != tuple(p.shape):
                raise HandreachError(f"policy.npz's {name!r} has shape {value.shape}, expected {tuple(p.shape)}")
            p.copy_(torch.from_numpy(value.astype(np.float64)))
    return policy


def make_policy(s: Settings, plant: TorchPlant):
    """The policy ``s`` names (gradient.policy, clock), fed by the plant's inputs and the clock's."""
    clock = Clock.of(s, plant)
    n_inputs = plant.n_inputs + (clock.width if clock else 0)
    if s.policy == "gru":
        return RecurrentController(n_inputs, s.gru_size, clock)
    return Controller(n_inputs, s.widths(), clock)


# ---- training --------------------------------------------------------------------
def sample_pairs(config: Config, n: int, rng) -> np.ndarray:
    """(n, 4) training pairs from the xoshiro stream ``rng`` (advanced in place), as the learner
    draws them at the end of its curriculum (``analysis.evaluation.draw_pairs``)."""
    return draw_pairs(config, n, rng, "training pairs")


def start_states(config: Config, pairs: np.ndarray) -> np.ndarray:
    """(n, 4) states at rest with the hand at each pair's start (``core.arm.joint_angles``)."""
    p = config.arm_params()
    states = np.zeros((len(pairs), 4))
    for i, (sx, sy, _, _) in enumerate(pairs):
        states[i, 0], states[i, 1] = arm_core.joint_angles(sx, sy, p)
    return states


def simulate(plant: TorchPlant, policy, pairs: np.ndarray, config: Config, n_steps: int, step=None, noise=None):
    """Roll the policy out from rest for ``n_steps`` steps in the torch plant, its memory (a GRU's
    hidden state) from ``policy.initial`` and its clock at k * dt before step k:
    (states (T + 1, B, 4), actions (T, B, 2), hands (T + 1, B, 2)), all differentiable.
    ``step``: a ``CompiledStep`` of this plant and policy (gradient.compile), which runs each
    step in its place; None: ``rollout_step``'s eager ops. ``noise``: (T, B, 2) N(0, 1) draws of
    [noise]'s motor noise (``draw_noise``), or None: no noise."""
    state = torch.tensor(start_states(config, pairs), dtype=DTYPE)
    target = torch.tensor(pairs[:, 2:], dtype=DTYPE)
    applied = plant.rest(len(pairs))   # the actuator at rest: its torques (and activations)
    states, actions = [state], []
    if hasattr(policy, "act"):
        memory, clock, act = policy.initial(len(pairs)), policy.clock, policy.act
    else:   # a plain function of the inputs (a fixed sequence of actions, as the loss's optimum replays)
        memory, clock, act = None, None, lambda x, m: (policy(x), m)
    run = step if step is not None else rollout_step(plant, act)
    for k in range(n_steps):
        clock_inputs = None if clock is None else clock.inputs(plant, k * plant.dt, len(pairs))
        state, applied, action, memory = run(state, applied, target, memory, clock_inputs,
                                             None if noise is None else noise[k])
        states.append(state)
        actions.append(action)
    states = torch.stack(states)
    return states, torch.stack(actions), plant.hand(states.reshape(-1, 4)).reshape(len(states), len(pairs), 2)


def draw_noise(plant: TorchPlant, n_steps: int, batch: int):
    """(T, B, 2) N(0, 1) draws for a training batch's motor noise from torch's seeded stream (saved
    with the training state), or None where [noise] is off."""
    return torch.randn(n_steps, batch, 2, dtype=DTYPE) if plant.noisy else None


def rollout_step(plant: TorchPlant, act):
    """``simulate``'s step as one function of tensors: (state, applied, target, memory, clock
    inputs or None, noise draws or None) -> (state, applied, action, memory)."""
    def step(state, applied, target, memory, clock_inputs, noise):
        x = plant.inputs(state, target, applied)
        if clock_inputs is not None:
            x = torch.cat([x, clock_inputs], dim=-1)
        action, memory = act(x, memory)
        torque = plant.action_torque(action)
        if noise is not None:
            torque = plant.noisy_torque(torque, noise)
        state, applied = plant.step(state, applied, torque)
        return state, applied, action, memory
    return step


COMPILE_ERROR = "gradient.compile = true"
RECOMPILE_LIMIT = 64   # compiled graphs per process (one per plant, policy shape and batch): 8 by default


class CompiledStep:
    """``rollout_step`` of a plant and policy through ``torch.compile`` (inductor, whole graph,
    static shapes): each step's forward a few fused C++ loops and its backward one autograd node,
    in place of a few hundred small eager ops and their backward nodes (docs/gradient.md).

    Built, it compiles at once (forward and backward) on a batch of ``batch`` zeros, so that a
    missing compiler or any failure of inductor is a one-line HandreachError naming
    gradient.compile before the first step; on one thread (``deterministic``) as the steps run,
    since inductor's C++ specialises on the thread count. Every input that carries a gradient
    in the rollout (state, applied torques, memory) is marked as needing one from the start, so
    that step 0 runs the graph every later step runs (not a second one compiled for it); the
    start state's gradient is computed and dropped. Inductor's disk cache is its own
    (TORCHINDUCTOR_CACHE_DIR, by default a folder in the system's temporary directory): a
    fresh machine compiles from nothing, and a cached graph is the same code, so the same bits."""

    def __init__(self, plant: TorchPlant, policy, batch: int):
        self.plant, self.policy = plant, policy
        try:
            from torch._inductor import cpp_builder
            cpp_builder.get_cpp_compiler()
        except Exception as exc:
            raise HandreachError(f"{COMPILE_ERROR}: no C++ compiler for torch.compile's inductor "
                                 f"({_first_line(exc)}); install one (g++ or clang++, or name it in CXX) or set "
                                 f"gradient.compile = false") from None
        self.fn = torch.compile(rollout_step(plant, policy.act), fullgraph=True, dynamic=False)
        _compiled(self._warm_up, batch)

    def _warm_up(self, batch: int):
        n, clock = batch, self.policy.clock
        memory = self.policy.initial(n)
        out = self(torch.zeros(n, 4, dtype=DTYPE), self.plant.rest(n), torch.zeros(n, 2, dtype=DTYPE),
                   memory, None if clock is None else clock.inputs(self.plant, 0.0, n),
                   torch.zeros(n, 2, dtype=DTYPE) if self.plant.noisy else None)
        sum(o.sum() for o in out if o is not None).backward()
        for p in self.policy.parameters():
            p.grad = None

    def __call__(self, state, applied, target, memory, clock_inputs, noise=None):
        for x in (state, applied, memory):   # the rollout's start (leaves): as every later step's inputs
            if x is not None and x.is_leaf:
                x.requires_grad_()
        with torch._dynamo.config.patch(recompile_limit=RECOMPILE_LIMIT, fail_on_recompile_limit_hit=True):
            return self.fn(state, applied, target, memory, clock_inputs, noise)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"


def _compiled(function, *args):
    """``function(*args)`` with any failure of torch.compile as a one-line HandreachError."""
    try:
        return function(*args)
    except HandreachError:
        raise
    except Exception as exc:
        raise HandreachError(f"{COMPILE_ERROR}: torch.compile failed ({_first_line(exc)}); set "
                             f"gradient.compile = false (the eager rollout)") from None


def loss_terms(plant: TorchPlant, s: Settings, states, actions, hands, target) -> dict:
    """The loss's terms (see the module docstring), each a scalar tensor; 'position' with its
    weights over time, the others unweighted. With gradient.fitts_slope each reach's hold
    begins at its own time (``fitts_hold_from``), and hold_speed is the mean over every reach's
    hold steps."""
    n_steps = actions.shape[0]
    gap2 = ((hands[1:] - target) ** 2).sum(-1)                                    # (T, B)
    distance = torch.sqrt(gap2 + 1e-12) if s.distance == "linear" else gap2
    hold_steps = int(round(s.hold / plant.dt))
    hold_from = n_steps - min(hold_steps, n_steps)
    own_time = s.fitts_slope > 0
    if own_time:
        start_distance = torch.sqrt(((hands[0] - target) ** 2).sum(-1))
        own_from = fitts_hold_from(plant, s, start_distance)
        in_hold = (torch.arange(n_steps)[:, None] >= own_from[None, :]).to(DTYPE)   # (T, B)
        position = ((s.position + s.hold_position * in_hold) * distance).mean()
    else:
        w = torch.full((n_steps,), s.position, dtype=DTYPE)
        if hold_steps > 0:
            w[hold_from:] += s.hold_position
        position = (w[:, None] * distance).mean()
    change = torch.diff(actions, dim=0, prepend=torch.zeros_like(actions[:1])) * (0.01 / plant.dt)
    th = states[1:, :, :2]
    beyond = torch.relu(-th) + torch.relu(th - math.pi)
    terms = dict(position=position, effort=(actions ** 2).sum(-1).mean(),
                 torque_change=(change ** 2).sum(-1).mean(), joint_limit=(beyond ** 2).sum(-1).mean())
    if s.hand_jerk > 0:   # off: not computed, so that the screen's runs are step for step what they were
        terms["hand_jerk"] = (hand_jerk(hands, plant.dt) ** 2).sum(-1).mean()
    if s.hold_speed > 0 and own_time:
        speed2 = ((torch.diff(hands, dim=0) / plant.dt) ** 2).sum(-1)
        terms["hold_speed"] = (speed2 * in_hold).sum() / in_hold.sum().clamp(min=1.0)
    elif s.hold_speed > 0 and hold_steps > 0:   # a stop where the hand lands, not a creep toward the centre
        velocity = torch.diff(hands, dim=0)[hold_from:] / plant.dt
        terms["hold_speed"] = (velocity ** 2).sum(-1).mean()
    return terms


def fitts_hold_from(plant: TorchPlant, s: Settings, distance) -> torch.Tensor:
    """(B,) the step at which each reach's hold begins under gradient.fitts_slope: its time
    T = fitts_intercept + fitts_slope * log2(1 + D / W) [s] (W = 2 touch_size) in steps,
    at most the fixed reach's horizon - hold."""
    n_steps = task_core.step_count(s.horizon, plant.dt)
    latest = n_steps - min(int(round(s.hold / plant.dt)), n_steps)
    seconds = s.fitts_intercept + s.fitts_slope * torch.log2(1.0 + distance / (2.0 * plant.touch_size))
    return torch.clamp(torch.round(seconds / plant.dt).to(torch.int64), 0, latest)


def hand_jerk(hands, dt: float):
    """(T, B, 2) the hand's jerk [m/s^3] at steps 1..T of hands (T + 1, B, 2): the third backward
    difference over dt^3, the hand at rest at hands[0] before the reach."""
    rest = hands[:1].expand(2, *hands.shape[1:])
    h = torch.cat([rest, hands])
    return (h[3:] - 3.0 * h[2:-1] + 3.0 * h[1:-2] - h[:-3]) / dt ** 3


def batch_outcomes(plant: TorchPlant, config: Config, states, hands, target) -> tuple[float, float]:
    """(fraction reached, mean steps to the first reach, the horizon where none) of a training
    batch by the paper's touch rule (no penalty or dwell: a progress figure only)."""
    with torch.no_grad():
        t = config.task
        touch = ((hands - target).abs() < t.touch_size).all(-1)
        v = plant.hand_velocity(states.reshape(-1, 4)).reshape(*states.shape[:2], 2)
        hit = touch & (v.norm(dim=-1) < config.reward_speed_limit)
        hit[0] = False
        reached = hit.any(0)
        first = torch.where(reached, hit.to(torch.int64).argmax(0), torch.full_like(reached, len(hit) - 1,
                                                                                     dtype=torch.int64))
    return float(reached.double().mean()), float(first.double().mean())


STATE_FILE = "training-state.npz"   # the trainer's whole state between steps (``save_state``)
STATE_FORMAT = 1
STOPS = ("", "plateau")   # the 'stopped' array: why the loop ended early (a state without it: running)
COUNTERS = ("step", "episodes")
TOTALS = ("seconds", "cpu_seconds", "since_success", "since_steps", "since_n", "loss")


@dataclass
class Trainer:
    """Everything a gradient training carries from one step to the next: the policy, Adam and
    its step-size schedule, the xoshiro stream of training pairs, the step counter, the batch
    outcomes since the last learning-curve row and the rows so far. Saved whole between two
    steps (``save_state``), it resumes to the bits of a run never stopped."""
    config: Config
    plant: TorchPlant
    policy: "Controller | RecurrentController"
    optimiser: torch.optim.Optimizer
    schedule: torch.optim.lr_scheduler.LRScheduler
    rng: np.ndarray
    curve_at: np.ndarray | None
    step: int = 0
    episodes: int = 0
    seconds: float = 0.0        # wall time of the gradient steps (learning-curve reaches excluded)
    cpu_seconds: float = 0.0
    since_success: float = 0.0
    since_steps: float = 0.0
    since_n: float = 0.0
    loss: float = float("nan")
    rows: list = field(default_factory=list)
    losses: list = field(default_factory=list)   # every step's training loss: the plateau rule reads them
    stopped: str = ""           # "plateau" once the plateau rule has ended the training
    step_fn: "CompiledStep | None" = None   # gradient.compile: the compiled rollout step; None: eager

    @property
    def settings(self) -> Settings:
        return self.config.gradient

    @property
    def n_steps(self) -> int:
        return task_core.step_count(self.settings.horizon, self.plant.dt)


def deterministic(function):
    """``function`` run on one thread with torch's deterministic algorithms (the caller's
    settings restored after), so that one seed fixes a run bit for bit."""
    def run(*args, **kwargs):
        threads, was = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
        torch.set_num_threads(1)
        torch.use_deterministic_algorithms(True)
        try:
            return function(*args, **kwargs)
        finally:
            torch.set_num_threads(threads)
            torch.use_deterministic_algorithms(was)
    return run


def new_trainer(config: Config) -> Trainer:
    """A trainer at step 0: weights from torch's stream seeded by training.seed, pairs from a
    xoshiro stream of the same seed."""
    s = config.gradient
    torch.manual_seed(config.training.seed)
    plant = TorchPlant(config, s.dt or config.task.eval_dt)
    policy = make_policy(s, plant)
    optimiser = torch.optim.Adam(policy.parameters(), lr=s.lr)
    decay = (s.lr_final / s.lr) ** (1.0 / max(1, s.steps - 1)) if s.lr > 0 else 1.0
    schedule = torch.optim.lr_scheduler.ExponentialLR(optimiser, decay)
    rng = rng_core.seed_state(config.training.seed)
    curve_at = random_pairs(config, s.curve_pairs, config.evaluation.seed) if s.curve_rows else None
    step_fn = deterministic(CompiledStep)(plant, policy, s.batch) if s.compile else None
    return Trainer(config, plant, policy, optimiser, schedule, rng, curve_at, step_fn=step_fn)


def plateaued(losses, n: int, tol: float) -> bool:
    """The plateau rule (gradient.plateau_steps = ``n``, plateau_tol = ``tol``): at a whole number
    of blocks of ``n`` steps, two at least, the mean loss of the last block has fallen by no more
    than ``tol`` of the block before's. Disjoint blocks, checked once each, so that a noisy batch
    loss gets one chance per block to end a training that is still improving, not one per step."""
    if n <= 0 or len(losses) < 2 * n or len(losses) % n:
        return False
    last, before = math.fsum(losses[-n:]) / n, math.fsum(losses[-2 * n:-n]) / n
    return before - last <= tol * before


def advance(trainer: Trainer, until: int, say=None, stop=lambda: False, tick=None):
    """Gradient steps until step ``until``, until the plateau rule ends the training (``plateaued``),
    or until ``stop()`` is true between two steps; ``tick(trainer)`` after each step (a progress
    bar, a checkpoint every so often)."""
    t, s = trainer, trainer.settings
    weights = dict(position=1.0, effort=s.effort, torque_change=s.torque_change, joint_limit=s.joint_limit,
                   hand_jerk=s.hand_jerk, hold_speed=s.hold_speed)
    every = max(1, -(-s.steps // s.curve_rows)) if s.curve_rows else 0
    config, plant, n_steps = t.config, t.plant, t.n_steps
    while t.step < until and not t.stopped and not stop():
        step = t.step + 1
        t0, c0 = time.perf_counter(), time.process_time()
        pairs = sample_pairs(config, s.batch, t.rng)
        target = torch.tensor(pairs[:, 2:], dtype=DTYPE)
        states, actions, hands = simulate(plant, t.policy, pairs, config, n_steps, t.step_fn,
                                          draw_noise(plant, n_steps, s.batch))
        terms = loss_terms(plant, s, states, actions, hands, target)
        loss = sum(weights[k] * v for k, v in terms.items())
        if not torch.isfinite(loss):
            raise HandreachError(f"training diverged at gradient step {step} (loss {loss.item()}); try a smaller "
                                 f"gradient.lr (now {s.lr:g}) or gradient.dt")
        t.optimiser.zero_grad()
        loss.backward()
        if s.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(t.policy.parameters(), s.grad_clip)
        t.optimiser.step()
        t.schedule.step()
        t.seconds += time.perf_counter() - t0
        t.cpu_seconds += time.process_time() - c0
        t.episodes += s.batch
        t.loss = loss.item()
        success, mean_steps = batch_outcomes(plant, config, states, hands, target)
        t.since_success += success * s.batch
        t.since_steps += mean_steps * s.batch
        t.since_n += s.batch
        t.step = step
        t.losses.append(t.loss)
        if plateaued(t.losses, s.plateau_steps, s.plateau_tol):
            t.stopped = "plateau"
        if every and (step % every == 0 or step == s.steps or t.stopped):
            row = curve_row(t, step * s.batch * n_steps)
            t.rows.append(row)
            t.since_success = t.since_steps = t.since_n = 0.0
            if say:
                say(f"gradient: step {step:,}/{s.steps:,}, {t.seconds:.0f} s; loss {t.loss:.4f} "
                    f"({', '.join(f'{k} {v.item():.4g}' for k, v in terms.items())}); success "
                    f"{100 * row['success']:.0f}% on {len(t.curve_at)} pairs (core, dt {t.plant.dt} s)")
        if say and t.stopped:
            say(f"gradient: the loss's plateau at step {step:,}: its mean over the last {s.plateau_steps:,} steps "
                f"fell by no more than {s.plateau_tol:g} of the block before's")
        if tick:
            tick(t)
    return t


def curve_row(t: Trainer, env_steps: int) -> dict:
    """A learning-curve row: the current weights reaching the curve's pairs in the core, at the
    step they are trained at and evaluated at (the plant's dt): a GRU or a clock counts steps,
    so at another step its timing would be another policy's."""
    config = t.config
    reaches = reach_pairs(NumpyPolicy(ALGO, t.policy.weights(), n_inputs=config.n_inputs), config, t.curve_at,
                          t.plant.dt)
    n = len(reaches)
    return dict(env_steps=env_steps, success=sum(r.outcome == "reached" for r in reaches) / n,
                penalty=sum(r.outcome == "penalty" for r in reaches) / n,
                timeout=sum(r.outcome == "timeout" for r in reaches) / n,
                mean_steps=float(np.mean([len(r.torques) for r in reaches])),
                train_episodes=t.episodes, train_success=t.since_success / t.since_n,
                train_mean_steps=t.since_steps / t.since_n, train_seconds=t.seconds, loss=t.loss)


@deterministic
def train(config: Config, seed: int, settings: Settings, say=None):
    """Train a controller for ``settings.steps`` steps from seed ``seed``; returns (Controller,
    learning-curve rows, train_seconds). One thread, torch's deterministic algorithms."""
    config = config.replace(gradient=asdict(settings), training={"seed": int(seed)})
    t = advance(new_trainer(config), settings.steps, say)
    return t.policy, t.rows, t.seconds


# ---- the trainer's state on disk: plain arrays by name, never a pickle ---------------
def save_state(path, t: Trainer, fingerprint: str):
    """The whole trainer (``Trainer``) as named arrays in ``path`` (atomically)."""
    arrays = {f"policy/{k}": v.detach().numpy() for k, v in t.policy.state_dict().items()}
    for i, state in t.optimiser.state_dict()["state"].items():
        for key in ("step", "exp_avg", "exp_avg_sq"):
            arrays[f"adam/{i}/{key}"] = torch.as_tensor(state[key]).detach().numpy()
    arrays.update(format=np.array(STATE_FORMAT), config=np.array(fingerprint), rng=t.rng,
                  torch_rng=torch.get_rng_state().numpy(), lr=np.array(t.optimiser.param_groups[0]["lr"]),
                  last_epoch=np.array(t.schedule.last_epoch),
                  counters=np.array([getattr(t, k) for k in COUNTERS], dtype=np.int64),
                  totals=np.array([getattr(t, k) for k in TOTALS], dtype=np.float64),
                  rows=np.array([[float(r[c]) for c in CURVE_COLUMNS] for r in t.rows], dtype=np.float64)
                  .reshape(-1, len(CURVE_COLUMNS)),
                  losses=np.array(t.losses, dtype=np.float64), stopped=np.array(STOPS.index(t.stopped)))
    atomic_savez(path, **arrays)


def load_state(path, config: Config, fingerprint: str) -> Trainer:
    """The trainer saved in ``path`` for ``config``; a missing, corrupt or foreign file is a
    one-line HandreachError naming it."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise HandreachError(f"{path}: missing") from None
    except Exception as exc:   # a truncated or foreign file: zipfile, numpy and OS errors alike
        raise HandreachError(f"{path}: not a readable training state ({type(exc).__name__}: {exc})") from None
    for key in ("format", "config", "rng", "torch_rng", "lr", "last_epoch", "counters", "totals", "rows"):
        if key not in arrays:
            raise HandreachError(f"{path}: no '{key}' array; the file is not a gradient training state")
    if int(arrays["format"]) != STATE_FORMAT:
        raise HandreachError(f"{path}: format {arrays['format']!r}; this handreach reads format {STATE_FORMAT}")
    if str(arrays["config"]) != fingerprint:
        raise HandreachError(f"{path}: saved for other settings than the folder's config.toml (was config.toml "
                             f"edited or replaced?); restore it or train into another folder")
    t = new_trainer(config)
    try:
        t.policy.load_state_dict({k[len("policy/"):]: torch.from_numpy(v.astype(np.float64))
                                  for k, v in arrays.items() if k.startswith("policy/")})
        saved = t.optimiser.state_dict()
        n_params = len(saved["param_groups"][0]["params"])
        if f"adam/0/step" in arrays:
            saved["state"] = {i: {key: torch.from_numpy(np.array(arrays[f"adam/{i}/{key}"]))
                                  for key in ("step", "exp_avg", "exp_avg_sq")} for i in range(n_params)}
        saved["param_groups"][0]["lr"] = float(arrays["lr"])
        t.optimiser.load_state_dict(saved)
        torch.set_rng_state(torch.from_numpy(arrays["torch_rng"].astype(np.uint8)))
    except (RuntimeError, KeyError, ValueError, TypeError) as exc:
        g = config.gradient
        shape = f"gru_size {g.gru_size}" if g.policy == "gru" else f"hidden {g.hidden!r}"
        raise HandreachError(f"{path}: its weights or Adam state do not fit gradient.policy {g.policy!r}, "
                             f"{shape}, clock {g.clock!r} ({str(exc).splitlines()[0]})") from None
    t.schedule.last_epoch = int(arrays["last_epoch"])
    t.schedule._last_lr = [float(arrays["lr"])]
    rng = arrays["rng"]
    if rng.shape != t.rng.shape or rng.dtype != t.rng.dtype:
        raise HandreachError(f"{path}: 'rng' has shape {rng.shape}, dtype {rng.dtype}; expected {t.rng.shape}, "
                             f"{t.rng.dtype}")
    t.rng = rng.copy()
    counters, totals, rows = arrays["counters"], arrays["totals"], arrays["rows"]
    if counters.shape != (len(COUNTERS),) or totals.shape != (len(TOTALS),) or \
            rows.ndim != 2 or rows.shape[1] != len(CURVE_COLUMNS):
        raise HandreachError(f"{path}: counters, totals or rows of the wrong shape")
    for key, value in zip(COUNTERS, counters.tolist()):
        if not 0 <= value <= config.gradient.steps * 10**6:
            raise HandreachError(f"{path}: '{key}' is {value}, not a count of this run")
        setattr(t, key, int(value))
    for key, value in zip(TOTALS, totals.tolist()):
        setattr(t, key, float(value))
    whole = {"env_steps", "train_episodes"}
    t.rows = [{c: int(v) if c in whole else float(v) for c, v in zip(CURVE_COLUMNS, r)} for r in rows.tolist()]
    # A state from before the plateau rule has no losses; its run has the rule off (its fingerprint says
    # so), which never reads them: NaN for its steps so far.
    losses = arrays.get("losses", np.full(t.step, np.nan) if config.gradient.plateau_steps == 0 else None)
    if losses is None or losses.ndim != 1 or losses.dtype != np.float64 or len(losses) != t.step:
        raise HandreachError(f"{path}: 'losses' missing or not the {t.step} float64 losses of its steps")
    t.losses = losses.tolist()
    stopped = arrays.get("stopped", np.array(0))
    if stopped.shape != () or stopped.dtype.kind not in "iu" or not 0 <= int(stopped) < len(STOPS):
        raise HandreachError(f"{path}: 'stopped' is {stopped!r}; expected one of 0..{len(STOPS) - 1}")
    t.stopped = STOPS[int(stopped)]
    return t


# ---- the folder ----------------------------------------------------------------
def run_gradient(out, config: Config | None = None, seed: int = 0, settings: Settings | None = None,
                 n_eval: int | None = None, log: bool = False):
    """``train_folder`` with the seed and the settings given apart from the config (the script
    ``experiments/gradient_controller.py``); returns (baseline.json dict, evaluation summary or None)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**63:
        raise HandreachError(f"--seed {seed!r}: allowed: a whole number from 0 to 2**63 - 1")
    config = (config or Config()).replace(gradient=asdict(settings or Settings()),
                                          training={"seed": int(seed), "learner": ALGO})
    return train_folder(out, config, n_eval=n_eval, progress=log)


def train_folder(out, config: Config | None = None, resume: bool = False, n_eval: int | None = None,
                 progress: bool = True):
    """Train (or resume) a controller into the run folder ``out`` (``rl.learner_folder``'s
    contract), then evaluate it on ``n_eval`` random pairs (default evaluation.n; 0: none)
    and write the baseline folder, baseline.json last. Returns (baseline.json dict,
    evaluation summary or None).

    Ctrl-C or SIGTERM: the state is saved and ``LearnerInterrupted`` raised (the command
    line exits at once outside the steps, with the folder resumable)."""
    from ..runtime import interrupts
    from ..runtime.files import checked_path
    from ..rl import learner_folder as folder
    from ..learning.runs import config_fingerprint
    out = checked_path(out, "run folder")
    if n_eval is not None and (isinstance(n_eval, bool) or not isinstance(n_eval, (int, np.integer))
                               or not 0 <= n_eval <= 1_000_000):
        raise HandreachError(f"--n-eval {n_eval!r}: allowed: a whole number from 0 (no evaluation) to 1,000,000")
    with interrupts.watching(), folder.locked(out) as release:
        config, finished = folder.prepare(out, None if config is None else
                                          config.replace("training", learner=ALGO), resume)
        if finished:
            return folder.finished_record(out)
        folder.start(out, config)
        state_path = out / folder.STATE_FILE
        fingerprint = config_fingerprint(config)
        s = config.gradient
        say = (lambda line: print(line, file=sys.stderr, flush=True)) if progress else None
        with interrupts.exit_at_once(folder.saved_line(out, "before the first gradient step"), cleanup=release):
            if say:
                say(f"train: gradient learner, {s.steps:,} steps of {s.batch} reaches of {s.horizon} s; "
                    f"building the torch plant and the policy" + (", and compiling the rollout step (gradient."
                    "compile: a minute or so of CPU with an empty inductor cache, seconds from a warm one)"
                                                                  if s.compile else ""))
            trainer = _start_trainer(config, state_path, fingerprint)
        _train_steps(trainer, out, state_path, fingerprint, progress, release)
        with interrupts.exit_at_once(folder.saved_line(out, "after training, while evaluating"), cleanup=release):
            return _finish(out, config, trainer, n_eval, progress)


@deterministic
def _start_trainer(config, state_path, fingerprint):
    return load_state(state_path, config, fingerprint) if state_path.is_file() else new_trainer(config)


@deterministic
def _train_steps(trainer: Trainer, out, state_path, fingerprint, progress, release):
    """The steps, a checkpoint every ``checkpoint_seconds`` and at a signal (which stops them)."""
    from ..runtime import interrupts
    from ..rl import learner_folder as folder
    from ..runtime.progress import Progress
    s = trainer.settings
    last = [time.perf_counter()]

    def tick(t):
        bar.update(t.step, f"loss {t.loss:.4g}")
        if time.perf_counter() - last[0] >= s.checkpoint_seconds:
            save_state(state_path, t, fingerprint)
            last[0] = time.perf_counter()

    with interrupts.deferred():   # a signal only sets the flag: the state is saved whole
        bar = Progress("train", s.steps, "gradient step", enabled=progress, done=trainer.step)
        bar.start(trainer.step)
        try:
            advance(trainer, s.steps, stop=lambda: interrupts.pending() is not None, tick=tick)
        finally:
            bar.close()
        if progress and trainer.stopped:
            print(f"train: stopped at gradient step {trainer.step:,} of {s.steps:,} by the plateau rule (the mean "
                  f"loss of the last {s.plateau_steps:,} steps fell by no more than {s.plateau_tol:g} of the block "
                  f"before's)", file=sys.stderr, flush=True)
        save_state(state_path, trainer, fingerprint)
        signum = interrupts.take()
    if signum is not None and trainer.step < s.steps and not trainer.stopped:
        raise folder.LearnerInterrupted(signum, trainer.step, out, "gradient step")


def _finish(out: Path, config: Config, t: Trainer, n_eval, progress):
    weights = t.policy.weights()
    summary = evaluation_rows = None
    eval_seconds = 0.0
    n = config.evaluation.n if n_eval is None else n_eval
    if n:
        t0 = time.perf_counter()
        reacher = BaselineReacher(config, NumpyPolicy(ALGO, weights, n_inputs=config.n_inputs), ALGO, out)
        pairs = random_pairs(config, n, config.evaluation.seed)
        summary, evaluation_rows = reacher.evaluate_rows(pairs, config.task.eval_dt, progress=progress)
        summary["pairs"] = f"random (seed {config.evaluation.seed})"
        eval_seconds = time.perf_counter() - t0
    s = config.gradient
    record = dict(handreach_version=__version__, algo=ALGO, learner=ALGO, obs_mode="inputs",
                  steps=int(t.rows[-1]["env_steps"]) if t.rows else None, requested_steps=s.steps,
                  gradient_steps=t.step, stopped_at=t.step, reason=t.stopped or "budget",
                  seed=int(config.training.seed), settings=asdict(s),
                  train_seconds=t.seconds, train_cpu_seconds=t.cpu_seconds, eval_seconds=eval_seconds,
                  success_rate=None if summary is None else summary["success_rate"],
                  human_like_fraction=None if summary is None else summary.get("human_like_fraction"),
                  torch=torch.__version__, machine=f"{platform.machine()} {platform.processor() or ''}".strip(),
                  python=platform.python_version())
    write_folder(out, config, record, curve_csv_text(t.rows, CURVE_COLUMNS), summary, evaluation_rows,
                 lambda folder: atomic_savez(folder / WEIGHTS_FILE, **weights), (WEIGHTS_FILE,), keep_folder=True)
    return record, summary
