"""Every figure from a tiny trained run: the files, and the numbers behind each plot."""
import csv
import json
import math

import numpy as np
import pytest
from PIL import Image

from handreach.model import arm
from handreach.cli import main
from handreach.outputs.figures import FIGURES, STAMP_FILE, WIDTHS, make_figures
from handreach.outputs.figures import data as fd
from handreach.outputs.figures import draw
from handreach.learning.policy import Policy

# The print settings every figure is checked at: (style, width name or None for the screen).
PRINT = [("default", None), ("paper", "single"), ("paper", "double")]

POINTS = [(0.06, 0.06), (0.24, 0.06), (0.06, 0.24), (0.24, 0.24)]
BASE = (-0.12, 0.0)


@pytest.fixture(scope="module")
def drawn(tiny_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    return out, make_figures(tiny_run, out, pdf=True)


@pytest.fixture(scope="module")
def policy(tiny_run):
    return Policy.load(tiny_run)


@pytest.fixture(scope="module")
def trained(trained_run):
    return Policy.load(trained_run)


def test_every_figure_is_written(drawn):
    out, results = drawn
    assert list(results) == list(FIGURES)
    for name, (file_name, _) in FIGURES.items():
        path = out / file_name
        assert path.is_file() and path.stat().st_size > 1000, name
        with Image.open(path) as image:
            assert image.format == ("GIF" if name == "animation" else "PNG")
        if name != "animation":
            assert path.with_suffix(".pdf").read_bytes()[:5] == b"%PDF-"
    assert not [p for p in out.iterdir() if p.name.startswith(".")]   # no temporary file left


def test_fig3_reaches_the_twelve_combinations(drawn):
    data = drawn[1]["fig3"]["data"]
    pairs = [(r.start, r.target) for r in data["reaches"]]
    assert sorted(pairs) == sorted((s, t) for s in POINTS for t in POINTS if s != t)
    assert len(pairs) == 12
    for reach in data["reaches"]:
        assert reach.hand[0] == pytest.approx(reach.start, abs=1e-12)   # starts at rest at its start
        assert reach.speed[0] == 0.0
        assert reach.dt == 0.01
        if reach.reached:
            # The task's reward condition, checked here from its definition.
            assert abs(reach.hand[-1, 0] - reach.target[0]) < 0.06 and abs(reach.hand[-1, 1] - reach.target[1]) < 0.06
            assert reach.speed[-1] < 0.06 * math.sqrt(8)
    assert data["speed_limit"] == pytest.approx(0.06 * math.sqrt(8))
    assert data["touch_size"] == 0.06


def test_fig3_is_the_policy_s_own_reach(drawn, policy):
    reach = drawn[1]["fig3"]["data"]["reaches"][2]
    again = policy.reach(reach.start, reach.target)
    assert np.array_equal(reach.hand, again.hand) and reach.outcome == again.outcome


def test_fig4_arm_geometry(drawn):
    data = drawn[1]["fig4"]["data"]
    assert data["base"] == pytest.approx(BASE)
    for point, elbow, hand, (th1, th2) in zip(POINTS, data["elbows"], data["hands"], data["angles"]):
        assert hand == pytest.approx(point, abs=1e-12)
        assert math.dist(BASE, elbow) == pytest.approx(0.3)
        assert math.dist(elbow, hand) == pytest.approx(0.3)
        assert 0 < th1 < math.pi and 0 < th2 < math.pi
        assert elbow == pytest.approx((BASE[0] + 0.3 * math.cos(th1), 0.3 * math.sin(th1)))


def _link_ends(data):
    return np.vstack([[data["base"]], data["elbows"], data["hands"]])


def test_fig4_axes_contain_every_drawn_arm(drawn):
    data = drawn[1]["fig4"]["data"]
    ends = _link_ends(data)
    # The arm for start (0.06, 0.24) folds its elbow out to x = -0.12 + 0.3 cos(th1) < -0.2.
    assert ends[:, 0].min() < -0.2
    ax = draw.draw_fig4(data).axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    assert np.all((x0 < ends[:, 0]) & (ends[:, 0] < x1)), (ax.get_xlim(), ends)
    assert np.all((y0 < ends[:, 1]) & (ends[:, 1] < y1)), (ax.get_ylim(), ends)


def _drawn_figures(results):
    """Every drawn figure of ``make_figures`` results, drawn again from its data."""
    for name, result in results.items():
        if name == "animation":
            continue
        if name == "learning":
            yield name, draw.draw_learning(result["data"])
            yield "learning log-x", draw.draw_learning(result["data"], log_x=True)
        else:
            yield name, getattr(draw, f"draw_{name}")(result["data"])


def uncovered_lines(fig) -> list:
    """Labels of the lines with data that no legend of ``fig`` shows ('_...' labels: none)."""
    legend_texts = {text.get_text() for legend in [ax.get_legend() for ax in fig.axes] + fig.legends
                    if legend is not None for text in legend.get_texts()}
    return [line.get_label() for ax in fig.axes for line in ax.get_lines()
            if len(line.get_xdata()) and (line.get_label().startswith("_") or line.get_label() not in legend_texts)]


def test_every_line_has_a_legend_entry(drawn, trained):
    figures = list(_drawn_figures(drawn[1])) + [("fig8 found", draw.draw_fig8(fd.fig8_data(trained, n_pairs=200)))]
    for name, fig in figures:
        assert fig.get_suptitle() == "", name   # the caption lives beside the figure (report), not in it
        assert uncovered_lines(fig) == [], name
        draw.plt.close(fig)


def test_fig3_speed_panels_share_their_y_axis(drawn):
    fig = draw.draw_fig3(drawn[1]["fig3"]["data"])
    speed_axes = [ax for ax in fig.axes if ax.get_xlabel() == "time [s]"]
    assert len(speed_axes) == 4
    for ax in speed_axes[1:]:
        assert ax.get_shared_y_axes().joined(speed_axes[0], ax)
        assert ax.get_ylim() == speed_axes[0].get_ylim()
    tallest = max(np.max(line.get_ydata()) for ax in speed_axes for line in ax.get_lines())
    assert speed_axes[0].get_ylim()[1] >= tallest   # the common scale holds every curve
    draw.plt.close(fig)


def test_fig5_marks_the_run_s_joint_speed_limit(tiny_run, policy):
    config = policy.config.replace("task", velocity_limit=2.0)
    slow = Policy(config, policy.w_in, policy.w_out)
    data = fd.fig5_data(slow)
    assert data["velocity_limit"] == 2.0
    assert np.all(np.abs(data["velocities"]) <= 2.0 + 1e-12)
    fig = draw.draw_fig5(data)
    ax_w = fig.axes[1]
    levels = sorted(float(line.get_ydata()[0]) for line in ax_w.get_lines() if "limit" in line.get_label())
    assert levels == [-2.0, 2.0]
    assert "joint-speed limit ±2.00 rad/s" in {t.get_text() for t in fig.legends[0].get_texts()}
    draw.plt.close(fig)
    default = fd.fig5_data(policy)["velocity_limit"]
    assert default == pytest.approx(math.pi)   # the paper's limit, from the run's config


def test_fig6_has_an_arrow_scale_key(drawn):
    from matplotlib.quiver import QuiverKey
    data = drawn[1]["fig6"]["data"]
    fig = draw.draw_fig6(data)
    keys = [a for ax in fig.axes for a in ax.get_children() if isinstance(a, QuiverKey)]
    assert len(keys) == 1 and keys[0].U == data["arrow_key"]
    assert keys[0].text.get_text() == f"{data['arrow_key']:g} m/s²"
    norms = np.hypot(data["accel"][..., 0], data["accel"][..., 1])
    assert 0 < data["arrow_key"] <= np.nanmax(norms)
    draw.plt.close(fig)


@pytest.mark.parametrize("vectors, key", [([[3.0, 4.0]], 5.0), ([[0.37, 0.0]], 0.2), ([[12.0, 0.0]], 10.0),
                                          ([[0.0, -1.9], [np.nan, np.nan]], 1.0), ([[np.nan, np.nan]], 1.0)])
def test_arrow_key_is_a_round_length_at_most_the_longest_arrow(vectors, key):
    assert fd.arrow_key_length(np.array(vectors)) == pytest.approx(key)


def test_learning_curves_on_a_log_axis(drawn):
    data = drawn[1]["learning"]["data"]
    for log_x, scale in ((False, "linear"), (True, "log")):
        fig = draw.draw_learning(data, log_x=log_x)
        assert {ax.get_xscale() for ax in fig.axes if ax.get_lines()} == {scale}
        draw.plt.close(fig)


def test_paper_style_sets_small_type(drawn):
    data = drawn[1]["fig4"]["data"]
    with draw.style("paper"):
        fig = draw.draw_fig4(data, width=3.5)
    assert fig.get_size_inches()[0] == pytest.approx(3.5)
    assert fig.axes[0].xaxis.label.get_size() == 8
    draw.plt.close(fig)


@pytest.mark.filterwarnings("error::UserWarning")   # e.g. "constrained_layout not applied": panels collapsed
@pytest.mark.parametrize("width, dpi, pixels", [("single", 200, 700), ("double", 100, 720), ("4.5", 100, 450)])
def test_print_width_and_dpi(tiny_run, tmp_path, width, dpi, pixels):
    out = tmp_path / "print"
    assert main(["figures", str(tiny_run), "--out", str(out), "--only", "fig3,fig4,learning", "--width", width,
                 "--dpi", str(dpi), "--style", "paper", "--log-x", "--pdf"]) == 0
    for name in ("fig3.png", "fig4.png", "learning.png"):
        with Image.open(out / name) as image:
            assert image.width == pixels, name
    assert (out / "fig4.pdf").read_bytes()[:5] == b"%PDF-"


def outside_the_page(fig, slack=0.01):
    """The bounds (inches) of everything drawn, if some of it lies outside the figure (would be
    clipped), else None; ``fig`` drawn already."""
    box = fig.get_tightbbox(fig.canvas.get_renderer())   # inches
    w, h = fig.get_size_inches()
    inside = box.x0 >= -slack and box.y0 >= -slack and box.x1 <= w + slack and box.y1 <= h + slack
    return None if inside else (box.bounds, (w, h))


@pytest.mark.filterwarnings("error::UserWarning")
@pytest.mark.parametrize("style, width", PRINT)
def test_the_learning_figure_of_a_run_lies_inside_the_page(drawn, style, width):
    """Every label, legend and panel inside the figure at each print width (nothing clipped); the
    reach figures are checked so in test_figures_of_a_run_keep_labels_apart_..."""
    with draw.style(style):
        fig = draw.draw_learning(drawn[1]["learning"]["data"], width=WIDTHS.get(width))
        draw.draw_as_saved(fig)
        assert outside_the_page(fig) is None, (style, width)
        draw.plt.close(fig)


@pytest.mark.parametrize("args, words", [(["--width", "narrow"], ["--width 'narrow'", "single (3.5 in)",
                                                                  "double (7.2 in)", "1..20"]),
                                         (["--width", "0.2"], ["--width '0.2'", "1..20"]),
                                         (["--width", "nan"], ["--width 'nan'"]),
                                         (["--dpi", "10"], ["--dpi 10", "50..1200"])])
def test_bad_print_options(tiny_run, tmp_path, capsys, args, words):
    _fails(capsys, ["figures", str(tiny_run), "--out", str(tmp_path / "o"), "--only", "fig4", *args], *words)
    assert not (tmp_path / "o").exists()


def make_baseline_folder(tiny_run, folder, hidden=8, seed=0):
    """A folder as 'handreach baseline' writes one, without training: a PPO policy of random
    weights (the layout ``baselines.NumpyPolicy`` reads) and a three-row learning curve."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True)
    (folder / "config.toml").write_text((tiny_run / "config.toml").read_text())
    (folder / "baseline.json").write_text('{"algo": "ppo", "steps": 3000}')
    np.savez(folder / "policy.npz", **{"mlp_extractor/policy_net/0/weight": rng.normal(0, 0.3, (hidden, 65)),
                                       "mlp_extractor/policy_net/0/bias": np.zeros(hidden),
                                       "action_net/weight": rng.normal(0, 0.3, (2, hidden)),
                                       "action_net/bias": np.zeros(2)})
    (folder / "learning.csv").write_text("env_steps,success,penalty,timeout,mean_steps\n0,0.0,0.5,0.5,120\n"
                                         "1000,0.25,0.25,0.5,100\n3000,0.5,0.25,0.25,80\n")
    return folder


def test_a_baseline_folder_gets_every_figure_but_the_value_map(tiny_run, tmp_path):
    folder = make_baseline_folder(tiny_run, tmp_path / "ppo")
    results = make_figures(folder, tmp_path / "figs", names=["fig4", "fig5", "fig6", "learning"])
    assert "value" in results["fig6"]["skipped"]
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["fig4.png", "fig5.png", STAMP_FILE,
                                                                     "learning.png"]
    learning = results["learning"]["data"]
    assert learning["kind"] == "baseline" and learning["env_steps"].tolist() == [0, 1000, 3000]
    assert learning["success"].tolist() == [0.0, 0.25, 0.5]
    fig = draw.draw_learning(learning)
    assert {ax.get_xlabel() for ax in fig.axes} == {"environment steps"}
    draw.plt.close(fig)
    assert fd.learning_data(tiny_run)["kind"] == "paper"


class _NoValue:
    """A reacher without a value function, as a baseline policy is."""
    has_value = False

    def __init__(self, policy):
        self.config, self.reach = policy.config, policy.reach


def test_no_value_figure_for_a_policy_without_value(tiny_run, policy, tmp_path):
    results = make_figures(tiny_run, tmp_path, names=["fig4", "fig6", "fig5"], policy=_NoValue(policy))
    assert "value" in results["fig6"]["skipped"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig4.png", "fig5.png", STAMP_FILE]


def test_fig5_torques_and_velocities(drawn):
    data = drawn[1]["fig5"]["data"]
    reach = data["reach"]
    assert reach.start == (0.06, 0.06) and reach.target == (0.24, 0.24)
    assert data["torques"].shape == (len(data["t"]) - 1, 2)
    assert data["velocities"].shape == (len(data["t"]), 2)
    assert np.all(np.abs(data["torques"][:, 0]) <= 8.0) and np.all(np.abs(data["torques"][:, 1]) <= 4.0)
    assert np.all(np.abs(data["velocities"]) <= math.pi + 1e-12)   # clipped joint velocities
    assert np.all(data["velocities"][0] == 0.0)


def test_fig6_value_map_and_motion_vectors(drawn, policy):
    data = drawn[1]["fig6"]["data"]
    xs, ys, value = data["x"], data["y"], data["value"]
    assert data["target"] == (0.24, 0.24)
    assert xs[0] == pytest.approx(-0.09) and xs[-1] == pytest.approx(0.39)
    for iy, y in enumerate(ys):
        for ix, x in enumerate(xs):
            if math.dist(BASE, (x, y)) > 0.6:
                assert math.isnan(value[iy, ix])               # out of reach
            if 0 <= x <= 0.3 and 0 <= y <= 0.3:
                assert np.isfinite(value[iy, ix])              # the whole visual field is reachable
    # One location checked from scratch: the value is the network's at rest there.
    ix, iy = 20, 30
    th1, th2 = arm.joint_angles(xs[ix], ys[iy])
    assert value[iy, ix] == pytest.approx(policy.outputs((th1, th2, 0.0, 0.0), (0.24, 0.24))[0])


@pytest.mark.parametrize("point", [(0.06, 0.06), (0.3, -0.06), (0.15, 0.3)])
def test_fig6_motion_vector_is_the_hand_acceleration_at_rest(policy, point):
    out = fd.location_outputs(policy, *point, (0.24, 0.24))
    th1, th2 = arm.joint_angles(*point)
    m1, m2 = out["motion"]
    torques = (8.0 * 2 * np.clip(m1, -0.5, 0.5), 4.0 * 2 * np.clip(m2, -0.5, 0.5))
    assert out["torques"] == pytest.approx(torques)
    # Independent check: a tiny RK4 step from rest moves the hand by a h^2 / 2.
    h = 1e-4
    after = arm.step((th1, th2, 0.0, 0.0), torques, h)
    moved = np.subtract(arm.hand_position(after), arm.hand_position((th1, th2)))
    assert out["hand_acceleration"] == pytest.approx(2 * moved / h**2, rel=1e-3, abs=1e-3)


def test_fig6_learned_value_peaks_at_the_target_and_the_hand_moves_toward_it(trained):
    data = fd.fig6_data(trained)
    xs, value = data["x"], data["value"]
    inside = (xs >= 0) & (xs <= 0.3)
    at_target = value[np.argmin(abs(xs - 0.24)), np.argmin(abs(xs - 0.24))]
    assert at_target > np.nanmean(value[np.ix_(inside, inside)])
    toward = total = 0
    for iy, y in enumerate(data["qy"]):
        for ix, x in enumerate(data["qx"]):
            if 0 <= x <= 0.3 and 0 <= y <= 0.3 and max(abs(x - 0.24), abs(y - 0.24)) >= 0.06:
                total += 1
                toward += float(np.dot(data["accel"][iy, ix], (0.24 - x, 0.24 - y))) > 0
    assert total > 50 and toward >= 0.9 * total


def test_fig7_starts_outside_the_visual_field(drawn, trained):
    for data in (drawn[1]["fig7"]["data"], fd.fig7_data(trained)):
        x, y = data["reach"].start
        assert not (0 <= x <= 0.3 and 0 <= y <= 0.3)
        assert data["arm"][2] == pytest.approx(data["reach"].start, abs=1e-12)
    assert fd.fig7_data(trained)["reached"]


def _row(i, outcome, n_peaks, ratio):
    return dict(index=i, outcome=outcome, n_peaks=n_peaks, path_length_ratio=ratio)


def test_fig8_picks_the_least_straight_reach_with_several_peaks():
    rows = [_row(0, "reached", 1, 3.0), _row(1, "timeout", 4, 5.0), _row(2, "reached", 2, 1.2),
            _row(3, "reached", 3, 1.1), _row(4, "reached", 2, 1.5)]
    assert fd.pick_fig8(rows)["index"] == 4
    assert fd.pick_fig8(rows[:2]) is None


def test_fig8_found_in_a_trained_run(trained):
    data = fd.fig8_data(trained, n_pairs=200)
    assert data["found"] and data["n_pairs"] == 200
    reach = data["reach"]
    assert reach.reached
    from handreach.analysis import metrics
    assert metrics.speed_peaks(reach.speed, reach.dt).size >= 2
    assert data["metrics"]["path_length_ratio"] == pytest.approx(data["row"]["path_length_ratio"])


def test_fig8_says_none_found(policy, tmp_path):
    data = fd.fig8_data(policy, rows=[_row(0, "timeout", 3, 2.0), _row(1, "reached", 1, 1.0)])
    assert not data["found"] and data["reach"] is None
    fig = draw.draw_fig8(data)
    texts = " ".join(t.get_text() for ax in fig.axes for t in ax.texts)
    assert "none found among 2 pairs" in texts
    assert draw.save(fig, tmp_path / "fig8.png")[0].is_file()


def test_learning_curves_are_the_log(drawn, tiny_run):
    data = drawn[1]["learning"]["data"]
    with open(tiny_run / "learning.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(v) for v in data["trial_end"]] == [int(r["trial_end"]) for r in rows] == [1000, 2000, 3000]
    for key in ("success", "penalty", "timeout", "mean_steps", "n_max", "amplitude", "start_radius"):
        assert data[key].tolist() == [float(r[key]) for r in rows]
    assert np.allclose(data["success"] + data["penalty"] + data["timeout"], 1.0)


def test_animation_frames(drawn):
    data = drawn[1]["animation"]["data"]
    frames = data["frames"]
    assert 2 <= len(data["reaches"]) <= 3 and len(frames) <= 3 * 45
    for frame in frames:
        # The whole target is in view (one cell's worth); the hand adds at most one more.
        assert 1.0 - 1e-9 <= frame["visual"].sum() <= 2.0 + 1e-9
        assert frame["arm"][0] == pytest.approx(BASE)
        assert frame["arm"][2] == pytest.approx(frame["hand"])
    with Image.open(drawn[0] / "animation.gif") as gif:
        assert gif.n_frames >= len(data["reaches"])   # Pillow merges the held last frames
        assert gif.width >= 800   # large enough to read the time and the sensor cells


def test_cli_draws_only_the_named_figures(tiny_run, tmp_path, capsys):
    out = tmp_path / "some" / "figs"
    assert main(["figures", str(tiny_run), "--out", str(out), "--only", "fig4,fig5"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["fig4.png", "fig5.png", STAMP_FILE]   # and how they were drawn
    assert "fig4:" in capsys.readouterr().out


def _fails(capsys, argv, *words):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, err


def test_unknown_figure_name(tiny_run, tmp_path, capsys):
    _fails(capsys, ["figures", str(tiny_run), "--out", str(tmp_path / "o"), "--only", "fig3,fig9"],
           "'fig9'", "allowed: fig3, fig4, fig5, fig6, fig7, fig8, learning, animation")
    assert not (tmp_path / "o").exists()


def test_output_folder_that_cannot_be_written(tiny_run, tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    _fails(capsys, ["figures", str(tiny_run), "--out", str(blocker / "figs")], "--out", "cannot write")


def test_run_without_checkpoint(tiny_run, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text((tiny_run / "config.toml").read_text())
    _fails(capsys, ["figures", str(run)], "checkpoint.npz", "no checkpoint")
    assert list(run.iterdir()) == [run / "config.toml"]


def test_missing_run_folder(tmp_path, capsys):
    _fails(capsys, ["figures", str(tmp_path / "nope")], "no such run folder")
    assert not (tmp_path / "nope").exists()


def test_evaluate_accepts_a_baseline_folder(tiny_run, tmp_path, capsys):
    """``handreach evaluate`` reaches with whatever the folder holds: here a baseline's policy."""
    from handreach.cli import main
    folder = make_baseline_folder(tiny_run, tmp_path / "ppo")
    assert main(["evaluate", str(folder), "--n", "5", "--quiet"]) == 0
    summary = json.loads((folder / "evaluation.json").read_text())
    assert summary["n"] == 5 and 0.0 <= summary["success_rate"] <= 1.0


def test_the_speed_line_is_the_runs_own_reward_limit(policy):
    """Under a [stopping] dwell the dashed line marks stopping.speed, the limit evaluation rewards."""
    from handreach.outputs.figures.data import fig3_data
    from handreach.learning.policy import Policy
    held = Policy(policy.config.replace("stopping", dwell=0.01, speed=0.1), policy.w_in, policy.w_out)
    assert fig3_data(held)["speed_limit"] == 0.1


# ---- what a reader sees: labels apart, legends off the data --------------------------------------

def long_learning_data(n=300, block=1000):
    """A learning log of ``n`` blocks (300k trials): curves that sweep their panels from corner to
    corner, so a legend anywhere inside a panel lies on a curve."""
    t = np.arange(1, n + 1) * block
    rise = 1 - np.exp(-t / (0.2 * t[-1]))
    return dict(trial_end=t.astype(float), success=rise, penalty=1 - rise, timeout=0.5 * np.ones(n) * rise * (1 - rise),
                mean_steps=200 * (1 - rise) + 20, mean_steps_success=150 * (1 - rise) + 10, n_max=100 + 100 * rise,
                amplitude=1 - 0.9 * rise, start_radius=0.1 + 0.26 * rise)


def _in_view(axis):
    """The tick labels of ``axis`` that are drawn (their tick inside the view interval)."""
    low, high = sorted(axis.get_view_interval())
    span = high - low
    return [label for loc, label in zip(axis.get_majorticklocs(), axis.get_majorticklabels())
            if low - 1e-9 * span <= loc <= high + 1e-9 * span and label.get_visible() and label.get_text().strip()]


def drawn_texts(fig) -> list:
    """Every text ``fig`` draws: tick labels in view, axis labels, titles, legend entries, its title."""
    texts = [fig._suptitle] if fig._suptitle is not None else []
    for ax in fig.axes:
        if not ax.get_visible() or not ax.axison:
            continue
        texts += _in_view(ax.xaxis) + _in_view(ax.yaxis) + [ax.xaxis.label, ax.yaxis.label, ax.title]
        if ax.get_legend() is not None:
            texts += ax.get_legend().get_texts()
    for legend in fig.legends:
        texts += legend.get_texts()
    return [t for t in texts if t.get_visible() and t.get_text().strip()]


def overlapping_texts(fig, redraw=True) -> list:
    """Pairs of texts of ``fig`` (tick labels, axis labels, titles, legend entries) whose boxes on the
    rendered page overlap: labels that run together. ``redraw=False``: ``fig`` is drawn already
    as it is on the page (``draw.draw_as_saved``; the checks of a figure need one such draw)."""
    if redraw:
        draw.draw_as_saved(fig)
    renderer = fig.canvas.get_renderer()
    texts = [t for t in drawn_texts(fig) if t is not fig._suptitle]
    boxes = [t.get_window_extent(renderer) for t in texts]
    return [(texts[i].get_text(), texts[j].get_text()) for i in range(len(texts)) for j in range(i + 1, len(texts))
            if boxes[i].x0 < boxes[j].x1 - 0.5 and boxes[j].x0 < boxes[i].x1 - 0.5
            and boxes[i].y0 < boxes[j].y1 - 0.5 and boxes[j].y0 < boxes[i].y1 - 0.5]


def _dense(xy, step=1.0):
    """``xy`` (px) and points every ``step`` px along each of its segments (NaN rows break it)."""
    out = [xy[np.isfinite(xy).all(axis=1)]]
    for a, b in zip(xy[:-1], xy[1:]):
        if np.isfinite(a).all() and np.isfinite(b).all():
            n = int(np.hypot(*(b - a)) / step)
            out += [a + (b - a) * k / (n + 1) for k in range(1, n + 1)]
    return np.vstack([np.reshape(o, (-1, 2)) for o in out])


def panel_points(ax) -> list:
    """(label, points in page px) of what ``ax`` draws: each line as drawn (steps included, a marker
    as its centre) and each patch's outline (its label or the patch's name)."""
    from matplotlib.cbook import STEP_LOOKUP_MAP
    found = []
    for line in ax.get_lines():
        x, y = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in line.get_data()))
        if not len(x):
            continue
        if line.get_drawstyle() != "default":
            x, y = STEP_LOOKUP_MAP[line.get_drawstyle()](x, y)
        xy = line.get_transform().transform(np.column_stack([x, y]))
        found.append((line.get_label(), _dense(xy) if line.get_linestyle() not in ("None", "") else
                      xy[np.isfinite(xy).all(axis=1)]))
    for patch in ax.patches:
        found.append((patch.get_label() or type(patch).__name__,
                      _dense(patch.get_transform().transform_path(patch.get_path()).vertices)))
    return found


