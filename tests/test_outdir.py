"""A tool deletes only what it wrote: manifests, refusals, and a user's file planted in
every writer's output folder surviving every flag."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from tendon_gym.agents.common import outdir
from tendon_gym.agents.common.io import atomic_write_text
from tendon_gym.agents.common.outdir import MANIFEST, OutputError, check, foreign, writing

from tests.test_cli import ROOT, call

THESIS = "thesis.tex"


def plant(folder: Path) -> Path:
    """The user's file in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / THESIS).write_text("three years of work")
    return folder / THESIS


def survives(path: Path) -> bool:
    return path.exists() and path.read_text() == "three years of work"


def test_the_manifest_lists_what_was_written_and_overwrite_removes_only_that(tmp_path):
    out = tmp_path / "out"
    with writing(out, "evaluate.py") as folder:
        atomic_write_text(out / "a.csv", "1")
        atomic_write_text(out / "sub" / "b.png", "2")
        assert folder.created
    m = json.loads((out / MANIFEST).read_text())
    assert m == {"tool": "evaluate.py", "files": ["a.csv", "sub/b.png"], "dirs": ["sub"]}
    assert foreign(out) == []
    with writing(out, "evaluate.py", overwrite=True):
        assert not (out / "a.csv").exists() and not (out / "sub").exists()
        atomic_write_text(out / "c.csv", "3")
    assert sorted(p.name for p in out.iterdir()) == ["c.csv", MANIFEST]
    mine = plant(out)
    (out / "sub").mkdir()
    assert foreign(out) == ["sub/", THESIS]
    with pytest.raises(OutputError, match="thesis.tex") as e:
        check(out, "evaluate.py", overwrite=True)
    assert "no tendon-gym tool wrote" in str(e.value) and "evaluation results" in str(e.value)
    assert survives(mine)


def test_a_folder_of_the_users_is_refused_with_what_it_holds(tmp_path):
    mine = plant(tmp_path / "mine")
    for overwrite in (False, True):
        with pytest.raises(OutputError, match="no tendon-gym tool wrote there") as e:
            check(tmp_path / "mine", "train.py", overwrite=overwrite)
        assert THESIS in str(e.value) and "already holds a run" not in str(e.value)
    assert survives(mine)


def test_another_tools_output_is_not_replaced(tmp_path):
    out = tmp_path / "run"
    with writing(out, "train.py"):
        atomic_write_text(out / "run.json", "{}")
    with pytest.raises(OutputError, match="a training run written by train.py"):
        check(out, "evaluate.py", overwrite=True)
    with pytest.raises(OutputError, match="--resume"):
        check(out, "train.py")


def test_the_working_directory_home_and_their_parents_are_never_emptied(tmp_path,
                                                                        monkeypatch):
    work = tmp_path / "home" / "me" / "project"
    with writing(work, "evaluate.py"):
        atomic_write_text(work / "a.csv", "1")
    monkeypatch.chdir(work)
    monkeypatch.setenv("HOME", str(tmp_path / "home" / "me"))
    for target, why in ((".", "is the working directory"), ("..", "is the home directory"),
                        (str(tmp_path / "home"), "holds the working directory")):
        with pytest.raises(OutputError, match=why):
            check(Path(target), "evaluate.py", overwrite=True)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(OutputError, match="is the home directory"):
        check(Path("~"), "evaluate.py", overwrite=True)
    assert (work / "a.csv").exists()


def test_a_nested_tools_folder_is_part_of_the_outer_output(tmp_path):
    out = tmp_path / "demo"
    with writing(out, "demo.py"):
        atomic_write_text(out / "REPORT.md", "r")
        with writing(out / "run", "train.py"):
            atomic_write_text(out / "run" / "model.zip", "m")
    assert json.loads((out / MANIFEST).read_text())["dirs"] == ["run"]
    assert foreign(out) == []
    outdir.remove_written(out)
    assert list(out.iterdir()) == []


def test_an_interrupted_run_removes_only_what_it_wrote(tmp_path):
    out = tmp_path / "new"
    with writing(out, "train.py") as folder:
        atomic_write_text(out / "run.json", "{}")
        folder.discard()
    assert not out.exists()
    mine = plant(tmp_path / "kept")
    with writing(tmp_path / "kept" / "run", "train.py") as folder:
        atomic_write_text(tmp_path / "kept" / "run" / "run.json", "{}")
        folder.discard()
    assert survives(mine) and not (tmp_path / "kept" / "run").exists()


# ---------------------------------------------------------------- every writer, every flag
@pytest.mark.parametrize("flags", [[], ["--overwrite"]])
def test_train_never_deletes_a_planted_file(flags, tmp_path):
    mine = plant(tmp_path / "out")
    r = call("train.py", "--algo", "ppo", "--decisions", "64", "--out",
             str(tmp_path / "out"), *flags)
    assert r.returncode == 2 and THESIS in r.stderr and survives(mine)
    (tmp_path / "out" / "run.json").write_text("{}")  # looks like a run, is not ours
    r = call("train.py", "--resume", str(tmp_path / "out"), "--decisions", "64")
    assert r.returncode == 2 and survives(mine)


