#!/usr/bin/env python
"""How low can the cost go? An open-loop cross-entropy search over the voltage sequence.

For one episode (task, seed) the plant is deterministic given the actions (the sensor
noise only reaches the observations), so the episode's cost is a function of the 2 x N
voltage sequence. This searches that sequence with the cross-entropy method: knots every
``--knot`` control steps (linear in between), started at the paper's controller's own
sequence, ``--samples`` candidates per iteration rolled out together in one native vector
env, the best ``--elite`` fraction refitting a diagonal Gaussian. The result is an
achievable cost (an upper bound on the optimum for a controller that knows the whole
reference and the plant; not a feedback policy), to put the learned policies' costs in
proportion.

``--causal``: the search does not see the future targets. The episode is cut where the
reference changes; each segment's voltages are searched in turn, after the best voltages
of the segments before it, on the cost of that segment alone. A segment's plan knows its
target (and its length), never the next target: a non-anticipating planner with a perfect
model and the true state, i.e. a bound for feedback policies rather than for a planner
that knows the reference in advance (which can move before a step and halve the cost).

    python benchmarks/cem_bound.py --task random_steps --seeds 1000 1001 1002 --causal
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from tendon_gym.agents.common.rollout import run_episodes
from tendon_gym.agents.controllers.baseline import BaselineController

import tendon_gym  # noqa: F401
from tendon_gym.env import DEFAULT_HORIZON
from tendon_gym.vector import TendonArmVectorEnv


def rollout_costs(venv: TendonArmVectorEnv, seed: int, actions: np.ndarray,
                  count_from: int = 0) -> np.ndarray:
    """Episode cost of each row's open-loop action sequence (rows, steps, 2), counting the
    steps from ``count_from`` on."""
    n, steps, _ = actions.shape
    venv.reset(seed=[seed] * n)
    cost = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    for t in range(steps):
        _, _, term, trunc, info = venv.step(actions[:, t])
        if t >= count_from:
            cost += np.where(alive, info["cost"], 0.0)
        alive &= ~(term | trunc)
        if not alive.any():
            break
    return cost


def expand(knots: np.ndarray, knot: int, steps: int) -> np.ndarray:
    """Knot values (rows, K, 2) -> per-step actions (rows, steps, 2), linear in between."""
    k = knots.shape[1]
    x = np.arange(steps) / knot
    i0 = np.minimum(np.floor(x).astype(int), k - 1)
    i1 = np.minimum(i0 + 1, k - 1)
    f = (x - i0)[None, :, None]
    return np.clip((1 - f) * knots[:, i0] + f * knots[:, i1], -1.0, 1.0).astype(np.float32)


def cem(venv: TendonArmVectorEnv, seed: int, prefix: np.ndarray, init: np.ndarray,
        iters: int, elite: float, knot: int, sigma: float, rng: np.random.Generator
        ) -> tuple[np.ndarray, float]:
    """Best per-step actions (len(init), 2) after the fixed ``prefix`` actions, by the cost
    of those steps; returns them and their cost."""
    samples, steps = venv.num_envs, len(init)
    k = steps // knot + 1
    mean = init[np.minimum(np.arange(k) * knot, steps - 1)][None].copy()  # (1, K, 2)
    std = np.full_like(mean, sigma)
    n_elite = max(int(elite * samples), 2)
    best, best_a = np.inf, init
    pre = np.broadcast_to(prefix, (samples, *prefix.shape))
    for _ in range(iters):
        cand = mean + std * rng.standard_normal((samples, k, 2))
        cand[0] = mean[0]  # keep the current mean among the candidates
        acts = expand(cand, knot, steps)
        c = rollout_costs(venv, seed, np.concatenate([pre, acts], axis=1), len(prefix))
        order = np.argsort(c)
        if c[order[0]] < best:
            best, best_a = float(c[order[0]]), acts[order[0]]
        el = cand[order[:n_elite]]
        mean = el.mean(axis=0, keepdims=True)
        std = 0.7 * std + 0.3 * el.std(axis=0, keepdims=True) + 1e-3
    return best_a, best


def search(task: str, seed: int, iters: int, samples: int, elite: float, knot: int,
           sigma: float, causal: bool = False) -> tuple[float, float]:
    steps = DEFAULT_HORIZON[task]
    # the default sensors: open-loop actions never read them, and the same seed then draws
    # the same references (the noise draws share each env's generator)
    venv = TendonArmVectorEnv(num_envs=samples, task=task, max_episode_steps=steps)
    one = TendonArmVectorEnv(num_envs=1, task=task, max_episode_steps=steps)
    (ep,) = run_episodes(one, BaselineController(one), [seed])
    base_cost = ep.total_cost
    vmax = one.configs[0].motor.voltage_max
    base = np.stack([ep.voltage_flexor, ep.voltage_extensor], axis=1) / vmax  # (steps, 2)
    rng = np.random.default_rng(seed)
    if not causal:
        _, best = cem(venv, seed, base[:0], base, iters, elite, knot, sigma, rng)
        return best, base_cost
    cuts = [0, *(np.flatnonzero(np.diff(ep.reference) != 0.0) + 1), steps]
    chosen = base[:0]
    total = 0.0
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        acts, c = cem(venv, seed, chosen, base[a:b], iters, elite, knot, sigma, rng)
        chosen = np.concatenate([chosen, acts])
        total += c
    return total, base_cost


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--task", default="random_steps", choices=list(DEFAULT_HORIZON))
    p.add_argument("--seeds", type=int, nargs="+", default=[1000, 1001, 1002])
    p.add_argument("--iters", type=int, default=150)
    p.add_argument("--samples", type=int, default=256)
    p.add_argument("--elite", type=float, default=0.05)
    p.add_argument("--knot", type=int, default=5, help="control steps between knots")
    p.add_argument("--sigma", type=float, default=0.15, help="initial std (normalised)")
    p.add_argument("--causal", action="store_true",
                   help="search segment by segment, never seeing a future target")
    a = p.parse_args()
    ratios = []
    for s in a.seeds:
        t0 = time.time()
        best, base = search(a.task, s, a.iters, a.samples, a.elite, a.knot, a.sigma,
                            a.causal)
        ratios.append(best / base)
        print(f"{a.task} seed {s}: baseline-colocated {base:.1f}, CEM {best:.1f} "
              f"({best / base:.3f}x), {time.time() - t0:.0f} s", flush=True)
    print(f"mean ratio {np.mean(ratios):.3f} over {len(ratios)} seeds")


if __name__ == "__main__":
    main()