def legend_covered_points(fig, tolerance=1.0, redraw=True) -> list:
    """Labels of what ``fig`` draws (lines, patch outlines: ``panel_points``) that passes under one of
    its legends, inside the panel: a point of it in page pixels, within the panel, more than
    ``tolerance`` px inside a legend's box (``redraw``: as in ``overlapping_texts``)."""
    if redraw:
        draw.draw_as_saved(fig)
    renderer = fig.canvas.get_renderer()
    covered = []
    for ax in fig.axes:
        legends = ([ax.get_legend()] if ax.get_legend() is not None else []) + list(fig.legends)
        boxes = [legend.get_window_extent(renderer) for legend in legends]
        panel = ax.get_window_extent(renderer)
        for label, xy in panel_points(ax):
            inside_panel = ((panel.x0 <= xy[:, 0]) & (xy[:, 0] <= panel.x1) & (panel.y0 <= xy[:, 1])
                            & (xy[:, 1] <= panel.y1))
            for box in boxes:
                under = ((box.x0 + tolerance < xy[:, 0]) & (xy[:, 0] < box.x1 - tolerance)
                         & (box.y0 + tolerance < xy[:, 1]) & (xy[:, 1] < box.y1 - tolerance))
                if np.any(inside_panel & under):
                    covered.append(label)
    return covered


