"""The tutorial notebook runs from top to bottom (nbclient + ipykernel), in a
temporary folder, and shows what it says it shows."""
import shutil
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat", reason="the test extra: nbformat, nbclient, ipykernel")
nbclient = pytest.importorskip("nbclient", reason="the test extra: nbformat, nbclient, ipykernel")

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "tutorial.ipynb"


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    work = tmp_path_factory.mktemp("notebook")
    shutil.copy(NOTEBOOK, work / NOTEBOOK.name)
    nb = nbformat.read(work / NOTEBOOK.name, as_version=4)
    # any cell error raises CellExecutionError, which fails the test with the cell's traceback
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(work)}},
                            allow_errors=False).execute()
    return nb, work


def _outputs(nb):
    return [(cell, out) for cell in nb.cells if cell.cell_type == "code" for out in cell.outputs]


def test_notebook_is_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    assert all(not c.get("outputs") and c.get("execution_count") is None for c in nb.cells if c.cell_type == "code")


def test_notebook_runs_without_errors(executed):
    nb, work = executed
    assert not [out for _, out in _outputs(nb) if out.output_type == "error"]
    # it trained 50,000 trials into its own folder, and evaluated them
    run = work / "runs" / "tutorial"
    assert (run / "train.json").is_file() and (run / "evaluation.json").is_file()
    import json
    assert json.loads((run / "train.json").read_text())["trials"] == 50_000


def test_notebook_draws_the_learning_curve_and_fig3(executed):
    nb, _ = executed
    images = [cell.source for cell, out in _outputs(nb) if "image/png" in out.get("data", {})]
    assert any("curve.trial_end" in source for source in images), "no learning-curve plot"
    assert any("draw_fig3" in source for source in images), "no Fig. 3"


def test_notebook_compares_with_ppo_and_says_it_is_a_smoke_test(executed):
    nb, _ = executed
    text = "".join(out.get("text", "") for _, out in _outputs(nb) if out.output_type == "stream")
    assert "paper's learner" in text and "PPO (smoke test)" in text
    assert any("not a result" in cell.source for cell in nb.cells if cell.cell_type == "markdown")


def test_notebook_prints_rounded_numbers(executed):
    """What the notebook prints and the tables it shows carry at most three decimals: a reader
    compares them with the README's, which are rounded."""
    import re
    nb, _ = executed
    shown = []
    for _, out in _outputs(nb):
        if out.output_type == "stream":
            shown.append(out.get("text", ""))
        elif "text/plain" in out.get("data", {}):
            shown.append(out["data"]["text/plain"])
    long = re.findall(r"\d+\.\d{4,}", "\n".join(shown))
    assert not long, long
