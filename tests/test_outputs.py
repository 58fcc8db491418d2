"""Output folders (``--out``): a command replaces only a folder it wrote itself (its marker file
lists everything in it) or an empty one, never a folder holding a user's file unless ``--force``
is given; ``--out .`` is refused; a failure leaves nothing behind, old folder untouched."""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path

import eirl
import pytest
from eirl import stages
from eirl.cli import main

SAFE = ["RRRRRRRDDDDDDD", "RRRRRRDRDDDDDD", "RRRRRDRRDDDDDD"]


@pytest.fixture
def demos(tmp_path: Path) -> Path:
    path = tmp_path / "experts.mcap"
    eirl.Demonstrations.from_actions(eirl.GridWorld(eirl.GridMap.builtin("8x8")), SAFE).save(path)
    return path


@pytest.fixture
def in_folder(tmp_path: Path) -> Iterator[Path]:
    old = Path.cwd()
    os.chdir(tmp_path)
    try:
        yield tmp_path
    finally:
        os.chdir(old)


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    try:
        rc = main(argv)
    except SystemExit as e:
        rc = int(e.code or 0)
    return rc, capsys.readouterr().err


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".") and p.name != stages.MARKER)


def test_a_folder_with_a_user_file_is_never_replaced(
    tmp_path: Path, demos: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mydata = tmp_path / "mydata"
    mydata.mkdir()
    (mydata / "notes.txt").write_text("x\n")
    for argv in (["irl", str(demos), "--all"], ["demo", "--channel", "perfect", "--quiet"]):
        rc, err = run([*argv, "--out", str(mydata)], capsys)
        assert rc == 2, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "--force" in lines[0] and str(mydata) in lines[0], err
        assert sorted(p.name for p in mydata.iterdir()) == ["notes.txt"]
        assert (mydata / "notes.txt").read_text() == "x\n"
        assert leftovers(tmp_path) == []


def test_a_folder_eirl_wrote_is_replaced_and_force_replaces_any(
    tmp_path: Path, demos: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert run(["irl", str(demos), "--all", "--out", str(out)], capsys)[0] == 0
    marker = json.loads((out / stages.MARKER).read_text())
    assert set(marker["paths"]) == {"weights.json", "report.md"}
    assert run(["irl", str(demos), "--all", "--out", str(out), "--method", "projection"], capsys)[0] == 0
    assert json.loads((out / "weights.json").read_text())["method"] == "projection"
    # A user's file added to a folder EIRL wrote makes it the user's.
    (out / "mine.txt").write_text("keep")
    rc, err = run(["irl", str(demos), "--all", "--out", str(out)], capsys)
    assert rc == 2 and "--force" in err and (out / "mine.txt").read_text() == "keep"
    assert run(["irl", str(demos), "--all", "--out", str(out), "--force"], capsys)[0] == 0
    assert not (out / "mine.txt").exists() and (out / "weights.json").is_file()
    assert leftovers(tmp_path) == []
    # --force kept the user's folder aside, whole.
    (aside,) = [p for p in tmp_path.iterdir() if p.name.startswith("out.replaced-")]
    assert (aside / "mine.txt").read_text() == "keep"
    # An empty folder holds nothing to lose.
    empty = tmp_path / "empty"
    empty.mkdir()
    assert run(["irl", str(demos), "--all", "--out", str(empty)], capsys)[0] == 0
    assert (empty / "weights.json").is_file()


@pytest.mark.parametrize("out", [".", "..", "./"])
def test_out_dot_is_refused_and_leaves_nothing(
    out: str, in_folder: Path, demos: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = sorted(p.name for p in in_folder.parent.iterdir())
    for force in ([], ["--force"]):
        rc, err = run(["irl", str(demos), "--all", "--out", out, *force], capsys)
        assert rc == 2 and len(err.strip().splitlines()) == 1 and "current folder" in err, err
    assert sorted(p.name for p in in_folder.iterdir()) == ["experts.mcap"]
    assert sorted(p.name for p in in_folder.parent.iterdir()) == before


def test_a_file_is_not_replaced_by_a_folder(tmp_path: Path, demos: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "out"
    f.write_text("mine")
    rc, err = run(["irl", str(demos), "--all", "--out", str(f), "--force"], capsys)
    assert rc == 2 and "not a folder" in err and f.read_text() == "mine"


@pytest.mark.parametrize("exc", [RuntimeError("disk on fire"), KeyboardInterrupt()])
def test_a_failure_leaves_no_partial_folder_and_the_old_one_untouched(tmp_path: Path, exc: BaseException) -> None:
    out = tmp_path / "out"
    with pytest.raises(type(exc)), stages.atomic_dir(out) as tmp:
        (tmp / "half.json").write_text("{")
        raise exc
    assert list(tmp_path.iterdir()) == []
    with stages.atomic_dir(out) as tmp:
        (tmp / "a.txt").write_text("first")
    with pytest.raises(type(exc)), stages.atomic_dir(out) as tmp:
        (tmp / "a.txt").write_text("second")
        raise exc
    assert (out / "a.txt").read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_nested_folders_are_listed_in_the_marker(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with stages.atomic_dir(out) as tmp:
        (tmp / "rollouts").mkdir()
        (tmp / "rollouts" / "a.mcap").write_bytes(b"x")
    with stages.atomic_dir(out) as tmp:  # replaces its own nested output
        (tmp / "b.txt").write_text("b")
    assert sorted(p.name for p in out.iterdir()) == [stages.MARKER, "b.txt"]
    with stages.atomic_dir(out) as tmp:
        (tmp / "rollouts").mkdir()
    (out / "rollouts" / "user.txt").write_text("mine")  # a user's file deep inside
    with pytest.raises(stages.OutputExistsError, match="--force"), stages.atomic_dir(out):
        pass
    assert (out / "rollouts" / "user.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_an_older_output_with_a_read_only_subfolder_is_replaced_without_leftovers(tmp_path: Path) -> None:
    """``eirl demo`` over an older output whose ``rollouts/`` is read-only: replaced, and no
    hidden temporary folder is left beside it."""
    out = tmp_path / "out"
    with stages.atomic_dir(out) as tmp:
        (tmp / "rollouts").mkdir()
        (tmp / "rollouts" / "a.mcap").write_bytes(b"x")
    (out / "rollouts").chmod(0o555)
    try:
        with stages.atomic_dir(out) as tmp:
            (tmp / "b.txt").write_text("b")
    finally:
        for p in tmp_path.rglob("*"):
            if p.is_dir():
                p.chmod(0o755)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert sorted(p.name for p in out.iterdir()) == [stages.MARKER, "b.txt"]


def test_a_file_output_is_replaced_only_when_eirl_wrote_it(tmp_path: Path) -> None:
    out = tmp_path / "policy.json"
    stages.write_file(out, "first\n")
    stages.write_file(out, "second\n")  # its own: replaced
    assert out.read_text() == "second\n"
    out.write_text("edited\n")  # edited by the user: now the user's
    with pytest.raises(stages.OutputExistsError, match="--force"):
        stages.write_file(out, "third\n")
    assert out.read_text() == "edited\n"
    stages.write_file(out, "third\n", force=True)
    (aside,) = [p for p in tmp_path.iterdir() if p.name.startswith("policy.json.replaced-")]
    assert aside.read_text() == "edited\n" and out.read_text() == "third\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([".eirl-outputs", aside.name, "policy.json"])
