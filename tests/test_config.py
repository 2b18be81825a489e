"""The typed config: defaults are the paper's, TOML round trip, and one-line errors."""
import math

import pytest

from handreach.config import Config
from handreach.errors import HandreachError


def test_defaults_are_the_papers_values():
    c = Config()
    assert (c.arm.mass1, c.arm.mass2, c.arm.length1, c.arm.length2) == (2.0, 2.0, 0.3, 0.3)
    assert (c.arm.friction1, c.arm.friction2, c.arm.tau_max1, c.arm.tau_max2) == (0.4, 0.2, 8.0, 4.0)
    assert (c.arm.base_x, c.arm.base_y) == (-0.12, 0.0)
    assert (c.task.dt, c.task.eval_dt) == (0.02, 0.01)
    assert c.task.speed_limit == pytest.approx(0.06 * math.sqrt(8))
    assert (c.task.reward, c.task.penalty) == (0.4, -0.4)
    assert (c.task.target_low, c.task.target_high, c.task.start_low, c.task.start_high) == (0.03, 0.27, -0.09, 0.39)
    assert c.learner.hidden == 20 and c.learner.beta == 0.9996
    assert c.training.trials == 1_000_000


def test_arm_params_follow_table_1():
    p = Config().arm_params()
    assert p.s1 == 0.15 and p.s2 == 0.15
    assert p.i1 == pytest.approx(2.0 * 0.09 / 3.0) and p.i2 == pytest.approx(0.06)


def test_toml_round_trip_is_exact(tmp_path):
    c = Config().replace("learner", zeta=3.5, actor_rule="td").replace("training", seed=11)
    path = tmp_path / "c.toml"
    path.write_text(c.to_toml())
    assert Config.load(path) == c


def test_replace_takes_whole_sections_as_keywords_and_keeps_its_other_forms():
    by_sections = Config().replace(learner={"hidden": 40, "zeta": 2}, training={"seed": 3})
    by_section = Config().replace("learner", hidden=40, zeta=2).replace("training", seed=3)
    by_key = Config().replace("learner", "hidden", value=40).replace("learner", "zeta", value=2) \
        .replace("training", "seed", value=3)
    as_dict = Config().replace({"learner": {"hidden": 40, "zeta": 2}, "training": {"seed": 3}})
    assert by_sections == by_section == by_key == as_dict
    assert by_sections.learner.hidden == 40 and by_sections.learner.zeta == 2.0 and by_sections.training.seed == 3
    assert by_sections.replace() == by_sections


@pytest.mark.parametrize("call, words", [
    (lambda c: c.replace(learner={"speed": 1}), ["unknown key learner.speed"]),
    (lambda c: c.replace(learner={"hidden": 0}), ["learner.hidden = 0 is out of range", "1..1000"]),
    (lambda c: c.replace(learner=40), ["learner=40 must be a dict of [learner] keys"]),
    (lambda c: c.replace(hidden=40), ["unknown section 'hidden'", "replace('learner', hidden=...)"]),
    (lambda c: c.replace({"learner": {}}, learner={}), ["learner given twice"]),
    (lambda c: c.replace("nope", x=1), ["unknown section 'nope'"]),
])
def test_replace_refuses_in_one_line(call, words):
    with pytest.raises(HandreachError) as info:
        call(Config())
    assert "\n" not in str(info.value) and all(w in str(info.value) for w in words), str(info.value)


