"""The plots read at a glance: plain tick labels on the log axes, none overlapping, no
label over the paper's controller's dashed line."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest


def _capture(monkeypatch, module) -> list:
    """The figures ``module`` saves, each on a canvas of its own (pyplot's is gone once
    the module closes the figure)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    class Figures(list):
        def __iter__(self):  # (on unpacking, after the module closed them)
            return iter([FigureCanvasAgg(f).figure for f in list.__iter__(self)])

    figs = Figures()
    monkeypatch.setattr(module, "atomic_savefig", lambda fig, path, **kw: figs.append(fig))
    return figs


def _labels(ax, which: str) -> list:
    axis = ax.xaxis if which == "x" else ax.yaxis
    return [t for t in axis.get_ticklabels(which="both") if t.get_visible() and t.get_text()]


def _plain(texts: list[str]) -> bool:
    return all("10^" not in s and "×" not in s and "$" not in s for s in texts)


def _disjoint(boxes: list) -> bool:
    boxes = sorted(boxes, key=lambda b: b.x0)
    return all(a.x1 <= b.x0 + 0.5 for a, b in zip(boxes, boxes[1:], strict=False))


def _summary() -> pd.DataFrame:
    rows = []
    ratios = {"moves": (0.017, 0.03, 1.0), "step": (0.77, 0.96, 1.0), "sine": (0.037, 0.05, 1.0),
              "chirp": (0.028, 0.04, 1.0)}
    for task, (learned, ctrl, ref) in ratios.items():
        for name, r, pooled in (("ppo_residual", learned, 3), ("lqr", ctrl, 0),
                                ("baseline-colocated", ref, 0), ("zero", 12.0 * ref, 0)):
            rows.append({"task": task, "policy": name, "ratio_to_reference": r,
                         "ratio_ci_low": r * 0.97, "ratio_ci_high": r * 1.03,
                         "pooled_seeds": pooled})
    return pd.DataFrame(rows)


def test_the_cost_ratio_plot_has_plain_ticks_apart_and_no_label_on_the_dashed_line(
        monkeypatch, tmp_path):
    from tendon_gym.agents.evaluation import plots

    figs = _capture(monkeypatch, plots)
    plots.plot_ratios(_summary(), tmp_path / "r.png")
    (fig,) = figs
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    panels = [ax for ax in fig.axes if ax.get_visible()]
    assert len(panels) == 4
    for ax in panels:
        labels = _labels(ax, "x")
        assert len(labels) >= 2 and _plain([t.get_text() for t in labels])
        assert _disjoint([t.get_window_extent(renderer) for t in labels]), ax.get_title()
        line_x = ax.transData.transform((1.0, 0.0))[0]
        for text in ax.texts:  # the off-scale marks stay clear of the dashed line at 1
            box = text.get_window_extent(renderer)
            assert not box.x0 <= line_x <= box.x1, (ax.get_title(), text.get_text())


@pytest.mark.parametrize("ratios", [(0.99, 0.995, 1.0), (0.4, 0.9, 3.0)])
def test_a_learning_curve_has_plain_log_ticks(monkeypatch, tmp_path, ratios):
    from tendon_gym.agents.learning import plots

    csv = tmp_path / "learning_curve.csv"
    head = "decisions,env_steps,wall_s,eval_cost_mean,eval_cost_sem,eval_score,ratio_moves"
    rows = [f"{(i + 1) * 1000},{(i + 1) * 5000},{i},1,0,{r},{r}" for i, r in enumerate(ratios)]
    csv.write_text("\n".join([head, *rows]) + "\n")
    figs = _capture(monkeypatch, plots)
    plots.plot_learning_curve(csv, tmp_path / "c.png")
    (fig,) = figs
    fig.canvas.draw()
    texts = [t.get_text() for t in _labels(fig.axes[0], "y")]
    assert texts and _plain(texts), texts
    assert all(float(s) > 0 for s in texts) and np.all(np.diff([float(s) for s in texts]) > 0)
