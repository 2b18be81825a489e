"""MotorNet as a peer: MotorNet's own GRU policy trained on its own muscle-driven arm with its
standard reaching loss, then measured by handreach's human-likeness rule.

    python experiments/motornet_peer.py --seed 0 --batches 1000 --n 200 --out runs/motornet/seed0
        [--eval-seed 12345] [--quiet]

Needs MotorNet (``pip install 'handreach[peer]'``, motornet 0.3.0 and torch).

The setup is MotorNet's standard one, built from its own classes (motornet 0.3.0):

- effector: ``RigidTendonArm26`` (two joints, six lumped muscles, Nijhof & Kouwenhoven's arm:
  links 0.309 and 0.333 m) with ``RigidTendonHillMuscleThelen``, the Hill muscle of its
  effector tutorial; Euler steps of dt = 0.01 s (its defaults);
- environment: ``RandomTargetReach`` with ``max_ep_duration`` 1 s, no noise and no added delay
  (its defaults): the policy sees the target, the fingertip and the muscles' lengths and
  velocities, each as of the last step;
- policy: ``motornet.policy.PolicyGRU``, one layer of 32 GRUs and a sigmoid readout to the six
  muscles, as its PyTorch training tutorial (``examples/4-train-net.ipynb``) builds it;
- loss: the L1 position error of that tutorial (mean over reaches and steps of |x - x*| + |y - y*|)
  plus 0.2 times the mean squared muscle activation, each muscle's scaled by its maximal
  isometric force over the mean one: the weight and the scaling of the activation cost in its
  custom reaching task (``examples/tf/4-tasks.ipynb``, ``L2ActivationLoss`` with weight 0.2;
  the PyTorch tutorial has no activation cost);
- training: Adam, learning rate 1e-3, gradient norm clipped at 1, batches of 32 reaches (the
  tutorial's). ``--seed`` seeds torch, numpy and the environment's generator: the same seed
  gives the same numbers on one machine (one torch thread).

A reach here is one MotorNet episode: 1 s (100 steps of 0.01 s, 101 samples with the start).
The start is drawn uniformly in joint space (shoulder 0-135 deg, elbow 0-155 deg), the target
likewise and independently: the hand 0.14-0.64 m from the shoulder, start-to-target distances
of 0.41 m in the median (10-90 %: 0.15-0.78 m, at most 1.16 m; 5,000 draws). The target is
shown from the first step: no hold period, no go cue, and the episode does not end when the
hand arrives. handreach's reach (the paper's arm) is a two-link arm with torque motors (links
0.3 m, 2 kg each), the target uniform in a 24 cm square in front of it and the start anywhere
within 0.36 m of it in the workspace (distances 0.20 m in the median, 0.10-0.32 m, at most
0.44 m over its 1,000 evaluation pairs), seen through a visual sensor; the trial ends when hand
and target touch (|dx|, |dy| < 6 cm, slowly) or at 4 s.

Evaluation: ``--n`` fresh reaches from the separate ``--eval-seed`` (the same reaches whatever
the training seed), without noise. For each, the fingertip's xy and its tangential speed from
the effector's Cartesian state (position and velocity, not differences) at every step, given to
``handreach.analysis.metrics.movement_metrics``. A reach counts as reached (``outcome`` reached,
else timeout) when at the end of the episode the hand is within ``REACHED_RADIUS_M`` = 1 cm of
the target (a fingertip-sized target of human reaching studies; MotorNet's L1 loss pulls the
hand onto the target point, not into a zone) and at rest, slower than 5 % of its peak speed
(``movement_end_speed_ratio`` < 0.05: the movement rule's own offset level, so that a reached
reach's movement ends inside the episode, and the share the learner screen calls "ends at
rest"). The human-like shares and the medians are over the reached reaches, as handreach
counts them (``handreach.analysis.evaluation.summarize``). The t0 rule measures from t = 0 to
the end of the episode, which here includes the time spent at the target after the movement:
read it with that in mind.

Files in ``--out`` (a new or empty folder): ``learning.csv`` (the loss per batch and the
time used), ``evaluation.reaches.csv`` (one row per reach, handreach's per-reach columns and a
few of this script's), ``evaluation.json`` (the summary ``handreach evaluate`` writes, so that
``python experiments/learner_screen.py motornet=runs/motornet/seed0 motornet=runs/motornet/seed1 ...``
tabulates the seeds with their BCa intervals) and ``peer.json`` (settings, versions, times, success, human-like shares,
medians; written last).
"""
from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

from handreach import __version__ as handreach_version
from handreach.analysis import evaluation, metrics
from handreach.config import TaskConfig
from handreach.errors import HandreachError
from handreach.runtime.files import atomic_write_text, check_writable