def test_partial_file_keeps_defaults(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[learner]\nzeta = 2\n")
    c = Config.load(path)
    assert c.learner.zeta == 2.0 and isinstance(c.learner.zeta, float)
    assert c.learner.eta == Config().learner.eta


@pytest.mark.parametrize("text, words", [
    ("[learner]\nzetta = 1\n", ["learner.zetta", "allowed", "zeta"]),
    ("[learnr]\nzeta = 1\n", ["[learnr]", "allowed", "learner"]),
    ("[learner]\neta = -1\n", ["learner.eta", "out of range", "0.0..10.0"]),
    ("[learner]\nhidden = 2.5\n", ["learner.hidden", "whole number"]),
    ("[learner]\nactor_rule = 'tdd'\n", ["learner.actor_rule", "printed", "td"]),
    ("[task]\ndt = 'fast'\n", ["task.dt", "not a number"]),
    ("[task]\ndt = true\n", ["task.dt", "not a number"]),
    ("[task]\ntarget_low = 0.2\ntarget_high = 0.1\n", ["target_low", "target_high"]),
    ("[learner\n", ["not valid TOML"]),
    ("[task]\nreward = 0.0\npenalty = 0.0\n", ["task.reward", "task.penalty"]),
])
def test_bad_config_gives_one_line_error(tmp_path, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(HandreachError) as err:
        Config.load(path)
    message = str(err.value)
    assert "\n" not in message and str(path) in message
    for w in words:
        assert w in message


def test_missing_config_file(tmp_path):
    with pytest.raises(HandreachError, match="cannot read"):
        Config.load(tmp_path / "nope.toml")


@pytest.mark.parametrize("sets, words", [
    # Shoulder 1 m right of the sensor: the nearest target is 0.73 m away, the arm reaches 0.6 m.
    (["arm.base_x=1.0"], ["target range", "reach", "arm.base_x"]),
    # Reach 0.2 m from (-0.12, 0): (0.27, 0.27) is 0.47 m away.
    (["arm.length1=0.1", "arm.length2=0.1"], ["target range", "reach", "arm.length1"]),
    # Start range [0.45, 0.8]^2: 0.18 m or more from every target, beyond radius_start = 0.1.
    (["task.start_low=0.45", "task.start_high=0.8"], ["start range", "curriculum.radius_start", "0.45..0.8"]),
    # Start range [0.5, 0.8]^2 lies wholly outside the reach circle (x + 0.12)^2 + y^2 <= 0.36.
    (["task.start_low=0.5", "task.start_high=0.8", "curriculum.radius_start=1.0", "curriculum.radius_max=1.0"],
     ["start range", "valid starts", "0.5..0.8"]),
])
def test_settings_that_leave_no_trial_are_refused_at_load_time(sets, words):
    with pytest.raises(HandreachError) as err:
        Config().with_overrides(sets)
    message = str(err.value)
    assert "\n" not in message
    for w in words:
        assert w in message


def test_the_defaults_pass_the_geometry_check():
    assert Config.from_dict({}) == Config()


def test_config_with_a_utf8_bom_is_read(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf[learner]\nzeta = 2\n")
    assert Config.load(path).learner.zeta == 2.0


def test_config_with_non_utf8_bytes_is_a_one_line_error(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes("[learner]\n# \xe9ta\nzeta = 2\n".encode("latin-1"))
    with pytest.raises(HandreachError) as err:
        Config.load(path)
    message = str(err.value)
    assert "\n" not in message and str(path) in message and "UTF-8" in message and "0xe9" in message


def test_the_cores_records_are_the_sections_own_fields():
    """Each section reaches the kernels as a record of its own fields, in its order, under
    its names; a choice of strings as its index in the choices, which the core's codes
    follow; [stopping] adds its dwell in steps. A record's defaults are the section's."""
    import dataclasses

    from handreach import config as config_module
    from handreach.core import learner as learner_core
    params = Config().replace("learner", actor_rule="td").replace("critic", rule="td0") \
        .replace("stopping", dwell=0.1).params()
    for group in ("learner", "curriculum", "critic", "effort", "actuator", "noise", "stopping"):
        section = config_module.SECTIONS[group]
        names = tuple(f.name for f in dataclasses.fields(section))
        record = getattr(params, group)
        assert record._fields == names + (("dwell_steps",) if group == "stopping" else ()), group
        assert all(type(v) in (float, int, bool) for v in record), group
        assert type(record)() == getattr(Config().params(), group), group
    assert (params.learner.actor_rule, params.critic.rule) == (learner_core.TD_ERROR, learner_core.TD0)
    assert (Config().params().learner.actor_rule, Config().params().critic.rule) == (learner_core.PRINTED,
                                                                                     learner_core.TS)
    assert (params.stopping.dwell_steps, params.stopping.from_trial) == (5, 0.0)
    assert type(params.curriculum.block) is int and type(params.stopping.ramp_trials) is float
