"""The output policy (``eirl.outputs``, README "Outputs") on every output option of every command.

The options come from the ``eirl`` parser itself: every subcommand's actions are walked, each
output option is the one its shared helper marked (``action.eirl_output``), and an option whose
name says "output" (``--out``, ``--json``, ``--save-x``, ...) but is not marked fails the test, as
does a marked one with no recipe below. Each output option is then tried, in a child process in
its own folder, against: an existing user file; the command's own input; a symlink to a user
file; a read-only folder; a 250-character name; a full disk (``RLIMIT_FSIZE``, with ``SIGXFSZ``
ignored so that writes fail with ``EFBIG``); and ``--force`` over a user's file. Nothing the user
had may change (bytes, mtime, symlink target) and nothing partial may be left.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import resource
import signal
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import eirl
import numpy as np
import pytest
from eirl import outputs
from eirl.cli import build_parser

TIMEOUT = 300.0
MAP4 = "SFFF\nFHFH\nFFFH\nHFFG\n"
#: Keys that walk the 4x4 map above from S to G (vi keys: j down, l right).
KEYS4 = b"jjlljl"


def _write_demos(path: Path) -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    eirl.Demonstrations.from_actions(world, ["RRRRRRRDDDDDDD", "RRRRRRDRDDDDDD"]).save(path)


def _write_recording(path: Path) -> None:
    x = np.cumsum(np.random.default_rng(0).integers(-40, 41, size=2 * 4097))
    np.save(path, x.astype(np.float32))


def _write_map(path: Path) -> None:
    path.write_text(MAP4)


def _write_bonn_like(path: Path) -> None:
    (path / "Z").mkdir(parents=True)
    (path / "Z" / "Z001.txt").write_text("1\n2\n")


@dataclass
class Recipe:
    """How to run one output option cheaply: the argv without the output, the input it reads
    (name → writer; ``input_arg`` the option naming it, None: a positional already in ``argv``),
    the output's file suffix, stdin, and whether the run can succeed here."""

    argv: list[str]
    inputs: dict[str, object] = field(default_factory=dict)
    own_input: str | None = None
    suffix: str = ""
    stdin: bytes = b""
    succeeds: bool = True
    env: dict[str, str] = field(default_factory=dict)


#: One recipe per (command, output option dest). A new output option needs one here.
RECIPES: dict[tuple[str, str], Recipe] = {
    ("demo", "out"): Recipe(
        ["demo", "--channel", "perfect", "--quiet", "--episodes", "100", "--rollouts", "0", "--demos", "d.mcap"],
        {"d.mcap": _write_demos},
        own_input="d.mcap",
    ),
    ("irl", "out"): Recipe(["irl", "d.mcap", "--all"], {"d.mcap": _write_demos}, own_input="d.mcap"),
    ("plan", "out"): Recipe(
        ["plan", "--method", "astar", "--map", "m.txt"], {"m.txt": _write_map}, own_input="m.txt", suffix=".json"
    ),
    ("evaluate", "json"): Recipe(
        ["evaluate", "--method", "astar", "--rollouts", "0", "--winds", "0", "--map", "m.txt"],
        {"m.txt": _write_map},
        own_input="m.txt",
        suffix=".json",
    ),
    ("record", "out"): Recipe(
        ["record", "--map", "m.txt", "--trials", "1"],
        {"m.txt": _write_map},
        own_input="m.txt",
        suffix=".mcap",
        stdin=KEYS4,
    ),
    ("stream", "out"): Recipe(
        ["stream", "--source", "replay:rec.npy", "--quiet"],
        {"rec.npy": _write_recording},
        own_input="rec.npy",
        suffix=".mcap",
    ),
    ("transfer", "out"): Recipe(
        [
            *["transfer", "--maps", "random:4:0.8:1", "--no-channels", "--episodes", "10"],
            *["--shaped-seeds", "1", "--quiet", "--jobs", "1", "--demos", "d.mcap"],
        ],
        {"d.mcap": _write_demos},
        own_input="d.mcap",
    ),
    # No Bonn data here: the command fails on it (or on the missing `train` extra) after the checks.
    ("train-decoder", "out"): Recipe(
        ["train-decoder", "--data", "bonn", "--no-progress"],
        {"bonn": _write_bonn_like},
        own_input="bonn",
        succeeds=False,
    ),
    # No network: every proxy is a closed port, so the download fails at once.
    ("fetch-bonn", "path"): Recipe(
        ["fetch-bonn", "--quiet"],
        succeeds=False,
        env={k: "http://127.0.0.1:9" for k in ("http_proxy", "https_proxy", "HTTP_PROXY", "HTTPS_PROXY")},
    ),
}


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    raise AssertionError("the eirl parser has no subcommands")


