"""The privileged bound: sampling MPC (cross-entropy method) on the batched simulator.

Every ``replan`` control steps (default 5: 10 ms) the planner reads the true state of
the env it controls (:meth:`get_state`), copies it into ``samples`` rows of its own
:class:`~tendon_gym.vector.TendonArmVectorEnv` and rolls candidate futures out for
``horizon`` steps, all rows at once. A candidate is a sequence of corrections added to
the LQR's feedback (:mod:`tendon_gym.agents.controllers.lqr`, on the true state, without
the integral state), piecewise linear between knots ``knot`` steps apart, so every
rollout is closed loop and the zero correction is the LQR itself. Each rollout is scored
by the env's own cost (``info["cost"]`` summed, the terminal charge of a termination
included) plus the LQR's cost-to-go of the final state. The cross-entropy method refits
a Gaussian over the knots to the ``elites`` best candidates for ``iterations`` rounds;
the best candidate's corrections are applied until the next plan, which starts from the
rest of it (warm start).

What it knows: the plant and its state exactly (privileged, not available to a
deployed controller), the task's rule and, by default, the reference's future. Each
plan's rollouts share one fresh random stream (common random numbers), not the env's
own, so they do not see the coming sensor noise or disturbances. What it knows of the
reference ahead (``preview``):

- ``task`` (default): the task's schedule over the whole horizon, on every task (a step
  is foreseen; on moves the schedule is drawn ahead, so this is a preview of the
  horizon). This is the bound the results tables compare with: it costs less than every
  policy and controller on every task (docs/results.md);
- ``auto``: what the env's observation shows. With the env's preview on
  (``TaskParams.preview_points``), the task's schedule over the preview horizon (the
  plan's horizon is cut to it); without it, the current reference held on step, random
  steps and moves (the planner does not know when the next change comes), the task's
  rule on sine and chirp (which a policy can learn from the reference and its rate);
- ``hold``: the current reference held, on every task.

``hold_gain`` k < 1 plans for k × the reference (held references, or the moves
schedule) and has the executed LQR track k × the reference too: a planner that holds
targets short. Not real time on this hardware (see the docs for the measured time per
episode).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from tendon_gym.agents.common.rollout import as_rows
from tendon_gym.agents.controllers.baseline import _config_of
from tendon_gym.agents.controllers.lqr import LQRController, LQRSettings, true_state

from tendon_gym.core.layout import N_OBS, O_REF, O_REF_RATE
from tendon_gym.core.params import INT_NONNEG, INT_POS, NONNEG, _f, _Validated

PREVIEWS = ("auto", "task", "hold")
#: tasks whose reference, without a preview, is held in the rollouts under "auto"
_HELD_TASKS = ("step", "random_steps", "moves")


@dataclass(frozen=True)
class MPCSettings(_Validated):
    """Planner settings, with units."""

    horizon: int = _f(50, "steps", "0.1 s: about a settling time of the LQR's step", INT_POS)
    knot: int = _f(5, "steps", "10 ms between knots of the correction", INT_POS)
    samples: int = _f(128, "-", "rollouts per iteration (rows of the planner's vector env)",
                      INT_POS)
    iterations: int = _f(3, "-", "cross-entropy rounds per plan", INT_POS)
    elites: int = _f(16, "-", "best rollouts the Gaussian is refitted to", INT_POS)
    noise: float = _f(0.15, "-", "initial std of a knot (normalised action)")
    min_noise: float = _f(0.02, "-", "floor of the refitted std", NONNEG)
    replan: int = _f(5, "steps", "control steps between plans (10 ms: the learned "
                     "policies' decision period)", INT_POS)
    preview: str = _f("task", "-", "task: the task's schedule ahead (the bound); auto: what "
                      "the env's observation previews (else held on step, random steps, "
                      "moves); hold: the current reference", None)
    seed: int = _f(0, "-", "the planner's generator", INT_NONNEG)
    hold_gain: float = _f(1.0, "-", "plan for and track this fraction of the reference "
                          "(held references and moves): below 1 the planner holds targets "
                          "short, towards 0", NONNEG)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.preview not in PREVIEWS:
            raise ValueError(f"MPCSettings.preview must be one of {PREVIEWS}, "
                             f"got {self.preview!r}")
        if self.elites > self.samples:
            raise ValueError("MPCSettings.elites must not exceed MPCSettings.samples")
        if self.replan > self.horizon:
            raise ValueError("MPCSettings.replan must not exceed MPCSettings.horizon")



class MPCPolicy:
    """The planner as a policy with SB3's ``predict``, bound to the env it controls
    (a single TendonArm env, wrapped or not, or a TendonArm vector env: its rows are
    planned one after another)."""

    def __init__(self, env: Any, settings: MPCSettings | None = None,
                 lqr: LQRSettings | None = None) -> None:
        from tendon_gym.vector import TendonArmVectorEnv

        self.s = s = settings or MPCSettings()
        self.env = getattr(env, "unwrapped", env)
        if not hasattr(self.env, "get_state"):
            raise ValueError("MPCPolicy needs a TendonArm env (with get_state)")
        cfg = _config_of(env)
        self.config = cfg
        var = self.env.variation
        self.sim = TendonArmVectorEnv(num_envs=s.samples, configs=[cfg] * s.samples,
                                      max_episode_steps=2**40, config=cfg,
                                      action_delay=var.action_delay,
                                      obs_delay=var.obs_delay, num_threads=1)
        # no integral state: a rollout could not carry the real controller's integral
        lqr = lqr or LQRSettings(w_integral=0.0)
        self.lqr_sim = LQRController(self.sim, state="true", settings=lqr)
        self.lqr_env = LQRController(self.env, state="true", settings=lqr)
        tk = cfg.task
        if s.preview == "auto" and tk.preview_points:
            mode, horizon = "task", min(s.horizon, max(1, round(tk.preview_horizon
                                                                / cfg.sim.dt)))
        elif s.preview == "auto":
            mode, horizon = ("hold" if tk.kind in _HELD_TASKS else "task"), s.horizon
        else:
            mode, horizon = s.preview, s.horizon
        self.hold = mode == "hold"
        self.horizon = horizon
        if s.hold_gain != 1.0 and not (self.hold or tk.kind == "moves"):
            raise ValueError("MPCSettings.hold_gain needs held references or the moves task")
        self.scaled = s.hold_gain != 1.0 and not self.hold  # (moves followed)
        n_knots = -(-horizon // s.knot) + 1
        t = np.arange(horizon) / s.knot  # knot coordinate of each step
        lo = np.minimum(t.astype(int), n_knots - 2)
        frac = t - lo
        self.interp = np.zeros((horizon, n_knots))  # (H, K): knots → per-step correction
        self.interp[np.arange(horizon), lo] = 1.0 - frac
        self.interp[np.arange(horizon), lo + 1] = frac
        self.n_knots = n_knots
        self.rng = np.random.default_rng(s.seed)
        self._plans: np.ndarray | None = None  # (rows, H, 2) corrections, from now on
        self._age = 0
        self.plan_seconds = 0.0  # wall time spent planning (for the README's figure)

    def reset(self) -> None:
        self._plans = None
        self.lqr_env.reset()

    # ------------------------------------------------------------------ planning
    def _fit_knots(self, seq: np.ndarray) -> np.ndarray:
        """Knots (K, 2) whose interpolation is closest to a per-step sequence (H, 2)."""
        return np.linalg.lstsq(self.interp, seq, rcond=None)[0]

    def _rollout(self, snap: Any, corr: np.ndarray) -> np.ndarray:
        """Cost (samples,) of rolling corrections ``corr`` (samples, H, 2) out from
        ``snap`` (one row, broadcast)."""
        sim = self.sim
        obs = sim.set_state(snap)
        cost = np.zeros(self.s.samples)
        alive = np.ones(self.s.samples, dtype=bool)
        for k in range(self.horizon):
            a = self.lqr_sim.predict(obs)[0] + corr[:, k]
            obs, _, term, _, info = sim.step(np.clip(a, -1.0, 1.0))
            cost += np.where(alive, info["cost"], 0.0)
            alive &= ~term
        tail = self.lqr_sim.cost_to_go(obs.astype(np.float64), true_state(sim.state))
        return cost + np.where(alive, tail, 0.0)

    def _plan(self, snap: Any, warm: np.ndarray) -> np.ndarray:
        """The best correction sequence (H, 2) from one row's snapshot."""
        s = self.s
        snap = snap.with_rng(np.full(1, self.rng.integers(1, 2**63), dtype=np.uint64))
        if self.hold:
            snap = snap.with_held_reference(s.hold_gain)
        elif self.scaled:
            snap = snap.with_scaled_moves(s.hold_gain)
        mean = self._fit_knots(warm)
        std = np.full_like(mean, s.noise)
        best_seq, best_cost = warm, np.inf
        for _ in range(s.iterations):
            knots = mean + std * self.rng.standard_normal((s.samples, *mean.shape))
            knots[0] = mean  # the current plan itself
            knots[1] = 0.0  # the LQR alone
            corr = np.einsum("hk,nkc->nhc", self.interp, knots)
            cost = self._rollout(snap, corr)
            order = np.argsort(cost)
            if cost[order[0]] < best_cost:
                best_cost, best_seq = cost[order[0]], corr[order[0]]
            elite = knots[order[:s.elites]]
            mean, std = elite.mean(axis=0), np.maximum(elite.std(axis=0), s.min_noise)
        return best_seq

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        obs2, single = as_rows(observation)
        n = obs2.shape[0]
        h = self.horizon
        if self._plans is None or self._plans.shape[0] != n:
            self._plans = np.zeros((n, h, 2))
            self._age = 0
        if episode_start is not None:
            self._plans[np.asarray(episode_start, dtype=bool).reshape(n)] = 0.0
        if self._age % self.s.replan == 0:
            t0 = time.perf_counter()
            snaps = self.env.get_state()
            for i in range(n):
                self._plans[i] = self._plan(snaps[i], self._plans[i])
            self.plan_seconds += time.perf_counter() - t0
            self._age = 0
        seen = obs2
        if self.s.hold_gain != 1.0:  # the executed LQR tracks k × the reference too
            seen = obs2.astype(np.float32, copy=True)
            seen[:, [O_REF, O_REF_RATE]] *= np.float32(self.s.hold_gain)
            seen[:, N_OBS:] *= np.float32(self.s.hold_gain)
        a = self.lqr_env.predict(seen)[0] + self._plans[:, 0]
        # the rest of the plan, shifted by one step, starts the next one (warm start)
        self._plans = np.concatenate([self._plans[:, 1:], self._plans[:, -1:]], axis=1)
        self._age += 1
        out = np.clip(a, -1.0, 1.0).astype(np.float32)
        return (out[0] if single else out), None
