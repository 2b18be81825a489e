"""An MLP policy trained by backprop through time through the torch copy of the arm.

The policy sees what the paper's network sees (``core.sensor.encode_inputs``, the
65 inputs of HandReach-v0's obs_mode 'inputs'; 85 with [actuator] seen) and acts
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

The trained weights are saved as a baseline folder with algo 'gradient'
(``baseline_folder.NumpyPolicy``'s 'gradient' layout: ``policy/<i>/weight`` and
``bias`` for the hidden layers, ``action/weight`` and ``bias`` for the head), so
that ``handreach evaluate``, ``figures`` and ``compare`` read it with no new reader
and its reaches are simulated by the core, not by this copy.
"""
from __future__ import annotations

import math
import platform
import sys
import time
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import numpy as np
import torch

from .._version import __version__
from ..rl.baseline_folder import (EVALUATION_FILE, WEIGHTS_FILE, BaselineReacher, NumpyPolicy, check_out,
                                 curve_csv_text, reach_pairs, write_folder)
from ..config import Config
from ..core import arm as arm_core
from ..core import rng as rng_core
from ..core import task as task_core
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


@dataclass(frozen=True)
class Settings:
    """The trainer's settings (``--set name=value``); the plant and task are the config's."""
    steps: int = 300               # gradient steps (batches)
    batch: int = 64                # reaches per batch
    hidden: str = "64,64"          # widths of the tanh hidden layers
    lr: float = 5e-3               # Adam's step size
    lr_final: float = 5e-4         # the step size falls geometrically to this by the last step
    grad_clip: float = 1.0         # largest gradient norm
    horizon: float = 1.2           # s, each training reach's length
    dt: float = 0.0                # s, the training step; 0: task.eval_dt, the step of the evaluation
    hold: float = 0.4              # s, the end of the horizon, weighted more: the hand should stay
    position: float = 1.0          # per m of hand-to-target distance, over the whole horizon
    hold_position: float = 2.0     # per m, added during the hold (position 0: only the end counts)
    effort: float = 1e-3           # per sum_i a_i^2
    torque_change: float = 30.0    # per sum_i (change of a_i per 10 ms)^2
    joint_limit: float = 100.0     # per rad^2 beyond [0, pi]
    hand_jerk: float = 0.0         # per (m/s^3)^2 of the hand's jerk (0: off)
    hold_speed: float = 0.0        # per (m/s)^2 of the hand's speed in the hold (0: off)
    curve_rows: int = 10           # learning-curve rows (core reaches of curve_pairs pairs)
    curve_pairs: int = 100

    LIMITS = {"steps": (1, 10**7), "batch": (1, 4096), "lr": (0.0, 1.0), "lr_final": (0.0, 1.0),
              "grad_clip": (0.0, 1e6), "horizon": (0.01, 60.0), "dt": (0.0, 0.1), "hold": (0.0, 60.0),
              "hold_position": (0.0, 1e6), "position": (0.0, 1e6), "effort": (0.0, 1e6),
              "torque_change": (0.0, 1e6), "joint_limit": (0.0, 1e6), "hand_jerk": (0.0, 1e6), "hold_speed": (0.0, 1e6),
              "curve_rows": (0, 1000),
              "curve_pairs": (1, 10**5)}

    def widths(self) -> list[int]:
        return [int(w) for w in self.hidden.split(",")]


def _names() -> list[str]:
    return [f.name for f in fields(Settings)]


