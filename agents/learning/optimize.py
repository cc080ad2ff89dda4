"""Hyperparameter search with Optuna (``train.py --optimize``), after rl-zoo3's.

Each trial trains the run spec's algorithm for ``--decisions`` with hyperparameters drawn
from the search space below, reports the periodic evaluation's mean cost (the env's own
cost, on the model-selection seeds) to Optuna after every evaluation, and is pruned when
the pruner finds it behind the other trials at the same step. The objective is the mean
cost of the last evaluation (minimised).

Storage: by default a journal file ``OUT/study.journal`` (no server; several processes
on one machine may share it); ``--storage`` takes any Optuna RDB URL
(``sqlite:///study.db``, ``postgresql://user@host/db``) so that machines pointed at one
database work on one study. A second call with the same storage and study name resumes
the study. The best trial's complete config is written to ``OUT/best_config.yaml``,
which ``train.py --config`` accepts.
"""

from __future__ import annotations

import copy
import math
import os
import warnings
from pathlib import Path
from typing import Any

import yaml
from tendon_gym.agents.common.cluster import connect, wait_all
from tendon_gym.agents.common.io import atomic_write_bytes
from tendon_gym.agents.learning.recipes import RunSpec, merge
from tendon_gym.agents.learning.training import train

#: the search spaces (what was searched; see the README for how the shipped configs
#: were found). Each entry: name -> (kind, low, high) or (choice, options).
SEARCH_SPACES: dict[str, dict[str, tuple[Any, ...]]] = {
    "ppo": {
        "learning_rate": ("log", 1e-4, 3e-3),
        "n_steps": ("choice", [128, 256, 512, 1024]),
        "batch_size": ("choice", [256, 512, 1024, 2048]),
        "n_epochs": ("choice", [5, 10, 20]),
        "gamma": ("choice", [0.98, 0.99, 0.995]),
        "gae_lambda": ("choice", [0.9, 0.95, 0.98]),
        "clip_range": ("choice", [0.1, 0.2, 0.3]),
        "ent_coef": ("log", 1e-8, 1e-2),
        "log_std_init": ("uniform", -3.0, -0.5),
        "net_width": ("choice", [64, 128, 256]),
        "cutoff_hz": ("choice", [10.0, 20.0, 40.0, None]),
    },
    "sac": {
        "learning_rate": ("log", 1e-4, 1e-3),
        "batch_size": ("choice", [256, 512, 1024]),
        "gamma": ("choice", [0.98, 0.99, 0.995]),
        "tau": ("choice", [0.005, 0.01, 0.02]),
        "train_freq": ("choice", [1, 2, 4]),
        "gradient_steps": ("choice", [1, 2]),
        "n_steps": ("choice", [1, 5, 10, 20]),
        "log_std_init": ("uniform", -4.0, -1.0),
        "net_width": ("choice", [128, 256]),
        "cutoff_hz": ("choice", [10.0, 20.0, 40.0, None]),
    },
}


def sample(trial: Any, algo: str) -> dict[str, Any]:
    """Draw one point of ``algo``'s search space."""
    out: dict[str, Any] = {}
    for name, (kind, *args) in SEARCH_SPACES[algo].items():
        if kind == "log":
            out[name] = trial.suggest_float(name, args[0], args[1], log=True)
        elif kind == "uniform":
            out[name] = trial.suggest_float(name, args[0], args[1])
        else:
            out[name] = trial.suggest_categorical(name, args[0])
    return out


def base_params(config: dict[str, Any], algo: str) -> dict[str, Any]:
    """The search-space point of ``config`` itself (parameters it cannot express left out),
    enqueued as a new study's first trial so that the search starts from the recipe."""
    hp = config.get("hyperparameters", {})
    kw = hp.get("policy_kwargs", {})
    have = dict(hp)
    if "net_arch" in kw and len(set(kw["net_arch"])) == 1:
        have["net_width"] = kw["net_arch"][0]
    if "log_std_init" in kw:
        have["log_std_init"] = kw["log_std_init"]
    filt = config.get("action_filter")
    have["cutoff_hz"] = None if not filt else float(filt["cutoff_hz"])
    out: dict[str, Any] = {}
    for name, (kind, *args) in SEARCH_SPACES[algo].items():
        if name not in have:
            continue
        v = have[name]
        if kind == "choice":
            if v in args[0]:
                out[name] = v
        elif isinstance(v, (int, float)):
            out[name] = min(max(float(v), args[0]), args[1])  # e.g. ent_coef 0 -> 1e-8
    return out


