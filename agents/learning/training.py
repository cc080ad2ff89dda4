"""Training PPO/SAC (optionally residual on the paper's controller) on TendonArm envs:
:func:`train` runs a :class:`~tendon_gym.agents.learning.recipes.RunSpec` into its run
folder, with checkpoints, interrupts and resume."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path
from typing import Any

from tendon_gym.agents.common.io import (
    atomic_write_json,
    interrupt_now_or_later,
)
from tendon_gym.agents.learning.checkpoints import save_run
from tendon_gym.agents.learning.envs import make_train_env
from tendon_gym.agents.learning.models import build_model, set_threads
from tendon_gym.agents.learning.plots import plot_learning_curve
from tendon_gym.agents.learning.recipes import RunSpec
from tendon_gym.agents.learning.selection import EvalCheckpointCallback

import tendon_gym  # noqa: F401  (registers the envs)


class Interrupted(Exception):
    """Training stopped by SIGINT/SIGTERM. ``checkpoint``: the checkpoint it can resume
    from (None: stopped before the first one; the run folder then holds nothing worth
    keeping and was removed if the run had made it), at ``decisions``."""

    def __init__(self, checkpoint: Path | None, decisions: int) -> None:
        super().__init__(f"interrupted at {decisions} decisions; checkpoint {checkpoint}")
        self.checkpoint = checkpoint
        self.decisions = decisions


def run_folder(out: Path) -> Path:
    """``out`` as the user meant it: inside a Ray Tune trial, which runs in a folder of
    Ray's own, a relative path is relative to the working directory the trial started in
    (Ray's ``TUNE_ORIG_WORKING_DIR``), not to the trial's folder."""
    out = Path(out).expanduser()
    start = os.environ.get("TUNE_ORIG_WORKING_DIR")
    if start and not out.is_absolute() and Path.cwd() != Path(start):
        return Path(start) / out
    return out


def train(spec: RunSpec, resume: bool = False, on_eval: Any = None,
          overwrite: bool = False, tool: str = "train.py") -> Path:
    """Train (or resume) the run into ``spec.out``; returns the final model path.

    The folder is claimed as ``tool``'s (:mod:`tendon_gym.agents.common.outdir`: a new or empty
    folder; ``overwrite`` replaces what ``tool`` wrote there before; ``resume`` continues
    the run from its last checkpoint, bit for bit). The first SIGINT/SIGTERM stops at the
    next rollout start after a checkpoint, a second one at once (the last checkpoint
    kept); either raises :class:`Interrupted`. Interrupted before its first checkpoint, a
    run removes what it wrote (and the folder, if it made it)."""
    from tendon_gym.agents.common.outdir import writing

    set_threads(spec.threads)
    spec.out = run_folder(spec.out)
    if spec.whole_budget() != spec.decisions:  # SB3 trains whole rollouts: say so
        print(f"{spec.decisions} decisions are trained as {spec.whole_budget()}: whole "
              f"rollouts of {spec.chunk} ({spec.n_envs} envs)", file=sys.stderr)
    with writing(spec.out, tool, overwrite=overwrite, resume=resume) as folder:
        cb: EvalCheckpointCallback | None = None
        venv: Any = None
        stops = 0
        old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

        def stop(signum: int, frame: Any) -> None:
            nonlocal stops
            stops += 1
            if stops == 1 and cb is not None and cb.model is not None:
                print("\nstopping after this update, with a checkpoint (press Ctrl-C "
                      "again to stop at once, from the last checkpoint)", file=sys.stderr,
                      flush=True)
                cb.request_stop()
            else:
                interrupt_now_or_later()  # not in the middle of writing a model file

        try:  # both explicitly: a process started in the background of a script inherits
            # SIGINT ignored, and Python then installs no KeyboardInterrupt handler of its own
            for s in old:
                signal.signal(s, stop)
        except ValueError:  # not the main thread (e.g. an Optuna worker): no handlers
            old.clear()
        try:
            atomic_write_json(spec.out / "run.json", spec.meta())
            venv = make_train_env(spec)
            model, done, exact = build_model(spec, venv, resume)
            if resume and not exact:
                print(f"resuming {spec.out} from a checkpoint without the envs' state (an "
                      "older version's): the envs start new episodes and the generators "
                      "restart, so this is not the run it continues, bit for bit",
                      file=sys.stderr)
            cfg = spec.config
            cb = EvalCheckpointCallback(spec, cfg.get("eval_freq", 50_000),
                                        cfg.get("eval_episodes", 32),
                                        cfg.get("checkpoint_freq", 100_000),
                                        cfg.get("checkpoint_minutes", 5.0), on_eval=on_eval)
            if resume:
                cb.last_checkpoint_at = done
            remaining = max(spec.decisions - done, 0)
            if remaining > 0:
                model.learn(total_timesteps=remaining, callback=cb,
                            progress_bar=spec.progress, reset_num_timesteps=not resume,
                            tb_log_name=spec.algo)
            if cb._stop:  # asked during the last rollout: no rollout start came to stop at
                cb.checkpoint()
                raise KeyboardInterrupt
        except KeyboardInterrupt:
            kept = cb.last_checkpoint_at if cb is not None else None
            if venv is not None:
                venv.close()
            folder.adopt(spec.out / "tb")
            if kept is None and not resume:
                folder.discard()
                raise Interrupted(None, 0) from None
            raise Interrupted(spec.out / "checkpoints" / "latest.zip", int(kept or 0)) from None
        finally:
            for s, h in old.items():
                signal.signal(s, h)
        if cb._stop:  # asked between the end of learning and the handlers' restoring
            venv.close()
            folder.adopt(spec.out / "tb")
            raise Interrupted(cb.checkpoint(), int(model.num_timesteps))
        if remaining == 0:
            cb.init_callback(model)
        cb.num_timesteps = model.num_timesteps
        if cb.last_eval_at != model.num_timesteps:
            cb.record_eval()
        cb.checkpoint()
        final = spec.out / "model.zip"
        save_run(model, venv, final)
        plot_learning_curve(spec.out / "learning_curve.csv", spec.out / "learning_curve.png",
                            title=f"{spec.algo.upper()}{' residual' if spec.residual else ''} "
                            f"on {spec.env_id}")
        venv.close()
        cb.eval_env.close()
        folder.adopt(spec.out / "tb")
        return final
