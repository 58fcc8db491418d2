"""The measurement that chose the transfer benchmark's planning rule (ARCHITECTURE.md).

On the development maps ``random:N:0.8:0-19`` (N = 16, 32, 64) — never the benchmark's default
held-out seeds 100-119 — the reward learned on the 8x8 (perfect channel, seed 0) is planned by
value iteration under each rule; printed per rule and size: how many maps the greedy wind-free
path reaches the goal on, and its mean risk per cell there, beside A*'s mean over the 24 orders.

    python benches/python/transfer_rule.py
"""

from __future__ import annotations

import eirl

SIZES = (16, 32, 64)


def main() -> None:
    maps = [f"random:{n}:0.8:0-19" for n in SIZES]
    print(f"{'rule':>14} {'size':>5} {'reached':>8} {'risk/cell':>10} {'A* orders':>10}")
    for horizon in eirl.benchmark.HORIZONS:
        res = eirl.transfer(maps, winds=(0.0,), horizon=horizon, channels=[], shaped_seeds=1, episodes=1)
        for size in res.summary["sizes"]:
            e = size["methods"]["eirl"]
            a = size["methods"]["astar_orders"]["risk_per_cell"]["mean"]
            rpc = e["risk_per_cell"]["mean"]
            reached = round(e["reached_goal"] * size["maps"])
            rpc_s = "n/a" if rpc is None else f"{rpc:.3f}"
            print(f"{horizon:>14} {size['size']:>5} {reached:>5}/{size['maps']} {rpc_s:>10} {a:>10.3f}")


if __name__ == "__main__":
    main()
