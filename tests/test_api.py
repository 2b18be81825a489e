"""The Python API (handreach.train, handreach.evaluate, Run, Evaluation, Table):
the same runs as the training driver, objects instead of tuples, one-line errors."""
import csv
import inspect
import json
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import handreach
from handreach import api
from handreach.config import Config
from handreach.errors import HandreachError
from handreach.learning.training import train as driver_train

SMALL = {"training": {"trials": 1200, "seed": 5, "log_block": 500, "checkpoint_every": 1000}}
PAIRS = [[0.06, 0.06, 0.24, 0.24], [0.24, 0.06, 0.06, 0.24], [0.0, 0.3, 0.15, 0.15]]


def _checkpoint(run_dir):
    with np.load(run_dir / "checkpoint.npz") as arrays:
        return {k: arrays[k].copy() for k in arrays.files}


def _same_checkpoint(a, b):
    ca, cb = _checkpoint(a), _checkpoint(b)
    return ca.keys() == cb.keys() and all(np.array_equal(ca[k], cb[k]) for k in ca)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    return handreach.train(tmp_path_factory.mktemp("api") / "run", SMALL, progress=False)


# ---- the names -----------------------------------------------------------

def test_public_names_import_from_the_package():
    from handreach import Config as C, Evaluation, Policy, Run, evaluate, train
    from handreach.learning.policy import Policy as policy_class
    assert (C, Policy, train, evaluate, Run, Evaluation) == (Config, policy_class, api.train, api.evaluate,
                                                            api.Run, api.Evaluation)
    assert set(["Config", "train", "evaluate", "Policy", "Run", "Evaluation"]) <= set(handreach.__all__)
    assert set(handreach.__all__) <= set(dir(handreach))
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        handreach.nothing  # noqa: B018


def test_dir_of_the_package_shows_its_names_and_no_helpers():
    code = "import handreach; print(dir(handreach))"
    names = eval(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout)
    assert names == ["Config", "Evaluation", "Policy", "Run", "Table", "__version__", "evaluate", "rl", "runtime", "train"]


