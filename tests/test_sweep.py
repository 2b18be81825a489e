"""handreach sweep: a one-factor experiment plan spelled on the command line."""
import pytest

from handreach.cli import main
from handreach.commands.sweep import parse_vary


def test_parse_vary_reads_toml_values_and_bare_words():
    assert parse_vary("learner.zeta=0.5,1,2") == ("learner.zeta", [0.5, 1, 2])
    assert parse_vary("learner.actor_rule=printed,td") == ("learner.actor_rule", ["printed", "td"])
    assert parse_vary("learner.clip_value_signal=true,false") == ("learner.clip_value_signal", [True, False])


def test_sweep_writes_the_experiment_outputs(tmp_path, capsys):
    argv = ["sweep", "--out", str(tmp_path / "sw"), "--vary", "learner.actor_rule=printed,td",
            "--seeds", "0,1", "--trials", "300", "--n-eval", "3"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    out = captured.out.splitlines()
    # A short summary and where the outputs are, not summary.md's tables.
    assert out[0] == "At 300 trials (means over seeds; confidence intervals in summary.md):"
    assert out[1].startswith("  learner.actor_rule=printed (control): success ") and out[1].endswith(", 2 seed(s)")
    assert out[2].startswith("  learner.actor_rule=td: success ")
    assert out[3] == (f"Outputs in {tmp_path / 'sw'}: report.html (the report), summary.md, comparisons.md, "
                      f"runs.csv, figures/")
    assert len(out) == 4
    # Off a terminal: at most one progress line per tenth of the trials, the last one at 100 %.
    progress = [line for line in captured.err.splitlines() if "% of the trials" in line]
    assert 1 <= len(progress) <= 10
    assert progress[-1].startswith("100 % of the trials (1,200 of 1,200), 4/4 runs complete")
    rows = (tmp_path / "sw" / "runs.csv").read_text().splitlines()
    assert rows[0].startswith("condition,learner.actor_rule,seed,trials,success_rate") and len(rows) == 5
    run = tmp_path / "sw" / "runs" / "learner.actor_rule=td" / "seed1"
    assert "actor_rule = \"td\"" in (run / "config.toml").read_text()
    assert "seed = 1" in (run / "config.toml").read_text()


@pytest.mark.parametrize("extra, words", [
    (["--vary", "learner.zeta"], ["--vary", "section.key="]),
    (["--vary", "learner.zeta=1,1"], ["learner.zeta", "twice"]),
    (["--vary", "training.seed=1,2"], ["training.seed", "seeds"]),
    (["--vary", "training.trials=5,10"], ["training.trials"]),
    (["--seeds", "a,b"], ["--seeds", "whole numbers"]),
    (["--jobs", "0"], ["--jobs"]),
    (["--trials", "0"], ["--trials", "at least 1"]),
])
def test_sweep_bad_input(tmp_path, capsys, extra, words):
    argv = ["sweep", "--out", str(tmp_path / "sw"), "--vary", "learner.zeta=1,2", "--trials", "10"] + extra
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    for w in words:
        assert w in err
    assert not (tmp_path / "sw").exists()
