"""The code on the docs pages runs as shown: every ```python block of docs/libraries.md
and of the README's quickstart, and the rl-zoo3 command."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def blocks(path: Path, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", path.read_text(), flags=re.S)


LIBRARIES = blocks(ROOT / "docs" / "libraries.md", "python")


def test_the_libraries_page_has_its_examples():
    assert len(LIBRARIES) >= 5


@pytest.mark.parametrize("i", range(len(LIBRARIES)))
def test_a_libraries_page_example_runs(i, capsys):
    namespace: dict = {"__name__": f"docs_example_{i}"}
    try:
        exec(compile(LIBRARIES[i], f"docs/libraries.md block {i}", "exec"), namespace)
    finally:  # an example that failed halfway leaves no Ray running for the next test
        if "ray" in sys.modules and sys.modules["ray"].is_initialized():
            sys.modules["ray"].shutdown()
    out = capsys.readouterr().out
    assert out.strip() or "model" in namespace, "an example prints what it shows"
    if "returns" in namespace:  # the CleanRL-style script
        assert all(np.isfinite(namespace["returns"])) and len(namespace["returns"]) == 6


def test_the_rl_zoo3_command_trains(tmp_path):
    pytest.importorskip("rl_zoo3")
    page = (ROOT / "docs" / "libraries.md").read_text()
    (tmp_path / "ppo_tendon.yml").write_text(blocks(ROOT / "docs" / "libraries.md", "yaml")[0])
    cmd = blocks(ROOT / "docs" / "libraries.md", "bash")[0].replace("\\\n", " ").split()
    assert cmd[:3] == ["python", "-m", "rl_zoo3.train"] and "rl-zoo3" in page
    cmd = [sys.executable, *cmd[1:], "-n", "1024"]  # a shorter run than the page's
    out = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert list((tmp_path / "logs" / "ppo").glob("TendonArmStep-v2_*/TendonArmStep-v2.zip"))


def _quickstart_commands() -> list[list[str]]:
    """The README's Quickstart shell commands (the ```bash block after the python one),
    as argument lists."""
    text = (ROOT / "README.md").read_text().split("## Quickstart", 1)[1].split("\n## ", 1)[0]
    (block,) = blocks_in(text, "bash")
    return [line.split() for line in block.replace("\\\n", " ").splitlines() if line.strip()]


def blocks_in(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def test_the_readmes_commands_in_order_give_the_sentences_and_the_plot_it_promises(tmp_path):
    """The Quickstart's train and evaluate commands as written (the budgets cut: fewer
    decisions and episodes), run one after the other where a user would run them: the
    training ends with the command to evaluate it, and the evaluation prints a ratio to
    the paper's controller and to the strongest of every controller with the same
    information for each task, and writes the cost-ratio plot."""
    train, evaluate = _quickstart_commands()
    assert train[0] == evaluate[0] == ".venv/bin/python"
    assert train[1] == "train.py" and evaluate[1] == "evaluate.py"
    cut = {"train.py": ["--decisions", "2048", "--no-progress"],
           "evaluate.py": ["--episodes", "3", "--no-progress"]}
    outs = []
    for cmd in (train, evaluate):
        full = [sys.executable, str(ROOT / cmd[1]), *cmd[2:], *cut[cmd[1]]]
        r = subprocess.run(full, cwd=tmp_path, capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, r.stderr[-3000:]
        outs.append(r.stdout)
    run = evaluate[evaluate.index("--policy") + 1]
    assert f"evaluate.py --policy {run}" in outs[0]  # train.py's next command
    out = Path(tmp_path) / evaluate[evaluate.index("--out") + 1]
    assert (out / "cost_ratios.png").exists()
    tasks = ("moves", "step", "sine", "chirp")
    for task in tasks:
        line = next(s for s in outs[1].splitlines()
                    if s.startswith(f"{Path(run).name} costs") and f" on {task} " in s)
        assert "the strongest controller with its information (of all 5)" in line, line
    header: list[str] = []
    for line in (out / "results.md").read_text().splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[0] == "policy":
            header = cells
        elif cells[0] == Path(run).name:  # its ratios and action rate are numbers
            for name, cell in zip(header, cells, strict=True):
                if name.startswith("ratio to") or name.startswith("action rate"):
                    assert cell != "–", (name, line)
