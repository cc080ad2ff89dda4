"""train.py / evaluate.py smoke tests with tiny budgets, and the learning check."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from tendon_gym.agents.common.io import atomic_save_model
from tendon_gym.agents.common.rollout import run_episode
from tendon_gym.agents.learning.policies import load_policy
from tendon_gym.agents.learning.recipes import RunSpec, default_config, merge
from tendon_gym.agents.learning.training import train

ROOT = Path(__file__).resolve().parents[1]
TINY_PPO = ("eval_freq: 256\ncheckpoint_freq: 256\neval_episodes: 1\n"
            "hyperparameters:\n  n_steps: 128\n  batch_size: 128\n  n_epochs: 2\n")
TINY_SAC = ("eval_freq: 200\ncheckpoint_freq: 200\neval_episodes: 1\n"
            "hyperparameters:\n  learning_starts: 100\n  buffer_size: 2000\n  batch_size: 64\n")


def run(script: str, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / script), *args], capture_output=True,
                          text=True, check=check, cwd=ROOT)


def call(script: str, *args: str) -> subprocess.CompletedProcess:
    """``script``'s ``main`` in this process, its output captured: the CLI's quick paths
    (help, errors before any work) without starting an interpreter; an exception other
    than argparse's exit propagates (a traceback fails the test)."""
    import contextlib
    import io

    from tendon_gym.agents.evaluation import cli as evaluate_cli
    from tendon_gym.agents.learning import cli as train_cli

    main = {"train.py": train_cli.main, "evaluate.py": evaluate_cli.main}[script]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else int(e.code is not None)
    return subprocess.CompletedProcess([script, *args], code or 0, out.getvalue(),
                                       err.getvalue())


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("cfg")
    (d / "ppo.yaml").write_text(TINY_PPO)
    (d / "sac.yaml").write_text(TINY_SAC)
    return {"ppo": d / "ppo.yaml", "sac": d / "sac.yaml", "dir": d}


@pytest.fixture(scope="module")
def ppo_run(tiny) -> Path:
    out = tiny["dir"] / "ppo"
    run("train.py", "--algo", "ppo", "--env", "TendonArmStep-v1", "--decisions", "512",
        "--n-envs", "2", "--config", str(tiny["ppo"]), "--out", str(out), "--no-progress")
    return out


def test_help_documents_every_flag():
    t = call("train.py", "--help").stdout
    for flag in ("--algo", "--env", "--env-kwargs", "--decisions", "--n-envs", "--seed",
                 "--out", "--config", "--resume", "--residual", "--threads", "--overwrite",
                 "--optimize", "--n-trials", "--n-jobs", "--storage", "--study-name"):
        assert flag in t
    e = call("evaluate.py", "--help").stdout
    for flag in ("--policy", "--task", "--episodes", "--seed", "--out"):
        assert flag in e
    assert "--out" in call("evaluate.py", "reproduce-paper", "--help").stdout
    assert "usage:" in run("train.py", "--help").stdout  # and the script itself starts


