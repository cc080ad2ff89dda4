"""Statistics of the comparison tables: pooling, CIs and paired ratios."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from tendon_gym.agents.evaluation.summary import METRICS, REFERENCE, family_of, summarize
from tendon_gym.agents.evaluation.tables import markdown_table


def _frame(costs: dict[str, list[float]]) -> pd.DataFrame:
    rows = []
    for name, cs in costs.items():
        for i, c in enumerate(cs):
            row = {k: 0.0 for k in METRICS}
            row.update(task="step", policy=name, family=family_of(name), seed=100 + i, cost=c)
            rows.append(row)
    return pd.DataFrame(rows)


def test_families_pool_seeds_and_ratios_pair_episodes():
    rng = np.random.default_rng(0)
    base = rng.uniform(50, 150, 40)  # a wide episode-to-episode spread
    df = _frame({REFERENCE: list(base), "ppo_s0": list(0.9 * base), "ppo_s1": list(0.8 * base),
                 "sac_s0": list(base + 1.0)})
    s = summarize(df).set_index("policy")
    assert set(s.index) == {REFERENCE, "ppo_s0", "ppo_s1", "sac_s0", "ppo"}  # one seed: no row
    assert s.loc["ppo", "pooled_seeds"] == 2 and s.loc["ppo", "episodes"] == 80
    assert s.loc["ppo", "cost"] == pytest.approx(0.85 * base.mean())
    # paired: an exact 0.9x on every episode has a ratio CI that is a point at 0.9, even
    # though the cost's own CI is wide
    assert s.loc["ppo_s0", "ratio_to_reference"] == pytest.approx(0.9)
    assert s.loc["ppo_s0", "ratio_ci_low"] == pytest.approx(0.9)
    assert s.loc["ppo_s0", "ratio_ci_high"] == pytest.approx(0.9)
    assert s.loc["ppo_s0", "cost_ci_high"] - s.loc["ppo_s0", "cost_ci_low"] > 5.0
    lo, hi = s.loc["sac_s0", "ratio_ci_low"], s.loc["sac_s0", "ratio_ci_high"]
    assert lo < s.loc["sac_s0", "ratio_to_reference"] < hi and lo > 1.0  # +1 every episode
    table = markdown_table(summarize(df), 40, 100)
    assert "**ppo** (2 seeds)" in table and "ratio to the paper's controller" in table


def test_ci_of_the_mean_covers_the_truth_about_95_percent_of_the_time():
    rng = np.random.default_rng(1)
    hits = 0
    for _ in range(40):
        df = _frame({REFERENCE: list(rng.normal(10.0, 2.0, 30))})
        s = summarize(df).iloc[0]
        hits += s.cost_ci_low < 10.0 < s.cost_ci_high
    assert 33 <= hits <= 40


def test_targets_table_needs_every_target_on_the_task():
    """A residual family meets the targets on a task only with its ratio to the strongest
    same-information controller at most 0.90 and its CI below 1, every seed at most 1.0,
    no slack step, no termination, at most 1.5x the paper's controller's action rate and
    (a task that holds targets) a hold gain of at least 0.97; a family from scratch with
    its ratio to the tracking form at most 1.0."""
    from tendon_gym.agents.evaluation.tables import TRACKING_FORM, targets_table

    base = np.linspace(50, 150, 20)
    df = _frame({REFERENCE: list(2 * base), TRACKING_FORM: list(base),
                 "res_s0": list(0.85 * base), "res_s1": list(0.85 * base),
                 "ppo_residual_s0": list(0.95 * base), "ppo_residual_s1": list(0.95 * base),
                 "ppo_s0": list(0.95 * base), "ppo_s1": list(0.95 * base)})
    df["action_rate"] = np.where(df.policy == REFERENCE, 0.01, 0.014)
    df["hold_gain"] = 0.99
    residual = {"res", "ppo_residual"}
    row5 = lambda t: next(ln for ln in t.splitlines() if "| res (5)" in ln)  # noqa: E731
    row = lambda t, fam: next(ln for ln in t.splitlines() if f"| {fam} (2)" in ln)  # noqa: E731
    t = targets_table(summarize(df), residual)
    assert "**yes**" in row(t, "res") and "| no" in row(t, "ppo_residual")  # 0.95 > 0.90
    assert "**yes**" in row(t, "ppo") and "from scratch" in row(t, "ppo")  # 0.95 <= 1.0
    assert "| no" in row(targets_table(summarize(df), {"ppo"}), "ppo")  # as a residual
    for column, value in (("action_rate", 0.02), ("slack_steps", 1.0), ("terminated", 1.0),
                          ("hold_gain", 0.9)):
        bad = df.copy()
        bad.loc[bad.policy == "res_s1", column] = value
        assert "**yes**" not in row(targets_table(summarize(bad), residual), "res"), column
    assert targets_table(summarize(df[~df.policy.str.endswith(("_s1",))]), residual) == ""
    # five seeds at 0.80x pool far below 0.90 with a CI below 1; one of them at 1.02x
    # alone still pools to 0.84x, but that seed fails the family
    five = {REFERENCE: list(2 * base), TRACKING_FORM: list(base)}
    five.update({f"res_s{k}": list(0.8 * base) for k in range(5)})
    df5 = _frame(five).assign(hold_gain=0.99)
    df5["action_rate"] = np.where(df5.policy == REFERENCE, 0.01, 0.014)
    assert "**yes**" in row5(targets_table(summarize(df5), residual))
    df5.loc[df5.policy == "res_s4", "cost"] = list(1.02 * base)
    s5 = summarize(df5).set_index("policy")
    assert s5.loc["res", "ratio_to_strongest"] < 0.9
    assert s5.loc["res", "ratio_to_strongest_ci_high"] < 1.0
    assert "| no" in row5(targets_table(summarize(df5), residual))


def test_the_strongest_same_information_controller_is_chosen_on_the_seeds_it_ran():
    """The yardstick of each task is the controller with the policies' information of
    lowest ratio to the paper's controller on its own seeds, among those that end no
    episode early; the privileged oracle is never it, and is a column of its own."""
    base = np.linspace(10, 200, 20)
    df = _frame({REFERENCE: list(base), "lqr": list(0.5 * base),
                 "baseline-tracking-colocated": list(0.6 * base), "ppo_s0": list(0.4 * base)})
    mpc = _frame({"mpc": list(0.1 * base[:3])})
    s = summarize(pd.concat([df, mpc], ignore_index=True)).set_index("policy")
    assert s.loc["ppo_s0", "strongest_controller"] == "lqr"
    assert s.loc["ppo_s0", "ratio_to_strongest"] == pytest.approx(0.8)
    assert s.loc["ppo_s0", "ratio_to_oracle"] == pytest.approx(4.0)
    assert s.loc["ppo_s0", "ratio_to_baseline-tracking-colocated"] == pytest.approx(0.4 / 0.6)
    failing = df.copy()
    failing.loc[(failing.policy == "lqr") & (failing.seed == 105), "terminated"] = 1.0
    s = summarize(failing).set_index("policy")  # the LQR ends an episode early: skipped
    assert s.loc["ppo_s0", "strongest_controller"] == "baseline-tracking-colocated"
    table = markdown_table(summarize(df), 20, 100)
    assert "strongest same-information controller (lqr)" in table and "Columns:" in table


def test_a_familys_ci_spans_its_training_seeds_not_only_its_episodes():
    """Three seeds of one family that differ (0.5x, 0.7x, 0.9x on every episode): the
    two-level CI covers the spread of the seeds; a CI over the pooled episodes alone
    would be a point near their mean."""
    from tendon_gym.agents.common.stats import two_level_ratio

    base = np.linspace(50, 150, 30)
    df = _frame({REFERENCE: list(base), "ppo_s0": list(0.5 * base),
                 "ppo_s1": list(0.7 * base), "ppo_s2": list(0.9 * base)})
    r = summarize(df).set_index("policy").loc["ppo"]
    assert r.ratio_to_reference == pytest.approx(0.7)
    assert r.ratio_ci_low <= 0.55 and r.ratio_ci_high >= 0.85
    one = two_level_ratio(np.stack([0.7 * base] * 3), base)
    assert one == pytest.approx((0.7, 0.7, 0.7))  # identical seeds, exact ratios: a point


def test_hold_metrics_find_where_the_joint_rests_under_each_held_target():
    from tendon_gym.metrics import hold_metrics

    dt = 0.002
    ref = np.concatenate([np.full(250, 0.3), np.full(200, -0.5), np.full(50, 0.2)])
    theta = 0.9 * ref  # rests at 90 % of each target...
    theta[450:] = 0.0  # ...but the last "hold" (0.1 s) is too short to count
    m = hold_metrics(theta, ref, dt)
    assert m["hold_gain"] == pytest.approx(0.9)
    assert m["hold_error_deg"] == pytest.approx(np.degrees((0.03 + 0.05) / 2))
    # only the hold's last 50 ms count: a slow approach before them does not
    theta[:225] = 0.0
    assert hold_metrics(theta, ref, dt)["hold_gain"] == pytest.approx(0.9)
    t = np.arange(1000) * dt
    sine = hold_metrics(np.sin(t), np.sin(t), dt)
    assert np.isnan(sine["hold_gain"]) and np.isnan(sine["hold_error_deg"])
    assert np.isnan(hold_metrics(np.zeros(500), np.zeros(500), dt)["hold_gain"])


def test_hold_gain_tells_a_controller_that_stops_short_from_one_that_does_not():
    from tendon_gym.agents.common.rollout import run_episodes
    from tendon_gym.agents.controllers.baseline import BaselineController, ScaledReference
    from tendon_gym.agents.evaluation.compare import vector_env

    from tendon_gym.metrics import hold_metrics

    seeds = [1000, 1001, 1002]
    gains = {}
    for k in (1.0, 0.85):
        venv = vector_env("random_steps", len(seeds))
        eps = run_episodes(venv, ScaledReference(BaselineController(venv), k), seeds)
        gains[k] = np.mean([hold_metrics(e.theta, e.reference, 0.002)["hold_gain"]
                            for e in eps])
    assert gains[1.0] == pytest.approx(1.0, abs=0.03)
    assert gains[0.85] == pytest.approx(0.85, abs=0.03)
    with pytest.raises(ValueError, match="gain"):
        ScaledReference(BaselineController(venv), float("nan"))


def _benchmark(name: str):
    """The module benchmarks/NAME.py (a script, not a package)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_hedging_script_shows_that_holding_short_costs_on_the_v2_task(capsys):
    mod = _benchmark("hedging")
    assert mod.main(["--episodes", "4", "--gain", "0.9", "--policy", "zero",
                     "--task", "moves", "--task", "step", "--task", "random_steps"]) == 0
    out = capsys.readouterr().out
    rows = [r.split("|")[1:-1] for r in out.splitlines()
            if r.startswith("| paper's controller") or r.startswith("| zero")]
    first = {(r[0].strip(), r[1].strip()): float(r[3].split()[0]) for r in rows}
    assert first[("paper's controller, k = 0.9", "step")] > 1.1  # 25° held at 22.5°
    assert first[("paper's controller, k = 0.9", "moves")] > 1.1
    step = [r for r in rows if r[1].strip() == "step" and "paper" in r[0]][0]
    assert float(step[4]) == pytest.approx(0.9, abs=0.02)
    zero = [r for r in rows if r[1].strip() == "random_steps" and "zero" in r[0]][0]
    ratio, low = (float(x) for x in zero[5].replace("[", " ").replace(",", " ").split()[:2])
    assert low > 5 and ratio >= low  # the zero policy: far worse, with a CI
    assert "on moves" in out and "holding short does not pay" in out