def check_settings(s: Settings) -> Settings:
    """``s``, or a one-line HandreachError naming the setting and its allowed values."""
    for f in fields(Settings):
        value = getattr(s, f.name)
        if f.name == "hidden":
            parts = str(value).split(",")
            if not all(p.strip().isdigit() and 1 <= int(p) <= 4096 for p in parts):
                raise HandreachError(f"hidden {value!r}: expected comma-separated widths from 1 to 4096, e.g. 64,64")
            continue
        lo, hi = Settings.LIMITS[f.name]
        kind = int if f.type in (int, "int") else float
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                (kind is int and not float(value).is_integer()) or not (lo <= value <= hi):
            raise HandreachError(f"{f.name} {value!r}: allowed: {'a whole number' if kind is int else 'a number'} "
                                 f"from {lo:g} to {hi:g}")
    if s.hold > s.horizon:
        raise HandreachError(f"hold {s.hold!r}: must not exceed horizon ({s.horizon!r} s)")
    if s.lr_final > s.lr:
        raise HandreachError(f"lr_final {s.lr_final!r}: must not exceed lr ({s.lr!r})")
    return s


def settings_from(assignments=(), **overrides) -> Settings:
    """Settings from 'name=value' assignments and keyword overrides, checked."""
    values = {}
    for text in assignments:
        name, sep, raw = str(text).partition("=")
        name = name.strip()
        if not sep or name not in _names():
            raise HandreachError(f"--set {text!r}: expected name=value with name one of {', '.join(_names())}")
        kind = {f.name: f.type for f in fields(Settings)}[name]
        try:
            values[name] = raw.strip() if kind in (str, "str") else \
                (int(raw) if kind in (int, "int") else float(raw))
        except ValueError:
            raise HandreachError(f"--set {text!r}: {raw.strip()!r} is not a {kind if isinstance(kind, str) else kind.__name__}") \
                from None
    values.update({k: v for k, v in overrides.items() if v is not None})
    return check_settings(replace(Settings(), **values))


# ---- the policy ------------------------------------------------------------------
class Controller(torch.nn.Module):
    """inputs -> tanh hidden layers -> tanh action in [-1, 1] (2), float64."""

    def __init__(self, n_inputs: int, widths):
        super().__init__()
        sizes = [n_inputs, *widths]
        self.hidden = torch.nn.ModuleList(torch.nn.Linear(a, b, dtype=DTYPE) for a, b in zip(sizes, sizes[1:]))
        self.head = torch.nn.Linear(sizes[-1], 2, dtype=DTYPE)
        with torch.no_grad():   # start near zero torque: the first reaches do not fling the arm
            self.head.weight.mul_(0.1)
            self.head.bias.zero_()

    def forward(self, x):
        for layer in self.hidden:
            x = torch.tanh(layer(x))
        return torch.tanh(self.head(x))

    def weights(self) -> dict:
        """The weights under policy.npz's names (float32, as ``NumpyPolicy`` runs them)."""
        out = {}
        for i, layer in enumerate(self.hidden):
            out[f"{HIDDEN_PREFIX}{i}/weight"] = layer.weight.detach().numpy().astype(np.float32)
            out[f"{HIDDEN_PREFIX}{i}/bias"] = layer.bias.detach().numpy().astype(np.float32)
        out[f"{HEAD_PREFIX}weight"] = self.head.weight.detach().numpy().astype(np.float32)
        out[f"{HEAD_PREFIX}bias"] = self.head.bias.detach().numpy().astype(np.float32)
        return out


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


def simulate(plant: TorchPlant, policy, pairs: np.ndarray, config: Config, n_steps: int):
    """Roll the policy out from rest for ``n_steps`` steps in the torch plant:
    (states (T + 1, B, 4), actions (T, B, 2), hands (T + 1, B, 2)), all differentiable."""
    state = torch.tensor(start_states(config, pairs), dtype=DTYPE)
    target = torch.tensor(pairs[:, 2:], dtype=DTYPE)
    applied = torch.zeros(len(pairs), 2, dtype=DTYPE)
    states, actions = [state], []
    for _ in range(n_steps):
        action = policy(plant.inputs(state, target, applied))
        state, applied = plant.step(state, applied, plant.action_torque(action))
        states.append(state)
        actions.append(action)
    states = torch.stack(states)
    return states, torch.stack(actions), plant.hand(states.reshape(-1, 4)).reshape(len(states), len(pairs), 2)


