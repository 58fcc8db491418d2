"""Wall time of one ``eirl train-decoder`` sweep under each executor: serial, process (``--jobs``
workers) and a local Ray cluster of ``--jobs`` CPUs, in one run, and Ray's overhead against
``process`` (issue 13: aim under 10 %).

The sweep is the same for every executor (by default task A-E, all 100 recordings per set, both
protocols, 5 folds: 10 units; rates 0.5 and 0.9; 3 dense / 1 ADMM / 2 retraining epochs), so the
three ``metrics.json`` tables must be identical, and the script checks that they are. Ray's
overhead is mostly fixed (starting and stopping the local cluster, putting the task's windows in
its object store): the script also prints it in seconds, which is what it adds to a full sweep
(about 30 minutes on a 2-core machine).

Usage: ``EIRL_BONN_DIR=DIR python benches/python/bench_executors.py [--jobs 2]
[--recordings-per-set 100] [--executors serial,process,ray]`` (needs the ``train`` extra, and the
``ray`` extra for the Ray executor).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=os.environ.get("EIRL_BONN_DIR"), help="the Bonn folder (or EIRL_BONN_DIR)")
    ap.add_argument("--task", default="A-E")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--recordings-per-set", type=int, default=100)
    ap.add_argument("--executors", default="serial,process,ray")
    args = ap.parse_args()
    if not args.data:
        raise SystemExit("bench_executors.py: give the Bonn folder with --data DIR or EIRL_BONN_DIR")
    from eirl.train.cli import main as train

    sweep = [
        "train-decoder",
        "--task",
        args.task,
        "--recordings-per-set",
        str(args.recordings_per_set),
        "--rates",
        "0.5,0.9",
        "--epochs-dense",
        "3",
        "--epochs-admm",
        "1",
        "--epochs-retrain",
        "2",
        "--export-rate",
        "none",
        "--jobs",
        str(args.jobs),
        "--no-progress",
        "--data",
        args.data,
    ]
    times: dict[str, float] = {}
    tables: dict[str, object] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for executor in args.executors.split(","):
            out = Path(tmp) / executor
            t = time.perf_counter()
            assert train([*sweep, "--executor", executor, "--out", str(out)]) == 0
            times[executor] = time.perf_counter() - t
            tables[executor] = json.loads((out / "metrics.json").read_text())["cv"]
            print(f"{executor:8s} {times[executor]:7.1f} s", flush=True)
    first = next(iter(tables.values()))
    same = all(t == first for t in tables.values())
    print(f"tables identical across {', '.join(tables)}: {same}")
    if "process" in times and "ray" in times:
        extra = times["ray"] - times["process"]
        print(
            f"ray against process: {extra:+.1f} s ({100 * extra / times['process']:+.1f} %); "
            f"on a 30-minute sweep that is {100 * extra / 1800:+.2f} %"
        )
    if "serial" in times and "process" in times:
        print(f"process ({args.jobs}) against serial: {times['serial'] / times['process']:.2f}x")
    if not same:
        raise SystemExit("the executors gave different tables")


if __name__ == "__main__":
    main()