@pytest.mark.parametrize("flags", [[], ["--overwrite"]])
def test_evaluate_never_deletes_a_planted_file(flags, tmp_path):
    for out in (tmp_path / "out", Path(".")):
        mine = plant(tmp_path / "out") if out != Path(".") else None
        r = call("evaluate.py", "--policy", "zero", "--task", "step", "--episodes", "1",
                 "--out", str(out), *flags)
        assert r.returncode == 2, r.stderr
        assert "--out" in r.stderr and (mine is None or survives(mine))
    r = call("evaluate.py", "reproduce-paper", "--out", str(tmp_path / "out"), *flags)
    assert r.returncode == 2 and THESIS in r.stderr and survives(tmp_path / "out" / THESIS)


def test_evaluate_overwrite_replaces_its_own_results_only(tmp_path):
    out = tmp_path / "eval"
    args = ["--policy", "zero", "--policy", "baseline-colocated", "--task", "step",
            "--episodes", "2", "--out", str(out), "--no-progress"]
    assert call("evaluate.py", *args).returncode == 0
    listed = set(json.loads((out / MANIFEST).read_text())["files"])
    assert {"results.json", "results.md", "step.png", "cost_ratios.png"} <= listed
    assert listed | {MANIFEST} == {p.relative_to(out).as_posix()
                                   for p in out.rglob("*") if p.is_file()}
    assert call("evaluate.py", *args).returncode == 2  # no --overwrite: refused
    assert call("evaluate.py", *args, "--overwrite").returncode == 0
    mine = plant(out)
    r = call("evaluate.py", *args, "--overwrite")
    assert r.returncode == 2 and THESIS in r.stderr and survives(mine)


def test_demo_never_deletes_a_planted_file(tmp_path):
    mine = plant(tmp_path / "demo")
    r = subprocess.run([sys.executable, str(ROOT / "demo.py"), "--out", str(tmp_path / "demo"),
                        "--decisions", "64"], capture_output=True, text=True, cwd=ROOT,
                       timeout=300)
    assert r.returncode == 2 and THESIS in r.stderr and survives(mine)
    assert "--overwrite" not in r.stderr  # (the demo has no such flag: it always replaces)


def test_ship_and_optimize_never_delete_a_planted_file(tmp_path):
    from tendon_gym.agents.learning.ship import ship

    run = tmp_path / "run"
    with writing(run, "train.py"):
        atomic_write_text(run / "best_model.zip", "m")
    mine = plant(tmp_path / "models" / "x_s0")
    with pytest.raises(OutputError, match=THESIS):
        ship(run, tmp_path / "models" / "x_s0")
    assert survives(mine)
    ship(run, tmp_path / "models" / "y_s0")  # a new one is written, then replaced
    ship(run, tmp_path / "models" / "y_s0")
    assert json.loads((tmp_path / "models" / "y_s0" / MANIFEST).read_text())["tool"] == "ship"
    mine = plant(tmp_path / "study")
    r = call("train.py", "--algo", "ppo", "--optimize", "--n-trials", "1", "--decisions",
             "64", "--out", str(tmp_path / "study"))
    assert r.returncode == 2 and THESIS in r.stderr and survives(mine)


def test_every_writer_goes_through_the_manifest():
    """No tool module deletes files or writes them around the manifest (the rule the
    suite cannot see otherwise)."""
    import re

    allowed = {ROOT / "agents" / "common" / "outdir.py", ROOT / "agents" / "common" / "io.py"}
    paths = [*sorted((ROOT / "agents").rglob("*.py")),
             *sorted((ROOT / "tendon_gym" / "sysid").glob("*.py")), ROOT / "demo.py"]
    assert len(paths) > 40  # every room's modules
    for path in paths:
        if path in allowed:
            continue
        text = path.read_text()
        for pattern in (r"rmtree\(", r"\.unlink\(", r"os\.remove\(", r"\.savefig\(",
                        r"\.write_text\(", r"open\([^)]*[\"']w"):
            assert not re.search(pattern, text), f"{path.name}: {pattern}"


def test_time_to_quality_never_deletes_a_planted_file(tmp_path):
    from tests.test_compare import _benchmark

    mine = plant(tmp_path / "ttq")
    with pytest.raises(OutputError, match=THESIS):
        _benchmark("time_to_quality").main(["--train", "ppo", "--seed", "7", "--minutes",
                                            "0.01", "--out", str(tmp_path / "ttq")])
    assert survives(mine)


def test_a_manifest_temp_file_left_by_a_killed_writer_is_removed_at_the_next_save(tmp_path):
    """A process killed while it wrote the manifest leaves its temp file; the next writer
    (holding the folder's lock, so no live writer is mid-write) removes it, and nothing
    foreign is left. Other dotfiles are the user's and stay."""
    out = tmp_path / "run"
    with writing(out, "train.py") as folder:
        atomic_write_text(out / "a.txt", "a")
        (out / f".{MANIFEST}.99999.tmp").write_text("{half a manifest")
        (out / ".mine").write_text("the user's")
        folder.save()
    assert not (out / f".{MANIFEST}.99999.tmp").exists()
    assert foreign(out) == [".mine"]