def loss_terms(plant: TorchPlant, s: Settings, states, actions, hands, target) -> dict:
    """The loss's terms (see the module docstring), each a scalar tensor; 'position' with its
    weights over time, the others unweighted."""
    n_steps = actions.shape[0]
    distance = torch.sqrt(((hands[1:] - target) ** 2).sum(-1) + 1e-12)           # (T, B)
    hold_steps = int(round(s.hold / plant.dt))
    hold_from = n_steps - min(hold_steps, n_steps)
    w = torch.full((n_steps,), s.position, dtype=DTYPE)
    if hold_steps > 0:
        w[hold_from:] += s.hold_position
    change = torch.diff(actions, dim=0, prepend=torch.zeros_like(actions[:1])) * (0.01 / plant.dt)
    th = states[1:, :, :2]
    beyond = torch.relu(-th) + torch.relu(th - math.pi)
    terms = dict(position=(w[:, None] * distance).mean(), effort=(actions ** 2).sum(-1).mean(),
                 torque_change=(change ** 2).sum(-1).mean(), joint_limit=(beyond ** 2).sum(-1).mean())
    if s.hand_jerk > 0:   # off: not computed, so that the screen's runs are step for step what they were
        terms["hand_jerk"] = (hand_jerk(hands, plant.dt) ** 2).sum(-1).mean()
    if s.hold_speed > 0 and hold_steps > 0:   # a stop where the hand lands, not a creep toward the centre
        velocity = torch.diff(hands, dim=0)[hold_from:] / plant.dt
        terms["hold_speed"] = (velocity ** 2).sum(-1).mean()
    return terms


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


def train(config: Config, seed: int, settings: Settings, say=None):
    """Train a controller; returns (Controller, learning-curve rows, train_seconds). Runs on one
    thread with torch's deterministic algorithms (the caller's settings are restored after)."""
    threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    try:
        return _train(config, seed, settings, say)
    finally:
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(deterministic)