EPISODE_S = 1.0             # MotorNet's default max_ep_duration
HIDDEN_UNITS = 32           # the PyTorch tutorial's GRU
BATCH_SIZE = 32             # the tutorial's reaches per batch
LEARNING_RATE = 1e-3        # the tutorial's Adam
MAX_GRAD_NORM = 1.0         # the tutorial's clipping ("important!")
ACTIVATION_WEIGHT = 0.2     # the activation cost's weight in MotorNet's custom reaching task
DEFAULT_BATCHES = 1000      # about 12 CPU minutes on the 2-core dev machine (0.7 CPU s a batch)
DEFAULT_EVAL_SEED = 12345   # handreach's evaluation.seed
REACHED_RADIUS_M = 0.01     # the hand within 1 cm of the target at the episode's end
AT_REST = 0.05              # and slower than this fraction of its peak speed (movement_end_speed_ratio)
PLATEAU_WINDOW = 100        # batches per window when the end of the loss curve is compared
LOG_EVERY = 100             # batches between progress lines

MEDIANS = ("movement_time_to_peak_ratio", "movement_time_to_peak_accel_ratio", "movement_peak_to_mean_speed_ratio",
           "movement_bell_rmse", "path_length_ratio")
PAIRS_NAME = "motornet RandomTargetReach (seed {seed})"   # evaluation.json's pairs: whose reaches they are
LEARNING_COLUMNS = ("batch", "loss", "position_loss", "activation_loss", "cpu_s", "wall_s")
EXTRA_COLUMNS = ("reach_distance_m", "end_distance_m", "handreach_touch")


class OneLineParser(argparse.ArgumentParser):
    """argparse's mistakes as one line (its usage line stays in --help)."""

    def error(self, message):
        self.exit(2, f"error: {message}\n")


def build(seed: int):
    """(environment, policy) of MotorNet's standard reaching setup, the weights drawn from ``seed``."""
    import motornet as mn
    import torch

    torch.manual_seed(seed)
    np.random.seed(seed)
    effector = mn.effector.RigidTendonArm26(muscle=mn.muscle.RigidTendonHillMuscleThelen())
    env = mn.environment.RandomTargetReach(effector=effector, max_ep_duration=EPISODE_S)
    policy = mn.policy.PolicyGRU(env.observation_space.shape[0], HIDDEN_UNITS, env.n_muscles,
                                 device=torch.device("cpu"))
    return env, policy


def rollout(env, policy, batch_size: int, seed: int | None = None, deterministic: bool = False) -> dict:
    """One episode of ``batch_size`` reaches: tensors (batch, steps + 1, ...) of the Cartesian
    state (x, y, vx, vy), the goal and the muscle activations, the reset state first.
    ``seed`` (re)seeds the environment's generator before the reset."""
    import torch

    hidden = policy.init_hidden(batch_size=batch_size)
    obs, info = env.reset(seed=seed, options={"batch_size": batch_size, "deterministic": deterministic})
    cartesian, goal, activation = [info["states"]["cartesian"]], [info["goal"]], [info["states"]["muscle"][:, 0, :]]
    terminated = False
    while not terminated:
        action, hidden = policy(obs, hidden)
        obs, _, terminated, _, info = env.step(action=action, deterministic=deterministic)
        cartesian.append(info["states"]["cartesian"])
        goal.append(info["goal"])
        activation.append(info["states"]["muscle"][:, 0, :])
    return dict(cartesian=torch.stack(cartesian, dim=1), goal=torch.stack(goal, dim=1),
                activation=torch.stack(activation, dim=1))


def reaching_loss(episode: dict, max_iso_force):
    """(total, position, activation) of MotorNet's standard reaching loss on one episode."""
    import torch

    position = torch.mean(torch.sum(torch.abs(episode["cartesian"][..., :2] - episode["goal"]), dim=-1))
    force_share = max_iso_force.reshape(1, 1, -1) / torch.mean(max_iso_force)
    activation = torch.mean((episode["activation"] * force_share) ** 2)
    return position + ACTIVATION_WEIGHT * activation, position, activation


def train(env, policy, batches: int, seed: int, log) -> list[dict]:
    """Adam on ``batches`` episodes of BATCH_SIZE reaches; one row of LEARNING_COLUMNS per batch."""
    import torch

    optimizer = torch.optim.Adam(policy.parameters(), lr=LEARNING_RATE)
    max_iso_force = env.muscle.max_iso_force
    rows = []
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for batch in range(1, batches + 1):
        # the first reset seeds the environment's generator; later ones continue its stream
        episode = rollout(env, policy, BATCH_SIZE, seed=seed if batch == 1 else None)
        loss, position, activation = reaching_loss(episode, max_iso_force)
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), max_norm=MAX_GRAD_NORM)
        optimizer.step()
        rows.append(dict(batch=batch, loss=loss.item(), position_loss=position.item(),
                         activation_loss=activation.item(), cpu_s=time.process_time() - cpu0,
                         wall_s=time.perf_counter() - wall0))
        if batch % LOG_EVERY == 0 or batch == batches:
            recent = rows[-LOG_EVERY:]
            log(f"batch {batch}/{batches}: loss {np.mean([r['loss'] for r in recent]):.4f} "
                f"(mean of the last {len(recent)}), {rows[-1]['cpu_s']:.0f} CPU s")
    return rows


