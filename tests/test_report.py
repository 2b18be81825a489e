"""The run report on a tiny run: markdown with relative links, self-contained HTML,
a summary box, a table of contents, one caption per figure, the comparison as data."""
import json
import re
import shutil

import pytest

from handreach.cli import main
from handreach.outputs.figures import FIGURES
from handreach.outputs.report import anchor, summary_blocks, to_html, to_markdown, write_report

METRIC_TITLES = ("time [s]", "path ratio", "deviation / chord", "speed peaks", "peak speed [m/s]",
                 "time to peak / time", "bell RMSE")


def count_drawing(patch: pytest.MonkeyPatch) -> list:
    """The names of the figure files saved from now on, while ``patch`` holds (every PNG and the
    GIF go through ``draw.save`` / ``draw.save_animation``)."""
    from handreach.outputs.figures import draw
    saved = []
    save, save_animation = draw.save, draw.save_animation

    def counting_save(fig, path, *args, **kwargs):
        saved.append(path.name)
        return save(fig, path, *args, **kwargs)

    def counting_animation(data, path, *args, **kwargs):
        saved.append(path.name)
        return save_animation(data, path, *args, **kwargs)
    patch.setattr(draw, "save", counting_save)
    patch.setattr(draw, "save_animation", counting_animation)
    return saved


@pytest.fixture(scope="module")
def figured(tiny_run, tmp_path_factory):
    """The tiny run with its figures just drawn by ``handreach figures``, and the names of the
    files that command saved. Every figure of a run is drawn once here for the tests below:
    ``reported`` and test_report_keeps_the_figures_just_drawn_... start from copies (their times
    kept, so the figures stay newer than the run's files: up_to_date)."""
    run = tmp_path_factory.mktemp("figured") / "run"
    shutil.copytree(tiny_run, run)
    with pytest.MonkeyPatch.context() as patch:
        saved = count_drawing(patch)
        assert main(["figures", str(run)]) == 0
    return run, saved


@pytest.fixture(scope="module")
def reported(figured, tmp_path_factory):
    """The tiny run reported on 20 random pairs: a copy of ``figured``, so the report keeps its
    figures and draws Fig. 8 again, searched among those pairs (that only Fig. 8 is drawn is
    test_report_keeps_the_figures_just_drawn_and_redraws_after_the_run_changes's)."""
    run = tmp_path_factory.mktemp("report") / "run"
    shutil.copytree(figured[0], run)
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


