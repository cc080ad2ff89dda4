"""A fit's files: ``report.md`` with plots, ``fit.json``, ``overrides.json`` and
``randomize.json`` (what ``gym.make(..., **overrides)`` and ``randomize=`` take)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from tendon_gym.sysid.fit import FitResult
from tendon_gym.sysid.log import SENSOR_COLUMNS, Log
from tendon_gym.sysid.replay import cut, measured, simulate

_UNITS = {"pot": ("°", np.degrees), "enc_flexor": ("°", np.degrees),
          "enc_extensor": ("°", np.degrees), "tension_flexor": ("N", lambda v: v),
          "tension_extensor": ("N", lambda v: v)}


def write_report(result: FitResult, logs: list[Log], out: Path, command: str = "",
                 refit: list[str] | None = None, failed: str = "") -> None:
    """Every file of a fit into ``out`` (a folder being written: its manifest lists them).
    ``refit``: the commands that refit with a missing parameter (when the model does not
    explain the logs); ``failed``: why the fit is not to be used (then no overrides and no
    randomisation are written, only the report and fit.json to see why)."""
    from tendon_gym.agents.common.io import atomic_write_json, atomic_write_text

    out = Path(out)
    atomic_write_json(out / "fit.json", {**result.to_json(), "failed": failed or None})
    if not failed:
        atomic_write_json(out / "overrides.json", result.overrides)
        atomic_write_json(out / "randomize.json", result.randomize)
    channels = plot_segment(result, logs, out / "validation.png")
    atomic_write_text(out / "report.md", markdown(result, channels, command, refit or [],
                                                  failed))


def plot_segment(result: FitResult, logs: list[Log], path: Path) -> dict[str, dict[str, float]]:
    """The last segment of the first log (held out when there is a validation share):
    measured against simulated before and after the fit, per channel, and the residual;
    returns each channel's RMS error over that segment (in its plot unit)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tendon_gym.agents.common.io import atomic_savefig

    s = result.segments
    dt = result.base.sim.dt
    seg = cut(logs[:1], s["length_steps"] * dt, 0.0, dt)
    one = seg.take(np.array([len(seg) - 1]))
    sim = simulate(logs, one, [result.base, result.config])[:, 0]  # (2, length, 5)
    meas = measured(logs, one)[0]
    t = (np.arange(one.length) + 1) * dt
    fig, axes = plt.subplots(len(SENSOR_COLUMNS), 2, figsize=(10, 9), sharex=True)
    rms: dict[str, dict[str, float]] = {}
    for c, name in enumerate(SENSOR_COLUMNS):
        unit, conv = _UNITS[name]
        ax, axr = axes[c]
        ax.plot(t, conv(meas[:, c]), "k", lw=1.4, label="measured")
        rms[name] = {}
        for label, k, style in (("before", 0, "C0--"), ("after", 1, "C3-")):
            ax.plot(t, conv(sim[k, :, c]), style, lw=1.0, label=f"simulated, {label}")
            err = conv(sim[k, :, c] - meas[:, c])
            axr.plot(t, err, style, lw=1.0, label=label)
            rms[name][label] = float(np.sqrt(np.nanmean(err ** 2)))
        ax.set_ylabel(f"{name} ({unit})", fontsize=8)
        axr.set_ylabel(f"residual ({unit})", fontsize=8)
        for a in (ax, axr):
            a.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[0, 1].legend(fontsize=7)
    for a in axes[-1]:
        a.set_xlabel("time in the segment (s)")
    fig.suptitle("a held-out segment: the logged commands replayed on the plant before and "
                 "after the fit", fontsize=9)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=100)
    plt.close(fig)
    return rms


