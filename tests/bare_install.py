"""The bare-install check (``make bare``, part of ``make test``): the wheel in ``dist/`` installed
into a fresh virtual environment with its dependencies only (no extras, no torch), then
``eirl demo`` from an empty folder outside the checkout, with no EIRL_* variable set. It must
decode real EEG (the decoder channel on the pool shipped in the wheel) and write its figures.
Prints the wheel's size, the package data's size and the demo's wall time.

Usage: python tests/bare_install.py dist/eirl-*.whl
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path


def main(wheel: str) -> int:
    whl = Path(wheel).resolve()
    with zipfile.ZipFile(whl) as z:
        data = sum(i.file_size for i in z.infolist() if i.filename.startswith("eirl/data/"))
    print(f"wheel {whl.name}: {whl.stat().st_size / 1e6:.2f} MB; package data (eirl/data/) {data / 1e6:.2f} MB")
    if data >= 2_000_000:
        print("bare install: the package data is over 2 MB", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory(prefix="eirl-bare-") as tmp:
        venv, work = Path(tmp) / "venv", Path(tmp) / "work"
        work.mkdir()
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=600)
        py = venv / "bin" / "python"
        subprocess.run(
            [str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", str(whl)], check=True, timeout=1800
        )
        env = {k: v for k, v in os.environ.items() if not k.startswith("EIRL_") and k != "PYTHONPATH"}
        started = time.perf_counter()
        r = subprocess.run(
            [str(venv / "bin" / "eirl"), "demo", "--out", "run", "--quiet"],
            cwd=work,
            env=env,
            capture_output=True,
            text=True,
            timeout=1800,
        )
        wall = time.perf_counter() - started
        if r.returncode != 0:
            print(f"bare install: eirl demo failed ({r.returncode}):\n{r.stdout}\n{r.stderr}", file=sys.stderr)
            return 1
        results = json.loads((work / "run" / "results.json").read_text())
        channel = results["channel"]
        figures = sorted(p.name for p in (work / "run").glob("*.png"))
        problems = []
        if channel["kind"] != "decoder":
            problems.append(f"channel {channel['kind']!r}, not the decoder channel")
        if channel.get("pool", {}).get("source") != "packaged":
            problems.append(f"pool {channel.get('pool')!r}, not the packaged one")
        if not figures:
            problems.append("no figures written")
        torch = subprocess.run([str(py), "-c", "import torch"], capture_output=True, timeout=120).returncode == 0
        if torch:
            problems.append("torch got installed without the train extra")
        if problems:
            print("bare install: " + "; ".join(problems), file=sys.stderr)
            return 1
        print(
            f"bare install: eirl demo from an empty folder in {wall:.1f} s — decoder channel on "
            f"{len(channel['pool']['recordings'])} packaged held-out recordings, measured command accuracy "
            f"{100 * channel['executed']['accuracy']:.1f} % ({100 * channel['expected_accuracy']['mean']:.1f} % expected), figures {', '.join(figures)}"
        )
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        raise SystemExit(2)
    raise SystemExit(main(sys.argv[1]))
