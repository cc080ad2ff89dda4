"""Reproduction of the paper's experiments (Figs 7-12) with the baseline controller."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tendon_gym.agents.common.io import (  # noqa: E402
    atomic_savefig,
    atomic_write_json,
    atomic_write_text,
)
from tendon_gym.agents.common.rollout import Episode, run_episode  # noqa: E402
from tendon_gym.agents.controllers.baseline import SENSING, BaselineController  # noqa: E402

from tendon_gym.core.config import EnvConfig  # noqa: E402
from tendon_gym.core.dynamics import tension  # noqa: E402
from tendon_gym.core.lanes import lane_params  # noqa: E402
from tendon_gym.core.layout import pack_params  # noqa: E402
from tendon_gym.core.params import TendonParams
from tendon_gym.metrics import (  # noqa: E402
    amplitude_ratio,
    phase_lag_ms,
    step_metrics,
    tension_metrics,
    tracking_metrics,
)

LABEL = {"noncolocated": "non-colocated (joint pot)", "colocated": "colocated (encoders + eq 11)"}


def run_experiment(task: str, sensing: str, seed: int = 0, **env_kwargs: Any) -> tuple[
        Episode, Any]:
    """One episode of the paper's controller on the step or sine task."""
    env_id = {"step": "TendonArmStep-v2", "sine": "TendonArmSine-v2"}[task]
    env = gym.make(env_id, **env_kwargs)
    ctrl = BaselineController(env, sensing=sensing)
    return run_episode(env, ctrl, seed=seed), env.unwrapped.config


def experiment_metrics(task: str, ep: Episode, cfg: EnvConfig) -> dict[str, float]:
    """Step or sine metrics plus tension and tracking statistics of one episode."""
    out: dict[str, float] = {}
    if task == "step":
        out.update(step_metrics(ep.t, ep.theta, cfg.task.step_time, cfg.task.step_size))
    else:
        out["phase_lag_ms"] = phase_lag_ms(ep.t, ep.reference, ep.theta, cfg.task.frequency)
        out["amplitude_ratio"] = amplitude_ratio(ep.t, ep.reference, ep.theta,
                                                 cfg.task.frequency)
    out.update(tracking_metrics(ep.theta, ep.reference))
    out.update(tension_metrics(ep.tension_flexor, ep.tension_extensor))
    hold = ep.t >= ep.t[-1] - 0.4  # the last 0.4 s: held (step) or steady (sine)
    out["tension_std_last_0.4s_N"] = float(
        0.5 * (np.std(ep.tension_flexor[hold]) + np.std(ep.tension_extensor[hold])))
    out["slack_steps"] = int(np.sum(ep.slack))
    out["terminated"] = bool(ep.terminated)
    return out


def static_tendon_curve(params: TendonParams, cycles: int = 1, n: int = 400,
                        peak_tension: float = 60.0, rate: float = 5e-3) -> tuple[
        np.ndarray, np.ndarray]:
    """Tension (N) vs stretch (m) of the model tendon for a slow load/unload cycle at
    stretch rate ``rate`` (m/s): the model's Fig 12."""
    cfg = EnvConfig(tendon=params)
    p = pack_params(cfg, 1)
    peak = peak_tension / params.stiffness
    up = np.linspace(0.0, peak, n)
    stretch = np.concatenate([np.concatenate([up, up[::-1]]) for _ in range(cycles)])
    rates = np.concatenate([np.concatenate([np.full(n, rate), np.full(n, -rate)])
                            for _ in range(cycles)])
    w = lane_params(p)
    f = np.array([tension(float(d), float(r), w, 0, True)
                  for d, r in zip(stretch, rates, strict=True)])
    return stretch, f


def reproduce_paper(out: Path, seed: int = 0) -> dict[str, Any]:
    """Run Figs 7-12, write PNGs, metrics.json and metrics.csv to ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    episodes: dict[tuple[str, str], Episode] = {}
    results: dict[str, dict[str, float]] = {}
    cfgs: dict[str, EnvConfig] = {}
    for task in ("step", "sine"):
        for sensing in SENSING:
            ep, cfg = run_experiment(task, sensing, seed=seed)
            episodes[(task, sensing)] = ep
            cfgs[task] = cfg
            results[f"{task}/{sensing}"] = experiment_metrics(task, ep, cfg)

    _plot_tracking(episodes, "step", ("noncolocated",), out / "fig7_step_noncolocated.png",
                   "Fig 7: 25° step, non-colocated sensing")
    _plot_tracking(episodes, "step", ("colocated",), out / "fig8_step_colocated.png",
                   "Fig 8: 25° step, colocated sensing")
    _plot_tensions(episodes, out / "fig9_tension_profiles.png")
    _plot_tracking(episodes, "sine", ("noncolocated",), out / "fig10_sine_noncolocated.png",
                   "Fig 10: 2 Hz sine, non-colocated sensing", results)
    _plot_tracking(episodes, "sine", ("colocated",), out / "fig11_sine_colocated.png",
                   "Fig 11: 2 Hz sine, colocated sensing", results)
    _plot_tendon(out / "fig12_tendon_characteristic.png")
    results["randomized_step/colocated"] = randomized_family(
        out / "randomized_step_family.png", seed=seed)

    atomic_write_json(out / "metrics.json", results)
    keys = sorted({k for r in results.values() for k in r})
    text = io.StringIO()
    w = csv.writer(text)
    w.writerow(["experiment", *keys])
    for name, r in results.items():
        w.writerow([name, *[r.get(k, "") for k in keys]])
    atomic_write_text(out / "metrics.csv", text.getvalue())
    return results


#: The ranges of the randomised family (relative factors on the nominal plant).
FAMILY_RANGES = {"tendon.stiffness": (0.7, 1.3), "tendon.damping": (0.5, 2.0),
                 "motor.inertia": (0.75, 1.25), "motor.coulomb": (0.5, 1.5),
                 "link.inertia": (0.75, 1.25)}


def randomized_family(path: Path, n: int = 20, seed: int = 0) -> dict[str, float]:
    """The colocated baseline's 25° step on ``n`` randomised plants; plot + worst metrics."""
    env = gym.make("TendonArmStep-v2", randomize=FAMILY_RANGES)
    ctrl = BaselineController(env, sensing="colocated")
    cfg = env.unwrapped.config
    fig, ax = plt.subplots(figsize=(6, 3.5))
    worst = {"overshoot_pct": 0.0, "settling_time_s": 0.0, "steady_state_error_deg": 0.0,
             "tension_min_N": float("inf")}
    for i in range(n):
        ep = run_episode(env, ctrl, seed=seed + i)
        m = step_metrics(ep.t, ep.theta, cfg.task.step_time, cfg.task.step_size)
        for k in ("overshoot_pct", "settling_time_s", "steady_state_error_deg"):
            worst[k] = max(worst[k], m[k])
        worst["tension_min_N"] = min(worst["tension_min_N"], float(min(
            ep.tension_flexor.min(), ep.tension_extensor.min())))
        ax.plot(ep.t, np.degrees(ep.theta), lw=0.8, alpha=0.7)
    ax.plot(ep.t, np.degrees(ep.reference), "k--", lw=1, label="reference")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angle (deg)")
    ax.set_title(f"25° step, colocated baseline, {n} randomised plants", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), fontsize=8, frameon=False)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return {f"worst_{k}": v for k, v in worst.items()}


