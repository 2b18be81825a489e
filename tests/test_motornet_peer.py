"""experiments/motornet_peer.py: its files on a tiny budget, the same numbers from the same seed,
one-line errors, and its measurement path on hand-made reaches."""
import csv
import json
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "experiments" / "motornet_peer.py"
TINY = ["--batches", "2", "--n", "5", "--seed", "3", "--quiet"]
DT = 0.01          # MotorNet's step [s]
EPISODE_S = 1.0    # MotorNet's episode [s]


def _script():
    return runpy.run_path(str(SCRIPT), run_name="not_main")


def _run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=300)


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    pytest.importorskip("motornet", reason="MotorNet is not installed (pip install -e '.[peer]')")
    root = tmp_path_factory.mktemp("peer")
    for name in ("a", "b"):
        result = _run(*TINY, "--out", str(root / name))
        assert result.returncode == 0, result.stderr[-2000:]
    return root / "a", root / "b"


def test_the_files_and_their_keys(two_runs):
    out, _ = two_runs
    assert sorted(p.name for p in out.iterdir()) == ["evaluation.json", "evaluation.reaches.csv", "learning.csv",
                                                     "peer.json"]
    peer = json.loads((out / "peer.json").read_text())
    for key in ("motornet_version", "torch", "seed", "eval_seed", "batches", "n", "settings", "train_cpu_s",
                "train_wall_s", "eval_cpu_s", "success_rate", "human_like_fraction", "human_like_t0_fraction",
                "medians", "loss_plateau", "evaluation"):
        assert key in peer, key
    assert (peer["seed"], peer["batches"], peer["n"]) == (3, 2, 5)
    assert peer["settings"]["hidden_units"] == 32 and peer["settings"]["batch_size"] == 32
    assert 0.0 <= peer["success_rate"] <= 1.0
    for share in ("human_like_fraction", "human_like_t0_fraction"):
        assert peer[share] is None or 0.0 <= peer[share] <= 1.0   # None: no reach reached
    assert set(peer["medians"]) == {"movement_time_to_peak_ratio", "movement_time_to_peak_accel_ratio",
                                    "movement_peak_to_mean_speed_ratio", "movement_bell_rmse", "path_length_ratio"}
    with open(out / "evaluation.reaches.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 5 and {r["outcome"] for r in rows} <= {"reached", "timeout"}
    assert all(r["time_s"] == "1.0" for r in rows)   # a whole MotorNet episode, 101 samples
    with open(out / "learning.csv", newline="") as f:
        learning = list(csv.DictReader(f))
    assert [int(r["batch"]) for r in learning] == [1, 2]


def test_the_same_seed_gives_the_same_numbers(two_runs):
    a, b = two_runs

    def numbers(folder):
        peer = json.loads((folder / "peer.json").read_text())
        return {k: v for k, v in peer.items() if not k.endswith("_s")}   # the times differ

    assert numbers(a) == numbers(b)
    for name in ("evaluation.reaches.csv", "evaluation.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    losses = [[line.split(",")[:4] for line in (f / "learning.csv").read_text().splitlines()] for f in (a, b)]
    assert losses[0] == losses[1]


def test_the_learner_screen_reads_the_folders(two_runs, capsys):
    a, b = two_runs
    main = runpy.run_path(str(ROOT / "experiments" / "learner_screen.py"), run_name="not_main")["main"]
    main([f"motornet={a}", f"motornet={b}"])
    lines = capsys.readouterr().out.splitlines()
    assert sum(line.startswith("| motornet | `") for line in lines) == 2
    assert any(line.startswith("| motornet | 2 |") for line in lines)


@pytest.mark.parametrize("args, words", [
    (["--batches", "-1"], "--batches -1"),
    (["--n", "0"], "--n 0"),
    (["--n", "many"], "--n"),
    (["--seed", "-2"], "--seed -2"),
])
def test_bad_input_is_one_line(tmp_path, args, words):
    result = _run(*args, "--out", str(tmp_path / "out"))
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and words in result.stderr
    assert not (tmp_path / "out").exists()


def test_a_non_empty_folder_is_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    result = _run("--batches", "1", "--n", "1", "--out", str(tmp_path))
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and "not empty" in result.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


# ---- the measurement path on hand-made reaches ----------------------------------------------

def _states(position, velocity, start, direction):
    """Cartesian states (x, y, vx, vy) of a straight reach along the unit ``direction``."""
    start, direction = np.asarray(start), np.asarray(direction)
    return np.column_stack([start + np.outer(position, direction), np.outer(velocity, direction)])


def _episode(distance, duration, profile):
    """A reach of ``distance`` [m] over ``duration`` [s], then held still to the end of the episode:
    position and velocity at every MotorNet step; ``profile`` 'minimum jerk' or 'constant'."""
    t = DT * np.arange(round(EPISODE_S / DT) + 1)
    tau = np.clip(t / duration, 0.0, 1.0)
    moving = t < duration
    if profile == "minimum jerk":
        position = distance * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
        velocity = distance / duration * (30 * tau**2 - 60 * tau**3 + 30 * tau**4)
    else:
        position = distance * tau
        velocity = np.where(moving, distance / duration, 0.0)
    return position, velocity


START = (0.1, 0.3)                 # m, a fingertip in MotorNet's workspace
DIRECTION = (0.6, 0.8)             # a unit vector, diagonal so that both axes move
DISTANCE, DURATION = 0.25, 0.6     # m, s: the reach, then 0.4 s at rest on the target


def test_a_minimum_jerk_reach_is_human_like_and_reached():
    peer = _script()
    position, velocity = _episode(DISTANCE, DURATION, "minimum jerk")
    t, hand, speed = peer["hand_trajectory"](_states(position, velocity, START, DIRECTION), DT)
    assert t[0] == 0.0 and t[-1] == pytest.approx(EPISODE_S) and len(t) == 101
    # the speed is the state's velocity: the bell's peak 1.875 D / T at tau = 0.5 (t = 0.3 s, a sample)
    assert speed.max() == pytest.approx(1.875 * DISTANCE / DURATION, rel=1e-12)
    assert t[np.argmax(speed)] == pytest.approx(DURATION / 2)
    target = np.asarray(START) + DISTANCE * np.asarray(DIRECTION)
    np.testing.assert_allclose(hand[-1], target, atol=1e-12)
    row = peer["reach_row"](0, t, hand, speed, target)
    assert row["human_like"] == 1 and row["n_peaks"] == 1
    assert row["movement_time_to_peak_ratio"] == pytest.approx(0.5, abs=0.02)
    assert row["outcome"] == "reached" and row["handreach_touch"] == 1
    # 2 cm short of the target it is not reached (the radius is 1 cm), however human-like
    short = peer["reach_row"](0, t, hand, speed, target + 0.02 * np.asarray(DIRECTION))
    assert short["outcome"] == "timeout" and short["human_like"] == 1


def test_a_constant_speed_reach_is_not_human_like():
    peer = _script()
    position, velocity = _episode(DISTANCE, DURATION, "constant")
    t, hand, speed = peer["hand_trajectory"](_states(position, velocity, START, DIRECTION), DT)
    assert np.ptp(speed[t < DURATION]) == pytest.approx(0.0, abs=1e-12)   # flat: no bell, no triangle
    target = np.asarray(START) + DISTANCE * np.asarray(DIRECTION)
    row = peer["reach_row"](0, t, hand, speed, target)
    assert row["human_like"] == 0 and row["human_like_t0"] == 0
    assert row["outcome"] == "reached"   # it does end on the target, at rest
