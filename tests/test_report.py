"""The run report on a tiny run: markdown with relative links, self-contained HTML."""
import re
import shutil

import pytest

from handreach.cli import main
from handreach.report import parse_markdown, to_html, to_markdown, write_report

METRIC_TITLES = ("time [s]", "path ratio", "deviation / chord", "speed peaks", "peak speed [m/s]",
                 "time to peak / time", "bell RMSE")


@pytest.fixture(scope="module")
def reported(tiny_run, tmp_path_factory):
    run = tmp_path_factory.mktemp("report") / "run"
    shutil.copytree(tiny_run, run)
    md, html = write_report(run, n=20)
    return run, md.read_text(), html.read_text()


def test_report_files(reported):
    run, md, html = reported
    assert (run / "report.md").is_file() and (run / "report.html").is_file()
    assert md.startswith("# handreach report: run")
    for heading in ("## Training", "## Movement metrics", "### The 12 combinations of Fig. 3",
                    "### 20 random pairs (seed 12345)", "## Figures", "## Comparison with human reaching models",
                    "## Config"):
        assert heading in md, heading
    assert "3,000 trials" in md


def test_fig3_table_has_one_row_per_pair(reported):
    md = reported[1]
    rows = [line for line in md.splitlines() if re.match(r"\| \d+ \| \(", line)]
    assert len(rows) == 12
    points = ["(0.06, 0.06)", "(0.24, 0.06)", "(0.06, 0.24)", "(0.24, 0.24)"]
    expected = [f"{s} → {t}" for s in points for t in points if s != t]
    assert [row.split(" | ")[1] for row in rows] == expected
    for row in rows:
        assert len(row.strip("|").split("|")) == 3 + len(METRIC_TITLES) + 2


def test_random_pair_summary_table(reported):
    md = reported[1]
    assert "| metric (reached pairs) | mean | median | 90th percentile |" in md
    for title in METRIC_TITLES:
        assert re.search(rf"^\| {re.escape(title)} \|", md, re.M), title
    assert re.search(r"Success \d+\.\d %, joint-limit penalty \d+\.\d %, timeout \d+\.\d %", md)


def test_images_are_linked_relatively_and_exist(reported):
    run, md, _ = reported
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert "figures/fig3.png" in links and "figures/learning.png" in links and "figures/animation.gif" in links
    assert len(links) == 8
    for link in links:
        assert not link.startswith("/") and (run / link).is_file(), link


def test_html_is_self_contained(reported):
    _, md, html = reported
    sources = re.findall(r'src="([^"]*)"', html)
    assert len(sources) == 8 and all(s.startswith("data:image/") for s in sources)
    assert "data:image/gif;base64," in html
    assert "<link" not in html and "http" not in html
    assert "<td>(0.06, 0.06) → (0.24, 0.24)</td>" in html
    assert "[task]" in html   # the config


def test_config_is_included_verbatim(reported):
    run, md, _ = reported
    assert (run / "config.toml").read_text().strip() in md


def test_without_comparison_it_says_how_to_make_one(reported):
    run, md, _ = reported
    assert f"handreach compare {run}" in md


def test_comparison_is_included_when_present(tiny_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    (run / "compare").mkdir()
    (run / "compare" / "compare.md").write_text("Learned vs models.\n\n| # | PLR |\n|---|---|\n| 0 | 1.020 |\n\n"
                                                "Models without a result:\n- pair 3, MTC: no convergence\n")
    assert main(["report", str(run), "--n", "5", "--quiet"]) == 0
    assert "report ->" in capsys.readouterr().out
    md = (run / "report.md").read_text()
    section = md.split("## Comparison with human reaching models", 1)[1].split("## Config", 1)[0]
    assert "Learned vs models." in section and "| 0 | 1.020 |" in section and "• pair 3, MTC" in section
    html = (run / "report.html").read_text()
    assert "<td>1.020</td>" in html


def test_markdown_and_html_say_the_same():
    blocks = parse_markdown("# Title\n\nSome `code` and **bold**.\n\n| a | b |\n|---|---|\n| 1 | x|y |\n")
    assert blocks[0] == ("h3", "Title")
    assert blocks[1] == ("p", "Some `code` and **bold**.")
    assert blocks[2][0] == "table" and blocks[2][1] == ["a", "b"]
    html = to_html(blocks, None, "t")
    assert "<code>code</code>" in html and "<strong>bold</strong>" in html
    assert "### Title" in to_markdown(blocks)


def test_report_on_a_run_without_checkpoint(tiny_run, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(tiny_run / "config.toml", run / "config.toml")
    assert main(["report", str(run), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no checkpoint" in err
    assert sorted(p.name for p in run.iterdir()) == ["config.toml"]