def _plot_tracking(episodes: dict, task: str, modes: tuple[str, ...], path: Path, title: str,
                   results: dict | None = None) -> None:
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for sensing in modes:
        ep = episodes[(task, sensing)]
        ax.plot(ep.t, np.degrees(ep.reference), "k--", lw=1, label="reference")
        ax.plot(ep.t, np.degrees(ep.theta), lw=1.5, label=f"joint angle, {LABEL[sensing]}")
        if results is not None:
            lag = results[f"{task}/{sensing}"]["phase_lag_ms"]
            title = f"{title} (lag {lag:.0f} ms)"
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angle (deg)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))  # one "reference" entry
    # below the axes, so that it never covers the curves
    ax.legend(unique.values(), unique.keys(), loc="upper center", bbox_to_anchor=(0.5, -0.2),
              ncol=3, fontsize=8, frameon=False)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def _plot_tensions(episodes: dict, path: Path) -> None:
    fig, axes = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    for ax, sensing in zip(axes, ("noncolocated", "colocated"), strict=True):
        ep = episodes[("step", sensing)]
        ax.plot(ep.t, ep.tension_flexor, label="flexor")
        ax.plot(ep.t, ep.tension_extensor, label="extensor")
        ax.set_ylabel("tension (N)")
        ax.set_title(f"Fig 9: tension during the 25° step, {LABEL[sensing]}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right", ncol=2)
        ax.set_ylim(top=ax.get_ylim()[1] * 1.25)  # room for the legend above the curves
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def _plot_tendon(path: Path) -> None:
    fig, ax = plt.subplots(figsize=(5, 4))
    for params, label in ((TendonParams(), "nominal (no path friction)"),
                          (TendonParams(path_friction=2.0), "path_friction = 2 N (hysteresis)")):
        d, f = static_tendon_curve(params)
        ax.plot(d * 1e3, f, label=label)
    k = TendonParams().stiffness
    ax.set_xlabel("stretch (mm)")
    ax.set_ylabel("tension (N)")
    ax.set_title(f"Fig 12: model tendon, compliance {1e3 / k:.3f} mm/N")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def format_table(results: dict[str, dict[str, float]]) -> str:
    """Markdown table of the headline metrics of both modes."""
    rows = [
        ("25° step: rise time 10-90 % (s)", "step", "rise_time_s", "{:.3f}"),
        ("25° step: overshoot (%)", "step", "overshoot_pct", "{:.1f}"),
        ("25° step: 2 % settling time (s)", "step", "settling_time_s", "{:.3f}"),
        ("25° step: steady-state error (deg)", "step", "steady_state_error_deg", "{:.3f}"),
        ("25° step: mean flexor tension (N)", "step", "tension_flexor_mean_N", "{:.1f}"),
        ("25° step: tension std, last 0.4 s (N)", "step", "tension_std_last_0.4s_N", "{:.3f}"),
        ("25° step: minimum tension (N)", "step", "tension_min_N", "{:.1f}"),
        ("2 Hz sine: phase lag (ms)", "sine", "phase_lag_ms", "{:.0f}"),
        ("2 Hz sine: amplitude ratio", "sine", "amplitude_ratio", "{:.2f}"),
        ("2 Hz sine: RMS error (deg)", "sine", "rms_error_deg", "{:.2f}"),
        ("2 Hz sine: minimum tension (N)", "sine", "tension_min_N", "{:.1f}"),
    ]
    lines = ["| metric | non-colocated | colocated |", "|---|---|---|"]
    for label, task, key, fmt in rows:
        vals = [fmt.format(results[f"{task}/{m}"][key]) if math.isfinite(
            results[f"{task}/{m}"][key]) else "∞" for m in ("noncolocated", "colocated")]
        lines.append(f"| {label} | {vals[0]} | {vals[1]} |")
    return "\n".join(lines)