def to_config(base: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
    """The full run config of a point of the search space on top of ``base``."""
    p = dict(params)
    hp: dict[str, Any] = {}
    width = p.pop("net_width", None)
    log_std = p.pop("log_std_init", None)
    cutoff = p.pop("cutoff_hz", "keep")
    hp.update(p)
    kw = copy.deepcopy(base["hyperparameters"].get("policy_kwargs", {}))
    if width is not None:
        kw["net_arch"] = [int(width), int(width)]
    if log_std is not None:
        kw["log_std_init"] = float(log_std)
    hp["policy_kwargs"] = kw
    if "batch_size" in hp and "n_steps" in hp:  # PPO: a minibatch no larger than a rollout
        n = hp["n_steps"] * base.get("n_envs", 1)
        hp["batch_size"] = min(hp["batch_size"], n)
    cfg = merge(base, {"hyperparameters": hp})
    if cutoff != "keep":
        cfg["action_filter"] = None if cutoff is None else {"cutoff_hz": float(cutoff)}
    return cfg


def _storage(spec: RunSpec, storage: str | None, folder: Any,
             heartbeat_s: float = 30.0) -> Any:
    """The study's storage: the journal file in its folder by default; a database URL
    with a heartbeat, so that a trial whose worker died is marked failed and run again
    (by the next worker to ask) rather than left running forever."""
    import optuna

    if storage is not None:
        if "://" not in storage:
            return storage
        with warnings.catch_warnings():  # (the heartbeat is "experimental" in Optuna)
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.storages.RDBStorage(
                storage, heartbeat_interval=heartbeat_s, grace_period=3 * heartbeat_s,
                heartbeat_stale_trial_callback=getattr(
                    optuna.storages, "RetryHeartbeatStaleTrialCallback",
                    optuna.storages.RetryFailedTrialCallback)(max_retry=2))
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    folder.add(spec.out / "study.journal")  # written by Optuna: ours
    return JournalStorage(JournalFileBackend(str(spec.out / "study.journal")))


#: trial states that count as done (a pruned trial spent its budget too)
FINISHED = ("COMPLETE", "PRUNED")


def study_name_of(spec: RunSpec) -> str:
    """The default study name of a run spec: ``tendon-ALGO[-residual]``."""
    return f"tendon-{spec.algo}{'-residual' if spec.residual else ''}"


def optimize(spec: RunSpec, n_trials: int, n_jobs: int = 1, storage: str | None = None,
             study_name: str | None = None, sampler: str = "tpe",
             pruner: str = "median", write_best: bool = True, worker: int | None = None,
             heartbeat_s: float = 30.0) -> dict[str, Any]:
    """Run ``n_trials`` trials (``n_jobs`` at a time) of the study; write the best
    trial's config to ``OUT/best_config.yaml`` (``write_best``); return its cost and that
    path. ``OUT`` is the study's folder (:mod:`tendon_gym.agents.common.outdir`): a new or empty
    one, or the folder of a study run before, which goes on; several processes (the
    workers of :func:`tendon_gym.agents.learning.optimize.optimize_on_ray`) may share it.

    ``worker``: this process is that worker of several, and ``n_trials`` its share in
    all: the trials it finished before (it was killed and runs again) count. With a
    database storage a running trial sends a heartbeat every ``heartbeat_s``; one silent
    for 3 heartbeats (its process died) is marked failed and queued again."""
    from tendon_gym.agents.common.outdir import read_manifest, writing

    with writing(spec.out, "optimize", resume=read_manifest(spec.out) is not None) as folder:
        return _optimize(spec, n_trials, n_jobs, storage, study_name, sampler, pruner, folder,
                         write_best, worker, heartbeat_s)


def _optimize(spec: RunSpec, n_trials: int, n_jobs: int, storage: str | None,
              study_name: str | None, sampler: str, pruner: str, folder: Any,
              write_best: bool, worker: int | None, heartbeat_s: float) -> dict[str, Any]:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    name = study_name or study_name_of(spec)
    samplers = {"tpe": optuna.samplers.TPESampler(seed=spec.seed, n_startup_trials=5),
                "random": optuna.samplers.RandomSampler(seed=spec.seed)}
    evals = max(spec.decisions // spec.config.get("eval_freq", spec.decisions), 1)
    pruners = {"median": optuna.pruners.MedianPruner(n_startup_trials=3,
                                                     n_warmup_steps=spec.decisions // 3,
                                                     interval_steps=1),
               "none": optuna.pruners.NopPruner()}
    study = optuna.create_study(storage=_storage(spec, storage, folder, heartbeat_s),
                                study_name=name,
                                direction="minimize", sampler=samplers[sampler],
                                pruner=pruners[pruner], load_if_exists=True)

    def objective(trial: optuna.Trial) -> float:
        params = sample(trial, spec.algo)
        if worker is not None:
            trial.set_user_attr("worker", worker)
        trial_spec = copy.copy(spec)
        trial_spec.config = to_config(spec.config, params)
        trial_spec.out = spec.out / "trials" / f"trial_{trial.number:03d}"
        trial_spec.progress = False
        last: list[float] = []

        def report(step: int, cost: float) -> None:
            last.append(cost)
            trial.report(cost, step)
            if trial.should_prune():
                raise optuna.TrialPruned()

        train(trial_spec, on_eval=report)
        cost = last[-1] if last else math.inf
        if not math.isfinite(cost):
            raise optuna.TrialPruned()
        return cost

    if not study.trials:  # a new study starts from the recipe it searches around
        study.enqueue_trial(base_params(spec.config, spec.algo))
    done = sum(t.state.is_finished() for t in study.trials)
    if worker is not None:  # a worker run again goes on with what is left of its share
        n_trials -= sum(t.user_attrs.get("worker") == worker and t.state.name in FINISHED
                        for t in study.get_trials(deepcopy=False))
    if n_trials > 0:
        print(f"study {name!r}: {done} finished trials so far; running {n_trials} more "
              f"({evals} evaluations each)", flush=True)
        study.optimize(objective, n_trials=n_trials, n_jobs=n_jobs, gc_after_trial=True,
                       catch=(ValueError,), show_progress_bar=spec.progress)
    with warnings.catch_warnings():  # a dead worker's trial is not left running
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        optuna.storages.fail_stale_trials(study)
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if not complete:
        return {"cost": math.inf, "path": None, "params": {}}
    best = study.best_trial
    path = Path(spec.out) / "best_config.yaml"
    if write_best:
        cfg = to_config(spec.config, best.params)
        if spec.residual:
            cfg.update({"residual": True, "residual_scale": spec.residual_scale,
                        "sensing": spec.sensing})
        head = (f"# best of study {name!r} (trial {best.number}, cost {best.value:.1f} on "
                f"the model-selection seeds, {spec.decisions} decisions per trial)\n")
        atomic_write_bytes(path, (head + yaml.safe_dump(cfg, sort_keys=False)).encode())
    return {"cost": float(best.value), "path": path, "params": best.params}


# -- on Ray ------------------------------------------------------------------------------

def optimize_worker(spec: Any, n_trials: int, storage: str | None, study_name: str,
                    sampler: str, pruner: str, worker: int, heartbeat_s: float
                    ) -> dict[str, Any]:
    """Optuna worker ``worker`` of the study (a Ray task's body): its share of
    ``n_trials``, less what it finished before it was killed, if it was."""
    spec.progress = False
    best = optimize(spec, n_trials=n_trials, storage=storage, study_name=study_name,
                    sampler=sampler, pruner=pruner, write_best=False, worker=worker,
                    heartbeat_s=heartbeat_s)
    return {"pid": os.getpid(), "n_trials": n_trials, "best": best["cost"]}


def optimize_on_ray(spec: Any, n_trials: int, workers: int, storage: str | None,
                    study_name: str | None = None, sampler: str = "tpe",
                    pruner: str = "median", address: str | None = None, cpus: int = 1,
                    retries: int = 3, heartbeat_s: float = 30.0,
                    progress: bool = True) -> dict[str, Any]:
    """The Optuna search of ``spec`` as ``workers`` Ray tasks on one study in ``storage``
    (a database URL every worker reaches, e.g. ``postgresql://user@host/db``; None: the
    journal file in the study's folder, on storage every worker sees), ``n_trials`` in
    all split between them; each worker's sampler is seeded apart. A worker killed is
    run again (``retries``) for what is left of its share; with a database its trial
    that was running is marked failed after 3 silent heartbeats (``heartbeat_s``) and
    run again. Returns :func:`~tendon_gym.agents.learning.optimize.optimize`'s result for the
    whole study (its best config written to ``OUT/best_config.yaml``)."""
    import copy

    if workers <= 0 or n_trials <= 0:
        raise ValueError("workers and n_trials must be positive")
    spec = copy.copy(spec)
    spec.out = Path(os.path.abspath(Path(spec.out).expanduser()))
    name = study_name or study_name_of(spec)
    common = {"storage": storage, "study_name": name, "sampler": sampler, "pruner": pruner,
              "heartbeat_s": heartbeat_s}
    optimize(spec, n_trials=0, write_best=False, **common)  # the study, its first trial
    ray = connect(address)
    task = ray.remote(num_cpus=cpus, max_retries=retries)(optimize_worker)
    shares = [n_trials // workers + (i < n_trials % workers) for i in range(workers)]
    refs = []
    for i, share in enumerate(s for s in shares if s):
        w = copy.copy(spec)
        w.seed = spec.seed + 1000 * i  # each worker's sampler draws its own points
        w.threads = cpus
        refs.append(task.options(name=f"optuna {name} worker {i}").remote(
            w, share, storage, name, sampler, pruner, i, heartbeat_s))
    wait_all(ray, refs, lambda i: f"worker {i} done", progress)
    return optimize(spec, n_trials=0, **common)