@pytest.mark.parametrize(("args", "message"), [
    (["--algo", "dqn"], "invalid choice"),
    (["--algo", "ppo", "--decisions", "-5"], "--decisions must be positive"),
    (["--algo", "ppo", "--env-kwargs", "bogus=1"], "bogus"),
    (["--algo", "ppo", "--env-kwargs", "tendon={stiffness: -1}"], "TendonParams.stiffness"),
    (["--resume", "/nonexistent/run"], "not found"),
    (["--config", "ppo_stepp"], "neither a file nor one of"),
    # a recipe name resolves (else the error would be the --config one)
    (["--config", "ppo_residual", "--decisions", "-5"], "--decisions must be positive"),
])
def test_bad_flags_fail_before_any_work(args, message, tmp_path):
    r = call("train.py", *args, "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and message in r.stderr
    assert not (tmp_path / "x").exists()


def test_train_writes_every_artefact(ppo_run):
    for name in ("model.zip", "model_vecnormalize.pkl", "best_model.zip", "run.json",
                 "learning_curve.csv", "learning_curve.png", "checkpoints/latest.zip",
                 "checkpoints/latest_vecnormalize.pkl"):
        assert (ppo_run / name).exists(), name
    assert any((ppo_run / "tb").rglob("events.*"))
    meta = json.loads((ppo_run / "run.json").read_text())
    assert meta["algo"] == "ppo" and meta["config"]["hyperparameters"]["n_steps"] == 128
    assert not list(ppo_run.glob(".*tmp*"))  # no temp files left behind


def test_resume_continues_from_the_checkpoint(ppo_run, tiny):
    before = json.loads((ppo_run / "checkpoints" / "latest.json").read_text())["decisions"]
    run("train.py", "--resume", str(ppo_run), "--decisions", "1024", "--no-progress")
    after = json.loads((ppo_run / "checkpoints" / "latest.json").read_text())["decisions"]
    assert before >= 512 and after >= 1024
    rows = (ppo_run / "learning_curve.csv").read_text().strip().splitlines()
    steps = [int(r.split(",")[0]) for r in rows[1:]]
    assert steps == sorted(steps) and steps[-1] >= 1024


def test_sac_and_residual_train(tiny):
    sac = tiny["dir"] / "sac"
    run("train.py", "--algo", "sac", "--env", "TendonArmStep-v1", "--decisions", "300",
        "--config", str(tiny["sac"]), "--out", str(sac), "--no-progress")
    assert (sac / "model.zip").exists()
    res = tiny["dir"] / "residual"
    extra = tiny["dir"] / "tension.yaml"
    extra.write_text("residual_at: tension\naction_repeat: 5\n")
    run("train.py", "--algo", "ppo", "--residual", "--env", "TendonArmStep-v2",
        "--decisions", "256", "--n-envs", "2", "--config", str(tiny["ppo"]), "--config",
        str(extra), "--out", str(res), "--no-progress")
    meta = json.loads((res / "run.json").read_text())
    assert meta["residual"] is True and meta["residual_scale"] == 0.3
    # the evaluated policy corrects the tension set-points and decides every 5 periods,
    # as it was trained
    from tendon_gym.agents.learning.repeat import RepeatPolicy

    policy = load_policy(str(res), gym.make("TendonArmStep-v2"))
    assert policy.residual.at == "tension"
    assert isinstance(policy.model.policy, RepeatPolicy) and policy.model.policy.k == 5


def test_evaluate_writes_results_and_is_deterministic(ppo_run, tmp_path):
    args = ["--policy", str(ppo_run), "--policy", "baseline-colocated", "--policy", "zero",
            "--task", "step", "--episodes", "3", "--no-progress"]
    from tendon_gym.agents.learning.policies import CONTROLLERS

    said = run("evaluate.py", *args, "--out", str(tmp_path / "a")).stdout
    run("evaluate.py", *args, "--out", str(tmp_path / "b"))
    ra = json.loads((tmp_path / "a" / "results.json").read_text())
    rb = json.loads((tmp_path / "b" / "results.json").read_text())
    assert ra == rb
    per = {r["policy"]: r for r in ra["summary"] if r["task"] == "step"}
    # every controller with the policies' information is added, and said so
    assert set(per) == {"ppo", "baseline-colocated", "zero", *CONTROLLERS}
    added = [c for c in CONTROLLERS if c != "baseline-colocated"]
    assert f"added the yardsticks {', '.join(added)}" in said
    assert f"the strongest controller with its information (of all {len(CONTROLLERS)})" \
        in said
    for name in per:
        for key in ("cost", "cost_iqm", "cost_ci_low", "cost_ci_high", "ratio_to_reference",
                    "ratio_ci_low", "ratio_ci_high", "cost_track", "cost_rate",
                    "cost_terminal", "rms_error_deg", "action_rate", "slack_steps",
                    "tension_p95_N", "tension_max_N", "terminated"):
            assert key in per[name], key
    assert per["baseline-colocated"]["cost"] < per["zero"]["cost"]
    assert per["baseline-colocated"]["ratio_to_reference"] == 1.0
    assert per["zero"]["ratio_to_reference"] > 10.0
    episodes = (tmp_path / "a" / "episodes.csv").read_text().strip().splitlines()
    assert len(episodes) == 1 + 3 * len(per)
    for f in ("results.csv", "results.md", "step.png", "cost_ratios.png"):
        assert (tmp_path / "a" / f).exists()


def test_evaluate_checks_every_policy_before_writing(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    r = run("evaluate.py", "--policy", "baseline-colocated", "--policy", str(empty), "--out",
            str(tmp_path / "out"), check=False)
    assert r.returncode == 2 and "no model" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_evaluate_rejects_unknown_policy(tmp_path):
    r = run("evaluate.py", "--policy", "nonsense", "--out", str(tmp_path), check=False)
    assert r.returncode == 2 and "nonsense" in r.stderr


def test_sb3_save_load_round_trip_gives_identical_actions(tmp_path):
    from stable_baselines3 import PPO

    env = gym.make("TendonArmStep-v1")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0, device="cpu")
    model.learn(64)
    obs = np.stack([env.observation_space.sample() for _ in range(20)])
    a1, _ = model.predict(obs, deterministic=True)
    atomic_save_model(model, tmp_path / "m.zip")
    a2, _ = PPO.load(tmp_path / "m.zip", device="cpu").predict(obs, deterministic=True)
    assert np.array_equal(a1, a2)


def test_a_stop_signal_during_a_save_waits_for_the_file(tmp_path):
    """train.py's SIGINT handler defers the stop while a model file is being written (a
    KeyboardInterrupt inside torch.save's zip writer became torch's RuntimeError and
    failed the interrupt test once), and stops at once otherwise."""
    import signal

    from tendon_gym.agents.common.io import _atomic, interrupt_now_or_later

    def handler(signum, frame):
        interrupt_now_or_later()

    def write(tmp):
        with open(tmp, "wb") as fh:
            fh.write(b"first half ")
            signal.raise_signal(signal.SIGINT)  # the handler runs here, mid-write
            fh.write(b"second half")

    old = signal.signal(signal.SIGINT, handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            _atomic(tmp_path / "m.bin", ".tmp", write)
        assert (tmp_path / "m.bin").read_bytes() == b"first half second half"
        with pytest.raises(KeyboardInterrupt):  # no write under way: at once
            signal.raise_signal(signal.SIGINT)
        _atomic(tmp_path / "n.bin", ".tmp", lambda t: Path(t).write_bytes(b"x"))  # no
        assert (tmp_path / "n.bin").read_bytes() == b"x"  # stale stop left behind
    finally:
        signal.signal(signal.SIGINT, old)


def test_short_ppo_run_beats_the_zero_policy(tmp_path):
    cfg = merge(default_config("ppo"), {"eval_freq": 10**9, "checkpoint_freq": 10**9,
                                        "hyperparameters": {"n_steps": 256,
                                                            "batch_size": 256}})
    spec = RunSpec(algo="ppo", env_id="TendonArmStep-v1", decisions=30_000, n_envs=8,
                   out=tmp_path / "learn", config=cfg, progress=False)
    train(spec)
    env = gym.make("TendonArmStep-v1")
    scores = {}
    for p in (str(spec.out), "zero", "random"):
        eps = [run_episode(env, load_policy(p, env), seed=100 + i) for i in range(3)]
        scores[p] = np.mean([e.total_cost for e in eps])
    # 30 000 steps learn to hold the tendons taut (the zero policy lets them go slack,
    # random voltages fling the joint), not yet to track: the tracking error is still
    # the zero policy's (≈ 23.7°), so only the env's cost is compared
    assert scores[str(spec.out)] < scores["zero"]
    assert scores[str(spec.out)] < scores["random"]


def test_an_existing_run_is_never_changed_without_resume(ppo_run, tiny):
    before = {p: p.stat().st_mtime_ns for p in ppo_run.rglob("*") if p.is_file()}
    r = run("train.py", "--algo", "ppo", "--env", "TendonArmStep-v1", "--decisions", "256",
            "--config", str(tiny["ppo"]), "--out", str(ppo_run), "--no-progress", check=False)
    assert r.returncode == 2 and "--resume" in r.stderr and "--overwrite" in r.stderr
    assert before == {p: p.stat().st_mtime_ns for p in ppo_run.rglob("*") if p.is_file()}


def test_overwrite_starts_afresh_and_removes_only_what_the_run_wrote(tiny, tmp_path):
    out = tmp_path / "x"
    args = ["--algo", "ppo", "--env", "TendonArmStep-v1", "--decisions", "256", "--n-envs",
            "2", "--config", str(tiny["ppo"]), "--out", str(out), "--no-progress"]
    run("train.py", *args)
    first = set(json.loads((out / "manifest.json").read_text())["files"])
    events = {f for f in first if f.startswith("tb/")}
    assert events and "model.zip" in first and "checkpoints/latest_state.pkl" in first
    run("train.py", *args, "--overwrite")
    assert not any((out / f).exists() for f in events)  # the old run's tensorboard files
    rows = (out / "learning_curve.csv").read_text().strip().splitlines()
    assert int(rows[-1].split(",")[0]) == 256 and len(rows) == 2  # not appended to
    (out / "thesis.tex").write_text("mine")
    r = run("train.py", *args, "--overwrite", check=False)
    assert r.returncode == 2 and "thesis.tex" in r.stderr
    assert (out / "thesis.tex").read_text() == "mine" and (out / "model.zip").exists()


@pytest.mark.parametrize(("text", "message"), [
    ("hyperparameters:\n  learnig_rate: 0.001\n", "did you mean 'learning_rate'"),
    ("eval_frq: 10\n", "did you mean 'eval_freq'"),
    ("action_filter: {cutoff_hz: -3}\n", "cutoff_hz"),
    ("action_filter: {cutoff_hz: 20, washout_s: 0.2}\n", "cutoff_hz: F"),
    ("env_kwargs: {randomize: {task.kind: [0, 1]}}\n", "task's kind"),
    ("env_kwargs: [1]\n", "'env_kwargs' must be a mapping"),
])
def test_a_config_typo_fails_before_any_file(text, message, tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(text)
    r = call("train.py", "--algo", "ppo", "--config", str(cfg), "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "x").exists()


def test_interrupt_saves_a_checkpoint_and_resume_continues(tiny, tmp_path):
    import signal
    import time

    out = tmp_path / "int"
    # started with SIGINT ignored, as a script's background job (`cmd &`) is: train.py
    # must still stop on it, not leave the run going
    p = subprocess.Popen([sys.executable, str(ROOT / "train.py"), "--algo", "ppo", "--env",
                          "TendonArmStep-v1", "--decisions", "10000000", "--n-envs", "2",
                          "--config", str(tiny["ppo"]), "--out", str(out), "--no-progress"],
                         cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    # generous limits: a cold numba cache on a busy machine compiles for minutes (a signal
    # is handled only once the compiler returns), a quiet one takes seconds
    deadline = time.time() + 600
    while not (out / "learning_curve.csv").exists() and time.time() < deadline:
        time.sleep(0.5)  # training is under way once the first evaluation is written
    assert (out / "learning_curve.csv").exists(), "no evaluation within 600 s"
    p.send_signal(signal.SIGINT)
    try:
        _, err = p.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        p.kill()  # no orphaned 10 M-step run left behind to load the machine
        p.communicate()
        raise
    assert p.returncode == 130, err
    assert "Traceback" not in err and f"--resume {out}" in err
    have = json.loads((out / "checkpoints" / "latest.json").read_text())["decisions"]
    assert have > 0 and (out / "checkpoints" / "latest.zip").exists()
    r = run("train.py", "--resume", str(out), "--decisions", str(have), "--no-progress")
    assert f"already has {have} decisions" in r.stdout


def test_sac_below_learning_starts_warns(tiny, tmp_path):
    r = run("train.py", "--algo", "sac", "--env", "TendonArmStep-v1", "--decisions", "50",
            "--config", str(tiny["sac"]), "--out", str(tmp_path / "s"), "--no-progress")
    assert "learning_starts" in r.stderr


def test_optuna_search_writes_a_config_train_accepts_and_resumes(tmp_path):
    out = tmp_path / "opt"
    cfg = tmp_path / "trial.yaml"
    cfg.write_text("eval_freq: 256\neval_episodes: 2\ncheckpoint_freq: 100000\n"
                   "n_envs: 2\nhyperparameters:\n  n_epochs: 1\n")
    args = ["--algo", "ppo", "--env", "TendonArmStep-v1", "--optimize", "--n-trials", "2",
            "--decisions", "512", "--config", str(cfg), "--out", str(out), "--no-progress",
            "--study-name", "t"]
    run("train.py", *args)
    best = out / "best_config.yaml"
    assert best.exists() and (out / "study.journal").exists()
    r = run("train.py", *args[:-2], "--study-name", "t", "--n-trials", "1")
    assert "2 finished trials so far" in r.stdout  # same storage and name: resumed
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    study = optuna.load_study(study_name="t", storage=JournalStorage(
        JournalFileBackend(str(out / "study.journal"))))
    assert len(study.trials) == 3
    run("train.py", "--env", "TendonArmStep-v1", "--decisions", "256", "--config", str(best),
        "--out", str(tmp_path / "from_best"), "--no-progress")
    meta = json.loads((tmp_path / "from_best" / "run.json").read_text())
    lr = study.best_trial.params["learning_rate"]
    assert meta["config"]["hyperparameters"]["learning_rate"] == pytest.approx(lr)


def test_ship_copies_the_best_model_into_a_loadable_folder(ppo_run, tmp_path):
    from tendon_gym.agents.learning.ship import ship

    dest = tmp_path / "models" / "ppo_s0"
    ship(ppo_run, dest)
    assert {p.name for p in dest.iterdir()} >= {"model.zip", "model_vecnormalize.pkl",
                                                 "run.json", "learning_curve.csv"}
    assert (dest / "model.zip").read_bytes() == (ppo_run / "best_model.zip").read_bytes()
    env = gym.make("TendonArmStep-v1")
    a = run_episode(env, load_policy(str(dest), env), seed=3)
    b = run_episode(env, load_policy(str(ppo_run), env, best=True), seed=3)
    assert np.array_equal(a.theta, b.theta)
    with pytest.raises(FileNotFoundError):
        ship(tmp_path / "nothing", tmp_path / "x")


def test_demo_writes_a_report_that_says_what_it_shows(tmp_path):
    out = tmp_path / "demo"
    res = subprocess.run([sys.executable, str(ROOT / "demo.py"), "--out", str(out),
                          "--decisions", "2048", "--episodes", "2", "--models", "ppo_residual_s1",
                          "ppo_residual_s0"], capture_output=True,
                         text=True, cwd=ROOT, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    text = (out / "REPORT.md").read_text()
    first = text.splitlines()[2:5]  # the three-line summary under the title
    assert first[0].startswith("1. **The run trained here**")
    # 2048 decisions learn nothing: the verdict says so, and that it stops short
    assert "not yet better than the paper's controller" in first[0]
    assert "strongest same-information controller on" in first[0]
    summary = json.loads((out / "eval" / "results.json").read_text())["summary"]
    gains = [r["hold_gain"] for r in summary if r["policy"] == "ppo_residual_demo"
             and r["hold_gain"] is not None and r["hold_gain"] == r["hold_gain"]]
    assert ("stops short of its held targets" in first[0]) == (min(gains) < 0.97)
    assert first[1].startswith("2.") and first[2].startswith("3. The paper's experiments")
    assert "paired bootstrap" in text and "Columns:" in text and "**zero**" in text
    zero = [ln for ln in text.splitlines() if ln.startswith("- **zero**")][0]
    lo, hi = (float(v) for v in zero.split("costs ")[1].split("x")[0].split("-"))
    assert lo < hi  # the range of the zero policy's ratios over the tasks, not one number
    for png in ("paper/fig7_step_noncolocated.png", "eval/cost_ratios.png", "eval/moves.png",
                "ppo_residual_demo/learning_curve.png"):
        assert (out / png).exists(), png
        assert png in text
    # progress when the output is not a terminal: a line per stage and per policy x task
    assert "[3/3]" in res.stdout and "policy x task" in res.stdout


def test_load_policy_warns_when_the_normalisation_is_missing(ppo_run, tmp_path):
    import shutil

    copy = tmp_path / "nonorm"
    shutil.copytree(ppo_run, copy)
    for p in copy.rglob("*_vecnormalize.pkl"):
        p.unlink()
    env = gym.make("TendonArmStep-v1")
    with pytest.warns(UserWarning, match="vecnormalize"):
        load_policy(str(copy), env)


def test_config_env_kwargs_reach_the_training_envs(tiny, tmp_path):
    cfg = tmp_path / "steps.yaml"
    cfg.write_text(tiny["ppo"].read_text() + "env_kwargs:\n  randomize:\n    task.step_time:"
                   " {low: 0.05, high: 0.5, relative: false}\n")
    out = tmp_path / "run"
    run("train.py", "--algo", "ppo", "--env", "TendonArmStep-v1", "--decisions", "256",
        "--n-envs", "2", "--config", str(cfg), "--out", str(out), "--no-progress",
        "--env-kwargs", "horizon=500")
    meta = json.loads((out / "run.json").read_text())
    assert meta["env_kwargs"]["horizon"] == 500
    assert meta["env_kwargs"]["randomize"] == {
        "task.step_time": {"low": 0.05, "high": 0.5, "relative": False}}
    from tendon_gym.agents.learning.envs import make_eval_env
    from tendon_gym.agents.learning.recipes import RunSpec

    spec = RunSpec(algo="ppo", env_id=meta["env_id"], env_kwargs=meta["env_kwargs"],
                   config=meta["config"])
    venv = make_eval_env(spec, 2)  # model selection draws its step times too
    _, info = venv.reset(seed=[10_000, 10_001])
    times = info["randomized"]["task.step_time"]
    assert len(set(times)) == 2 and all(0.05 <= t <= 0.5 for t in times)


def test_a_resume_config_overrides_the_runs_env_kwargs(tiny, tmp_path):
    first, later = tmp_path / "a.yaml", tmp_path / "b.yaml"
    first.write_text(tiny["ppo"].read_text() + "env_kwargs: {horizon: 500}\n")
    later.write_text("env_kwargs: {horizon: 400}\n")
    out = tmp_path / "run"
    run("train.py", "--algo", "ppo", "--env", "TendonArmStep-v1", "--decisions", "256",
        "--n-envs", "2", "--config", str(first), "--out", str(out), "--no-progress")
    run("train.py", "--resume", str(out), "--config", str(later), "--decisions", "512",
        "--no-progress")
    assert json.loads((out / "run.json").read_text())["env_kwargs"]["horizon"] == 400


def _interrupt_when(cmd: list[str], ready: Any, timeout: float = 600) -> tuple[int, str]:
    """Start ``cmd``, send SIGINT once ``ready()`` holds; (exit code, stderr)."""
    import signal
    import time

    p = subprocess.Popen([sys.executable, *cmd], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    deadline = time.time() + timeout
    while not ready() and time.time() < deadline and p.poll() is None:
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    try:
        _, err = p.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        p.kill()
        p.communicate()
        raise
    return p.returncode, err


def test_an_interrupt_during_setup_keeps_nothing_and_says_so(tmp_path):
    out = tmp_path / "run"
    code, err = _interrupt_when([str(ROOT / "train.py"), "--config", "ppo_residual", "--out",
                                 str(out), "--no-progress"],
                                lambda: (out / "run.json").exists())
    assert code == 130, err
    assert "Traceback" not in err and "nothing was kept" in err
    assert not out.exists()  # the folder it made, and everything in it, is gone


def test_evaluate_and_demo_stop_cleanly_on_an_interrupt(tmp_path):
    import time

    out = tmp_path / "eval"
    t0 = time.time()
    code, err = _interrupt_when([str(ROOT / "evaluate.py"), "--policy", "mpc", "--task",
                                 "moves", "--out", str(out), "--no-progress"],
                                lambda: time.time() > t0 + 8)
    assert code == 130 and "Traceback" not in err and "nothing was written" in err, err
    assert not out.exists()
    demo = tmp_path / "demo"
    code, err = _interrupt_when([str(ROOT / "demo.py"), "--out", str(demo)],
                                lambda: (demo / "paper").exists())
    assert code == 130 and "Traceback" not in err and "interrupted while" in err, err
    # in the training stage (its first evaluation written): the designed message, 130
    demo = tmp_path / "demo2"
    code, err = _interrupt_when([str(ROOT / "demo.py"), "--out", str(demo)],
                                lambda: (demo / "ppo_residual_demo" / "learning_curve.csv"
                                         ).exists())
    assert code == 130 and "Traceback" not in err, err
    assert "interrupted while training" in err, err


def test_evaluate_help_lists_every_named_policy_and_shipped_model():
    import re

    from tendon_gym.agents.learning.policies import NAMED, shipped_models

    text = re.sub(r"-\s+", "-", " ".join(call("evaluate.py", "--help").stdout.split()))
    for name in (*NAMED, *shipped_models()):
        assert name in text, name


def test_an_interrupt_during_a_compile_waits_for_it_instead_of_being_lost():
    """llvmlite drops an exception raised in its callbacks (it prints "Exception
    ignored"): a Ctrl-C while a kernel compiles takes effect once the compile is done."""
    import os
    import time

    from tendon_gym.agents.common.io import interrupt_now_or_later

    space: dict = {"stop": interrupt_now_or_later}
    fake = os.sep.join(["", "site-packages", "numba", "core", "compiler.py"])
    exec(compile("def compile_step():\n    stop()\n    return 'compiled'\n", fake, "exec"),
         space)
    assert space["compile_step"]() == "compiled"  # not raised inside the "compiler"
    with pytest.raises(KeyboardInterrupt):
        time.sleep(1.0)  # raised here, 50 ms later


def test_printed_commands_use_the_interpreter_that_runs_the_tool(tmp_path, monkeypatch):
    """A tool started as ``.venv/bin/python train.py`` (no venv active) says
    ``.venv/bin/python train.py …`` in its follow-up commands, not ``python``."""
    import shutil

    from tendon_gym.agents.common import commands

    exe = tmp_path / ".venv" / "bin" / "python"
    exe.parent.mkdir(parents=True)
    exe.symlink_to(sys.executable)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "executable", str(exe))
    monkeypatch.setattr(sys, "argv", [str(ROOT / "train.py")])
    monkeypatch.setattr(shutil, "which", lambda name: None)  # no python on the PATH
    assert commands.command("train") == ".venv/bin/python train.py"
    monkeypatch.setattr(shutil, "which", lambda name: str(exe) if name == "python" else None)
    assert commands.command("evaluate") == "python evaluate.py"
    monkeypatch.setattr(sys, "argv", ["tendon-gym-train"])
    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert commands.command("train") == ".venv/bin/python -m tendon_gym.agents.learning.cli"
