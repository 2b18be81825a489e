"""handreach sweep: one setting over seeds, reuse of finished runs, bad input."""
import pytest

from handreach.cli import main
from handreach.config import Config
from handreach.errors import HandreachError
from handreach.sweep import parse_vary, plan


def test_parse_vary_reads_toml_values_and_bare_words():
    assert parse_vary("learner.zeta=0.5,1,2") == ("learner.zeta", [0.5, 1, 2])
    assert parse_vary("learner.actor_rule=printed,td") == ("learner.actor_rule", ["printed", "td"])
    assert parse_vary("learner.clip_value_signal=true,false") == ("learner.clip_value_signal", [True, False])


def test_plan_validates_every_value_before_running():
    key, values = parse_vary("learner.zeta=1,-3")
    with pytest.raises(HandreachError, match="learner.zeta"):
        plan(Config(), key, values, [0], 10)
    runs = plan(Config(), *parse_vary("learner.zeta=1,2"), [4, 5], 10)
    assert [(name, c.learner.zeta, c.training.seed, c.training.trials) for name, _, c in runs] == [
        ("learner.zeta=1/seed4", 1.0, 4, 10), ("learner.zeta=1/seed5", 1.0, 5, 10),
        ("learner.zeta=2/seed4", 2.0, 4, 10), ("learner.zeta=2/seed5", 2.0, 5, 10)]


def test_sweep_command_writes_table_and_reuses_runs(tmp_path, capsys):
    argv = ["sweep", "--out", str(tmp_path / "sw"), "--vary", "learner.actor_rule=printed,td",
            "--seeds", "0", "--trials", "300", "--n-eval", "5"]
    assert main(argv) == 0
    rows = (tmp_path / "sw" / "sweep.csv").read_text().splitlines()
    assert rows[0].startswith("value,seed,success_rate") and len(rows) == 3
    assert (tmp_path / "sw" / "learner.actor_rule=td" / "seed0" / "config.toml").is_file()
    stamp = (tmp_path / "sw" / "learner.actor_rule=td" / "seed0" / "checkpoint.npz").stat().st_mtime_ns
    assert main(argv) == 0  # finished runs are reused, not retrained
    assert (tmp_path / "sw" / "learner.actor_rule=td" / "seed0" / "checkpoint.npz").stat().st_mtime_ns == stamp
    assert (tmp_path / "sw" / "sweep.csv").read_text().splitlines() == rows


@pytest.mark.parametrize("extra, words", [
    (["--vary", "learner.zeta"], ["--vary", "section.key="]),
    (["--seeds", "a,b"], ["--seeds", "whole numbers"]),
    (["--jobs", "0"], ["--jobs"]),
])
def test_sweep_bad_input(tmp_path, capsys, extra, words):
    assert main(["sweep", "--out", str(tmp_path / "sw"), "--trials", "10"] + extra) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    for w in words:
        assert w in err
