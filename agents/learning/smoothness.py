"""Smoothness regularisation of the policy's mean action (config key ``smoothness``),
after CAPS (Mysore et al., "Regularizing action policies for smooth control with
reinforcement learning", ICRA 2021).

The learned voltages chatter: half of it is the network amplifying sensor noise (with
ideal sensors PPO's action rate halves, docs/experiments.md §14), the rest is how it
tracks. Penalising the action change in the *reward* (``rate_shaping``) charges the
exploration noise too and stops PPO from learning (§13). These terms act on the policy's
deterministic (mean) action inside the policy loss instead, so exploration is untouched:

- temporal: ``temporal`` × mean over motors of |μ(o_{t+1}) − μ(o_t)| for consecutive
  observations of one episode (the issue's ``action_rate`` of the raw network output);
- spatial: ``spatial`` × mean |μ(o) − μ(o + σ ε)|, ε ~ N(0, 1) in the normalised
  observation (``sigma`` in running standard deviations): the network's gain on noise.

μ is clamped to the action bounds (a saturated output does not move the voltage). The
weights are per unit of normalised action, beside PPO's clipped surrogate (computed on
normalised advantages) or SAC's actor loss. :class:`SmoothPPO` and :class:`SmoothSAC`
are SB3's PPO and SAC with the term added to the policy/actor loss of every gradient step;
their training loops are SB3 2.x's ``train`` with that one addition. A saved model loads
with plain ``PPO.load`` / ``SAC.load`` (the policy is the standard ``MlpPolicy``).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import torch as th
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.utils import explained_variance, polyak_update
from tendon_gym.agents.learning.threads import updating
from torch.nn import functional as F

#: the keys of the ``smoothness`` config mapping
KEYS = ("temporal", "spatial", "sigma")


def validate(value: Any) -> None:
    """Raise ``ValueError`` naming the field if ``value`` is not null or a mapping of
    :data:`KEYS` to numbers >= 0 (``sigma`` > 0 when ``spatial`` > 0)."""
    if value is None:
        return
    if not isinstance(value, dict) or not set(value) <= set(KEYS):
        raise ValueError(f"config key 'smoothness' must be null or a mapping with keys "
                         f"from {KEYS}, got {value!r}")
    for k, v in value.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0:
            raise ValueError(f"smoothness.{k} must be a number >= 0, got {v!r}")
    if value.get("spatial", 0) > 0 and not value.get("sigma", 0) > 0:
        raise ValueError("smoothness.sigma must be > 0 when smoothness.spatial > 0")


class Smoothness:
    """The two penalties on a mean-action function ``mu`` (tensor → tensor in [-1, 1])."""

    def __init__(self, temporal: float = 0.0, spatial: float = 0.0, sigma: float = 0.0
                 ) -> None:
        self.temporal, self.spatial, self.sigma = float(temporal), float(spatial), float(sigma)

    def loss(self, mu: Any, obs: th.Tensor, next_obs: th.Tensor | None = None,
             valid: th.Tensor | None = None, mu_obs: th.Tensor | None = None) -> th.Tensor:
        """The penalty on a batch; ``next_obs``/``valid``: each row's successor and whether
        it is one (the pair lies in one episode); ``mu_obs``: ``mu(obs)`` if the caller
        has it already (then ``mu`` runs on the other rows only)."""
        parts = [] if mu_obs is not None else [obs]
        temporal = self.temporal > 0 and next_obs is not None and valid is not None
        if temporal:
            parts.append(next_obs)
        if self.spatial > 0:
            parts.append(obs + self.sigma * th.randn_like(obs))
        if not parts:
            return obs.new_zeros(())
        acts = list(th.clamp(mu(th.cat(parts)), -1.0, 1.0).split(len(obs)))  # one pass
        if mu_obs is not None:
            acts.insert(0, th.clamp(mu_obs, -1.0, 1.0))
        out = acts[0].new_zeros(())
        if temporal:
            diff = (acts[1] - acts[0]).abs().mean(dim=1)
            w = valid.float()  # type: ignore[union-attr]
            out = out + self.temporal * (diff * w).sum() / w.sum().clamp(min=1.0)
        if self.spatial > 0:
            out = out + self.spatial * (acts[-1] - acts[0]).abs().mean()
        return out

    @property
    def active(self) -> bool:
        return self.temporal > 0 or self.spatial > 0


class SmoothRolloutSamples(NamedTuple):
    """PPO's minibatch with each row's successor observation."""

    observations: th.Tensor
    actions: th.Tensor
    old_values: th.Tensor
    old_log_prob: th.Tensor
    advantages: th.Tensor
    returns: th.Tensor
    next_observations: th.Tensor
    next_valid: th.Tensor


class SmoothRolloutBuffer(RolloutBuffer):
    """A rollout buffer whose minibatches carry each observation's successor in the same
    env (``next_valid`` false at the last step of the rollout and where an episode
    starts)."""

    def get(self, batch_size: int | None = None) -> Any:
        if not self.generator_ready:
            # flattened like the other arrays: row env * buffer_size + t
            starts = self.swap_and_flatten(self.episode_starts).reshape(-1)
            t = np.arange(starts.size) % self.buffer_size
            nxt = np.minimum(np.arange(starts.size) + 1, starts.size - 1)
            self._next = nxt
            self._next_valid = (t < self.buffer_size - 1) & (starts[nxt] == 0)
        yield from super().get(batch_size)

    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> SmoothRolloutSamples:
        base = super()._get_samples(batch_inds, env)
        nxt = self._next[batch_inds]
        return SmoothRolloutSamples(*base, self.to_torch(self.observations[nxt]),
                                    self.to_torch(self._next_valid[batch_inds]))


class SmoothPPO(PPO):
    """PPO with the :class:`Smoothness` penalty on the mean action in its loss
    (``smoothness``: the config mapping). ``update_precision="bf16"``: in the update, the
    hidden layers' products run in bfloat16 (torch's CPU autocast), the output layers,
    the distribution and the losses in float32; collection and evaluation stay float32."""

    def __init__(self, *args: Any, smoothness: dict[str, float] | None = None,
                 update_threads: int | None = None, update_precision: str | None = None,
                 **kwargs: Any) -> None:
        kwargs.setdefault("rollout_buffer_class", SmoothRolloutBuffer)
        self.smoothness = dict(smoothness or {})
        self.update_threads = update_threads
        self.update_precision = update_precision
        super().__init__(*args, **kwargs)

    def _autocast(self) -> Any:
        """The update's precision: bfloat16 autocast for ``update_precision="bf16"``."""
        return th.autocast("cpu", dtype=th.bfloat16,
                           enabled=getattr(self, "update_precision", None) == "bf16")

    def _latents(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """The actor's and critic's last hidden layers (float32), in the update's precision."""
        p = self.policy
        with self._autocast():
            features = p.extract_features(obs)
            if p.share_features_extractor:
                latent_pi, latent_vf = p.mlp_extractor(features)
            else:
                latent_pi = p.mlp_extractor.forward_actor(features[0])
                latent_vf = p.mlp_extractor.forward_critic(features[1])
        return latent_pi.float(), latent_vf.float()

    def _mean_action(self, obs: th.Tensor) -> th.Tensor:
        """μ(obs), the actor alone (the smoothness term's pass on the successors)."""
        p = self.policy
        with self._autocast():
            # as SB3's get_distribution: the actor's own features extractor
            latent_pi = p.mlp_extractor.forward_actor(
                BasePolicy.extract_features(p, obs, p.pi_features_extractor))
        return p.action_net(latent_pi.float())

    def _evaluate(self, obs: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, ...]:
        """SB3's ``evaluate_actions`` (values, log-probabilities, entropy) and the mean
        action of the same forward pass (the smoothness term's μ(o_t))."""
        p = self.policy
        latent_pi, latent_vf = self._latents(obs)
        dist = p._get_action_dist_from_latent(latent_pi)
        return (p.value_net(latent_vf), dist.log_prob(actions), dist.entropy(),
                dist.distribution.mean)

    def train(self) -> None:
        with updating(getattr(self, "update_threads", None)):
            self._train()

    def _train(self) -> None:  # SB3 2.x PPO.train plus the smoothness term
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = (None if self.clip_range_vf is None else
                         self.clip_range_vf(self._current_progress_remaining))  # type: ignore[operator]
        smooth = Smoothness(**self.smoothness)
        logs: dict[str, list[float]] = {k: [] for k in
                                        ("entropy_loss", "policy_gradient_loss", "value_loss",
                                         "clip_fraction", "smoothness_loss")}
        continue_training = True
        for _epoch in range(self.n_epochs):
            approx_kl_divs = []
            for data in self.rollout_buffer.get(self.batch_size):
                values, log_prob, entropy, mean = self._evaluate(data.observations,
                                                                 data.actions)
                values = values.flatten()
                adv = data.advantages
                if self.normalize_advantage and len(adv) > 1:
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                ratio = th.exp(log_prob - data.old_log_prob)
                policy_loss = -th.min(adv * ratio, adv * th.clamp(ratio, 1 - clip_range,
                                                                    1 + clip_range)).mean()
                values_pred = values if clip_range_vf is None else data.old_values + th.clamp(
                    values - data.old_values, -clip_range_vf, clip_range_vf)
                value_loss = F.mse_loss(data.returns, values_pred)
                entropy_loss = -th.mean(-log_prob) if entropy is None else -th.mean(entropy)
                smooth_loss = (smooth.loss(self._mean_action, data.observations,
                                           data.next_observations, data.next_valid, mean)
                               if smooth.active else th.zeros(()))
                loss = (policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss
                        + smooth_loss)
                logs["policy_gradient_loss"].append(policy_loss.item())
                logs["value_loss"].append(value_loss.item())
                logs["entropy_loss"].append(entropy_loss.item())
                logs["smoothness_loss"].append(smooth_loss.item())
                logs["clip_fraction"].append(
                    th.mean((th.abs(ratio - 1) > clip_range).float()).item())
                with th.no_grad():
                    log_ratio = log_prob - data.old_log_prob
                    approx_kl_divs.append(
                        th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy())
                if self.target_kl is not None and approx_kl_divs[-1] > 1.5 * self.target_kl:
                    continue_training = False
                    break
                self.policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
                self.policy.optimizer.step()
            self._n_updates += 1
            if not continue_training:
                break
        for k, v in logs.items():
            self.logger.record(f"train/{k}", float(np.mean(v)) if v else float("nan"))
        self.logger.record("train/approx_kl", float(np.mean(approx_kl_divs)))
        self.logger.record("train/explained_variance", explained_variance(
            self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten()))
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")


def load_overrides(algo: str) -> dict[str, Any]:
    """``custom_objects`` for loading a checkpoint (perhaps of a plain run) to resume it
    with the smoothness term: PPO needs the rollout buffer with successors."""
    return {"rollout_buffer_class": SmoothRolloutBuffer} if algo == "ppo" else {}


class SmoothSAC(SAC):
    """SAC with the :class:`Smoothness` penalty on the deterministic action in its actor
    loss. The successor of a replayed transition is the next stored observation of the
    same env (the n-step buffer's ``next_observations`` lie n steps ahead)."""

    def __init__(self, *args: Any, smoothness: dict[str, float] | None = None,
                 update_threads: int | None = None, **kwargs: Any) -> None:
        self.smoothness = dict(smoothness or {})
        self.update_threads = update_threads
        super().__init__(*args, **kwargs)

    def _successors(self, batch_size: int) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Normalised observations of ``batch_size`` stored steps, their successors, and
        whether each successor is one (same episode, already stored)."""
        buf = self.replay_buffer
        assert buf is not None
        hi = buf.buffer_size if buf.full else buf.pos
        # torch's generator, which SB3 seeds with the run's seed
        t = th.randint(0, hi, (batch_size,)).numpy()
        env = th.randint(0, buf.n_envs, (batch_size,)).numpy()
        nxt = (t + 1) % buf.buffer_size
        valid = (buf.dones[t, env] == 0) & (nxt != buf.pos)
        norm = self._vec_normalize_env

        def obs(i: np.ndarray) -> th.Tensor:
            o = buf.observations[i, env]
            return buf.to_torch(norm.normalize_obs(o) if norm is not None else o)

        return obs(t), obs(nxt), buf.to_torch(valid)

    def _mean_action(self, obs: th.Tensor) -> th.Tensor:
        return self.actor(obs, deterministic=True)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        with updating(getattr(self, "update_threads", None)):
            self._train(gradient_steps, batch_size)

    def _train(self, gradient_steps: int, batch_size: int) -> None:
        # SB3 2.x SAC.train plus the smoothness term
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers.append(self.ent_coef_optimizer)
        self._update_learning_rate(optimizers)
        smooth = Smoothness(**self.smoothness)
        logs: dict[str, list[float]] = {k: [] for k in
                                        ("ent_coef", "actor_loss", "critic_loss",
                                         "ent_coef_loss", "smoothness_loss")}
        for step in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            discounts = data.discounts if data.discounts is not None else self.gamma
            if self.use_sde:
                self.actor.reset_noise()
            actions_pi, log_prob = self.actor.action_log_prob(data.observations)
            log_prob = log_prob.reshape(-1, 1)
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                ent_coef = th.exp(self.log_ent_coef.detach())
                ent_coef_loss = -(self.log_ent_coef
                                  * (log_prob + self.target_entropy).detach()).mean()
                logs["ent_coef_loss"].append(ent_coef_loss.item())
                self.ent_coef_optimizer.zero_grad()
                ent_coef_loss.backward()
                self.ent_coef_optimizer.step()
            else:
                ent_coef = self.ent_coef_tensor
            logs["ent_coef"].append(ent_coef.item())
            with th.no_grad():
                next_actions, next_log_prob = self.actor.action_log_prob(data.next_observations)
                next_q = th.cat(self.critic_target(data.next_observations, next_actions), dim=1)
                next_q = th.min(next_q, dim=1, keepdim=True)[0] \
                    - ent_coef * next_log_prob.reshape(-1, 1)
                target_q = data.rewards + (1 - data.dones) * discounts * next_q
            current_q = self.critic(data.observations, data.actions)
            critic_loss = 0.5 * sum(F.mse_loss(q, target_q) for q in current_q)
            logs["critic_loss"].append(critic_loss.item())  # type: ignore[union-attr]
            self.critic.optimizer.zero_grad()
            critic_loss.backward()  # type: ignore[union-attr]
            self.critic.optimizer.step()
            q_pi = th.min(th.cat(self.critic(data.observations, actions_pi), dim=1), dim=1,
                          keepdim=True)[0]
            smooth_loss = (smooth.loss(self._mean_action, *self._successors(batch_size))
                           if smooth.active else th.zeros(()))
            actor_loss = (ent_coef * log_prob - q_pi).mean() + smooth_loss
            logs["actor_loss"].append(actor_loss.item())
            logs["smoothness_loss"].append(smooth_loss.item())
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()
            if step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        for k, v in logs.items():
            if v:
                self.logger.record(f"train/{k}", float(np.mean(v)))
