"""The comparison's plots: each task's first episode per policy, and the cost ratios
with their CIs."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from tendon_gym.agents.common.axes import plain_log_axis  # noqa: E402
from tendon_gym.agents.common.io import atomic_savefig  # noqa: E402
from tendon_gym.agents.common.rollout import Episode  # noqa: E402
from tendon_gym.agents.evaluation.summary import REFERENCE, family_of  # noqa: E402


def plot_task(first: dict[str, Episode], task: str, path: Path) -> None:
    """A row per policy family (its seeds as separate lines), three panels each: joint
    angle against the reference, tensions, voltages (the first evaluation episode)."""
    fams: dict[str, list[tuple[str, Episode]]] = {}
    for name, ep in first.items():
        fams.setdefault(family_of(name), []).append((name, ep))
    nrow = len(fams)
    fig, axes = plt.subplots(nrow, 3, figsize=(11, 2.3 * nrow + 0.6), sharex=True,
                             squeeze=False)
    for i, (fam, members) in enumerate(fams.items()):
        ax = axes[i]
        ref = members[0][1]
        ax[0].plot(ref.t, np.degrees(ref.reference), "k--", lw=1, label="reference")
        for name, ep in members:
            (line,) = ax[0].plot(ep.t, np.degrees(ep.theta), lw=1.2, label=name)
            c = line.get_color()
            ax[1].plot(ep.t, ep.tension_flexor, color=c, lw=1.0)
            ax[1].plot(ep.t, ep.tension_extensor, color=c, lw=1.0, ls=":")
            ax[2].plot(ep.t, ep.voltage_flexor, color=c, lw=0.8)
            ax[2].plot(ep.t, ep.voltage_extensor, color=c, lw=0.8, ls=":")
        ax[0].set_ylabel(f"{fam}\njoint angle (°)", fontsize=9)
        ax[0].legend(fontsize=8, loc="best")
        ax[1].set_ylabel("tension (N)", fontsize=9)
        ax[2].set_ylabel("voltage (V)", fontsize=9)
        for a in ax:
            a.grid(alpha=0.3)
    for a in axes[-1]:
        a.set_xlabel("time (s)")
    axes[0, 1].set_title("— flexor, ··· extensor", fontsize=9)
    axes[0, 2].set_title("— flexor, ··· extensor", fontsize=9)
    fig.suptitle(f"{task}: the first evaluation episode of each policy")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)


#: policies far off the learned-vs-controller scale: drawn as an arrow at the axis' edge
OFF_SCALE = ("zero", "random")


def plot_ratios(summary: pd.DataFrame, path: Path) -> None:
    """Cost ratio to the reference with its 95 % CI, a panel per task (log scale, two
    panels a row, plain tick labels), the axis fitted to the policies that control the
    joint; the zero and random policies, 10-100x off that scale, are marked beyond its
    right edge with their ratio."""
    if "ratio_to_reference" not in summary:
        return
    tasks = list(dict.fromkeys(summary.task))
    names = list(dict.fromkeys(summary.policy))
    ncol = min(2, len(tasks))
    nrow = -(-len(tasks) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.6 * ncol + 2.2,
                                                  (0.26 * len(names) + 1.0) * nrow + 0.6),
                             squeeze=False)
    for i, ax in enumerate(axes.flat):
        if i >= len(tasks):
            ax.set_visible(False)
            continue
        task = tasks[i]
        t = summary[summary.task == task].set_index("policy").reindex(names)
        y = np.arange(len(names))
        r = t.ratio_to_reference.to_numpy(float)
        lo, hi = t.ratio_ci_low.to_numpy(float), t.ratio_ci_high.to_numpy(float)
        off = np.array([n in OFF_SCALE for n in names])
        ok = np.isfinite(r) & ~off
        pooled = t.pooled_seeds.to_numpy(float) > 0
        for sel, color in ((ok & ~pooled, "C0"), (ok & pooled, "C3")):
            ax.errorbar(r[sel], y[sel], xerr=[r[sel] - lo[sel], hi[sel] - r[sel]], fmt="o",
                        ms=4, capsize=2, color=color)
        ax.axvline(1.0, color="k", lw=1, ls="--")
        ax.set_xscale("log")
        shown = np.concatenate([lo[ok], hi[ok], [1.0]])
        left, right = np.nanmin(shown) / 1.3, np.nanmax(shown) * 1.3
        ax.set_xlim(left, right)
        plain_log_axis(ax.xaxis, left, right)
        for k in np.flatnonzero(off & np.isfinite(r)):  # beyond the panel's right edge
            ax.annotate(f"{r[k]:.0f}x →", (1.0, y[k]), xycoords=("axes fraction", "data"),
                        xytext=(3, 0), textcoords="offset points", ha="left", va="center",
                        fontsize=8, color="0.4", annotation_clip=False)
        ax.set_yticks(y, names if i % ncol == 0 else [""] * len(names), fontsize=8)
        ax.set_ylim(len(names) - 0.5, -0.5)
        ax.set_title(task)
        ax.set_xlabel(f"cost / cost of {REFERENCE}", fontsize=9)
        ax.grid(alpha=0.3, which="both")
    fig.suptitle("cost ratio with its paired 95 % CI (red: a family, seeds pooled; dashed: "
                 "the paper's controller)", fontsize=9)
    fig.tight_layout(w_pad=3.0)
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)