def lines_outside_their_axes(fig, tolerance=0.5, redraw=True) -> list:
    """(panel title or y label, line label) of every line of ``fig`` with a point outside its panel's
    view (the axes' limits, in page px, ``tolerance`` px of slack): a curve cut off by its axis
    (``redraw``: as in ``overlapping_texts``)."""
    if redraw:
        draw.draw_as_saved(fig)
    renderer = fig.canvas.get_renderer()
    outside = []
    for ax in fig.axes:
        panel = ax.get_window_extent(renderer)
        for line in ax.get_lines():
            xy = line.get_transform().transform(np.asarray(line.get_xydata(), dtype=float))
            xy = xy[np.isfinite(xy).all(axis=1)]
            if len(xy) and not np.all((panel.x0 - tolerance <= xy[:, 0]) & (xy[:, 0] <= panel.x1 + tolerance)
                                      & (panel.y0 - tolerance <= xy[:, 1]) & (xy[:, 1] <= panel.y1 + tolerance)):
                outside.append((ax.get_title() or ax.get_ylabel(), line.get_label()))
    return outside


def test_the_checks_see_a_cut_curve_and_a_covered_one():
    """The two checks can fail: a curve above its axis's top, a legend laid on a curve."""
    fig, ax = draw.plt.subplots()
    ax.plot([0, 1], [0, 1], label="rising")
    ax.plot([0, 1], [1, 0], label="falling")
    ax.legend(loc="center")   # where the two lines cross
    assert lines_outside_their_axes(fig) == []
    assert "rising" in legend_covered_points(fig) and "falling" in legend_covered_points(fig)
    ax.set_ylim(0, 0.5)
    assert ("", "rising") in lines_outside_their_axes(fig) and ("", "falling") in lines_outside_their_axes(fig)
    draw.plt.close(fig)


