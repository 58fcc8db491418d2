"""The numbers README.md quotes about ``eirl demo``, produced by running it.

    python scripts/readme_numbers.py            # (re)writes docs/readme_numbers.json
    python scripts/readme_numbers.py --check    # exit 1 if the committed file differs

Runs ``eirl demo`` (its defaults, from the repository root, so that the shipped decoder in
``models/`` is the one found, and with ``EIRL_BONN_DIR`` / ``EIRL_DECODER`` removed from the
environment, so that the result does not depend on the machine) for seeds 0, 1, 2 with 5 votes
(the default) and 1 vote (the paper), with 3 and 7 votes for the vote-accuracy table, and once
on the perfect channel (the risk-neutral control the README quotes), and on the confusion
channel by name with 5 and 1 votes (the end-to-end runs of ``tests/test_demo.py``). From each run's
``results.json`` and ``demonstrations.mcap`` it keeps what the README states: the channel, the
qualification counts, each method's greedy path (steps, risk, goal) and the exact per-command
accuracy. Floats are rounded to 6 decimals, so the file is the same on every machine.

``tests/test_readme_numbers.py`` re-runs this script and compares with the committed file, and
checks every README sentence that quotes it. When the demo changes (its default channel, its
settings), run this script, commit the file, and let that test name the README sentences to
update.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "readme_numbers.json"
SEEDS = (0, 1, 2)
VOTES = (5, 1)
ACCURACY_VOTES = (1, 3, 5, 7)
METHODS = ("experts", "eirl_lam0", "eirl_lam0.5", "eirl_lam1", "q_learning", "astar", "risk_neutral")


def rounded(value: Any) -> Any:
    """``value`` with every float rounded to 6 decimals (JSON-stable across machines)."""
    if isinstance(value, float):
        return round(value, 6)
    if isinstance(value, dict):
        return {k: rounded(v) for k, v in value.items()}
    if isinstance(value, list):
        return [rounded(v) for v in value]
    return value


def run_demo(args: list[str], scratch: Path) -> tuple[dict[str, Any], Path]:
    """``eirl demo ARGS --out SCRATCH/…`` as a user runs it; its results and its folder."""
    out = scratch / f"run{len(list(scratch.iterdir()))}"
    env = {k: v for k, v in os.environ.items() if k not in ("EIRL_BONN_DIR", "EIRL_DECODER")}
    cmd = [sys.executable, "-m", "eirl.cli", "demo", *args, "--quiet", "--out", str(out)]
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    if r.returncode != 0:
        raise SystemExit(f"eirl demo {' '.join(args)} failed ({r.returncode}):\n{r.stderr}")
    return json.loads((out / "results.json").read_text(encoding="utf-8")), out


def summary(args: list[str], results: dict[str, Any], folder: Path) -> dict[str, Any]:
    """What the README may quote of one run."""
    import eirl

    grid = eirl.GridMap.builtin(results["map"]["name"])
    demos = eirl.Demonstrations.load(folder / "demonstrations.mcap")
    goals = set(grid.goals)
    at_goal = [i for i in range(len(demos)) if demos.states(i)[-1] in goals]
    calm = [i for i in at_goal if not demos.metadata(i)["wind_pushed"]]
    d, q, ch = results["demonstrations"], results["qualified"], results["channel"]
    return {
        "command": "eirl demo " + " ".join(args),
        "channel": ch["kind"],
        "votes": ch.get("votes"),
        "executed_accuracy": ch.get("executed", {}).get("accuracy"),
        "expected_accuracy": ch.get("expected_accuracy"),
        "demonstrations": {
            "trajectories": d["trajectories"],
            "reached_goal": d["reached_goal"],
            "wind_pushed": d["wind_pushed"],
            "reached_goal_unpushed": len(calm),
        },
        "qualified": {
            "rule": q["rule"],
            "strict": q["strict"],
            "experts": q["trajectories"],
            "longest": max(q["steps"]),
        },
        "greedy": {
            key: {k: results["methods"][key]["greedy"][k] for k in ("steps", "risk", "reached_goal")}
            for key in METHODS
            if key in results["methods"]
        },
        "context": {
            "shortest_paths": results["context"]["shortest_paths"],
            "astar_orders": {k: results["context"]["astar_orders"][k] for k in ("min", "mean", "max")},
            "shaped_q_seeds": {k: results["context"]["shaped_q_seeds"][k] for k in ("min", "mean", "max")},
        },
    }


def generate(log: bool = True) -> dict[str, Any]:
    """Every run; the JSON-ready file content."""
    runs: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="eirl-readme-") as tmp:
        scratch = Path(tmp)
        plan = [(f"seed{s}_votes{v}", ["--seed", str(s), "--votes", str(v)]) for v in VOTES for s in SEEDS]
        plan += [(f"seed0_votes{v}", ["--seed", "0", "--votes", str(v)]) for v in ACCURACY_VOTES if v not in VOTES]
        plan += [("perfect_seed0", ["--seed", "0", "--channel", "perfect"])]
        # The confusion channel by name (tests/test_demo.py's end-to-end run), whatever the default.
        plan += [
            (f"confusion_seed0_votes{v}", ["--seed", "0", "--votes", str(v), "--channel", "confusion"]) for v in VOTES
        ]
        for name, args in plan:
            if log:
                print(f"eirl demo {' '.join(args)}", file=sys.stderr, flush=True)
            results, folder = run_demo(args, scratch)
            runs[name] = summary(args, results, folder)
    accuracy = {}
    for v in ACCURACY_VOTES:
        e = runs[f"seed0_votes{v}"]["expected_accuracy"]
        if e is not None:
            accuracy[str(v)] = {"mean": e["mean"], "per_action": e["per_action"]}
    return rounded({"generated_by": "python scripts/readme_numbers.py", "runs": runs, "vote_accuracy": accuracy})


def dump(data: dict[str, Any]) -> str:
    return json.dumps(data, indent=1, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--check", action="store_true", help="compare with the committed file instead of writing it")
    p.add_argument("--out", type=Path, default=OUT, help=f"the file to write (default {OUT.relative_to(ROOT)})")
    args = p.parse_args(argv)
    text = dump(generate())
    if args.check:
        if args.out.read_text(encoding="utf-8") != text:
            print(f"{args.out} is out of date: run python scripts/readme_numbers.py", file=sys.stderr)
            return 1
        return 0
    tmp = args.out.with_name(f".{args.out.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(args.out)  # whole or not at all
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
