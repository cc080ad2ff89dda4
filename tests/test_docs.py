"""The README and the docs pages stay true to the code."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tendon_gym.doc_tables import TABLES, blocks

README = Path(__file__).resolve().parents[1] / "README.md"
DOCS = README.parent / "docs"


@pytest.mark.fast
def test_docs_tables_are_the_generated_ones():
    """Every table generated from the declarations (config fields, observation, info,
    kernel parameter and state rows) is on a docs page and equal to what the code gives."""
    found: dict[str, str] = {}
    for page in sorted(DOCS.glob("*.md")):
        for name, text in blocks(page.read_text()).items():
            assert name not in found, f"table {name!r} is generated on two pages"
            found[name] = text
            assert text == TABLES[name]().strip(), (
                f"{page.name}: table {name!r} is stale: run `python -m tendon_gym.doc_tables "
                "docs/*.md`")
    assert set(found) == set(TABLES), f"no page has the tables {set(TABLES) - set(found)}"


def test_readme_is_a_users_page():
    """At most 250 lines, and none of a lab notebook's words: no session, no issue
    numbers, no dates, no pointers into the research log's sections."""
    text = README.read_text()
    assert len(text.splitlines()) <= 250
    notebook = re.compile(r"\bsessions?\b|(^|[^\w/])#\d+\b|\b20\d\d-\d\d-\d\d\b|§", re.I | re.M)
    assert not notebook.findall(text), notebook.findall(text)
    for page in DOCS.glob("*.md"):
        if page.name != "experiments.md":
            assert not re.search(r"\bsessions?\b", page.read_text(), re.I), page.name


def test_readme_gives_the_two_commands():
    text = README.read_text()
    assert "make demo" in text and "make test" in text


ROOT = README.parent


def _local_references(text: str) -> set[str]:
    """Relative link targets and image paths, and every ``name.md`` mentioned."""
    import re

    refs = {m.group(1) for m in re.finditer(r"\]\(([^)#\s]+)", text)}
    refs = {r for r in refs if not re.match(r"[a-z]+://", r)}
    refs |= set(re.findall(r"(?<![\w/.-])((?:[\w.-]+/)*[\w.-]+\.md)\b", text))
    return refs


#: files the tools write (named in the docs as outputs, not as files of the repository)
#: files tools write (named in the docs as what they write, not files of the repository)
GENERATED = {"REPORT.md", "results.md", "targets.md", "report.md", "identifiability.md"}


def test_every_file_the_readme_and_docs_name_exists():
    missing = []
    for doc in [README, *sorted((ROOT / "docs").glob("*.md"))]:
        for ref in _local_references(doc.read_text()):
            if ref.startswith(("runs/", "OUT/")) or Path(ref).name in GENERATED:
                continue
            base = ROOT if ref.startswith(("docs/", "models/", "agents/", "tendon_gym/",
                                           "benchmarks/", "tests/")) else doc.parent
            target = (base / ref) if not (ROOT / ref).exists() else ROOT / ref
            if not target.exists():
                missing.append(f"{doc.name}: {ref}")
    assert not missing, f"named but missing: {missing}"


def test_the_reference_finder_sees_links_and_md_names():
    refs = _local_references("see [x](docs/a.png) and NOTES.md, not [y](https://e.org/z.md)")
    assert refs == {"docs/a.png", "NOTES.md"}


@pytest.mark.fast
def test_the_code_generated_from_the_declarations_is_current():
    """dynamics.py's dispatch over the switched terms (layout.SWITCHES) is what the
    generator writes: a switch declared without regenerating fails here."""
    from pathlib import Path

    import tendon_gym
    from tendon_gym.doc_tables import CODE, code_blocks, switch_dispatch

    makers = {"switch-dispatch": switch_dispatch}
    for name, fname in CODE.items():
        text = (Path(tendon_gym.__file__).parent / fname).read_text()
        assert code_blocks(text).get(name) == makers[name](), (
            f"{fname}: the generated block {name!r} is stale: run `python -m "
            "tendon_gym.doc_tables docs/*.md`")


def test_the_readme_names_every_console_command():
    import tomllib

    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    text = README.read_text()
    assert [s for s in scripts if f"`{s}`" not in text] == []


def test_the_docs_home_page_is_the_front_door():
    """The site's home page says what the package is, shows the leaderboard figure,
    gives the three workflows' commands and links every page of the site; the theme
    gives full-width tables, search and copy buttons."""
    import yaml

    home = (DOCS / "index.md").read_text()
    assert "![" in home and "results/cost_ratios.png" in home
    for command in ("train.py", "evaluate.py", "tendon-gym-excite", "tendon-gym-fit",
                    "tendon-gym-scaleout", "make demo"):
        assert command in home, command
    site = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    pages = [next(iter(item.values())) for item in site["nav"]]
    assert [p for p in pages if p != "index.md" and f"]({p})" not in home] == []
    assert site["theme"]["name"] == "material"
    assert "content.code.copy" in site["theme"]["features"]
    assert (DOCS / site["extra_css"][0]).exists()
    shipped = {p.name.rsplit("_s", 1)[0] for p in (ROOT / "agents" / "models").iterdir()}
    for family in ("ppo_residual", "sac_residual", "ppo", "sac"):
        said = f"`{family}`" in home
        assert said == (family in shipped), family  # it names the shipped families only