def test_report_on_a_run_without_checkpoint(tiny_run, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(tiny_run / "config.toml", run / "config.toml")
    assert main(["report", str(run), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no checkpoint" in err
    assert sorted(p.name for p in run.iterdir()) == ["config.toml"]


# ---- summary box ---------------------------------------------------------------------------

def _box(md):
    """The summary box of a report.md: its blockquote lines, '> ' removed."""
    lines = md.split("\n\n", 2)[2].splitlines()   # after the title and the intro paragraph
    box = []
    for line in lines:
        if not line.startswith(">"):
            break
        box.append(line[2:])
    return "\n".join(box)


def test_the_report_opens_with_the_summary_box(reported):
    run, md, html = reported
    assert md.startswith("# handreach report: run\n")   # the paper's learner: no baseline in the title
    box = _box(md)
    assert box.startswith("## Summary")
    assert "| reaching |" in box and "| straight path |" in box and "| one speed peak |" in box
    assert "20 random pairs" in box   # no evaluation.json in this run: the report's own evaluation
    assert html.index('class="summary"') < html.index('id="training"')


SUMMARY = dict(n=1000, pairs="random (seed 12345)", success_rate=0.987, penalty_rate=0.01, timeout_rate=0.003,
               straight_fraction=0.5, path_length_ratio=dict(mean=1.05, median=1.0334, p90=1.2),
               single_peak_fraction=0.25)


def _box_table(summary, source="x"):
    blocks = summary_blocks(summary, source)
    tables = [b for b in blocks if b[0] == "table"]
    return {row[0]: row[2] for row in tables[0][2]} if tables else {}


def test_summary_box_shows_the_run_s_numbers_and_skips_absent_metrics():
    rows = _box_table(SUMMARY)
    assert list(rows) == ["reaching", "straight path", "one speed peak"]   # no bell numbers: no bell row
    assert rows["reaching"] == "success 98.7 % (penalty 1.0 %, time-out 0.3 %)"
    assert rows["straight path"].startswith("straight 50.0 % of reached pairs")
    assert rows["straight path"].endswith("median path ratio 1.033")
    assert rows["one speed peak"] == "one peak in 25.0 % of reached pairs"
    partial = dict(success_rate=1.0, bell_shaped_fraction=None, straight_fraction=float("nan"))
    assert list(_box_table(partial)) == ["reaching"]
    assert _box_table({}) == {}
    assert "none of the numbers" in summary_blocks({}, "`evaluation.json`")[1][1]


def test_summary_box_measures_the_bell_by_the_standard_metrics():
    summary = dict(SUMMARY, bell_shaped_fraction=0.125, time_to_peak_ratio=dict(median=0.3),
                   peak_to_mean_speed_ratio=dict(median=1.6), sparc=dict(median=-1.7), ldlj=dict(median=None))
    bell = _box_table(summary)["bell-shaped speed"]
    assert bell.startswith("bell-shaped 12.5 % of reached pairs")
    # The minimum-jerk bell, closed form: peak at T/2, peak / mean speed 1.875.
    assert "time to peak / time 0.30 (minimum jerk 0.50)" in bell
    assert "peak / mean speed 1.600 (minimum jerk 1.875)" in bell
    assert "SPARC -1.70" in bell and "LDLJ" not in bell   # a metric without a value is left out


def test_summary_box_has_a_human_like_row_with_the_rule_s_criteria():
    rows = _box_table(dict(SUMMARY, human_like_fraction=0.0625))
    assert list(rows) == ["reaching", "straight path", "one speed peak", "human-like"]
    assert rows["human-like"] == ("human-like 6.2 % of reached pairs (all of: single peak, peak speed at 0.4-0.6, "
                                  "peak accel at 0.08-0.3, peak/mean 1.5-1.86, bell rmse <= 0.05, path <= 1.05)")
    assert "human-like" not in _box_table(dict(SUMMARY, human_like_fraction=None))


def test_corrupt_evaluation_json_is_a_one_line_error_before_any_output(tiny_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    (run / "evaluation.json").write_text("{not json")
    before = sorted(p.name for p in run.iterdir())
    assert main(["report", str(run), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "evaluation.json" in err and "handreach evaluate" in err
    assert sorted(p.name for p in run.iterdir()) == before


# ---- contents and captions -----------------------------------------------------------------

def test_table_of_contents_links_every_section_and_figure(reported):
    _, md, html = reported
    nav = re.search(r'<nav class="toc">(.*?)</nav>', html, re.S).group(1)
    targets = re.findall(r'href="#([^"]+)"', nav)
    ids = set(re.findall(r' id="([^"]+)"', html))
    assert targets and set(targets) <= ids
    for heading in re.findall(r"^## (.+)$", md, re.M):
        if heading != "Summary":
            assert anchor(heading) in targets, heading
    for name in FIGURES:
        assert name in targets, name
    assert "- [Movement metrics](#movement-metrics)" in md


def test_anchors_are_github_s():
    assert anchor("Comparison with human reaching models") == "comparison-with-human-reaching-models"
    assert anchor("Fig. 3: hand paths") == "fig-3-hand-paths"


def test_one_visible_caption_per_figure(reported):
    _, md, html = reported
    body = re.sub(r'<nav class="toc">.*?</nav>', "", html, flags=re.S)
    visible = re.sub(r"<[^>]+>", " ", re.sub(r'src="[^"]*"', "", body))   # text only: tags and alt dropped
    for name, (_, caption) in FIGURES.items():
        assert visible.count(caption) == 1, (name, visible.count(caption))
        alt, shown = re.search(rf'<figure id="{name}"[^>]*><img alt="([^"]*)"[^>]*><figcaption>(.*?)</figcaption>',
                               html).groups()
        assert alt == caption.split(":")[0] and len(alt) < len(shown)   # alt names the figure, not its caption
    assert not re.search(r"^### Fig", md, re.M)   # no heading repeats a caption


def test_the_animation_is_shown_large(reported):
    html = reported[2]
    assert re.search(r'<figure id="animation" class="animation"><img [^>]*src="data:image/gif;base64,', html)
    assert re.search(r"figure\.animation img\{width:100%", html)


def test_markdown_and_html_say_the_same():
    blocks = [("h2", "A title"), ("p", "Some `code` and **bold**."), ("table", ["a", "b"], [["1", "x|y"]]),
              ("box", [("p", "boxed")]), ("toc", [(1, "A title", "a-title")])]
    html = to_html(blocks, None, "t")
    assert '<h2 id="a-title">A title</h2>' in html and "<code>code</code>" in html
    assert '<section class="summary"><p>boxed</p></section>' in html
    assert '<li><a href="#a-title">A title</a></li>' in html
    md = to_markdown(blocks)
    assert "## A title" in md and "| 1 | x\\|y |" in md and "> boxed" in md and "- [A title](#a-title)" in md


# ---- the comparison, as data -------------------------------------------------------------------

def _comparison(policy):
    """A comparison of two pairs made the way ``compare_run`` makes one, without the solvers:
    the learned reach, the closed-form minimum-jerk reach, the other models failed."""
    from handreach.human import compare, minimum_jerk
    from handreach.human.trajectory import failed
    config = policy.config
    rows = []
    for index, (start, target) in enumerate((((0.06, 0.06), (0.24, 0.24)), ((0.24, 0.06), (0.06, 0.24)))):
        reach = policy.reach(start, target)
        models = {prefix: failed(model, "error: not solved in this test") for prefix, model in compare.MODELS}
        if reach.reached:
            models["mj"] = minimum_jerk.minimum_jerk_reach(start, tuple(reach.hand[-1]), reach.duration,
                                                           config.arm_params())
        rows.append(compare.pair_row(index, "fig3", reach, models))
    summary = compare.summarize(rows)
    summary.update(run="a run", dt=config.task.eval_dt, end="reach", intervals=20, mtc_limits=False)
    return compare._clean(dict(summary=summary, rows=rows))


@pytest.fixture(scope="module")
def compared(reported, tmp_path_factory):
    """The tiny run with a comparison on disk, reported; a copy of ``reported``'s folder, so that
    its figures, already drawn, are kept (only Fig. 8, searched among other random pairs, is
    drawn again: test_report_keeps_the_figures_just_drawn_and_redraws_after_the_run_changes)."""
    from handreach.learning.policy import Policy
    run = tmp_path_factory.mktemp("compared") / "run"
    shutil.copytree(reported[0], run)
    data = _comparison(Policy.load(run))
    (run / "compare").mkdir()
    (run / "compare" / "compare.json").write_text(json.dumps(data))
    (run / "compare" / "compare.md").write_text("MARKDOWN ONLY: never read by the report\n")
    md, html = write_report(run, n=3)
    return run, data, md.read_text(), html.read_text()


def _section(md):
    return md.split("## Comparison with human reaching models", 1)[1].split("## Config", 1)[0]


def test_comparison_is_read_as_data_not_from_the_markdown(compared):
    from handreach.human import compare
    run, data, md, html = compared
    section = _section(md)
    assert "MARKDOWN ONLY" not in md
    assert "| " + " | ".join(compare.TABLE_HEADER) + " |" in section
    for row in data["rows"]:
        cells = f"| {row['index']} | ({row['hand_x']:.2f}, {row['hand_y']:.2f}) → "
        assert cells in section
    assert f"| mean |  | {data['summary']['reached']}/2 reached |" in section
    assert "• pair 0, minimum torque change: error: not solved in this test" in section
    assert "Learned reach vs models of human reaching: run `a run`" in section
    assert "<th>RMSE_v MJ</th>" in html


def test_evaluation_json_and_a_comparison_passed_in(reported, tmp_path):
    """The summary box reads RUN/evaluation.json; a comparison passed in is shown instead of any on disk.
    (The tiny run as ``reported`` left it: its figures are kept, as in ``compared``.)"""
    from handreach.learning.policy import Policy
    run = tmp_path / "run"
    shutil.copytree(reported[0], run)
    (run / "evaluation.json").write_text(json.dumps(SUMMARY))
    (run / "compare").mkdir()
    (run / "compare" / "compare.json").write_text("{corrupt")   # not read: the data is passed in
    data = _comparison(Policy.load(run))
    data["summary"]["run"] = "passed in"
    md = write_report(run, n=3, comparison=data)[0].read_text()
    box = _box(md)
    assert "success 98.7 %" in box and "from `evaluation.json` (1000 pairs, random (seed 12345))" in box
    assert "bell-shaped speed" not in box
    assert "run `passed in`" in _section(md)


def test_corrupt_comparison_is_a_one_line_error_before_any_output(tiny_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    (run / "compare").mkdir()
    (run / "compare" / "compare.json").write_text(json.dumps(dict(summary={}, rows=[])))
    before = sorted(p.name for p in run.iterdir())
    assert main(["report", str(run), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "compare.json" in err and "handreach compare" in err
    assert sorted(p.name for p in run.iterdir()) == before


def test_report_of_a_baseline_folder(tiny_run, tmp_path):
    from test_figures import make_baseline_folder
    folder = make_baseline_folder(tiny_run, tmp_path / "ppo")
    md, html = (path.read_text() for path in write_report(folder, n=3))
    assert "A Stable-Baselines3 baseline (`baseline.json`): PPO, 3,000 environment steps" in md
    assert md.startswith("# handreach report: ppo (Stable-Baselines3 PPO baseline)\n")
    assert "<title>handreach report: ppo (Stable-Baselines3 PPO baseline)</title>" in html
    assert "Fig. 6 is not drawn" in md and "figures/fig6.png" not in md and 'id="fig6"' not in html
    assert "against environment steps (learning.csv)" in md
    assert len(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)) == 7   # every image but the value map


# ---- figures already drawn are kept -----------------------------------------------------------

@pytest.fixture
def drawing_counter(monkeypatch):
    """The names of the figure files saved while the test runs (count_drawing)."""
    return count_drawing(monkeypatch)


def _captions(md: str) -> list:
    return re.findall(r"^\*([^*].*[^*])\*$", md, re.M)   # the figures' captions, not **Contents**


def test_report_keeps_the_figures_just_drawn_and_redraws_after_the_run_changes(figured, tmp_path, drawing_counter):
    import os
    run = tmp_path / "run"
    shutil.copytree(figured[0], run)          # `handreach figures RUN` just drew every figure
    assert sorted(figured[1]) == sorted(file for file, _ in FIGURES.values())
    drawn = {p.name: p.stat().st_mtime_ns for p in (run / "figures").iterdir()}
    # The report on the run's default pairs (evaluation.n, those Fig. 8 was searched among): nothing drawn.
    first = write_report(run)[0].read_text()
    assert drawing_counter == []
    assert {p.name: p.stat().st_mtime_ns for p in (run / "figures").iterdir()} == drawn
    # Other random pairs: only Fig. 8, searched among them, is drawn again.
    write_report(run, n=20)
    assert drawing_counter == ["fig8.png"]
    # Figures drawn with other options (the paper's style) are not the report's: drawn again.
    assert main(["figures", str(run), "--only", "fig4", "--style", "paper"]) == 0
    del drawing_counter[:]
    write_report(run)
    assert drawing_counter == ["fig4.png", "fig8.png"]
    # A checkpoint newer than the figures (training went on): every figure drawn again, the same captions.
    del drawing_counter[:]
    checkpoint = run / "checkpoint.npz"
    later = max(p.stat().st_mtime_ns for p in (run / "figures").iterdir()) + 10**9
    os.utime(checkpoint, ns=(later, later))
    again = write_report(run)[0].read_text()
    assert sorted(drawing_counter) == sorted(file for file, _ in FIGURES.values())
    assert _captions(again) == _captions(first) and len(_captions(first)) == 8


def test_report_redraws_figures_without_a_record_of_how_they_were_drawn(tiny_run, tmp_path, drawing_counter):
    from handreach.outputs.figures import STAMP_FILE
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    assert main(["figures", str(run), "--only", "fig4,fig5"]) == 0
    (run / "figures" / STAMP_FILE).write_text("{not json")
    del drawing_counter[:]
    write_report(run, n=3)
    assert {"fig4.png", "fig5.png"} <= set(drawing_counter)


def test_long_config_lines_wrap_in_the_html(reported):
    css = re.search(r"<style>(.*?)</style>", reported[2], re.S).group(1)
    pre = re.search(r"(?m)^pre\{([^}]*)\}", css).group(1)
    assert "white-space:pre-wrap" in pre and "overflow-wrap:anywhere" in pre