def hand_trajectory(cartesian: np.ndarray, dt: float):
    """(t [s], hand (n, 2) [m], speed (n,) [m/s]) of one reach from its Cartesian states
    (n, 4) = (x, y, vx, vy) sampled every ``dt`` s: the speed from the state's velocity."""
    cartesian = np.asarray(cartesian, dtype=np.float64)
    t = dt * np.arange(len(cartesian))
    return t, cartesian[:, :2], np.hypot(cartesian[:, 2], cartesian[:, 3])


def reach_row(index: int, t, hand, speed, target) -> dict:
    """The per-reach row: handreach's columns (``evaluation.ROW_KEYS``), then EXTRA_COLUMNS."""
    m = metrics.movement_metrics(t, hand, speed, target)
    reached = m["endpoint_error_m"] <= REACHED_RADIUS_M and m["movement_end_speed_ratio"] < AT_REST
    task = TaskConfig()
    offset = np.abs(hand[-1] - np.asarray(target))
    row = dict(index=index, hand_x=float(hand[0, 0]), hand_y=float(hand[0, 1]), target_x=float(target[0]),
               target_y=float(target[1]), outcome="reached" if reached else "timeout")
    row.update((name, m[name]) for name in metrics.METRIC_NAMES)
    row.update((name, int(m[name])) for name in metrics.FLAG_NAMES)
    row["reach_distance_m"] = float(np.hypot(*(np.asarray(target) - hand[0])))
    row["end_distance_m"] = m["endpoint_error_m"]
    # handreach's own touch at the episode's end, for scale: both offsets under touch_size, slowly
    row["handreach_touch"] = int(bool(np.all(offset < task.touch_size)) and speed[-1] < task.speed_limit)
    return row


def evaluate(env, policy, n: int, seed: int) -> list[dict]:
    """One row per reach of ``n`` fresh reaches drawn from ``seed``, without noise."""
    import torch

    with torch.no_grad():
        episode = rollout(env, policy, n, seed=seed, deterministic=True)
    cartesian = episode["cartesian"].numpy()
    targets = episode["goal"][:, -1, :].numpy().astype(np.float64)
    rows = []
    for i in range(n):
        t, hand, speed = hand_trajectory(cartesian[i], env.dt)
        rows.append(reach_row(i, t, hand, speed, targets[i]))
    return rows


def plateau(rows: list[dict]) -> dict:
    """The mean loss over the last PLATEAU_WINDOW batches against the window before it."""
    losses = np.array([r["loss"] for r in rows])
    if len(losses) < 2 * PLATEAU_WINDOW:
        return dict(window=PLATEAU_WINDOW, previous=None, last=None, relative_change=None)
    previous, last = losses[-2 * PLATEAU_WINDOW:-PLATEAU_WINDOW].mean(), losses[-PLATEAU_WINDOW:].mean()
    return dict(window=PLATEAU_WINDOW, previous=float(previous), last=float(last),
                relative_change=float((last - previous) / previous))


def csv_text(rows: list[dict], columns) -> str:
    lines = [",".join(columns)]
    for r in rows:
        lines.append(",".join(repr(r[c]) if isinstance(r[c], float) else str(r[c]) for c in columns))
    return "\n".join(lines) + "\n"


