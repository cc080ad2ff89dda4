"""Building a run's SB3 model: new from its recipe, or from its checkpoint with the
run's whole state put back (resume); torch's threads and rl-zoo3's ``lin_`` schedules."""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.vec_env import VecEnv, VecNormalize
from tendon_gym.agents.learning import smoothness
from tendon_gym.agents.learning.checkpoints import (
    REPLAY_BUFFER,
    RUN_STATE,
    checkpoint_decisions,
    settle_checkpoint,
)
from tendon_gym.agents.learning.policies import _algo_class
from tendon_gym.agents.learning.recipes import RunSpec
from tendon_gym.agents.learning.saved import Unpickler, load_model

import tendon_gym  # noqa: F401  (registers the envs)


def set_threads(n: int) -> None:
    """Torch's intra-op threads (the default, 1, measured fastest here: docs/experiments)."""
    import torch

    torch.set_num_threads(int(n))


def schedules(hp: dict[str, Any]) -> dict[str, Any]:
    """rl-zoo3's notation: a value ``"lin_X"`` is a schedule falling linearly from X at the
    start of training to 0 at the end (SB3 calls it with the remaining progress 1 → 0)."""
    out = dict(hp)
    for k, v in hp.items():
        if isinstance(v, str) and v.startswith("lin_"):
            x = float(v[4:])
            out[k] = lambda progress, x=x: progress * x
    return out


def build_model(spec: RunSpec, venv: VecEnv, resume: bool) -> tuple[Any, int, bool]:
    """A new model, or the run's checkpoint with the run's whole state put back into it
    and ``venv`` (resume); (model, decisions done, whether the resume is exact: False
    for a checkpoint without the env stack's state, from an older version)."""
    cls = _algo_class(spec.algo)
    extra: dict[str, Any] = {}
    if (spec.config.get("smoothness") or spec.config.get("update_threads")
            or spec.config.get("update_precision")):
        cls = {"ppo": smoothness.SmoothPPO, "sac": smoothness.SmoothSAC}[spec.algo]
        extra = {"smoothness": spec.config.get("smoothness") or {},
                 "update_threads": spec.config.get("update_threads")}
        if spec.config.get("update_precision"):
            extra["update_precision"] = spec.config["update_precision"]
    ckpt = spec.out / "checkpoints" / "latest.zip"
    if not resume:
        model = cls("MlpPolicy", venv, seed=spec.seed, device="cpu", verbose=0,
                    tensorboard_log=str(spec.out / "tb"), **extra,
                    **schedules(spec.config["hyperparameters"]))
        return model, 0, True
    settle_checkpoint(spec.out)  # a checkpoint half written when a process was killed
    if not ckpt.exists():
        raise FileNotFoundError(f"--resume: no checkpoint at {ckpt}")
    # the config's hyperparameters (a resumed run may change them, e.g. the learning
    # rate of a fine-tune), not the checkpoint's; the network cannot change
    hp = {k: v for k, v in schedules(spec.config["hyperparameters"]).items()
          if k != "policy_kwargs"}
    model = load_model(cls, ckpt, env=venv, device="cpu", force_reset=False, custom_objects={
        **hp, **(smoothness.load_overrides(spec.algo) if extra else {})})
    for key, value in extra.items():  # the config's, also when a plain run resumes with them
        setattr(model, key, value)
    buffer = ckpt.with_name(REPLAY_BUFFER)
    if hasattr(model, "replay_buffer") and buffer.exists():
        # an off-policy run resumes with the transitions it had collected (without
        # them it would take gradient steps on a nearly empty buffer at once)
        model.load_replay_buffer(buffer)
    state = ckpt.with_name(RUN_STATE)
    exact = state.exists()
    if exact:
        from tendon_gym.agents.learning.resume import restore

        with open(state, "rb") as fh:
            restore(model, venv, Unpickler(fh).load())
    else:  # an older checkpoint: the normalisation only, the envs start afresh
        norm = ckpt.with_name("latest_vecnormalize.pkl")
        if isinstance(venv, VecNormalize) and norm.exists():
            saved = VecNormalize.load(str(norm), venv.venv)
            vars(venv).update({k: v for k, v in vars(saved).items() if k != "venv"})
        model._last_obs = None  # reset the envs at the start of learn()
    return model, int(checkpoint_decisions(spec.out) or 0), exact