def test_step_times_script_tells_a_policy_that_timed_the_benchmark(capsys, monkeypatch):
    """A controller that starts the 25° move at 0.08 s by its own clock is cheaper than
    the paper's controller with the step at 0.1 s and far dearer with it at 0.6 s."""
    from tendon_gym.agents.controllers.baseline import BaselineController

    from tendon_gym.core.layout import O_REF, O_REF_RATE

    mod = _benchmark("step_times")

    class Clocked:
        def __init__(self, venv):
            self.inner, self.n = BaselineController(venv), None

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            self.n = np.where(episode_start, 0, self.n + 1) if self.n is not None \
                else np.zeros(len(obs), dtype=int)
            obs = np.array(obs)
            obs[:, O_REF] = np.where(self.n >= 40, np.radians(25.0), 0.0)
            obs[:, O_REF_RATE] = 0.0
            return self.inner.predict(obs, state, episode_start)

    real = mod.load_policy
    monkeypatch.setattr(mod, "load_policy", lambda s, v, best=False: Clocked(v)
                        if s == "clocked" else real(s, v, best=best))
    assert mod.main(["--policy", "clocked", "--policy", "baseline-colocated",
                     "--time", "0.1", "--time", "0.6", "--episodes", "3"]) == 0
    rows = {r.split("|")[1].strip(): r.split("|")[2:-1]
            for r in capsys.readouterr().out.splitlines() if r.startswith("| ")}
    at = {k: [float(c.split()[0]) for c in v] for k, v in rows.items() if k != "policy"}
    assert at["baseline-colocated"] == [1.0, 1.0]
    assert at["clocked"][0] < 0.95 and at["clocked"][1] > 3.0