def test_place_legends_finds_a_free_corner_or_goes_outside():
    fig, (free, full) = draw.plt.subplots(1, 2, layout="constrained")
    free.plot([0, 1], [0.5, 0.5], label="level")      # through the middle: every corner free
    for k in range(8):                                  # lines through every corner and the middle
        full.plot([0, 1], [k / 7, 1 - k / 7], label=f"line {k}")
        full.plot([k / 7, k / 7], [0, 1], color="0.5")
    draw._legend(free, loc="center")
    draw._legend(full)
    draw.place_legends(fig)
    assert legend_covered_points(fig) == []
    assert free.get_legend()._loc == 1                # the first free corner, "upper right": inside
    box = full.get_legend().get_window_extent(fig.canvas.get_renderer())
    assert box.x0 >= full.get_window_extent(fig.canvas.get_renderer()).x1   # beside the full panel
    draw.plt.close(fig)


def test_fig3_speed_axes_hold_the_tallest_curve_of_any_panel(drawn):
    """The bug the shared axis had: its top set from the first panel's curves, so that a faster reach
    in panel (2) ran off the top."""
    import dataclasses
    data = dict(drawn[1]["fig3"]["data"])
    second = tuple(data["points"][1])
    data["reaches"] = [dataclasses.replace(r, hand_velocity=r.hand_velocity * 5 + 0.5) if r.start == second else r
                       for r in data["reaches"]]
    fig = draw.draw_fig3(data)
    assert lines_outside_their_axes(fig) == []
    top = fig.axes[5].get_ylim()[1]
    tallest = max(float(r.speed.max()) for r in data["reaches"])
    assert tallest < top <= 1.1 * tallest
    draw.plt.close(fig)


