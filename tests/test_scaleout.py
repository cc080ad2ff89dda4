"""Scale-out on Ray (tendon_gym.agents.scaleout): trainings as Ray tasks that survive a
killed worker bit for bit, Optuna workers on one study over a PostgreSQL server,
comparisons whose results do not depend on where they ran, and Ray Tune's trial folders."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

ray = pytest.importorskip("ray")

TINY = ("eval_freq: 256\ncheckpoint_freq: 128\neval_episodes: 2\n"
        "hyperparameters:\n  n_steps: 32\n  batch_size: 64\n  n_epochs: 1\n")
ARGS = ["--algo", "ppo", "--env", "TendonArmStep-v2", "--n-envs", "2"]


@pytest.fixture
def local_ray():
    from tendon_gym.agents.common.cluster import connect

    r = connect("local", cpus=2)
    yield r
    r.shutdown()


def _weights(run: Path) -> list[np.ndarray]:
    from tendon_gym.agents.learning.policies import _algo_class

    m = _algo_class("ppo").load(run / "model.zip", device="cpu")
    return [v.numpy() for v in m.policy.state_dict().values()]


def _kill_when_checkpointed(run: Path, name: str, found: dict) -> None:
    """SIGKILL the Ray worker training ``name`` once its run has a checkpoint."""
    import psutil
    from tendon_gym.agents.learning.checkpoints import checkpoint_decisions

    deadline = time.time() + 240
    while time.time() < deadline:
        if (run / "checkpoints" / "latest.json").exists():
            for p in psutil.process_iter(["cmdline"]):
                if (p.info["cmdline"] or [""])[0] == f"ray::train {name}":
                    found["at"] = checkpoint_decisions(run)
                    os.kill(p.pid, signal.SIGKILL)
                    found["pid"] = p.pid
                    return
        time.sleep(0.02)


def test_a_training_whose_worker_is_killed_resumes_and_ends_as_if_never_killed(
        tmp_path, local_ray):
    """Killed after a checkpoint, the training's Ray task is retried in a new worker; it
    resumes from that checkpoint and ends with the weights of the same run untouched
    (trained here in this process with the same arguments)."""
    from tendon_gym.agents.learning.cli import main
    from tendon_gym.agents.scaleout import train_runs

    recipe = tmp_path / "tiny.yaml"
    recipe.write_text(TINY)
    extra = [*ARGS, "--decisions", "4096"]
    found: dict = {}
    killer = threading.Thread(target=_kill_when_checkpointed,
                              args=(tmp_path / "runs" / "tiny_s3", "tiny_s3", found))
    killer.start()
    [res] = train_runs([str(recipe)], [3], tmp_path / "runs", extra=extra, progress=False)
    killer.join()
    assert "pid" in found, "the worker was not found to kill"
    assert res["pid"] != found["pid"]  # a new worker finished it
    assert found["at"] <= res["resumed_from"] < 4096  # from the last checkpoint at least
    assert main([*extra, "--config", str(recipe), "--seed", "3", "--no-progress",
                 "--threads", "1", "--out", str(tmp_path / "whole")]) == 0
    for a, b in zip(_weights(tmp_path / "whole"), _weights(tmp_path / "runs" / "tiny_s3"),
                    strict=True):
        assert np.array_equal(a, b)
    from tendon_gym.agents.common.outdir import foreign

    assert foreign(tmp_path / "runs" / "tiny_s3") == []  # every file is in its manifest


def test_without_shared_storage_a_run_trains_on_its_node_and_comes_back_whole(
        tmp_path, local_ray):
    from tendon_gym.agents.common.outdir import foreign
    from tendon_gym.agents.scaleout import train_runs

    recipe = tmp_path / "tiny.yaml"
    recipe.write_text(TINY)
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "thesis.tex").write_text("mine")
    [res] = train_runs([str(recipe)], [1], tmp_path / "runs", sync=True, progress=False,
                       extra=[*ARGS, "--decisions", "256"])
    run = tmp_path / "runs" / "tiny_s1"
    assert res["out"] == str(run) and "files" not in res
    assert (run / "model.zip").exists() and (run / "learning_curve.csv").exists()
    assert foreign(run) == []
    assert (tmp_path / "runs" / "thesis.tex").read_text() == "mine"


def test_a_checkpoint_half_written_when_killed_is_finished_or_dropped(tmp_path):
    from tendon_gym.agents.common.io import atomic_write_text
    from tendon_gym.agents.common.outdir import foreign, writing
    from tendon_gym.agents.learning.checkpoints import COMMITTED, STAGING, checkpoint_decisions

    run = tmp_path / "run"
    ckpt = run / "checkpoints"
    with writing(run, "train.py"):  # as the run writes them: into its manifest
        atomic_write_text(ckpt / "latest.json", '{"decisions": 128}')
        atomic_write_text(ckpt / STAGING / "latest.json", '{"decisions": 256}')
    assert checkpoint_decisions(run) == 128  # no marker: the new one is dropped
    assert not any((ckpt / STAGING).iterdir())
    with writing(run, "train.py", resume=True):
        atomic_write_text(ckpt / STAGING / "latest.json", '{"decisions": 256}')
        atomic_write_text(ckpt / STAGING / COMMITTED, "")
    (ckpt / STAGING / "notes.txt").write_text("mine")  # not the run's: left alone
    assert checkpoint_decisions(run) == 256  # all written: moved in
    assert "checkpoints/latest.json" not in foreign(run)
    assert (ckpt / STAGING / "notes.txt").read_text() == "mine"


@pytest.fixture
def postgres(tmp_path):
    pgserver = pytest.importorskip("pgserver")
    pytest.importorskip("psycopg")
    server = pgserver.get_server(tmp_path / "pg", cleanup_mode="stop")
    yield server.get_uri()
    server.cleanup()


def _study_spec(out: Path):
    from tendon_gym.agents.learning.recipes import RunSpec, default_config, merge

    cfg = merge(default_config("ppo"), {
        "eval_freq": 128, "checkpoint_freq": 128, "eval_episodes": 2,
        "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1}})
    return RunSpec(algo="ppo", env_id="TendonArmStep-v2", decisions=256, n_envs=2, out=out,
                   config=cfg, progress=False)


def test_optuna_workers_on_ray_share_one_postgresql_study_without_losing_a_trial(
        tmp_path, local_ray, postgres):
    import optuna
    from tendon_gym.agents.common.outdir import foreign
    from tendon_gym.agents.learning.optimize import optimize_on_ray

    best = optimize_on_ray(_study_spec(tmp_path / "study"), n_trials=5, workers=2,
                           storage=postgres, study_name="s", pruner="none", progress=False)
    trials = optuna.load_study(study_name="s", storage=postgres).get_trials(deepcopy=False)
    assert [t.number for t in trials] == list(range(5))  # 5, none twice, none lost
    assert all(t.state == optuna.trial.TrialState.COMPLETE for t in trials)
    assert len({tuple(sorted(t.params.items())) for t in trials}) == 5
    assert sorted(t.user_attrs["worker"] for t in trials) == [0, 0, 0, 1, 1]
    assert sorted(p.name for p in (tmp_path / "study" / "trials").iterdir()) == \
        [f"trial_{i:03d}" for i in range(5)]
    assert best["cost"] == min(t.value for t in trials)
    assert (tmp_path / "study" / "best_config.yaml").exists()
    assert foreign(tmp_path / "study") == []  # both workers' files in one manifest


def test_an_optuna_worker_killed_mid_trial_is_run_again_for_what_is_left_of_its_share(
        tmp_path, local_ray, postgres):
    import optuna
    import psutil
    from tendon_gym.agents.learning.optimize import optimize_on_ray

    killed: list[int] = []

    def worker_1() -> int | None:
        for p in psutil.process_iter(["cmdline"]):
            if (p.info["cmdline"] or [""])[0] == "ray::optuna k worker 1":
                return p.pid
        return None

    def kill_worker_1_in_a_trial() -> None:
        deadline = time.time() + 240
        while time.time() < deadline and worker_1() is None:  # the study exists then
            time.sleep(0.05)
        while time.time() < deadline and not killed:
            running = optuna.load_study(study_name="k", storage=postgres).get_trials(
                deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))
            pid = worker_1()
            if pid is not None and any(t.user_attrs.get("worker") == 1 for t in running):
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
            time.sleep(0.05)

    killer = threading.Thread(target=kill_worker_1_in_a_trial)
    killer.start()
    optimize_on_ray(_study_spec(tmp_path / "study"), n_trials=4, workers=2,
                    storage=postgres, study_name="k", pruner="none", heartbeat_s=1.0,
                    progress=False)
    killer.join()
    assert killed
    trials = optuna.load_study(study_name="k", storage=postgres).get_trials(deepcopy=False)
    done = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(done) == 4  # the budget, whole
    assert sorted(t.user_attrs["worker"] for t in done) == [0, 0, 1, 1]  # the share, redone
    lost = [t for t in trials if t.state != optuna.trial.TrialState.COMPLETE]
    assert len(lost) == 1 and lost[0].state != optuna.trial.TrialState.RUNNING  # failed


def test_a_comparison_on_ray_gives_the_results_it_gives_here(local_ray):
    from tendon_gym.agents.common.cluster import ray_mapper
    from tendon_gym.agents.evaluation.compare import run_all

    args = (["baseline-colocated", "lqr"], ["step", "sine"], 3, 1000)
    here, first = run_all(*args, progress=False)
    there, first_ray = run_all(*args, progress=False, mapper=ray_mapper(progress=False))
    cols = [c for c in here.columns if c != "seconds_per_episode"]
    assert here[cols].equals(there[cols])
    assert np.array_equal(first["sine"]["lqr"].theta, first_ray["sine"]["lqr"].theta)


def test_ray_tune_trials_write_a_relative_run_folder_where_the_driver_runs(
        tmp_path, monkeypatch):
    """Ray Tune runs each trial in a folder of its own: a relative ``out`` still lands
    relative to the working directory the tuning started in."""
    from ray import tune
    from tendon_gym.agents.common.cluster import connect

    monkeypatch.chdir(tmp_path)
    connect("local", cpus=2)  # (Ray's workers start where Ray was started)

    def trainable(config: dict) -> dict:
        from tendon_gym.agents.learning.recipes import RunSpec, default_config, merge
        from tendon_gym.agents.learning.training import train

        cfg = merge(default_config("ppo"), {
            "eval_freq": 128, "checkpoint_freq": 128, "eval_episodes": 1,
            "hyperparameters": {"n_steps": 64, "batch_size": 64, "n_epochs": 1}})
        spec = RunSpec(algo="ppo", env_id="TendonArmStep-v2", decisions=128, n_envs=2,
                       out=Path("runs") / f"lr{config['lr']}", config=cfg, progress=False)
        train(spec)
        return {"done": 1}

    tuner = tune.Tuner(trainable, param_space={"lr": tune.grid_search([1, 2])},
                       run_config=tune.RunConfig(storage_path=str(tmp_path / "ray"),
                                                 verbose=0))
    try:
        assert not tuner.fit().errors
    finally:
        ray.shutdown()
    for lr in (1, 2):
        assert (tmp_path / "runs" / f"lr{lr}" / "model.zip").exists()


def test_the_scaleout_command_refuses_what_it_must_not_touch_before_starting_ray(
        tmp_path, capsys):
    from tendon_gym.agents.scaleout import main

    run = tmp_path / "runs" / "ppo_residual_s0"
    run.mkdir(parents=True)
    (run / "thesis.tex").write_text("mine")
    for argv, message in [
        (["--recipe", "ppo_residual", "--seed", "0", "--out", str(tmp_path / "runs")],
         "thesis.tex"),
        (["--recipe", "ppo_residual", "--seed", "0", "--out", str(tmp_path / "runs"),
          "--overwrite"], "thesis.tex"),
        (["--recipe", "ppo_residual", "--seed", "0", "--out", str(tmp_path / "x"), "--",
          "--out", "y"], "--out is this command's"),
    ]:
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2
        assert message in capsys.readouterr().err
    assert (run / "thesis.tex").read_text() == "mine"
    assert not ray.is_initialized()