def test_time_to_quality_is_the_first_evaluation_better_on_every_task(tmp_path):
    ttq = _benchmark("time_to_quality")
    run = tmp_path / "run"
    run.mkdir()
    assert not ttq.reached(run, 1.0)  # no curve yet
    rows = [(100, 5.0, 40.0, 1.2, 0.9), (200, 10.0, 35.0, 0.95, 0.99),
            (300, 15.0, 30.0, 0.8, 1.01), (400, 20.0, 33.0, 0.7, 0.6)]
    (run / "learning_curve.csv").write_text(
        "decisions,wall_s,eval_score,ratio_moves,ratio_step\n"
        + "".join(f"{d},{w},{s},{a},{b}\n" for d, w, s, a, b in rows))
    r = ttq.time_to_quality(run)
    assert (r["decisions"], r["seconds"]) == (200, 10.0)
    assert r["ratios"] == {"moves": 0.95, "step": 0.99}
    assert r["best_seconds"] == 15.0  # the lowest score, not the first quality
    assert ttq.reached(run, 1.0) and not ttq.reached(run, 0.5)
    assert ttq.time_to_quality(run, below=0.9)["decisions"] == 400


def test_the_privileged_mpc_is_called_beaten_where_a_policy_costs_less():
    """No table calls the privileged MPC a bound: its column says on which task a policy
    beats it."""
    from tendon_gym.agents.evaluation.tables import TRACKING_FORM, targets_table

    base = np.linspace(10, 200, 20)
    rows = []
    for task, learned in (("step", 0.5), ("sine", 2.0)):
        df = _frame({REFERENCE: list(base), TRACKING_FORM: list(base),
                     "ppo_s0": list(learned * base), "ppo_s1": list(learned * base),
                     "mpc": list(base)})
        rows.append(df.assign(task=task))
    summary = summarize(pd.concat(rows, ignore_index=True))
    table = markdown_table(summary, 20, 100)
    step, sine = table.split("#### sine")
    assert "ratio to the privileged MPC (beaten here: no bound)" in step
    assert "ratio to the privileged MPC" in sine and "beaten" not in sine.split("Columns:")[0]
    targets = targets_table(summary)
    beaten_rows = [ln for ln in targets.splitlines() if "beaten on this task" in ln]
    assert len(beaten_rows) == 1 and "| step " in beaten_rows[0]


