"""The wheel, built from the repository and installed into a fresh venv outside it, makes
an env, loads a shipped model by name and runs an evaluation with its console command."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(cmd: list[str], cwd: Path, env: dict[str, str] | None = None) -> str:
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, f"{cmd} failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r.stdout


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
          "--wheel-dir", str(out), str(ROOT)], cwd=out)
    (whl,) = out.glob("tendon_gym-*.whl")
    return whl


def test_the_wheel_installs_one_import_name_and_ships_models_and_recipes(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"tendon_gym"}
    assert any(n.startswith("tendon_gym/agents/models/ppo_residual_s0/model.zip") for n in names)
    assert any(n.startswith("tendon_gym/agents/configs/ppo.yaml") for n in names)
    meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(wheel).read(meta).decode()
    assert "License-Expression: MIT" in text
    entry = zipfile.ZipFile(wheel).read(meta.replace("METADATA", "entry_points.txt")).decode()
    assert "tendon-gym-evaluate" in entry and "tendon-gym-train" in entry


def test_the_installed_wheel_works_outside_the_repository(wheel, tmp_path):
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=tmp_path)
    py = venv / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps",
          "--no-index", str(wheel)], cwd=tmp_path)
    # the dependencies come from this interpreter's site-packages, appended after the
    # fresh venv's own (which alone holds tendon_gym: the repository is not on the path)
    site = Path(sysconfig.get_paths(vars={"base": str(venv), "platbase": str(venv)})["purelib"])
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    work = tmp_path / "work"
    work.mkdir()
    out = _run([str(py), "-c", (
        "import gymnasium as gym, tendon_gym\n"
        "from tendon_gym.agents import load_policy\n"
        "env = gym.make('TendonArmStep-v2')\n"
        "policy = load_policy('ppo_residual_s0', env)\n"
        "obs, _ = env.reset(seed=0)\n"
        "a, _ = policy.predict(obs, deterministic=True)\n"
        "assert env.action_space.contains(a)\n"
        "print(tendon_gym.__file__)\n")], cwd=work, env=env)
    assert str(venv) in out and str(ROOT) not in out
    _run([str(venv / "bin" / "tendon-gym-evaluate"), "--policy", "ppo_residual_s0",
          "--policy", "baseline-colocated", "--task", "step", "--episodes", "2",
          "--out", str(work / "eval"), "--no-progress"], cwd=work, env=env)
    assert (work / "eval" / "results.csv").stat().st_size > 0


def test_make_installs_torchs_cpu_build_first_and_the_demo_only_what_it_needs(tmp_path):
    """``make -n`` in a clone without a venv: torch comes from PyTorch's CPU wheel index
    with a bounded timeout and a fallback to the configured index (so a machine that sees
    only the public index gets the CPU build, and one that cannot reach it does not
    hang); ``make demo`` installs the train extra only, ``make test`` the dev and docs
    extras too."""
    import shutil

    for f in ("Makefile", "pyproject.toml"):
        shutil.copy(ROOT / f, tmp_path / f)

    def dry(target: str) -> str:
        return subprocess.run(["make", "-n", target], cwd=tmp_path, capture_output=True,
                              text=True, check=True).stdout.replace("\\\n", " ")

    demo, test = dry("demo"), dry("test")
    torch_line = next(line for line in demo.splitlines() if '"torch==' in line)
    assert "--index-url https://download.pytorch.org/whl/cpu" in torch_line
    assert "--timeout" in torch_line and "|| " in torch_line  # bounded, then the fallback
    assert demo.index('"torch==') < demo.index("pip install -e")  # torch first
    assert 'pip install -e ".[train]"' in demo and "dev" not in demo
    assert 'pip install -e ".[train,dev,docs]"' in test
    assert "demo.py" in demo and "pytest" in test
