"""The package list, which pyproject.toml cannot compute: the repository's ``agents/``
folder is installed as ``tendon_gym.agents`` (one import name that no other distribution
owns), its data folders (recipes, shipped models) listed as packages of their own so that
setuptools ships them without ambiguity. Everything else is in pyproject.toml."""

from pathlib import Path

from setuptools import setup

here = Path(__file__).resolve().parent
data = sorted(p.relative_to(here / "agents") for p in (here / "agents").rglob("*")
              if p.is_dir() and p.name != "__pycache__")
setup(packages=["tendon_gym", "tendon_gym.core", "tendon_gym.sysid", "tendon_gym.agents",
                *(".".join(("tendon_gym.agents", *p.parts)) for p in data)],
      package_dir={"tendon_gym.agents": "agents"})
