"""The log-log figure of the README's Speed section: cost against map size, from the JSON that
``bench_planning.py --json`` writes.

Usage: ``python benches/python/plot_speed.py a.json [b.json …] [--out planning_speed.png]``
(matplotlib, from the ``train`` extra). The figure is generated, not committed.
"""

from __future__ import annotations

import argparse
import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

SERIES = [
    ("vi_s", "value_iteration (issue 10)", "-o"),
    ("old_s", "state-order sweeps (before)", "--s"),
    ("scipy_s", "scipy.sparse Jacobi VI", ":^"),
    ("eval_inf_s", "evaluate, horizon=None", "-d"),
    ("eval_limit_s", "evaluate, step limit", "--x"),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("json", nargs="+", help="outputs of bench_planning.py --json, merged")
    ap.add_argument("--out", default="planning_speed.png")
    args = ap.parse_args()
    rows = []
    for path in args.json:
        with open(path) as f:
            rows.extend(json.load(f))
    kinds = sorted({r["dynamics"] for r in rows})
    fig, axes = plt.subplots(1, len(kinds), figsize=(5.5 * len(kinds), 4.2), squeeze=False)
    for ax, kind in zip(axes[0], kinds):
        sel = sorted((r for r in rows if r["dynamics"] == kind), key=lambda r: r["n"])
        for key, label, style in SERIES:
            pts = [(r["n"] ** 2, r[key]) for r in sel if r.get(key) is not None]
            if pts:
                ax.plot(*zip(*pts), style, label=label)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("states (map side²)")
        ax.set_ylabel("seconds")
        ax.set_title(f"{kind}, wind 0.1, γ = 0.99, tol 1e-8")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