def output_options() -> list[tuple[str, str, str, str]]:
    """(command, dest, flag, kind) of every output option of every command."""
    found = []
    for name, sub in sorted(_subparsers(build_parser()).items()):
        for action in sub._actions:
            kind = getattr(action, "eirl_output", None)
            if kind is not None:
                found.append((name, action.dest, action.option_strings[0], kind))
    return found


def test_every_output_option_is_registered_and_has_a_recipe() -> None:
    unmarked = [
        f"eirl {name} {flag}"
        for name, sub in _subparsers(build_parser()).items()
        for action in sub._actions
        for flag in action.option_strings
        if outputs.looks_like_output(flag) and getattr(action, "eirl_output", None) is None
    ]
    assert unmarked == [], f"output options not declared with eirl.outputs.add_output: {unmarked}"
    found = output_options()
    assert {(c, d) for c, d, _, _ in found} >= {("plan", "out"), ("evaluate", "json"), ("demo", "out")}
    missing = [f"eirl {c} {f}" for c, d, f, _ in found if (c, d) not in RECIPES]
    assert missing == [], f"output options without a recipe in tests/test_output_policy.py: {missing}"
    for c, _, f, kind in found:
        if kind != "download":
            sub = _subparsers(build_parser())[c]
            assert any("--force" in a.option_strings for a in sub._actions), f"eirl {c} has {f} but no --force"


# ---- the cases -------------------------------------------------------------------------------


def snapshot(folder: Path) -> dict[str, tuple[object, ...]]:
    """Every path under ``folder``: a symlink's target, a file's bytes (hash), mode and mtime."""
    out: dict[str, tuple[object, ...]] = {}
    for root, dirs, files in os.walk(folder):
        for n in dirs + files:
            p = Path(root) / n
            rel = p.relative_to(folder).as_posix()
            st = os.lstat(p)
            if p.is_symlink():
                out[rel] = ("link", os.readlink(p))
            elif p.is_dir():
                out[rel] = ("dir", st.st_mode)
            else:
                out[rel] = ("file", hashlib.sha256(p.read_bytes()).hexdigest(), st.st_mode, st.st_mtime_ns)
    return out


def _child_limits(fsize: int | None) -> object:
    def limits() -> None:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if fsize is not None:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # inherited across exec: writes fail with EFBIG
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    return limits


def run_eirl(recipe: Recipe, out_args: list[str], cwd: Path, fsize: int | None = None) -> tuple[int, str]:
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", RAYON_NUM_THREADS="2", **recipe.env)
    env.pop("EIRL_DECODER", None)
    env.pop("EIRL_BONN_DIR", None)
    proc = subprocess.run(
        [sys.executable, "-m", "eirl.cli", *recipe.argv, *out_args],
        cwd=cwd,
        input=recipe.stdin,
        capture_output=True,
        timeout=TIMEOUT,
        env=env,
        preexec_fn=_child_limits(fsize),
    )
    return proc.returncode, proc.stderr.decode("utf-8", "replace")


def _one_line_error(rc: int, err: str) -> None:
    assert rc != 0 and "Traceback" not in err, err
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith(("[eirl", "eirl stream: live"))]
    assert len(lines) == 1 and lines[0].startswith("eirl"), err


def _no_temporaries(folder: Path) -> None:
    left = [rel for rel in snapshot(folder) if Path(rel).name.startswith(outputs.TMP_PREFIX)]
    assert left == [], f"temporaries left: {left}"


CASES = [(c, d, f, k) for c, d, f, k in output_options()]
IDS = [f"{c}-{f.lstrip('-')}" for c, _, f, _ in CASES]


@pytest.fixture
def work(tmp_path: Path) -> Path:
    w = tmp_path / "w"
    w.mkdir()
    return w


def _setup(recipe: Recipe, work: Path) -> None:
    for name, writer in recipe.inputs.items():
        writer(work / name)  # type: ignore[operator]
    (work / "notes.txt").write_text("my notes\n")
    os.utime(work / "notes.txt", ns=(1_000_000_000, 1_000_000_000))


@pytest.mark.parametrize(("cmd", "dest", "flag", "kind"), CASES, ids=IDS)
def test_an_existing_user_file_or_a_symlink_to_one_is_refused(
    cmd: str, dest: str, flag: str, kind: str, work: Path
) -> None:
    recipe = RECIPES[(cmd, dest)]
    _setup(recipe, work)
    os.symlink("notes.txt", work / "link")
    before = snapshot(work)
    for target in ("notes.txt", "link"):
        rc, err = run_eirl(recipe, [flag, target], work)
        _one_line_error(rc, err)
        assert snapshot(work) == before, f"{flag} {target} changed the folder: {err}"


