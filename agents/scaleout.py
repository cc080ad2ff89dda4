"""Scale-out on Ray: trainings, Optuna workers and evaluations as Ray tasks.

``address``: ``None`` or ``"local"`` starts a Ray on this machine (one worker per core
unless ``cpus`` says otherwise); ``"auto"`` joins the Ray already running here; any other
value is a cluster's address (``ray://host:10001``, ``host:6379``). Each training or
Optuna worker takes ``cpus`` CPUs of Ray's (and as many torch threads), so Ray runs as
many at a time as the cluster has cores.

Run folders are paths the driver resolves (a relative ``out`` is relative to the
driver's working directory, not to a worker's): on a cluster they must be on storage
every node sees (NFS, a mounted bucket) or, with ``sync=True``, each training runs in a
folder of its node's own and the driver receives its files at the end. The tasks import
this package, so every node needs it installed (the same version), with the recipe and
model files they name.

A training killed with its worker (the process, the node) is retried up to ``retries``
times; the retry resumes from the run's last checkpoint, bit for bit, so at most the
work since that checkpoint is lost (``checkpoint_minutes`` and ``checkpoint_freq`` bound
it). A run killed before its first checkpoint starts again.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tendon_gym.agents.common.cluster import connect, wait_all

# -- trainings -------------------------------------------------------------------------

def run_name(recipe: str, seed: int) -> str:
    """``NAME_sSEED``: the run folder's name of a recipe (a name or a YAML file's path)."""
    return f"{Path(recipe).stem}_s{seed}"


def train_run(args: list[str], out: str, node_local: bool = False) -> dict[str, Any]:
    """One training (``train.py`` ARGS ``--out OUT``) as a Ray task's body: it resumes
    ``out`` if a checkpoint is there (a retry after its worker was killed), starts afresh
    over what an earlier attempt wrote if none is, else starts. Returns what happened;
    with ``node_local`` the run folder's files too (``files``, a tar.gz)."""
    from tendon_gym.agents.common.outdir import read_manifest
    from tendon_gym.agents.learning.checkpoints import checkpoint_decisions
    from tendon_gym.agents.learning.cli import main

    folder = Path(out)
    have = checkpoint_decisions(folder) if folder.is_dir() else None
    if have is not None:
        argv = [*args, "--resume", out]
    elif read_manifest(folder) is not None:  # an attempt killed before its checkpoint
        argv = [*args, "--out", out, "--overwrite"]
    else:
        argv = [*args, "--out", out]
    t0 = time.perf_counter()
    code = main(argv)
    if code != 0:
        raise RuntimeError(f"train.py {' '.join(argv)} exited with {code}")
    result = {"out": out, "resumed_from": have, "seconds": time.perf_counter() - t0,
              "pid": os.getpid()}
    if node_local:
        from tendon_gym.agents.common.outdir import pack

        result["files"] = pack(folder)
    return result


def _node_local(out: Path) -> str:
    """The folder on a worker's node that a ``sync`` run trains in."""
    import hashlib

    tag = hashlib.sha1(str(out).encode()).hexdigest()[:10]
    return str(Path(tempfile.gettempdir()) / "tendon-gym-runs" / f"{out.name}-{tag}")


def train_runs(recipes: Sequence[str], seeds: Sequence[int], out: Path,
               address: str | None = None, cpus: int = 1, retries: int = 3,
               extra: Sequence[str] = (), overwrite: bool = False, resume: bool = False,
               sync: bool = False, progress: bool = True,
               total_cpus: int | None = None) -> list[dict[str, Any]]:
    """Every recipe × seed trained as a Ray task into ``out/NAME_sSEED``
    (:func:`run_name`), ``cpus`` CPUs each; ``extra``: more ``train.py`` arguments for
    every run (``--decisions 200000``). Folders are checked first (the rules of
    :mod:`tendon_gym.agents.common.outdir`): a folder that exists is refused unless
    ``overwrite`` (what train.py wrote there is removed first) or ``resume`` (a run with
    a checkpoint goes on from it). Returns each run's :func:`train_run` result."""
    from tendon_gym.agents.common.outdir import OutputError, check, read_manifest, remove_written

    out = Path(os.path.abspath(Path(out).expanduser()))
    jobs = [(r, s, out / run_name(r, s)) for r in recipes for s in seeds]
    for _, _, folder in jobs:
        check(folder, "train.py", overwrite=overwrite, resume=resume)
        if resume and folder.is_dir() and any(folder.iterdir()) and \
                read_manifest(folder) is None:
            raise OutputError(f"{folder} holds files no run of train.py wrote")
    for _, _, folder in jobs:
        if overwrite and not resume:
            remove_written(folder)
    ray = connect(address, total_cpus)
    task = ray.remote(num_cpus=cpus, max_retries=retries)(train_run)
    refs = []
    for recipe, seed, folder in jobs:
        args = ["--config", recipe, "--seed", str(seed), "--no-progress",
                "--threads", str(cpus), *extra]
        where = _node_local(folder) if sync else str(folder)
        refs.append(task.options(name=f"train {folder.name}").remote(args, where, sync))
    results = wait_all(ray, refs, lambda i: f"trained {jobs[i][2].name}", progress)
    if sync:
        from tendon_gym.agents.common.outdir import unpack

        for (_, _, folder), res in zip(jobs, results, strict=True):
            unpack(res.pop("files"), folder, "train.py")
            res["out"] = str(folder)
    return results