def markdown(result: FitResult, channels: dict[str, dict[str, float]], command: str,
             refit: list[str] | None = None, failed: str = "") -> str:
    """report.md: whether the model explains the logs (and what it may lack), the
    fitted values with uncertainties, identifiability, validation."""
    r = result
    lines = ["# System identification report", ""]
    if failed:
        lines += [f"**The fit failed: {failed}** No overrides were written.", ""]
    a = r.adequacy
    if a and not a["explained"]:
        lines += [f"**The model does not explain these logs**: the residual it leaves is "
                  f"{a['ratio']:.1f}x the noise of the readings (pot and tension sensors; "
                  f"at most {a['threshold']} when the model explains a log). The fitted "
                  "values absorb what the model lacks, and the uncertainties below are "
                  "widened by that factor. What freeing each parameter not fitted would "
                  "remove of the residual (a score test at the fit):", "",
                  "| parameter | share of the residual | estimate | now |",
                  "|---|---|---|---|"]
        for c in a["candidates"]:
            lines.append(f"| `{c['name']}` | {100 * c['share']:.0f} % | {c['estimate']:.4g} "
                         f"| {c['start']:.4g} |")
        if refit:
            lines += ["", "Refit with the first of them:", "", "```bash", *refit, "```"]
        lines.append("")
    elif a:
        lines += [f"The model explains these logs: the residual it leaves is "
                  f"{a['ratio']:.2f}x the noise of the readings (pot and tension sensors).", ""]
    if command:
        lines += [f"Made by `{command}` in {r.seconds:.1f} s ({r.iterations} iterations; "
                  f"{r.segments['train']} training and {r.segments['validation']} held-out "
                  f"segments of {r.segments['length_steps']} control periods).", ""]
    lines += ["## Fitted values", "",
              "| parameter | start | fitted | ± 1 std | change |", "|---|---|---|---|---|"]
    for n in r.names:
        v, s0 = r.values[n], r.start[n]
        sd = r.std.get(n)
        change = f"{100 * (v / s0 - 1):+.1f} %" if s0 else "–"
        std = "held (not identifiable)" if n in r.held else (
            f"{sd:.3g}" if sd is not None and math.isfinite(sd) else "–")
        lines.append(f"| `{n}` | {s0:.5g} | {v:.5g} | {std} | {change} |")
    ident = r.identifiability
    lines += ["", f"The uncertainties: {a.get('std_method', 'curvature')}. The curvature's is a "
              "cluster-robust Gauss-Newton covariance with the segments as the independent "
              "units, so what varies from segment to segment (noise, the state estimates) "
              "widens it.", "",
              "## Identifiability (before the fit)", "",
              "| parameter | sensitivity (relative) | |", "|---|---|---|"]
    for n in r.names:
        note = ("flat: the logs do not tell its value" if n in ident["flat"] else
                "collinear with " + ", ".join(a for a, b, _ in ident["collinear"] if b == n)
                if any(b == n for _, b, _ in ident["collinear"]) else "identifiable")
        lines.append(f"| `{n}` | {ident['sensitivity'][n]:.2e} | {note} |")
    if r.validation:
        b, a = r.validation["before"], r.validation["after"]
        lines += ["", "## Validation (held-out segments)", "",
                  "| | before | after |", "|---|---|---|",
                  f"| RMS joint error (°) | {b['rms_joint_error_deg']:.3f} | "
                  f"{a['rms_joint_error_deg']:.3f} |",
                  f"| RMS normalised residual | {b['rms_residual']:.4f} | "
                  f"{a['rms_residual']:.4f} |"]
    lines += ["", "A held-out segment, replayed (`validation.png`), RMS error per channel:", "",
              "| channel | before | after |", "|---|---|---|"]
    for name, v in channels.items():
        unit = _UNITS[name][0]
        lines.append(f"| {name} ({unit}) | {v['before']:.4g} | {v['after']:.4g} |")
    lines += ["", "![validation](validation.png)", "",
              "## Using the fitted plant", "",
              "```python",
              "import json, gymnasium as gym, tendon_gym",
              "overrides = json.load(open('overrides.json'))",
              "env = gym.make('TendonArm-v2', **overrides)          # the fitted plant",
              "env = gym.make('TendonArm-v2', **overrides,",
              "               randomize=json.load(open('randomize.json')))  # and its spread",
              "```", "",
              "`overrides.json`: " + json.dumps(r.overrides), "",
              "`randomize.json` (± 2 std): " + json.dumps(r.randomize), ""]
    return "\n".join(lines)