def test_verdicts_for_some_policies_name_every_controller_evaluated():
    """A sentence for a chosen policy says among which controllers its strongest one was
    chosen: all those the comparison ran, not only the rows the sentences are for."""
    from tendon_gym.agents.evaluation.tables import verdicts
    from tendon_gym.agents.learning.policies import CONTROLLERS

    base = np.linspace(50, 150, 10)
    costs = {c: list((1.0 + 0.1 * k) * base) for k, c in enumerate(CONTROLLERS)}
    costs.update({"ppo_s0": list(0.8 * base), "ppo_s1": list(0.8 * base)})
    said = verdicts(summarize(_frame(costs)), only=["ppo"])
    assert len(said) == 1 and said[0].startswith("ppo (2 seeds pooled)")
    assert f"of all {len(CONTROLLERS)}" in said[0] and ": better than it." in said[0]


def test_two_policies_the_tables_would_name_alike_are_refused(tmp_path):
    from tendon_gym.agents.evaluation.compare import compare, name_clash

    run = tmp_path / "ppo_residual_s0"  # a run folder named like the shipped model
    run.mkdir()
    assert name_clash(["ppo_residual_s0", "lqr", "ppo_residual_s1"]) is None
    message = name_clash(["ppo_residual_s0", str(run)])
    assert message is not None and "'ppo_residual_s0'" in message and str(run) in message
    with pytest.raises(ValueError, match="both be named"):
        compare(["ppo_residual_s0", str(run)], ["step"], 2, 1000, tmp_path / "out")
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_time_to_quality_holds_a_run_out_against_its_own_yardstick(tmp_path):
    """``time_to_quality.py --held-out``: the ratio to the run's ``selection_reference``
    (a named controller), or to the strongest controller when it names none."""
    import json

    mod = _benchmark("time_to_quality")
    run = tmp_path / "run"
    run.mkdir()
    assert mod.yardstick(run) == "ratio_to_strongest"  # no run.json
    for ref, col in [("baseline-colocated", "ratio_to_baseline-colocated"),
                     ("strongest", "ratio_to_strongest"), (None, "ratio_to_strongest")]:
        (run / "run.json").write_text(json.dumps({"config": {"selection_reference": ref}}))
        assert mod.yardstick(run) == col
