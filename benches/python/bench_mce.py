"""One MCE iteration on the slippery 8x8 map, horizon 200: ``imitation`` against eirl, same run.

One iteration is the soft backup over the horizon plus the occupancy of its time-indexed policy:
``imitation.algorithms.mce_irl.mce_partition_fh`` + ``mce_occupancy_measures`` (numpy), and
``eirl.soft_value_iteration`` + ``eirl.state_occupancy`` called from Python (the arrays cross
both ways). Both sides solve the same model: EIRL's, rewritten in ``imitation``'s conventions
exactly as ``imitation_reference.py`` does (65 states, horizon 201); the reward is the default
features times the weights of ``benches/mce.rs``, γ = 0.99. The issue's target: eirl at least
100x faster than ``imitation``.

Everything is measured in this one invocation. The two sides alternate in ``--rounds`` rounds
(each a batch of calls per side, timed by wall clock and by this process's CPU time); the ratio
of each round is taken, and the report gives the median over rounds (the machine may be
shared: the median of same-round ratios is what to quote). Unless ``--no-cargo``, the criterion
bench ``mce/iteration_8x8_slippery_h200`` (``benches/mce.rs``, the Rust functions alone) is run
in the middle of the rounds — ``cargo bench -p eirl-benches --bench mce -- --noplot iteration``
— and its estimate read from this run's criterion output (never a stale one: the file must be
newer than the start of the run).

Needs ``imitation``: ``bash benches/python/setup_imitation.sh``, then
``.venv-imitation/bin/python benches/python/bench_mce.py [--rounds 9] [--no-cargo]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import eirl
import numpy as np

REPO = Path(__file__).resolve().parents[2]
BENCH_ID = "mce/iteration_8x8_slippery_h200"
W = np.array([0.1, -0.2, -0.6, -2.0, 3.0, -0.7])
GAMMA, HORIZON = 0.99, 200


def per_call(fn: Callable[[], object], calls: int) -> tuple[float, float]:
    """(wall, CPU) seconds per call over a batch of ``calls`` calls."""
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - w0) / calls, (time.process_time() - c0) / calls


def read_criterion(since: float) -> tuple[float, Path] | None:
    """Criterion's estimate (s) for ``BENCH_ID``, if written after ``since`` (a time stamp)."""
    root = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target")) / "criterion"
    for bench in root.glob("*/*/new/benchmark.json"):
        if json.loads(bench.read_text()).get("full_id") != BENCH_ID:
            continue
        path = bench.with_name("estimates.json")
        if path.stat().st_mtime < since:
            return None
        est = json.loads(path.read_text())
        return (est.get("slope") or est["median"])["point_estimate"] * 1e-9, path
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=9, help="alternating rounds of both sides (default 9)")
    parser.add_argument("--imitation-calls", type=int, default=5, help="imitation calls per round (default 5)")
    parser.add_argument("--eirl-calls", type=int, default=200, help="eirl calls per round (default 200)")
    parser.add_argument("--no-cargo", action="store_true", help="do not run the criterion bench")
    args = parser.parse_args()
    if min(args.rounds, args.imitation_calls, args.eirl_calls) < 1:
        parser.error("--rounds, --imitation-calls and --eirl-calls must be at least 1")

    import imitation
    import imitation_reference as ref
    from imitation.algorithms import mce_irl
    from seals import base_envs

    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), is_slippery=True)
    r = np.asarray(eirl.default_features(world.map) @ W)
    t, reward, start = ref.augmented(world, r, GAMMA)
    env = base_envs.TabularModelMDP(
        transition_matrix=t, reward_matrix=reward, horizon=HORIZON + 1, initial_state_dist=start
    )

    def imitation_iteration() -> None:
        _, _, pi = mce_irl.mce_partition_fh(env, reward=reward, discount=GAMMA)
        mce_irl.mce_occupancy_measures(env, reward=reward, pi=pi, discount=GAMMA)

    def eirl_iteration() -> None:
        _, _, pi = eirl.soft_value_iteration(world, r, gamma=GAMMA, horizon=HORIZON)
        eirl.state_occupancy(world, pi, gamma=GAMMA, horizon=HORIZON)

    imitation_iteration()
    eirl_iteration()
    started = time.time()
    rounds: list[tuple[tuple[float, float], tuple[float, float]]] = []
    rust = None
    for k in range(args.rounds):
        rounds.append((per_call(imitation_iteration, args.imitation_calls), per_call(eirl_iteration, args.eirl_calls)))
        if k == args.rounds // 2 and not args.no_cargo:
            cmd = ["cargo", "bench", "-p", "eirl-benches", "--bench", "mce", "--", "--noplot", "iteration"]
            print("running:", " ".join(cmd), flush=True)
            subprocess.run(cmd, cwd=REPO, check=True)
            rust = read_criterion(started)
            if rust is None:
                print(f"criterion wrote no fresh estimate for {BENCH_ID}")

    med = statistics.median
    im_wall, im_cpu = med(i[0] for i, _ in rounds), med(i[1] for i, _ in rounds)
    py_wall, py_cpu = med(e[0] for _, e in rounds), med(e[1] for _, e in rounds)
    ratio_wall = med(i[0] / e[0] for i, e in rounds)
    ratio_cpu = med(i[1] / e[1] for i, e in rounds if e[1] > 0)
    print(f"imitation {imitation.__version__}, numpy {np.__version__}, eirl {eirl.__version__}")
    print(
        f"one MCE iteration, 8x8 slippery, horizon {HORIZON}, γ = {GAMMA}: medians over {args.rounds} "
        f"alternating rounds ({args.imitation_calls} imitation / {args.eirl_calls} eirl calls each)"
    )
    print(f"  {'':58} {'wall':>10} {'CPU':>10}")
    print(f"  {'imitation mce_partition_fh + mce_occupancy_measures':58} {im_wall * 1e3:8.3f}ms {im_cpu * 1e3:8.3f}ms")
    print(
        f"  {'eirl from Python (soft_value_iteration + state_occupancy)':58} {py_wall * 1e3:8.3f}ms {py_cpu * 1e3:8.3f}ms"
    )
    print(f"  {'ratio (median of the rounds own ratios)':58} {ratio_wall:9.1f}x {ratio_cpu:9.1f}x")
    spread = sorted(i[0] / e[0] for i, e in rounds)
    print(f"  wall ratios of the rounds, lowest to highest: {', '.join(f'{x:.0f}' for x in spread)}")
    verdict = "meets" if ratio_wall >= 100 else "MISSES"
    print(
        f"eirl / imitation = {ratio_wall:.0f}x by wall clock ({ratio_cpu:.0f}x by CPU time): {verdict} the 100x target"
    )
    if rust is not None:
        t_rs, path = rust
        print(
            f"  Rust alone (criterion, run in this invocation): {t_rs * 1e3:.3f} ms = {im_wall / t_rs:.0f}x the "
            f"median imitation wall time ({path})"
        )


if __name__ == "__main__":
    main()