# -- command line --------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tendon-gym-scaleout", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="""Train every recipe x seed as Ray tasks, each run into OUT/RECIPE_sSEED
(what `make models RAY=local` does).

Examples:
  %(prog)s --recipe ppo_residual --seed 0 --seed 1 --seed 2 --out runs/models
  %(prog)s --address ray://head:10001 --recipe ppo_residual --seed 0 \\
      --out /shared/runs -- --decisions 2000000

Without --address a Ray starts on this machine (a worker per core). On a cluster OUT
must be storage every node sees, or give --sync. A training whose worker is killed is
retried (--retries) and resumes from its last checkpoint, bit for bit. The Optuna
search on Ray: train.py --optimize --ray; comparisons: evaluate.py --ray.""")
    p.add_argument("--recipe", action="append", required=True,
                   help="a recipe name (agents/configs) or YAML file; repeat for several")
    p.add_argument("--seed", type=int, action="append", required=True,
                   help="a training seed; repeat for several")
    p.add_argument("--out", type=Path, required=True,
                   help="the results directory: each run goes to OUT/RECIPE_sSEED")
    p.add_argument("--address", default=None,
                   help="Ray: 'local' (default: start one here), 'auto' (the one running "
                        "here) or a cluster's address (ray://host:10001)")
    p.add_argument("--cpus", type=int, default=1, help="CPUs (torch threads) per training")
    p.add_argument("--num-cpus", type=int, default=None,
                   help="CPUs of a local Ray (default: every core)")
    p.add_argument("--retries", type=int, default=3,
                   help="times a training killed with its worker is retried (resuming)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace runs train.py wrote there before (only their files)")
    p.add_argument("--resume", action="store_true",
                   help="continue the runs that have a checkpoint; start the others")
    p.add_argument("--sync", action="store_true",
                   help="no shared storage: train in each node's own folder and copy the "
                        "finished runs to OUT")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("train_args", nargs=argparse.REMAINDER,
                   help="after --: more train.py arguments for every run (a --config "
                        "here is merged on the recipe)")
    return p


def main(argv: list[str] | None = None) -> int:
    from tendon_gym.agents.common.outdir import OutputError

    parser = build_parser()
    args = parser.parse_args(argv)
    extra = [a for a in args.train_args if a != "--"]
    if args.cpus <= 0 or args.retries < 0:
        parser.error("--cpus must be positive and --retries at least 0")
    for flag in ("--out", "--resume", "--seed", "--optimize"):
        if flag in extra:
            parser.error(f"{flag} is this command's to set, not train.py's")
    t0 = time.perf_counter()
    try:
        results = train_runs(args.recipe, args.seed, args.out, address=args.address,
                             cpus=args.cpus, retries=args.retries, extra=extra,
                             overwrite=args.overwrite, resume=args.resume, sync=args.sync,
                             progress=not args.no_progress and sys.stderr.isatty(),
                             total_cpus=args.num_cpus)
    except OutputError as e:
        parser.error(f"--out: {e}")
    except KeyboardInterrupt:
        print(f"\ninterrupted: each run keeps its last checkpoint in {args.out}; continue "
              "with the same command and --resume", file=sys.stderr)
        return 130
    for r in results:
        how = f" (resumed from {r['resumed_from']} decisions)" if r["resumed_from"] else ""
        print(f"{r['out']}: {r['seconds'] / 60:.1f} min{how}")
    print(f"{len(results)} runs in {(time.perf_counter() - t0) / 60:.1f} min")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