def json_safe(value):
    """NaN and infinity as null: peer.json stays strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def prepare_out(out: Path) -> None:
    """A new or empty folder, refused in one line otherwise."""
    if out.exists() and not out.is_dir():
        raise HandreachError(f"--out {out}: is a file, not a folder")
    if out.is_dir() and any(out.iterdir()):
        raise HandreachError(f"--out {out}: not empty; choose a new or empty folder")
    check_writable(out)
    out.mkdir(parents=True, exist_ok=True)


def run(args, log) -> dict:
    import motornet
    import torch

    torch.set_num_threads(1)   # one thread: the machine is shared, and one thread repeats to the digit
    env, policy = build(args.seed)
    learning = train(env, policy, args.batches, args.seed, log)
    train_cpu_s = learning[-1]["cpu_s"] if learning else 0.0
    train_wall_s = learning[-1]["wall_s"] if learning else 0.0
    cpu0, wall0 = time.process_time(), time.perf_counter()
    rows = evaluate(env, policy, args.n, args.eval_seed)
    eval_cpu_s, eval_wall_s = time.process_time() - cpu0, time.perf_counter() - wall0

    summary = evaluation.summarize(rows, env.dt)
    reached = [r for r in rows if r["outcome"] == "reached"]
    peer = dict(
        peer="motornet",
        handreach_version=handreach_version, motornet_version=motornet.__version__, torch=torch.__version__,
        numpy=np.__version__, python=platform.python_version(),
        machine=f"{platform.machine()} {platform.processor() or ''}".strip(), torch_threads=torch.get_num_threads(),
        seed=args.seed, eval_seed=args.eval_seed, batches=args.batches, n=args.n,
        settings=dict(effector="RigidTendonArm26", muscle="RigidTendonHillMuscleThelen",
                      environment="RandomTargetReach", policy="motornet.policy.PolicyGRU",
                      hidden_units=HIDDEN_UNITS, n_muscles=env.n_muscles, dt_s=env.dt, episode_s=EPISODE_S,
                      batch_size=BATCH_SIZE, optimizer="Adam", learning_rate=LEARNING_RATE,
                      max_grad_norm=MAX_GRAD_NORM,
                      loss="mean |x - x*| + |y - y*| + 0.2 mean (activation * F_max / mean F_max)^2",
                      activation_weight=ACTIVATION_WEIGHT, reached_radius_m=REACHED_RADIUS_M,
                      reached_end_speed_ratio_below=AT_REST),
        train_cpu_s=train_cpu_s, train_wall_s=train_wall_s, eval_cpu_s=eval_cpu_s, eval_wall_s=eval_wall_s,
        final_loss=learning[-1]["loss"] if learning else None, loss_plateau=plateau(learning),
        success_rate=summary["success_rate"],
        human_like_fraction=summary["human_like_fraction"],
        human_like_t0_fraction=summary["human_like_t0_fraction"],
        medians={name: summary[name]["median"] for name in MEDIANS},
        handreach_touch_rate=float(np.mean([r["handreach_touch"] for r in rows])),
        end_distance_median_m=float(np.median([r["end_distance_m"] for r in rows])),
        reach_distance_median_m=float(np.median([r["reach_distance_m"] for r in rows])),
        reached=len(reached),
        evaluation=summary,
    )
    columns = evaluation.ROW_KEYS + EXTRA_COLUMNS
    atomic_write_text(args.out / "learning.csv", csv_text(learning, LEARNING_COLUMNS))
    atomic_write_text(args.out / "evaluation.reaches.csv", csv_text(rows, columns))
    # handreach evaluate's summary, so that experiments/learner_screen.py reads the folder as a run's
    atomic_write_text(args.out / "evaluation.json", json.dumps(json_safe(dict(summary, pairs=PAIRS_NAME.format(
        seed=args.eval_seed))), indent=2) + "\n")
    atomic_write_text(args.out / "peer.json", json.dumps(json_safe(peer), indent=2) + "\n")
    return peer


def main(argv=None) -> int:
    parser = OneLineParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0, help="seeds the weights and the training reaches")
    parser.add_argument("--batches", type=int, default=DEFAULT_BATCHES,
                        help=f"training batches of {BATCH_SIZE} reaches (default {DEFAULT_BATCHES}; 0: untrained)")
    parser.add_argument("--n", type=int, default=200, help="evaluation reaches (default 200)")
    parser.add_argument("--eval-seed", type=int, default=DEFAULT_EVAL_SEED,
                        help=f"seed of the evaluation reaches (default {DEFAULT_EVAL_SEED})")
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="new or empty folder")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = parser.parse_args(argv)
    try:
        if args.batches < 0:
            raise HandreachError(f"--batches {args.batches}: allowed 0 or more")
        if args.n <= 0:
            raise HandreachError(f"--n {args.n}: allowed 1 or more")
        for name in ("seed", "eval_seed"):
            if not 0 <= getattr(args, name) < 2**32:
                raise HandreachError(f"--{name.replace('_', '-')} {getattr(args, name)}: allowed 0..2^32 - 1")
        try:
            import motornet  # noqa: F401
        except ImportError as exc:
            raise HandreachError(f"MotorNet is not installed ({exc}); pip install 'handreach[peer]'") from None
        prepare_out(args.out)
        log = (lambda line: None) if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))
        peer = run(args, log)
    except HandreachError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"motornet peer, seed {peer['seed']}, {peer['batches']} batches ({peer['train_cpu_s']:.0f} CPU s): "
          f"success {peer['success_rate']:.1%}, human-like {_share(peer['human_like_fraction'])} "
          f"(t0 rule {_share(peer['human_like_t0_fraction'])}) of {peer['reached']} reached; {args.out}")
    return 0


def _share(value) -> str:
    return "–" if value is None else f"{value:.1%}"


if __name__ == "__main__":
    sys.exit(main())
