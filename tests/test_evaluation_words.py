"""What an evaluation says in words: the command's human-like line, the Evaluation repr."""
from pathlib import Path

from handreach.analysis.evaluation import Evaluation
from handreach.analysis.table import Table
from handreach.commands.evaluate import human_like_line

RULE = "human-like (the movement rule: straight, bell-shaped from onset to offset)"


def test_the_human_like_line_names_the_rule_and_gives_the_share():
    assert human_like_line({"human_like_fraction": 0.055}) == f"{RULE} 5.5% of successful reaches"
    assert human_like_line({"human_like_fraction": 0.0}) == f"{RULE} 0.0% of successful reaches"
    assert human_like_line({"human_like_fraction": None}) == f"{RULE} n/a (no successful reach)"


def test_evaluation_repr_shows_none_unquoted_and_a_path_quoted():
    summary = dict(n=50, dt=0.01, success_rate=0.98)
    unwritten = Evaluation(summary=summary, rows=Table(), json_path=None, csv_path=None)
    assert repr(unwritten) == "Evaluation(50 reaches at dt 0.01 s, success 98.0%; None)"
    written = Evaluation(summary=summary, rows=Table(), json_path=Path("runs/r/evaluation.json"),
                         csv_path=Path("runs/r/evaluation.reaches.csv"))
    assert repr(written) == "Evaluation(50 reaches at dt 0.01 s, success 98.0%; 'runs/r/evaluation.json')"
