"""Planning at scale: value iteration and exact evaluation from 64x64 to 1024x1024.

On the random maps ``GridMap.random(N, 0.8, 7)`` with wind 0.1, gamma = 0.99, tol = 1e-8
(issue 10's setting), for deterministic moves + wind and slippery moves (success 1/3) + wind:

* ``eirl.value_iteration`` (the default, ``order="auto"``: Gauss-Seidel passes in decreasing
  order of value through the model's two stages, block by block, then revisiting only the states
  whose inputs moved, reported as passes and as sweeps' worth of backups; on slippery maps of at
  most 4,096 states on the ice, alternating sweeps with policy solves);
* alternating sweeps with a solve after each policy change (``order="alternating"``, the default
  on slippery maps before) and the solver before issue 10 (``solver="sweeps", order="state"``),
  in the same run;
* the peer a user would write: Jacobi value iteration with ``scipy.sparse`` on the same CSR model
  (``GridWorld.transition_model()``, terminal values held at 0), when scipy is installed (it is
  not a dependency of eirl: ``pip install scipy`` into the bench's environment);
* the cost of one sparse sweep (one CSR matrix-vector product over all (s, a) rows) and the
  ratio of each solver's time to it;
* exact evaluation of the optimal policy with the world's step limit and with ``horizon=None``.

Prints a table and writes the figures as JSON (``--json``, read by ``plot_speed.py``).
Usage: ``python benches/python/bench_planning.py [--sizes 64,128,256] [--json out.json]
[--no-old] [--no-scipy]`` (``--no-old`` skips both older solvers). Timings are the best of
``--repeats`` runs on one world (one run above 512²); the step-limited evaluation (limit 2·S,
which a wandering policy runs to the end) is timed up to ``--limit-eval-max`` (256). The first
solve on a world also builds its two-stage model (``GridWorld`` keeps it, as scipy's peer keeps
its CSR matrix): a single run, as at 1024², includes that build; the ``build_s`` field of the
JSON is the first solve's time less the best.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import Any

import eirl
import numpy as np

try:
    import scipy.sparse as sp
except ImportError:  # pragma: no cover - depends on the environment
    sp = None

GAMMA, TOL, WIND = 0.99, 1e-8, 0.1


def best_of(repeats: int, f: Callable[[], Any]) -> tuple[float, Any]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t)
    return best, out


def scipy_jacobi(world: eirl.GridWorld) -> tuple[np.ndarray, int, float]:
    """Jacobi VI on the CSR model: V <- max_a (R[s, a] + gamma P[s, a, :] V), terminals at 0.

    Returns the values, the sweeps and the time of one sweep (one CSR product)."""
    assert sp is not None
    indptr, nxt, prob = world.transition_model()
    n = world.n_states
    p = sp.csr_matrix((prob, nxt, indptr), shape=(4 * n, n))
    terminal = np.array([t in "HG" for t in "".join(world.map.to_rows())])
    r_sa = p @ world.state_rewards()
    r_sa[np.repeat(terminal, 4)] = 0.0
    v = np.zeros(n)
    sweeps = 0
    while True:
        sweeps += 1
        v_new = (r_sa + GAMMA * (p @ v)).reshape(n, 4).max(axis=1)
        v_new[terminal] = 0.0
        delta = np.abs(v_new - v).max()
        v = v_new
        if delta < TOL or sweeps >= 1_000_000:
            break
    t_sweep, _ = best_of(5, lambda: p @ v)
    return v, sweeps, t_sweep


def sparse_sweep_time(world: eirl.GridWorld) -> float:
    """One CSR product over all (s, a) rows, numpy only (a plain gather-multiply-reduce)."""
    indptr, nxt, prob = world.transition_model()
    v = np.zeros(world.n_states)
    rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))

    def sweep() -> np.ndarray:
        return np.bincount(rows, weights=prob * v[nxt], minlength=len(indptr) - 1)

    t, _ = best_of(3, sweep)
    return t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="64,128,256", help="comma-separated map sides")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", help="write the figures here")
    ap.add_argument("--no-old", action="store_true", help="skip the two older solvers")
    ap.add_argument("--no-scipy", action="store_true", help="skip the scipy.sparse peer")
    ap.add_argument(
        "--limit-eval-max", type=int, default=256, help="time the step-limited evaluation up to this side only"
    )
    args = ap.parse_args()
    use_scipy = sp is not None and not args.no_scipy
    if sp is None:
        print("scipy is not installed: skipping the scipy.sparse Jacobi peer (pip install scipy)")
    rows: list[dict[str, Any]] = []
    for n in (int(x) for x in args.sizes.split(",")):
        m = eirl.GridMap.random(n, 0.8, 7)
        for slippery in (False, True):
            world = eirl.GridWorld(m, is_slippery=slippery, wind=WIND)
            row: dict[str, Any] = {"n": n, "dynamics": "slippery+wind" if slippery else "deterministic+wind"}
            reps = args.repeats if n <= 512 else 1
            t0 = time.perf_counter()
            res = eirl.value_iteration(world, GAMMA, TOL, full=True)
            t_first = time.perf_counter() - t0
            t_new = t_first
            if reps > 1:
                t_new, res = best_of(reps - 1, lambda: eirl.value_iteration(world, GAMMA, TOL, full=True))
                t_new = min(t_new, t_first)
            live = sum(t not in "HG" for t in "".join(m.to_rows()))
            row.update(
                vi_s=t_new,
                build_s=t_first - t_new,
                sweeps=res.iterations,
                backup_sweeps=res.backups / live,
                linear_iterations=res.linear_iterations,
            )
            if not args.no_old:
                t_alt, alt = best_of(
                    reps, lambda: eirl.value_iteration(world, GAMMA, TOL, full=True, order="alternating")
                )
                row.update(alt_s=t_alt, alt_sweeps=alt.iterations, alt_linear_iterations=alt.linear_iterations)
                t_old, old = best_of(
                    reps, lambda: eirl.value_iteration(world, GAMMA, TOL, full=True, solver="sweeps", order="state")
                )
                row.update(old_s=t_old, old_sweeps=old.iterations)
                row["max_diff_old"] = float(np.abs(old.values - res.values).max())
            if use_scipy:
                t_sp, (v_sp, sweeps_sp, t_csr) = best_of(1, lambda: scipy_jacobi(world))
                row.update(scipy_s=t_sp, scipy_sweeps=sweeps_sp, csr_sweep_s=t_csr)
                row["max_diff_scipy"] = float(np.abs(v_sp - res.values).max())
            else:
                row["csr_sweep_s"] = sparse_sweep_time(world)
            row["vi_in_sweeps"] = t_new / row["csr_sweep_s"]
            t_inf, ev_inf = best_of(reps, lambda: eirl.evaluate(world, res.policy, horizon=None))
            row.update(eval_inf_s=t_inf, success=ev_inf.success_rate, steps=ev_inf.mean_steps)
            t_lim = float("nan")
            if n <= args.limit_eval_max:
                t_lim, ev = best_of(reps, lambda: eirl.evaluate(world, res.policy))
                row["eval_limit_s"] = t_lim
                row["eval_diff"] = abs(ev.success_rate - ev_inf.success_rate) if ev.unresolved < 1e-12 else None
            rows.append(row)
            parts = [
                f"{n:>5}² {row['dynamics']:<18}",
                f"VI {t_new * 1e3:9.1f} ms ({res.iterations} passes, {row['backup_sweeps']:.1f} sweeps of backups"
                f" + {res.linear_iterations} linear its, = {row['vi_in_sweeps']:.0f} CSR sweeps)",
            ]
            if "alt_s" in row:
                parts.append(
                    f"alternating {row['alt_s'] * 1e3:9.1f} ms ({row['alt_sweeps']} sweeps +"
                    f" {row['alt_linear_iterations']} linear its, {row['alt_s'] / t_new:.1f}x)"
                )
            if "old_s" in row:
                parts.append(
                    f"old {row['old_s'] * 1e3:9.1f} ms ({row['old_sweeps']} sweeps, {row['old_s'] / t_new:.1f}x)"
                )
            if "scipy_s" in row:
                parts.append(
                    f"scipy Jacobi {row['scipy_s'] * 1e3:9.1f} ms ({row['scipy_sweeps']} sweeps,"
                    f" {row['scipy_s'] / t_new:.1f}x)"
                )
            parts.append(f"evaluate limit {t_lim * 1e3:.1f} ms, horizon=None {t_inf * 1e3:.1f} ms")
            print(" | ".join(parts), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
