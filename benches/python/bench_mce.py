"""One MCE iteration on the slippery 8x8 map, horizon 200: ``imitation`` against eirl, same run.

One iteration is the soft backup over the horizon plus the occupancy of its time-indexed policy:
``imitation.algorithms.mce_irl.mce_partition_fh`` + ``mce_occupancy_measures`` (numpy), and
``eirl.soft_value_iteration`` + ``eirl.state_occupancy`` called from Python (the arrays cross
both ways) and the Rust functions alone, read from criterion's result of bench
``mce/iteration_8x8_slippery_h200`` (``benches/mce.rs``; with ``--rerun``, or when absent, it
runs ``cargo bench -p eirl-benches --bench mce -- --noplot iteration``). Both sides solve the same
model: EIRL's, rewritten in ``imitation``'s conventions exactly as ``imitation_reference.py``
does (65 states, horizon 201); the reward is the default features times the weights of
``benches/mce.rs``, γ = 0.99. The issue's target: eirl at least 100x faster than ``imitation``.

Needs ``imitation``: ``bash benches/python/setup_imitation.sh``, then
``.venv-imitation/bin/python benches/python/bench_mce.py [--repeats 20] [--rerun] [--no-cargo]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import eirl

REPO = Path(__file__).resolve().parents[2]
BENCH_ID = "mce/iteration_8x8_slippery_h200"
W = np.array([0.1, -0.2, -0.6, -2.0, 3.0, -0.7])
GAMMA, HORIZON = 0.99, 200


def best(fn: Callable[[], object], repeats: int) -> float:
    """The fastest of ``repeats`` calls, in seconds (after one warm-up call)."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def read_criterion() -> tuple[float, Path] | None:
    root = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target")) / "criterion"
    for bench in root.glob("*/*/new/benchmark.json"):
        if json.loads(bench.read_text()).get("full_id") != BENCH_ID:
            continue
        est = json.loads(bench.with_name("estimates.json").read_text())
        return (est.get("slope") or est["median"])["point_estimate"] * 1e-9, bench.with_name("estimates.json")
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--rerun", action="store_true", help="rerun the criterion bench even if a result exists")
    parser.add_argument("--no-cargo", action="store_true", help="never run cargo; skip the Rust figure if absent")
    args = parser.parse_args()

    import imitation
    from imitation.algorithms import mce_irl
    from seals import base_envs

    import imitation_reference as ref

    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), is_slippery=True)
    r = np.asarray(eirl.default_features(world.map) @ W)
    t, reward, start = ref.augmented(world, r, GAMMA)
    env = base_envs.TabularModelMDP(transition_matrix=t, reward_matrix=reward, horizon=HORIZON + 1, initial_state_dist=start)

    def imitation_iteration() -> None:
        _, _, pi = mce_irl.mce_partition_fh(env, reward=reward, discount=GAMMA)
        mce_irl.mce_occupancy_measures(env, reward=reward, pi=pi, discount=GAMMA)

    def eirl_iteration() -> None:
        _, _, pi = eirl.soft_value_iteration(world, r, gamma=GAMMA, horizon=HORIZON)
        eirl.state_occupancy(world, pi, gamma=GAMMA, horizon=HORIZON)

    rust = None if args.rerun else read_criterion()
    if rust is None and not args.no_cargo:
        cmd = ["cargo", "bench", "-p", "eirl-benches", "--bench", "mce", "--", "--noplot", "iteration"]
        print("running:", " ".join(cmd), flush=True)
        subprocess.run(cmd, cwd=REPO, check=True)
        rust = read_criterion()

    t_im = best(imitation_iteration, args.repeats)
    t_py = best(eirl_iteration, args.repeats)
    print(f"imitation {imitation.__version__}, numpy {np.__version__}, eirl {eirl.__version__}")
    print(f"one MCE iteration, 8x8 slippery, horizon {HORIZON}, γ = {GAMMA} (best of {args.repeats})")
    print(f"  imitation mce_partition_fh + mce_occupancy_measures  {t_im * 1e3:9.3f} ms")
    print(f"  eirl from Python (soft_value_iteration + state_occupancy) {t_py * 1e3:9.3f} ms  {t_im / t_py:7.1f}x")
    verdict = "meets" if t_im / t_py >= 100 else "MISSES"
    print(f"eirl / imitation = {t_im / t_py:.0f}x (same run, best of {args.repeats} each): {verdict} the 100x target")
    if rust is not None:
        t_rs, path = rust
        print(f"  Rust alone: {t_rs * 1e3:.3f} ms = {t_im / t_rs:.0f}x (criterion's estimate, a mean over its "
              f"samples taken in another run; {path})")

if __name__ == "__main__":
    main()