@pytest.mark.parametrize(("cmd", "dest", "flag", "kind"), CASES, ids=IDS)
def test_the_commands_own_input_is_refused(cmd: str, dest: str, flag: str, kind: str, work: Path) -> None:
    recipe = RECIPES[(cmd, dest)]
    if recipe.own_input is None:
        pytest.skip(f"eirl {cmd} reads no input file")
    _setup(recipe, work)
    inp = recipe.own_input
    os.symlink(inp, work / "alias")
    targets = [inp, "alias", str(work / inp)]
    if (work / inp).is_file():
        os.link(work / inp, work / "hard")
        targets.append("hard")
    before = snapshot(work)
    for target in targets:
        rc, err = run_eirl(recipe, [flag, target], work)
        _one_line_error(rc, err)
        assert snapshot(work) == before, f"{flag} {target} changed the folder: {err}"
    for force in ["--force"] if kind != "download" else []:
        rc, err = run_eirl(recipe, [flag, inp, force], work)
        _one_line_error(rc, err)
        assert "input" in err, err
        assert snapshot(work) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
@pytest.mark.parametrize(("cmd", "dest", "flag", "kind"), CASES, ids=IDS)
def test_a_read_only_folder_is_refused_and_left_as_it_was(
    cmd: str, dest: str, flag: str, kind: str, work: Path
) -> None:
    recipe = RECIPES[(cmd, dest)]
    _setup(recipe, work)
    ro = work / "ro"
    ro.mkdir()
    (ro / "kept.txt").write_text("x")
    ro.chmod(0o555)
    try:
        before = snapshot(work)
        for target in ("ro/out" + recipe.suffix, "ro/a/b/out" + recipe.suffix):
            rc, err = run_eirl(recipe, [flag, target], work)
            _one_line_error(rc, err)
            assert snapshot(work) == before, err
    finally:
        ro.chmod(0o755)


@pytest.mark.parametrize(("cmd", "dest", "flag", "kind"), CASES, ids=IDS)
def test_a_250_character_name_works(cmd: str, dest: str, flag: str, kind: str, work: Path) -> None:
    recipe = RECIPES[(cmd, dest)]
    _setup(recipe, work)
    name = "n" * (250 - len(recipe.suffix)) + recipe.suffix
    before = snapshot(work)
    rc, err = run_eirl(recipe, [flag, name], work)
    assert "too long" not in err.lower(), err
    _no_temporaries(work)
    if recipe.succeeds:
        assert rc == 0, err
        assert (work / name).exists()
        # Written by eirl: a second run replaces it without --force.
        rc, err = run_eirl(recipe, [flag, name], work)
        assert rc == 0, err
    else:
        _one_line_error(rc, err)
        assert snapshot(work) == before, err
    after = snapshot(work)
    assert {k: v for k, v in after.items() if k in before} == before


@pytest.mark.parametrize(("cmd", "dest", "flag", "kind"), CASES, ids=IDS)
def test_a_full_disk_leaves_nothing_partial_and_the_old_output_untouched(
    cmd: str, dest: str, flag: str, kind: str, work: Path
) -> None:
    recipe = RECIPES[(cmd, dest)]
    _setup(recipe, work)
    target = "out" + recipe.suffix
    if recipe.succeeds:
        rc, err = run_eirl(recipe, [flag, target], work)
        assert rc == 0, err  # an older output of eirl's, to be replaced
    before = snapshot(work)
    rc, err = run_eirl(recipe, [flag, target], work, fsize=64)
    _one_line_error(rc, err)
    assert snapshot(work) == before, err
    _no_temporaries(work)


@pytest.mark.parametrize(("cmd", "dest", "flag", "kind"), CASES, ids=IDS)
def test_force_keeps_what_eirl_did_not_write(cmd: str, dest: str, flag: str, kind: str, work: Path) -> None:
    recipe = RECIPES[(cmd, dest)]
    if not recipe.succeeds or kind == "download":
        pytest.skip(f"eirl {cmd} cannot run to the end here")
    _setup(recipe, work)
    target = work / ("mine" + recipe.suffix)
    if kind == "folder":
        target.mkdir()
        (target / "notes.txt").write_text("mine\n")
    else:
        target.write_text("mine\n")
    kept = snapshot(target.parent)
    rc, err = run_eirl(recipe, [flag, target.name], work)
    _one_line_error(rc, err)
    assert "--force" in err and snapshot(target.parent) == kept
    rc, err = run_eirl(recipe, [flag, target.name, "--force"], work)
    assert rc == 0, err
    aside = [p for p in work.iterdir() if p.name.startswith(target.name + ".replaced-")]
    assert len(aside) == 1, sorted(p.name for p in work.iterdir())
    if kind == "folder":
        assert (aside[0] / "notes.txt").read_text() == "mine\n"
    else:
        assert aside[0].read_text() == "mine\n"
    _no_temporaries(work)