@pytest.mark.parametrize("style, width", PRINT)
def test_learning_figure_tick_labels_stay_apart_and_legends_cover_no_curve(style, width):
    for log_x in (False, True):
        with draw.style(style):
            fig = draw.draw_learning(long_learning_data(), width=WIDTHS.get(width),
                                     log_x=log_x)
            draw.draw_as_saved(fig)             # once, for both checks
            assert overlapping_texts(fig, redraw=False) == [], (style, width, log_x)
            assert legend_covered_points(fig, redraw=False) == [], (style, width, log_x)
        ticks = [t.get_text() for t in _in_view(fig.axes[4].xaxis)]
        if not log_x:
            assert ticks[-1] == "300k" and all(t.endswith("k") or t == "0" for t in ticks), ticks
        draw.plt.close(fig)


@pytest.fixture(scope="module")
def trained_data(trained):
    """The reach figures' data of a run that reaches (Fig. 8 found): curves that fill their panels."""
    data = dict(fig3=fd.fig3_data(trained), fig5=fd.fig5_data(trained), fig7=fd.fig7_data(trained),
                fig8=fd.fig8_data(trained, n_pairs=200))
    assert data["fig8"]["found"]
    return data


@pytest.mark.filterwarnings("error::UserWarning")
@pytest.mark.parametrize("style, width", PRINT)
@pytest.mark.parametrize("run", ["tiny", "trained"])
def test_figures_of_a_run_keep_labels_apart_curves_inside_and_legends_off_the_data(drawn, trained_data, run, style,
                                                                                   width):
    """Every curve inside its panel's limits; no legend on a curve, a marker, a target's square or the
    speed limit; no two labels run together; every label, legend and panel inside the figure
    (nothing clipped, and no layout warning); at each print width."""
    data = {name: drawn[1][name]["data"] for name in ("fig3", "fig4", "fig5", "fig6", "fig7", "fig8")} \
        if run == "tiny" else trained_data
    with draw.style(style):
        for name, values in data.items():
            fig = getattr(draw, f"draw_{name}")(values, width=WIDTHS.get(width))
            draw.draw_as_saved(fig)             # once, for the four checks
            assert outside_the_page(fig) is None, (name, style, width)
            assert overlapping_texts(fig, redraw=False) == [], (name, style, width)
            assert lines_outside_their_axes(fig, redraw=False) == [], (name, style, width)
            assert legend_covered_points(fig, redraw=False) == [], (name, style, width)
            draw.plt.close(fig)


def test_fig4_has_a_title(drawn):
    fig = draw.draw_fig4(drawn[1]["fig4"]["data"])
    assert fig.axes[0].get_title() == "arm at the 4 starts of Fig. 3"
    draw.plt.close(fig)
