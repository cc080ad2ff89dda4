"""System identification: the log format's checks, a record-fit-recover round trip on a
short log, identifiability, and the commands."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tendon_gym.core.config import EnvConfig
from tendon_gym.sysid import FitSettings, fit, read_log
from tendon_gym.sysid.excite import plan
from tendon_gym.sysid.fit import sensitivities
from tendon_gym.sysid.problem import get_field, with_values


@pytest.fixture(scope="module")
def truth() -> EnvConfig:
    """A plant 30 % stiffer, with 20 % more amplifier gain and 30 % less link inertia."""
    nom = EnvConfig()
    names = ["tendon.stiffness", "motor.amp_gain", "link.inertia"]
    return with_values(nom, names, np.array([get_field(nom, n) * f
                                             for n, f in zip(names, (1.3, 1.2, 0.7), strict=True)]))


@pytest.fixture(scope="module")
def rig_log(truth):
    return plan(6.0, seed=3, config=truth)[1]


def test_a_recorded_log_reads_back_in_the_documented_format(rig_log):
    from tendon_gym.sysid.log import LOG_COLUMNS

    assert list(rig_log.columns) == list(LOG_COLUMNS)
    lg = read_log(rig_log)
    assert len(lg) == 3000 and lg.dt == 0.002
    assert np.allclose(lg.t[1] - lg.t[0], 0.002)
    assert np.all(np.abs(lg.u) <= 1.0) and lg.sensors.shape == (3000, 5)
    # the schedule a lab's controller follows
    schedule, _ = plan(3.0, seed=3)
    assert set(schedule.columns) == {"t", "reference", "reference_rate", "bias_tension"}
    assert set(schedule.bias_tension) == {10.0, 25.0}  # the co-contraction steps


def test_the_fit_recovers_the_plant_it_was_recorded_on(rig_log, truth):
    names = ["tendon.stiffness", "motor.amp_gain", "link.inertia"]
    res = fit([read_log(rig_log)], names, EnvConfig(), settings=FitSettings())
    for n in names:
        assert res.values[n] == pytest.approx(get_field(truth, n), rel=0.02), n
        assert 0 < res.std[n] < 0.05 * res.values[n]
    before, after = res.validation["before"], res.validation["after"]
    assert after["rms_joint_error_deg"] < 0.3 * before["rms_joint_error_deg"]
    assert res.overrides["tendon"]["stiffness"] == res.values["tendon.stiffness"]
    lo = res.randomize["link.inertia"]["low"]
    assert lo < res.values["link.inertia"] < res.randomize["link.inertia"]["high"]
    import gymnasium as gym

    env = gym.make("TendonArm-v2", **res.overrides, randomize=res.randomize)
    env.reset(seed=0)  # the fitted plant and its spread make an env


def test_a_parameter_the_log_cannot_tell_is_reported_and_held(rig_log):
    lg = read_log(rig_log)
    ident = sensitivities([lg], ["tendon.stiffness", "disturbance.magnitude",
                                 "motor.amp_gain", "motor.torque_constant"])
    assert ident["flat"] == ["disturbance.magnitude"]  # no disturbance in the log
    assert [(a, b) for a, b, _ in ident["collinear"]] == [("motor.amp_gain",
                                                          "motor.torque_constant")]
    res = fit([lg], ["tendon.stiffness", "disturbance.magnitude"],
              settings=FitSettings(max_iterations=3))
    assert res.held == ["disturbance.magnitude"]
    assert res.values["disturbance.magnitude"] == EnvConfig().disturbance.magnitude
    assert "disturbance.magnitude" not in res.randomize


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d.drop(columns="pot"), r"missing column\(s\) \['pot'\]; the file has \['t', "),
    (lambda d: d.assign(tension_flexor=d.tension_flexor.where(d.index != 77)), "row 77"),
    (lambda d: d.assign(t=d.t.where(d.index != 50, 0.0)), "does not increase at row 50"),
    (lambda d: d.assign(t=d.t * 2), "sampled every 0.004 s"),
    (lambda d: d.assign(t=d.t * 1000), "milliseconds.*divide the column by 1000"),
    (lambda d: d.assign(tension_extensor=d.tension_extensor * 1000), "mN"),
    (lambda d: d.assign(pot=np.degrees(d.pot) * 10), "degrees or mrad"),
    (lambda d: d.assign(u_flexor=d.u_flexor * 10), "volts"),
    (lambda d: d.drop(index=range(100, 110)), "gap"),
])
def test_a_bad_log_is_refused_naming_the_column_or_row(edit, message, rig_log):
    with pytest.raises(ValueError, match=message):
        read_log(edit(rig_log.copy()))


def test_a_log_with_another_delimiter_is_refused_naming_it(rig_log, tmp_path):
    path = tmp_path / "semicolons.csv"
    rig_log.to_csv(path, sep=";", index=False)
    with pytest.raises(ValueError, match="separated by ';'"):
        read_log(path)
    import pandas as pd

    assert len(read_log(pd.read_csv(path, sep=";"))) == len(rig_log)  # the way it says


def test_logs_in_volts_and_bad_parameters(rig_log):
    volts = rig_log.rename(columns={"u_flexor": "v_flexor", "u_extensor": "v_extensor"})
    volts[["v_flexor", "v_extensor"]] *= 10.0
    assert np.allclose(read_log(volts).u, read_log(rig_log).u)
    lg = read_log(rig_log)
    for name, message in (("tendon.stifness", "no field"), ("task.step_size", "section"),
                          ("sensors.pot_noise", "not a numeric constant")):
        with pytest.raises(ValueError, match=message):
            fit([lg], [name])
    with pytest.raises(ValueError, match="give its bounds"):
        fit([lg], ["tendon.path_friction"])  # starts at 0


def test_the_fit_command_writes_its_report_and_never_overwrites(rig_log, tmp_path):
    from tendon_gym.sysid.cli import fit_main
    from tendon_gym.sysid.log import write_log

    write_log(rig_log, tmp_path / "rig.csv")
    out = tmp_path / "fit"
    args = [str(tmp_path / "rig.csv"), "--fit", "tendon.stiffness", "--iterations", "4",
            "--out", str(out)]
    assert fit_main(args) == 0
    for f in ("report.md", "fit.json", "overrides.json", "randomize.json", "validation.png"):
        assert (out / f).exists(), f
    text = (out / "report.md").read_text()
    assert "Identifiability" in text and "Validation" in text and "tendon.stiffness" in text
    with pytest.raises(SystemExit):
        fit_main(args)  # an existing fit is not replaced without --overwrite
    assert fit_main([*args, "--overwrite"]) == 0
    (out / "thesis.tex").write_text("mine")
    with pytest.raises(SystemExit):
        fit_main([*args, "--overwrite"])
    assert (out / "thesis.tex").read_text() == "mine"
    fitted = json.loads((out / "fit.json").read_text())["parameters"]["tendon.stiffness"]
    assert math.isfinite(fitted["fitted"]) and fitted["std"] > 0


def test_the_commands_have_help(capsys):
    from tendon_gym.sysid.cli import excite_main, fit_main

    for main in (fit_main, excite_main):
        with pytest.raises(SystemExit) as e:
            main(["--help"])
        assert e.value.code == 0
    text = capsys.readouterr().out
    assert "--fit" in text and "--overwrite" in text and "plan.csv" in text


def test_the_excitation_command_writes_its_plan_and_never_deletes_a_planted_file(tmp_path):
    from tendon_gym.sysid.cli import excite_main

    out = tmp_path / "excite"
    assert excite_main(["--seconds", "3", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} >= {"plan.csv", "expected_log.csv",
                                                "identifiability.md", "manifest.json"}
    read_log(out / "expected_log.csv")  # the expected log is a log
    (out / "thesis.tex").write_text("mine")
    for flags in ([], ["--overwrite"]):
        with pytest.raises(SystemExit):
            excite_main(["--seconds", "3", "--out", str(out), *flags])
    assert (out / "thesis.tex").read_text() == "mine"


def test_the_sysid_page_quotes_the_identifiability_the_excite_command_prints(tmp_path, capsys):
    import re
    from pathlib import Path

    from tendon_gym.sysid.cli import excite_main

    assert excite_main(["--seconds", "60", "--out", str(tmp_path / "x")]) == 0
    printed = dict(re.findall(r"^\s+([\w.]+): sensitivity ([0-9.e+-]+)$",
                              capsys.readouterr().out, flags=re.M))
    assert len(printed) == 5
    page = (Path(__file__).resolve().parents[1] / "docs" / "sysid.md").read_text()
    page = " ".join(page.split())
    for name, value in printed.items():
        assert f"`{name}` {float(value):.2g}" in page, (name, value)


# ---------------------------------------------------------------- a rig the model lacks
F5 = ["tendon.stiffness", "link.inertia", "motor.coulomb", "motor.damping", "motor.amp_gain"]
#: what the rig has and the fit is not told of
UNMODELLED = {"tendon": {"path_friction": 3.0, "damping": 60.0}}


@pytest.fixture(scope="module")
def unmodelled_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("rig") / "rig.csv"
    plan(60.0, seed=1, config=EnvConfig.from_overrides(**UNMODELLED))[1].to_csv(path,
                                                                                  index=False)
    return path


def test_a_rig_the_model_lacks_is_said_so_with_what_is_missing(unmodelled_log, tmp_path,
                                                               capsys):
    """Fitted with the defaults on a log of a plant with path friction and more tendon
    damping: the fit warns, records the misfit in fit.json and at the top of the report,
    names a missing parameter among its first candidates with the command that refits
    with it, and its uncertainties cover what the misfit did to the link inertia."""
    from pathlib import Path

    from tendon_gym.sysid.cli import fit_main

    out = tmp_path / "fit"
    assert fit_main([str(unmodelled_log), "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert any(line.startswith("warning: the model does not explain the logs")
               for line in said.splitlines())
    res = json.loads((out / "fit.json").read_text())
    a = res["adequacy"]
    assert a["explained"] is False and a["ratio"] > 5
    names = [c["name"] for c in a["candidates"][:3]]
    assert {"tendon.damping", "tendon.path_friction"} & set(names), names
    assert "refit: tendon-gym-fit" in said
    report = (out / "report.md").read_text()
    assert report.index("does not explain") < report.index("## Fitted values")
    inertia = res["parameters"]["link.inertia"]
    truth = EnvConfig().link.inertia  # (not changed in the rig: its error is the misfit's)
    assert abs(inertia["fitted"] - truth) <= 2 * inertia["std"], inertia
    assert inertia["std"] > 5 * res["std_curvature"]["link.inertia"]
    assert Path(out / "overrides.json").exists()


def test_a_log_the_model_explains_is_said_so(rig_log, truth):
    res = fit([read_log(rig_log)], ["tendon.stiffness", "motor.amp_gain", "link.inertia"],
              settings=FitSettings(max_iterations=10))
    assert res.adequacy["explained"] and res.adequacy["ratio"] < 1.5
    assert res.adequacy["candidates"] == [] and res.std == res.std_curvature


def test_a_parameter_that_starts_at_zero_is_recovered():
    """Path friction fitted from 0 (bounds from 0, as the docs say) on a log of a plant
    with 3 N of it: it leaves zero and comes back, and the model then explains the log."""
    cfg = EnvConfig.from_overrides(tendon={"path_friction": 3.0})
    lg = read_log(plan(30.0, seed=2, config=cfg)[1])
    res = fit([lg], [*F5, "tendon.path_friction"], bounds={"tendon.path_friction": (0, 10)},
              settings=FitSettings(max_iterations=20))
    assert res.values["tendon.path_friction"] == pytest.approx(3.0, rel=0.05)
    assert res.moved and res.adequacy["explained"]


def test_a_fit_that_stops_where_it_started_on_a_rig_it_cannot_explain_fails_loudly(
        unmodelled_log, tmp_path, capsys):
    from tendon_gym.sysid.cli import fit_main

    out = tmp_path / "fit"
    code = fit_main([str(unmodelled_log), "--fit", "disturbance.magnitude", "--out",
                     str(out)])
    assert code == 1 and "error: the fit failed" in capsys.readouterr().err
    assert not (out / "overrides.json").exists() and (out / "report.md").exists()


@pytest.mark.parametrize(("factor", "hint"), [(np.degrees(1.0), "degrees"),
                                              (50.0, "motor side")])
def test_encoders_in_degrees_or_on_the_motor_side_are_refused(rig_log, factor, hint):
    bad = rig_log.assign(enc_flexor=rig_log.enc_flexor * factor,
                         enc_extensor=rig_log.enc_extensor * factor)
    with pytest.raises(ValueError, match=hint):
        read_log(bad, cfg=EnvConfig())
    with pytest.raises(ValueError, match=hint):
        fit([read_log(bad)], ["tendon.stiffness"])


def test_the_overrides_build_the_plant_that_was_fitted(rig_log, tmp_path):
    """overrides.json holds the constants given with --set as well as the fitted ones:
    gym.make(**overrides) is the fitted plant."""
    import gymnasium as gym

    from tendon_gym.sysid.cli import fit_main

    path = tmp_path / "rig.csv"
    rig_log.to_csv(path, index=False)
    out = tmp_path / "fit"
    assert fit_main([str(path), "--fit", "tendon.stiffness", "--iterations", "5", "--set",
                     "motor={current_lag: 0.0008}", "--out", str(out)]) == 0
    over = json.loads((out / "overrides.json").read_text())
    assert over["motor"]["current_lag"] == 0.0008 and "stiffness" in over["tendon"]
    env = gym.make("TendonArm-v2", **over).unwrapped
    res = json.loads((out / "fit.json").read_text())
    assert env.config.motor.current_lag == 0.0008
    assert env.config.tendon.stiffness == res["parameters"]["tendon.stiffness"]["fitted"]


def test_train_adds_a_given_randomize_to_the_recipes_and_records_the_merge(tmp_path):
    from tendon_gym.agents.learning.cli import build_parser, resolve
    from tendon_gym.agents.learning.recipes import recipe_config

    p = build_parser()
    args = p.parse_args(["--config", "ppo_residual", "--out", str(tmp_path / "r"),
                         "--env-kwargs",
                         "randomize={tendon.stiffness: {low: 40000, high: 44000, "
                         "relative: false}}"])
    spec, _ = resolve(args, p)
    got = spec.env_kwargs["randomize"]
    assert set(recipe_config("ppo_residual")["env_kwargs"]["randomize"]) < set(got)
    assert got["tendon.stiffness"] == {"low": 40000, "high": 44000, "relative": False}
    assert spec.meta()["env_kwargs"]["randomize"] == got  # what run.json records
