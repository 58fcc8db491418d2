"""Every code block of README.md runs as written.

- ```python blocks run in a fresh folder where the repository's relative paths the README uses
  (``tests/fixtures``, ``models``) resolve, so whatever a block writes lands in that folder.
- ```sh blocks run under bash (``set -e``) in such a folder, with the ``eirl`` console script of
  this interpreter's environment on ``PATH`` and scripted key presses on standard input (for
  ``eirl record``). ``make`` lines are not run (``make test`` runs this file): the test checks
  that the Makefile has the target. The EEG block needs the Bonn data (``EIRL_BONN_DIR`` or
  ``../shared/data/bonn``, replacing the README's ``/path/to/bonn``) and torch, and runs
  ``eirl train-decoder`` with smoke-sized options appended (a few recordings, one epoch).
- ```rust blocks are run by ``cargo test -p eirl-graph --test readme``.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
TEXT = README.read_text()
BLOCKS = re.findall(r"```python\n(.*?)```", TEXT, flags=re.S)
SHELL = re.findall(r"```sh\n(.*?)```", TEXT, flags=re.S)
FENCES = re.findall(r"^```(\w*)$", TEXT, flags=re.M)
#: The safe path of the 8x8 map in vi keys, three times (for `eirl record --trials 3`), then q.
KEYS = ("lllllll" + "jjjjjjj") * 3 + "q"
#: Appended to `eirl train-decoder` lines: later options win in argparse.
SMOKE = (
    " --recordings-per-set 4 --folds 2 --fold-limit 1 --rates 0.6 --protocols segment"
    " --epochs-dense 1 --epochs-admm 1 --epochs-retrain 1 --no-progress"
)


def bonn_dir() -> Path | None:
    root = Path(os.environ.get("EIRL_BONN_DIR", ROOT.parent / "shared" / "data" / "bonn"))
    return root if (root / "Z").is_dir() else None


def workdir(tmp: Path) -> Path:
    """A folder in which the README's repository-relative paths resolve."""
    (tmp / "tests").mkdir()
    (tmp / "tests" / "fixtures").symlink_to(ROOT / "tests" / "fixtures", target_is_directory=True)
    if (ROOT / "models").is_dir():
        (tmp / "models").symlink_to(ROOT / "models", target_is_directory=True)
    return tmp


def test_readme_has_python_blocks() -> None:
    assert BLOCKS, "README.md should show the Python API"


def test_every_block_is_tested() -> None:
    # python and sh blocks run here, the one rust block in eirl-graph's tests/readme.rs
    assert set(FENCES) <= {"python", "sh", "rust", ""}, FENCES
    assert FENCES.count("rust") == 1


def test_first_screen_is_the_two_commands() -> None:
    first = SHELL[0].strip().splitlines()
    assert [line.split("#")[0].strip() for line in first] == ["make demo", "make test"]
    assert TEXT.index("make demo") < TEXT.index("## A short tour")


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_block_runs(index: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(workdir(tmp_path))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    code = compile(BLOCKS[index], f"README.md block {index}", "exec")
    exec(code, {"__name__": f"readme_block_{index}"})


@pytest.mark.parametrize("index", range(len(SHELL)))
def test_readme_shell_block_runs(index: int, tmp_path: Path) -> None:
    block = SHELL[index]
    lines = [line for line in block.splitlines() if line.strip()]
    makefile = (ROOT / "Makefile").read_text()
    for line in lines:
        if line.startswith("make "):
            target = line.split()[1]
            assert re.search(rf"^{re.escape(target)}:", makefile, flags=re.M), f"no make target {target}"
    script = [line for line in lines if not line.startswith("make ")]
    if not script:
        return
    eeg_block = "/path/to/bonn" in block or "fetch-bonn" in block
    if eeg_block:
        bonn = bonn_dir()
        if bonn is None:
            pytest.skip("the Bonn EEG data is not at EIRL_BONN_DIR or ../shared/data/bonn")
        if "train-decoder" in block and importlib.util.find_spec("torch") is None:
            pytest.skip("eirl train-decoder needs torch (the train extra)")
        script = [line.replace("/path/to/bonn", str(bonn)) for line in script]
        # the decoded moves wander: give the EEG-driven trial keys enough to end it
        keys = "lj" * 200 + "q"
    else:
        keys = KEYS
    script = [line + SMOKE if line.startswith("eirl train-decoder") else line for line in script]
    env = dict(os.environ)
    env.pop("EIRL_BONN_DIR", None)
    if "fetch-bonn" in block:
        # `eirl fetch-bonn` finds the verified local copy there and downloads nothing.
        env["EIRL_BONN_DIR"] = str(bonn_dir())
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    r = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", "\n".join(script)],
        input=keys,
        capture_output=True,
        text=True,
        cwd=workdir(tmp_path),
        env=env,
        timeout=600,
    )
    assert r.returncode == 0, f"README sh block {index} failed:\n{r.stdout[-2000:]}\n{r.stderr[-4000:]}"