def _train(config: Config, seed: int, settings: Settings, say):
    torch.manual_seed(seed)
    dt = settings.dt or config.task.eval_dt
    plant = TorchPlant(config, dt)
    n_steps = task_core.step_count(settings.horizon, dt)
    policy = Controller(plant.n_inputs, settings.widths())
    optimiser = torch.optim.Adam(policy.parameters(), lr=settings.lr)
    decay = (settings.lr_final / settings.lr) ** (1.0 / max(1, settings.steps - 1)) if settings.lr > 0 else 1.0
    schedule = torch.optim.lr_scheduler.ExponentialLR(optimiser, decay)
    rng = rng_core.seed_state(seed)
    weights = dict(position=1.0, effort=settings.effort, torque_change=settings.torque_change,
                   joint_limit=settings.joint_limit, hand_jerk=settings.hand_jerk,
                   hold_speed=settings.hold_speed)
    curve_at = random_pairs(config, settings.curve_pairs, config.evaluation.seed) if settings.curve_rows else None
    every = max(1, -(-settings.steps // settings.curve_rows)) if settings.curve_rows else 0
    rows, seconds, episodes = [], 0.0, 0
    since = dict(success=0.0, steps=0.0, n=0)
    for step in range(1, settings.steps + 1):
        t0 = time.perf_counter()
        pairs = sample_pairs(config, settings.batch, rng)
        target = torch.tensor(pairs[:, 2:], dtype=DTYPE)
        states, actions, hands = simulate(plant, policy, pairs, config, n_steps)
        terms = loss_terms(plant, settings, states, actions, hands, target)
        loss = sum(weights[k] * v for k, v in terms.items())
        if not torch.isfinite(loss):
            raise HandreachError(f"training diverged at step {step} (loss {loss.item()}); try a smaller lr "
                                 f"(now {settings.lr:g}) or dt")
        optimiser.zero_grad()
        loss.backward()
        if settings.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(policy.parameters(), settings.grad_clip)
        optimiser.step()
        schedule.step()
        seconds += time.perf_counter() - t0
        episodes += settings.batch
        success, mean_steps = batch_outcomes(plant, config, states, hands, target)
        since["success"] += success * settings.batch
        since["steps"] += mean_steps * settings.batch
        since["n"] += settings.batch
        if every and (step % every == 0 or step == settings.steps):
            reaches = reach_pairs(NumpyPolicy(ALGO, policy.weights(), n_inputs=config.n_inputs), config, curve_at, config.task.dt)
            n = len(reaches)
            row = dict(env_steps=step * settings.batch * n_steps,
                       success=sum(r.outcome == "reached" for r in reaches) / n,
                       penalty=sum(r.outcome == "penalty" for r in reaches) / n,
                       timeout=sum(r.outcome == "timeout" for r in reaches) / n,
                       mean_steps=float(np.mean([len(r.torques) for r in reaches])),
                       train_episodes=episodes, train_success=since["success"] / since["n"],
                       train_mean_steps=since["steps"] / since["n"], train_seconds=seconds, loss=loss.item())
            since = dict(success=0.0, steps=0.0, n=0)
            rows.append(row)
            if say:
                say(f"gradient: step {step:,}/{settings.steps:,}, {seconds:.0f} s; loss {loss.item():.4f} "
                    f"({', '.join(f'{k} {v.item():.4g}' for k, v in terms.items())}); success "
                    f"{100 * row['success']:.0f}% on {n} pairs (core, dt {config.task.dt} s)")
    return policy, rows, seconds


# ---- the folder ----------------------------------------------------------------
def run_gradient(out, config: Config | None = None, seed: int = 0, settings: Settings | None = None,
                 n_eval: int | None = None, log: bool = False):
    """Train a controller, then write ``out`` as a baseline folder with algo 'gradient':
    policy.npz, config.toml, learning.csv, evaluation.json (+ .reaches.csv, ``n_eval`` pairs,
    default evaluation.n; 0: none) and baseline.json last (it marks the folder complete).
    Nothing is left in ``out`` if it fails. Returns (baseline.json dict, evaluation summary or None)."""
    out = Path(out)
    config = config or Config()
    settings = check_settings(settings or Settings())
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**63:
        raise HandreachError(f"--seed {seed!r}: allowed: a whole number from 0 to 2**63 - 1")
    check_out(out)
    say = (lambda line: print(line, file=sys.stderr, flush=True)) if log else None
    cpu = time.process_time()
    policy, rows, train_seconds = train(config, int(seed), settings, say)
    cpu = time.process_time() - cpu
    weights = policy.weights()
    summary = evaluation_rows = None
    eval_seconds = 0.0
    n = config.evaluation.n if n_eval is None else n_eval
    if n:
        t0 = time.perf_counter()
        reacher = BaselineReacher(config, NumpyPolicy(ALGO, weights, n_inputs=config.n_inputs), ALGO, out)
        pairs = random_pairs(config, n, config.evaluation.seed)
        summary, evaluation_rows = reacher.evaluate_rows(pairs, config.task.eval_dt, progress=log)
        summary["pairs"] = f"random (seed {config.evaluation.seed})"
        eval_seconds = time.perf_counter() - t0
    record = dict(handreach_version=__version__, algo=ALGO, obs_mode="inputs",
                  steps=int(rows[-1]["env_steps"]) if rows else None, requested_steps=settings.steps,
                  seed=int(seed), settings=asdict(settings), train_seconds=train_seconds, train_cpu_seconds=cpu,
                  eval_seconds=eval_seconds, success_rate=None if summary is None else summary["success_rate"],
                  torch=torch.__version__, machine=f"{platform.machine()} {platform.processor() or ''}".strip(),
                  python=platform.python_version())
    write_folder(out, config, record, curve_csv_text(rows, CURVE_COLUMNS), summary, evaluation_rows,
                 lambda folder: atomic_savez(folder / WEIGHTS_FILE, **weights), (WEIGHTS_FILE,))
    return record, summary