def test_import_handreach_loads_neither_numba_nor_the_core():
    code = ("import sys, handreach; "
            "print(sorted(m for m in ('numba', 'handreach.core', 'handreach.config', 'matplotlib', 'pandas') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


# ---- train -----------------------------------------------------------------

def test_train_returns_the_run_it_wrote(small_run):
    run = small_run
    assert isinstance(run, api.Run) and run.path.is_dir()
    assert run.summary == json.loads((run.path / "train.json").read_text())
    assert run.summary["trials"] == 1200 and run.config.training.seed == 5
    # the learning curve: blocks ending at 500, 1000 and the partial block at 1200, as in the file
    with open(run.path / "learning.csv", newline="") as f:
        header, *records = list(csv.reader(f))
    assert run.learning.columns == tuple(header)
    assert run.learning["trial_end"].tolist() == [500, 1000, 1200]
    assert run.learning["trials"].tolist() == [500, 500, 200]
    assert run.learning["trial_end"].dtype.kind == "i" and run.learning["success"].dtype.kind == "f"
    assert run.learning["success"].tolist() == [float(r[header.index("success")]) for r in records]
    assert np.allclose(run.learning["success"] + run.learning["penalty"] + run.learning["timeout"], 1.0)


def test_learning_curve_is_a_dataframe(small_run):
    frame = pd.DataFrame(small_run.learning)
    assert list(frame.columns) == list(small_run.learning.columns) and len(frame) == 3
    assert frame["trial_end"].tolist() == [500, 1000, 1200]
    pd.testing.assert_frame_equal(small_run.learning.to_pandas(), frame)
    pd.testing.assert_frame_equal(small_run.learning.to_dataframe(), frame)


def test_api_run_is_the_driver_run_bit_for_bit(small_run, tmp_path):
    driver_train(tmp_path / "driver", Config.from_dict(SMALL), progress=False)
    assert _same_checkpoint(small_run.path, tmp_path / "driver")
    assert (small_run.path / "learning.csv").read_text() == (tmp_path / "driver" / "learning.csv").read_text()


def test_config_as_config_dict_or_toml_path_gives_one_run(small_run, tmp_path):
    toml = tmp_path / "small.toml"
    toml.write_text("[training]\ntrials = 1200\nseed = 5\nlog_block = 500\ncheckpoint_every = 1000\n")
    handreach.train(tmp_path / "from_config", Config.from_dict(SMALL), progress=False)
    handreach.train(str(tmp_path / "from_toml"), toml, progress=False)
    assert _same_checkpoint(small_run.path, tmp_path / "from_config")
    assert _same_checkpoint(small_run.path, tmp_path / "from_toml")


def test_trials_and_resume(tmp_path):
    short = dict(SMALL, training=dict(SMALL["training"], trials=700))
    handreach.train(tmp_path / "split", short, progress=False)
    run = handreach.train(tmp_path / "split", resume=True, trials=1200, progress=False)
    assert run.summary["trials"] == 1200
    handreach.train(tmp_path / "whole", short, trials=1200, progress=False)
    assert _same_checkpoint(tmp_path / "split", tmp_path / "whole")


@pytest.mark.parametrize("config, match", [
    (42, "config: expected .*Config, a dict .*or a TOML path, got int"),
    ({"learner": {"zeta": -1}}, "learner.zeta"),
    ({"nonsense": {}}, "unknown section"),
    ("/nonexistent/handreach.toml", "cannot read config"),
])
def test_bad_config_is_one_line_error_and_writes_nothing(tmp_path, config, match):
    with pytest.raises(HandreachError, match=match) as info:
        handreach.train(tmp_path / "run", config, progress=False)
    assert "\n" not in str(info.value)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("trials", [0, -5, True, 2.5, "100"])
def test_bad_trials(tmp_path, trials):
    with pytest.raises(HandreachError, match="trials"):
        handreach.train(tmp_path / "run", SMALL, trials=trials, progress=False)
    assert not (tmp_path / "run").exists()


# ---- Run.load ---------------------------------------------------------------

def test_run_load_reads_the_same_run(small_run):
    loaded = api.Run.load(str(small_run.path))
    assert loaded.config == small_run.config and loaded.summary == small_run.summary
    assert loaded.learning.columns == small_run.learning.columns
    assert all(np.array_equal(loaded.learning[c], small_run.learning[c], equal_nan=True)
               for c in loaded.learning)
    policy = loaded.policy()
    assert isinstance(policy, handreach.Policy) and policy.config == small_run.config


@pytest.mark.parametrize("damage, match", [
    (lambda run: (run / "train.json").unlink(), "train.json: missing"),
    (lambda run: (run / "train.json").write_text("{not json"), "train.json: not a readable JSON"),
    (lambda run: (run / "train.json").write_text("[1, 2]"), "train.json: expected a JSON object"),
    (lambda run: (run / "learning.csv").unlink(), "learning.csv: cannot read"),
    (lambda run: (run / "learning.csv").write_text("a,b\n1\n"), "learning.csv: line 2 has 1 cells"),
    (lambda run: (run / "config.toml").unlink(), "config.toml: missing"),
])
def test_run_load_damaged_run(small_run, tmp_path, damage, match):
    import shutil
    copy = tmp_path / "copy"
    shutil.copytree(small_run.path, copy)
    damage(copy)
    with pytest.raises(HandreachError, match=match) as info:
        api.Run.load(copy)
    assert "\n" not in str(info.value)


def test_run_repr_is_one_short_line_of_what_differs_from_the_defaults(small_run):
    assert repr(small_run) == (f"Run({str(small_run.path)!r}, trials=1200, settings: training.trials=1200, "
                               f"training.seed=5, training.log_block=500, training.checkpoint_every=1000)")
    wide = api.Run(small_run.path, Config().replace(learner={"hidden": 40, "zeta": 2.0, "eta": 0.5, "beta": 0.9},
                                                     training={"seed": 3, "trials": 10, "log_block": 5}),
                   {"trials": 10}, small_run.learning)
    assert repr(wide).endswith("settings: learner.hidden=40, learner.eta=0.5, learner.zeta=2.0, "
                               "learner.beta=0.9, training.trials=10, training.seed=3, ... (7 in all))")
    bare = api.Run(small_run.path, Config(), {}, small_run.learning)
    assert repr(bare) == f"Run({str(small_run.path)!r}, trials=None, settings: the defaults)"


def test_run_load_missing_folder(tmp_path):
    with pytest.raises(HandreachError, match="no such run folder"):
        api.Run.load(tmp_path / "absent")


# ---- evaluate ---------------------------------------------------------------

def test_evaluate_returns_summary_and_rows(tiny_run, tmp_path):
    evaluation = handreach.evaluate(tiny_run, n=6, json_out=tmp_path / "e.json")
    assert isinstance(evaluation, api.Evaluation)
    assert evaluation.json_path == tmp_path / "e.json" and evaluation.csv_path == tmp_path / "e.reaches.csv"
    assert evaluation.summary == json.loads(evaluation.json_path.read_text())
    assert evaluation.summary["n"] == 6 == evaluation.rows.n_rows
    with open(evaluation.csv_path, newline="") as f:
        header, *records = list(csv.reader(f))
    assert evaluation.rows.columns == tuple(header)
    assert evaluation.rows["outcome"].tolist() == [r[header.index("outcome")] for r in records]
    outcomes = evaluation.rows["outcome"].tolist()
    assert evaluation.summary["success_rate"] == outcomes.count("reached") / 6
    assert len(pd.DataFrame(evaluation.rows)) == 6


def test_run_evaluate_is_evaluate(tiny_run, tmp_path):
    run = api.Run.load(tiny_run)
    a = run.evaluate(n=4, json_out=tmp_path / "a.json")
    b = handreach.evaluate(str(tiny_run), n=4, json_out=tmp_path / "b.json")
    assert a.csv_path.read_text() == b.csv_path.read_text()


def test_pairs_array_is_the_pairs_file(tiny_run, tmp_path):
    pairs_file = tmp_path / "pairs.csv"
    pairs_file.write_text("hand_x,hand_y,target_x,target_y\n" + "".join(",".join(map(str, p)) + "\n" for p in PAIRS))
    from_file = handreach.evaluate(tiny_run, pairs_file, json_out=tmp_path / "file.json")
    from_array = handreach.evaluate(tiny_run, np.array(PAIRS), json_out=tmp_path / "array.json")
    from_list = handreach.evaluate(tiny_run, PAIRS, json_out=tmp_path / "list.json")
    assert from_array.csv_path.read_text() == from_file.csv_path.read_text() == from_list.csv_path.read_text()
    assert from_array.rows["hand_x"].tolist() == [p[0] for p in PAIRS]
    assert from_array.summary["pairs"] == "array of 3 pairs"
    assert json.loads(from_array.json_path.read_text())["pairs"] == "array of 3 pairs"
    assert {k: v for k, v in from_array.summary.items() if k != "pairs"} == \
        {k: v for k, v in from_file.summary.items() if k != "pairs"}


def test_a_pairs_array_beyond_the_limit_is_refused_before_it_is_written(tiny_run, tmp_path, monkeypatch):
    from handreach import reachers
    monkeypatch.setattr(reachers, "MAX_PAIRS", 2)
    with pytest.raises(HandreachError, match=r"^pairs: 3 pairs would need about 0.0 MiB of memory; the limit is"):
        handreach.evaluate(tiny_run, PAIRS, json_out=tmp_path / "e.json")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("pairs, match", [
    (np.zeros(4), r"\(n, 4\) array .* got shape \(4,\)"),
    (np.zeros((2, 3)), r"got shape \(2, 3\)"),
    (np.zeros((0, 4)), r"got shape \(0, 4\)"),
    ([["a", "b", "c", "d"]], "got not numbers"),
    ([[0.06, 0.06, 0.24, 0.24], [0.06, np.nan, 0.24, 0.24]], "pairs array: row 1: hand_y = 'nan' is not a finite"),
    ([[0.06, 0.06, 0.24, 0.24], [2.0, 2.0, 0.24, 0.24]], r"pairs array: row 1: hand \(2.0, 2.0\) is out of reach"),
    ([[0.06, 0.06, 0.5, 0.24]], r"pairs array: row 0: target \(0.5, 0.24\) is outside the visual field"),
])
def test_bad_pairs_array(tiny_run, tmp_path, pairs, match):
    out = tmp_path / "e.json"
    with pytest.raises(HandreachError, match=match) as info:
        handreach.evaluate(tiny_run, pairs, json_out=out)
    assert "\n" not in str(info.value) and "handreach-pairs-" not in str(info.value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kwargs, message", [
    (dict(n=0), "n = 0 is out of range; allowed: 1..1000000 [pairs]"),
    (dict(n=2.5), "n = 2.5 must be a whole number in 1..1000000"),
    (dict(n="3"), "n = '3' is not a number"),
    (dict(n=10**9), "n = 1000000000 is out of range; allowed: 1..1000000 [pairs]; 1,000,000,000 pairs would need"),
    (dict(dt=5), "dt = 5: allowed 0.0001..0.1 s"),
    (dict(dt="x"), "dt = 'x': allowed 0.0001..0.1 s"),
    (dict(json_out="e.txt"), "json_out = 'e.txt': must end in .json"),
])
def test_evaluate_errors_name_the_arguments_as_python_spells_them(tiny_run, tmp_path, monkeypatch, kwargs, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(HandreachError) as info:
        handreach.evaluate(tiny_run, **kwargs)
    assert str(info.value).startswith(message) and "--" not in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_evaluate_takes_a_numpy_integer_n(tiny_run, tmp_path):
    assert handreach.evaluate(tiny_run, n=np.int64(2), json_out=tmp_path / "e.json").summary["n"] == 2


# ---- Table ---------------------------------------------------------------------

def test_len_of_a_table_counts_its_rows_as_for_a_data_frame(small_run):
    table = api.Table({"a": [1, 2], "b": [0.5, 1.5], "c": ["x", "y"]})
    assert len(table) == 2 == len(table.to_pandas()) and len(table.columns) == 3
    assert list(table) == ["a", "b", "c"] and dict(table).keys() == {"a", "b", "c"}
    assert len(small_run.learning) == 3 == small_run.learning.n_rows   # blocks ending at 500, 1000, 1200
    empty = api.Table({"a": [], "b": []})
    assert len(empty) == 0 and not empty and list(pd.DataFrame(empty).columns) == ["a", "b"]
    assert table and len(api.Table()) == 0

def test_table_from_rows_and_back():
    rows = [dict(a=1, b=0.5, c="x"), dict(a=2, b=float("nan"), c="yy")]
    table = api.Table.from_rows(rows)
    assert table.columns == ("a", "b", "c") and table.n_rows == 2
    assert table["a"].dtype.kind == "i" and table["b"].dtype.kind == "f" and table["c"].dtype.kind == "U"
    assert table.row(0) == rows[0]
    assert repr(table) == "Table(2 rows; columns: a, b, c)"
    assert api.Table.from_rows([]).n_rows == 0


def test_table_read_csv_types(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("whole,real,word\n1,1.5,reached\n2,nan,penalty\n\n")
    table = api.Table.read_csv(path)
    assert table["whole"].tolist() == [1, 2] and table["whole"].dtype.kind == "i"
    assert table["real"][0] == 1.5 and np.isnan(table["real"][1])
    assert table["word"].tolist() == ["reached", "penalty"]


@pytest.mark.parametrize("columns, match", [
    ({"a": [1, 2], "b": [1]}, "differ in length: a=2, b=1"),
    ({"a": [[1, 2]]}, "column\\(s\\) a: must be one-dimensional"),
])
def test_table_rejects_ragged_columns(columns, match):
    with pytest.raises(HandreachError, match=match):
        api.Table(columns)


def test_table_read_csv_errors(tmp_path):
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(HandreachError, match="empty.csv: empty"):
        api.Table.read_csv(tmp_path / "empty.csv")
    with pytest.raises(HandreachError, match="absent.csv: cannot read"):
        api.Table.read_csv(tmp_path / "absent.csv")


def test_to_pandas_without_pandas_is_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    with pytest.raises(HandreachError, match="to_pandas needs pandas"):
        api.Table({"a": [1]}).to_pandas()


# ---- docstrings are the reference (numpy style) ---------------------------------------

def test_config_and_its_building_methods_have_numpy_docstrings():
    assert "Parameters\n----------" in inspect.getdoc(Config) and "Examples\n--------" in inspect.getdoc(Config)
    for method in (Config.load, Config.from_dict, Config.replace):
        doc = inspect.getdoc(method)
        for section in ("Parameters\n----------", "Returns\n-------\nConfig", "Raises\n------\nHandreachError"):
            assert section in doc, (method.__name__, section)
    assert "\npath : str or os.PathLike" in inspect.getdoc(Config.load)

def _public_callables():
    for name in api.__all__:
        obj = getattr(api, name)
        if getattr(obj, "__module__", None) not in (api.__name__, "handreach.analysis.table",
                                                    "handreach.analysis.evaluation"):
            continue  # re-exported (Config, Policy): documented where they live
        yield name, obj
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if not attr.startswith("_") and (inspect.isfunction(member) or isinstance(member, (classmethod,
                                                                                                    property))):
                    yield f"{name}.{attr}", getattr(obj, attr) if not isinstance(member, property) else member


def test_every_public_name_has_a_docstring_with_its_parameters():
    checked = 0
    for name, obj in _public_callables():
        doc = inspect.getdoc(obj)
        assert doc, f"{name} has no docstring"
        target = obj.fget if isinstance(obj, property) else obj
        if inspect.isclass(target) or not callable(target):
            continue
        params = [p for p in inspect.signature(target).parameters if p not in ("self", "cls")]
        if params and not re.search(r"^[^.]*; see \[`\w+`\]", doc):  # "...; see [`evaluate`][...]"
            assert "Parameters\n----------" in doc, f"{name}: no numpy-style Parameters section"
            for p in params:
                assert f"\n{p} :" in doc or doc.startswith(f"{p} :") or f"\n{p}\n" in doc, \
                    f"{name}: parameter {p} undocumented"
        checked += 1
    assert checked >= 8


def test_evaluate_shows_how_far_it_is_by_default_as_train_does(tiny_run, tmp_path, capsys):
    handreach.evaluate(tiny_run, n=3, json_out=tmp_path / "e.json")
    # (a load or a draw that outlasts the notice's delay on a busy machine adds its own lines)
    counts = [line for line in capsys.readouterr().err.splitlines() if "reaches" in line]
    assert len(counts) == 1 and re.fullmatch(r"evaluate: 3/3 reaches \(100%\), [\d.]+ s", counts[0])
    handreach.evaluate(tiny_run, n=3, json_out=tmp_path / "e.json", progress=False)
    assert capsys.readouterr().err == ""
