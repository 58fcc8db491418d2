"""Env steps per second on the 8x8 map: Gymnasium's FrozenLake-v1 vs eirl from Python vs Rust.

Measures, on the built-in 8x8 map with a random-action policy that resets on termination:

* Gymnasium ``FrozenLake-v1`` (``gym.make``, so with its default wrappers, as users call it),
  deterministic moves (FrozenLake has no wind);
* the same through ``eirl.envs.WindyFrozenLakeEnv`` (``gym.make("eirl/WindyFrozenLake-v0")``),
  wind 0.1;
* ``eirl.GridWorld.step`` called from Python, wind 0.1;
* the Rust ``Env::step`` with wind 0.1: this script runs ``cargo bench -p eirl-benches --bench
  gridworld -- --noplot env_step_8x8`` (bench ``gridworld/env_step_8x8/wind0.1`` of
  ``benches/gridworld.rs``) between two Gymnasium measurements and reads the estimate that run
  wrote (``target/criterion/.../new/estimates.json``, checked to be newer than the run's start):
  both sides in the same run, never a result cached from another day.

and prints each figure with its ratio to Gymnasium (issue 2: the Rust env at least 200x, aim 500x);
the Gymnasium figure is the mean of the rates measured before and after the cargo run, and both
are printed (their spread is the machine's noise).

Usage: ``python benches/python/bench_env.py [--steps 200000] [--no-cargo]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import eirl
import numpy as np

REPO = Path(__file__).resolve().parents[2]
BENCH_ID = "gridworld/env_step_8x8/wind0.1"


def steps_per_second(
    reset: Callable[[int], object],
    step: Callable[[int], tuple],
    n: int,
    repeats: int = 3,  # type: ignore[type-arg]
) -> float:
    """Best of ``repeats`` runs of ``n`` random-action steps (resetting at episode ends)."""
    actions = np.random.default_rng(0).integers(4, size=n).tolist()
    best = 0.0
    for r in range(repeats):
        reset(r)
        t0 = time.perf_counter()
        for a in actions:
            out = step(a)
            if out[2] or out[3]:
                reset(r)
        best = max(best, n / (time.perf_counter() - t0))
    return best


def gymnasium_rate(n: int) -> float:
    import gymnasium as gym

    env = gym.make("FrozenLake-v1", map_name="8x8", is_slippery=False)
    return steps_per_second(lambda s: env.reset(seed=s), env.step, n)


def eirl_gym_rate(n: int) -> float:
    import eirl.envs  # noqa: F401  (registers the id)
    import gymnasium as gym

    env = gym.make("eirl/WindyFrozenLake-v0", map_name="8x8", wind=0.1)
    return steps_per_second(lambda s: env.reset(seed=s), env.step, n)


def eirl_python_rate(n: int) -> float:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), wind=0.1)
    return steps_per_second(lambda s: world.reset(seed=s), world.step, n)


def criterion_dir() -> Path:
    return Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target")) / "criterion"


def read_criterion(since: float) -> tuple[float, Path] | None:
    """(ns per step, estimates.json) of the Rust bench, if criterion wrote one after ``since``."""
    for bench in criterion_dir().glob("*/*/new/benchmark.json"):
        meta = json.loads(bench.read_text())
        if meta.get("full_id") != BENCH_ID:
            continue
        estimates = bench.with_name("estimates.json")
        if estimates.stat().st_mtime < since:
            continue  # another day's result: not this run's
        est = json.loads(estimates.read_text())
        elements = meta["throughput"]["Elements"]
        point = (est.get("slope") or est["median"])["point_estimate"]
        return point / elements, estimates
    return None


def run_criterion() -> None:
    cmd = ["cargo", "bench", "-p", "eirl-benches", "--bench", "gridworld", "--", "--noplot", "env_step_8x8"]
    print("running:", " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=REPO, check=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=200_000, help="steps per timed run (default 200000)")
    parser.add_argument("--no-cargo", action="store_true", help="never run cargo: no Rust figure")
    args = parser.parse_args()

    gym_before = gymnasium_rate(args.steps)
    rust = None
    if not args.no_cargo:
        started = time.time()
        run_criterion()
        rust = read_criterion(started)
        if rust is None:
            raise SystemExit(f"cargo bench ran but wrote no estimate for {BENCH_ID} under {criterion_dir()}")
    gym_after = gymnasium_rate(args.steps)
    gym_rate = (gym_before + gym_after) / 2
    rows: list[tuple[str, float]] = [
        (f"gymnasium FrozenLake-v1 8x8 env.step (gym.make; {gym_before:.4g} before, {gym_after:.4g} after)", gym_rate)
    ]
    rows.append(("eirl/WindyFrozenLake-v0 8x8 wind 0.1 env.step (gym.make)", eirl_gym_rate(args.steps)))
    rows.append(("eirl.GridWorld.step from Python, 8x8 wind 0.1", eirl_python_rate(args.steps)))
    if rust is not None:
        ns, path = rust
        rows.append((f"Rust Env::step, 8x8 wind 0.1 (criterion, {ns:.1f} ns/step)", 1e9 / ns))

    width = max(len(name) for name, _ in rows)
    print(f"{'':{width}}  {'steps/s':>12}  {'x gymnasium':>11}")
    for name, rate in rows:
        print(f"{name:{width}}  {rate:12.4g}  {rate / gym_rate:11.1f}")
    if rust is not None:
        ratio = 1e9 / rust[0] / gym_rate
        verdict = "meets" if ratio >= 200 else "MISSES"
        print(
            f"\nRust / gymnasium = {ratio:.0f}x: {verdict} the 200x target (aim 500x); Rust figure from {rust[1]}, this run"
        )
    else:
        print("\n--no-cargo: no Rust figure")


if __name__ == "__main__":
    main()
