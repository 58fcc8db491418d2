"""``eirl demo``: the pipeline on the built-in 8x8 map, with embedded defaults.

Today it compares the planners that exist — A* and reward-shaped Q-learning — on the greedy
path of the wind-free map and on success under wind; later stages (demonstrations, apprenticeship
learning, the EIRL planner, the decoder channel, the report) extend the same command.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import eirl

SHAPED = (100.0, -10.0, -1.0)
WINDS = (0.1, 0.2, 0.3)


def add_parser(sub: Any) -> None:
    """Registers ``eirl demo``."""
    p = sub.add_parser("demo", help="run the pipeline on the built-in 8x8 map", description=__doc__)
    p.add_argument("--out", type=Path, default=Path("eirl-out"), help="output folder (default: eirl-out)")
    p.add_argument("--map", default="8x8", help="map: 8x8, 4x4, a file of S F H G rows, or random:SIZE:P:SEED")
    p.add_argument("--seed", type=int, default=0, help="seed of every random step (default 0)")
    p.add_argument("--episodes", type=int, default=60_000, help="Q-learning episodes (default 60000)")
    p.add_argument("--rollouts", type=int, default=10_000, help="Monte-Carlo rollouts per wind level")
    p.set_defaults(func=run)


def load_map(spec: str) -> eirl.GridMap:
    """A map from a built-in name, `random:SIZE:P:SEED`, or a file of rows."""
    path = Path(spec)
    if path.is_file():
        return eirl.GridMap.parse(path.read_text())
    return eirl.GridMap.parse(spec)


def greedy_path(world: eirl.GridWorld, policy: np.ndarray) -> list[int]:
    """The states visited by a deterministic policy on `world` (no wind) from the start."""
    s, _ = world.reset(seed=0)
    path = [s]
    for _ in range(world.max_steps):
        s, _, terminated, truncated, _ = world.step(int(policy[s]))
        path.append(s)
        if terminated or truncated:
            break
    return path


def describe(world: eirl.GridWorld, policy: np.ndarray, rollouts: int, seed: int) -> dict[str, Any]:
    """Greedy path on the wind-free map and success under each wind level (exact and Monte-Carlo)."""
    grid = world.map
    path = greedy_path(world, policy)
    risk = eirl.path_risk(grid, path)
    out: dict[str, Any] = {
        "path": path,
        "steps": len(path) - 1,
        "reached_goal": path[-1] in grid.goals,
        "risk": risk,
        "risk_per_cell": risk / len(path),
        "wind": {},
    }
    for wind in (0.0, *WINDS):
        windy = world.with_wind(wind)
        exact = eirl.evaluate(windy, policy)
        mc = eirl.evaluate(windy, policy, rollouts=rollouts, seed=seed)
        out["wind"][str(wind)] = {
            kind: {
                "success_rate": ev.success_rate,
                "hole_rate": ev.hole_rate,
                "mean_steps": ev.mean_steps,
                "mean_risk": ev.mean_risk,
            }
            for kind, ev in (("exact", exact), ("monte_carlo", mc))
        }
    return out


def write_atomic(path: Path, text: str) -> None:
    """Writes `text` to `path` whole or not at all (temporary file, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def run(args: argparse.Namespace) -> int:
    """Runs the demo and prints its table."""
    t0 = time.perf_counter()
    grid = load_map(args.map)
    world = eirl.GridWorld(grid)
    print(f"map {args.map} ({grid.rows}x{grid.cols}), seed {args.seed}")
    print(grid.render(color=False))
    methods: dict[str, np.ndarray] = {}
    methods["A*"] = np.asarray(eirl.astar_policy(grid), dtype=np.int64)
    shaped = eirl.GridWorld(grid, reward=SHAPED)
    print(f"Q-learning on the shaped reward {SHAPED}: {args.episodes} episodes ...", flush=True)
    ql = eirl.q_learning(
        shaped, episodes=args.episodes, epsilon=1.0, epsilon_end=0.01, epsilon_decay="exponential", seed=args.seed
    )
    methods["Q-learning (shaped)"] = np.asarray(ql.policy(), dtype=np.int64)
    results = {name: describe(world, pol, args.rollouts, args.seed) for name, pol in methods.items()}

    header = f"{'method':<22}{'steps':>6}{'risk':>7}{'risk/cell':>10}" + "".join(
        f"{'succ@' + str(w):>10}" for w in WINDS
    )
    print(header)
    print("-" * len(header))
    for name, r in results.items():
        row = f"{name:<22}{r['steps']:>6}{r['risk']:>7.0f}{r['risk_per_cell']:>10.3f}"
        row += "".join(f"{r['wind'][str(w)]['exact']['success_rate']:>10.3f}" for w in WINDS)
        print(row)
    for name, r in results.items():
        print(f"\n{name} path:")
        print(grid.render(path=r["path"], color=False))
    summary = {
        "map": grid.to_rows(),
        "seed": args.seed,
        "episodes": args.episodes,
        "rollouts": args.rollouts,
        "methods": results,
        "seconds": time.perf_counter() - t0,
    }
    write_atomic(args.out / "results.json", json.dumps(summary, indent=2))
    print(f"\nwrote {args.out / 'results.json'} in {summary['seconds']:.2f} s")
    return 0
