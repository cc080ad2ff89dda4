"""The README stays true to the code."""

from __future__ import annotations

from pathlib import Path

from tendon_gym.params import parameter_table

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_parameter_table_is_the_generated_one():
    text = README.read_text()
    start = text.index("<!-- params:start -->") + len("<!-- params:start -->")
    end = text.index("<!-- params:end -->")
    assert text[start:end].strip() == parameter_table().strip(), (
        "README parameter table is stale: paste `python -m tendon_gym.params`")


def test_readme_gives_the_two_commands():
    text = README.read_text()
    assert "make demo" in text and "make test" in text
