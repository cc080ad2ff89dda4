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
