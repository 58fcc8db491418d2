"""The pipeline's stages, as functions and as the ``eirl irl``, ``eirl plan`` and ``eirl evaluate``
subcommands on the user's own inputs.

- ``eirl irl DEMOS.mcap [--map MAP] [--out DIR] [--method max-margin|projection|mce]``:
  apprenticeship learning (max-margin or projection) or maximum-causal-entropy IRL from a
  demonstration set; writes ``weights.json`` and ``report.md`` into ``DIR``.
- ``eirl plan [--map MAP] --method astar|shaped|eirl [--weights weights.json] [--demos DEMOS]
  [--lam L] [--out policy.json]``: a policy and its greedy path.
- ``eirl evaluate [--map MAP] (--policy policy.json | --method ...) [--winds 0,0.1,0.2,0.3]
  [--rollouts N]``: the table of docs/method.md §10 for one policy.

A map is a built-in name (``8x8``, ``4x4``), ``random:SIZE:P:SEED``, or a file of ``S F H G``
rows. Every output is written by the policy of :mod:`eirl.outputs` (whole or not at all, never
over a file or folder EIRL did not write unless ``--force``, which keeps it aside). Bad input
raises ``ValueError`` (or an :class:`eirl.EirlError`), which the ``eirl`` tool turns into a
one-line message and exit status 2.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import eirl

from . import outputs
from .results import ApprenticeshipRecord, Exact, Greedy, MceRecord, MonteCarlo, PolicyEvaluation, WindEntry

#: The paper's shaped reward schedule (goal, hole, frozen), docs/method.md §10.
SHAPED = (100.0, -10.0, -1.0)
#: Wind levels of the comparison (docs/method.md §10; 0 is the wind-free check).
WINDS = (0.0, 0.1, 0.2, 0.3)
#: Names of the default features, in the order of ``eirl.default_features`` (docs/method.md §9).
FEATURE_NAMES = ("level 0", "level 1", "level >= 2", "hole", "goal", "distance to goal")
#: Q-learning defaults of docs/method.md §10: α, γ, ε from 1.0 decaying exponentially to 0.01.
Q_DEFAULTS: dict[str, Any] = {
    "episodes": 60_000,
    "alpha": 0.1,
    "gamma": 0.9,
    "epsilon": 1.0,
    "epsilon_end": 0.01,
    "epsilon_decay": "exponential",
}
METHODS = ("astar", "shaped", "eirl")


# ---- inputs ----------------------------------------------------------------------------------


def load_demos(path: str | Path, world: eirl.GridWorld) -> eirl.Demonstrations:
    """A demonstration set from an MCAP file, checked against ``world``."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"demonstrations file {p} does not exist")
    demos = eirl.Demonstrations.load(p)
    wind = max((float(demos.metadata(i)["wind"]) for i in range(len(demos))), default=0.0)
    demos.validate(world.with_wind(wind) if wind > 0 else world)
    return demos


def read_json(path: str | Path, what: str) -> dict[str, Any]:
    """A JSON object from ``path`` (``ValueError`` naming the file when it is not one)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{what} file {p} does not exist")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{what} file {p} is not JSON: {e}") from e
    if not isinstance(data, dict):
        raise ValueError(f"{what} file {p} does not hold a JSON object")
    return data


def parse_winds(text: str) -> tuple[float, ...]:
    """``"0,0.1,0.2"`` → (0.0, 0.1, 0.2), each in [0, 1]."""
    try:
        winds = tuple(float(w) for w in text.split(",") if w.strip())
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"bad wind list {text!r}: {e}") from e
    if not winds or any(not 0.0 <= w <= 1.0 for w in winds):
        raise argparse.ArgumentTypeError(f"bad wind list {text!r}: give probabilities in [0, 1]")
    return winds


def seed_arg(text: str) -> int:
    """A ``--seed``: a whole number in 0..2**64 − 1 (every seed reaches Rust as a ``u64``)."""
    try:
        seed = int(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"invalid int value {text!r} for a seed: give a whole number") from e
    if not 0 <= seed < 2**64:
        raise argparse.ArgumentTypeError(f"seed {seed} is outside 0..2**64-1")
    return seed


def count_arg(low: int) -> Any:
    """An argparse type: a whole number at least ``low`` and below 2**63 (a count such as
    ``--episodes`` or ``--rollouts``; the size policy in ARCHITECTURE.md bounds the rest)."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(f"invalid int value {text!r}: give a whole number") from e
        if not low <= n < 2**63:
            raise argparse.ArgumentTypeError(f"{n} is outside {low}..2**63-1")
        return n

    return parse


def require_module(module: str, extra: str, what: str) -> None:
    """Raises ``ImportError`` naming the extra that installs ``module`` when it is missing."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise ImportError(f"{what} needs {module}, from the `{extra}` extra: pip install 'eirl[{extra}]'")


# ---- outputs ---------------------------------------------------------------------------------


# The output policy lives in :mod:`eirl.outputs`; these names are kept here for the commands
# and for users of ``eirl.stages``.
write_atomic = outputs.write_atomic
write_file = outputs.write_file
atomic_file = outputs.atomic_file
atomic_dir = outputs.atomic_dir
check_out_dir = outputs.check_out_dir
check_out_file = outputs.check_out_file
OutputExistsError = outputs.OutputExistsError
MARKER = outputs.MARKER


def add_out_args(p: argparse.ArgumentParser, default: str | None, what: str = "output folder") -> None:
    """``--out DIR`` and ``--force`` for a command writing its output with :func:`atomic_dir`."""
    force_help = (
        "replace --out even if it holds files EIRL did not write (the old folder is kept as OUT.replaced-TIMESTAMP)"
    )
    if default is None:
        outputs.add_output(p, "--out", "folder", required=True, help=what, force_help=force_help)
    else:
        outputs.add_output(
            p, "--out", "folder", default=Path(default), help=f"{what} (default {default})", force_help=force_help
        )


def add_out_file(p: argparse.ArgumentParser, flag: str, default: str | None, what: str) -> None:
    """An output file option (``--out FILE``, ``--json FILE``) and ``--force``, for :func:`write_file`."""
    kw: dict[str, Any] = (
        {"help": what} if default is None else {"default": Path(default), "help": f"{what} (default {default})"}
    )
    outputs.add_output(p, flag, "file", **kw)


# ---- planning --------------------------------------------------------------------------------


def q_settings(episodes: int | None = None, seed: int = 0) -> dict[str, Any]:
    """The Q-learning settings of docs/method.md §10, with ``episodes`` and ``seed``."""
    s = dict(Q_DEFAULTS, seed=seed)
    if episodes is not None:
        s["episodes"] = episodes
    return s


def plan_astar(grid: eirl.GridMap) -> np.ndarray:
    """The closed-loop A* policy (Manhattan heuristic, holes as walls, order LDRU)."""
    return np.asarray(eirl.astar_policy(grid), dtype=np.int64)


def plan_shaped(grid: eirl.GridMap, settings: dict[str, Any]) -> np.ndarray:
    """Q-learning on the shaped schedule (100, −10, −1) (baseline 1 of docs/method.md §10)."""
    world = eirl.GridWorld(grid, reward=SHAPED)
    return np.asarray(eirl.q_learning(world, **settings).policy(), dtype=np.int64)


def plan_eirl(
    grid: eirl.GridMap,
    state_reward: np.ndarray,
    settings: dict[str, Any],
    demos: eirl.Demonstrations | None = None,
    lam: float = 0.0,
) -> np.ndarray:
    """EIRL: Q-learning on R(s') = wᵀφ(s'), with probability ``lam`` following the experts' most
    frequent action where they visited the state."""
    if not 0.0 <= lam <= 1.0:
        raise ValueError(f"the expert dependency lam = {lam} is outside [0, 1]")
    world = eirl.GridWorld(grid)
    kwargs: dict[str, Any] = dict(settings, state_reward=np.asarray(state_reward, dtype=np.float64))
    if demos is not None and lam > 0.0:
        return np.asarray(eirl.eirl_plan(world, demos, lam=lam, **kwargs).policy(), dtype=np.int64)
    if lam > 0.0:
        raise ValueError(f"lam = {lam} needs the expert demonstrations (--demos)")
    return np.asarray(eirl.q_learning(world, **kwargs).policy(), dtype=np.int64)


# ---- evaluation ------------------------------------------------------------------------------


def greedy_path(world: eirl.GridWorld, policy: np.ndarray) -> list[int]:
    """The states a deterministic policy visits on ``world`` from the start (to a terminal state
    or the step limit)."""
    s, _ = world.reset(seed=0)
    path = [s]
    for _ in range(world.max_steps):
        s, _, terminated, truncated, _ = world.step(int(policy[s]))
        path.append(s)
        if terminated or truncated:
            break
    return path


def _ev(ev: eirl.Evaluation) -> Exact:
    return Exact(
        success_rate=ev.success_rate,
        hole_rate=ev.hole_rate,
        truncation_rate=ev.truncation_rate,
        mean_steps=ev.mean_steps,
        mean_risk=ev.mean_risk,
    )


def _mc(ev: eirl.Evaluation, seed: int) -> MonteCarlo:
    assert ev.rollouts is not None and ev.success_se is not None and ev.hole_se is not None
    assert ev.steps_se is not None and ev.risk_se is not None
    return MonteCarlo(
        **_ev(ev),
        rollouts=ev.rollouts,
        success_se=ev.success_se,
        hole_se=ev.hole_se,
        steps_se=ev.steps_se,
        risk_se=ev.risk_se,
        seed=seed,
    )


def evaluate_policy(
    grid: eirl.GridMap,
    policy: np.ndarray,
    winds: Sequence[float] = WINDS,
    rollouts: int = 10_000,
    seed: int = 0,
) -> PolicyEvaluation:
    """The greedy path on the wind-free map (steps, risk R, R per cell) and, under each wind,
    success, hole rate, mean steps and mean risk exactly and from ``rollouts`` seeded rollouts."""
    world = eirl.GridWorld(grid)
    path = greedy_path(world, policy)
    risk = eirl.path_risk(grid, path)
    greedy = Greedy(
        path=path, steps=len(path) - 1, reached_goal=path[-1] in grid.goals, risk=risk, risk_per_cell=risk / len(path)
    )
    out = PolicyEvaluation(greedy=greedy, wind={})
    for wind in winds:
        windy = world.with_wind(wind)
        entry = WindEntry(exact=_ev(eirl.evaluate(windy, policy)))
        if rollouts > 0:
            entry["monte_carlo"] = _mc(eirl.evaluate(windy, policy, rollouts=rollouts, seed=seed), seed)
        out["wind"][f"{wind:g}"] = entry
    return out


def table_text(name: str, ev: PolicyEvaluation) -> str:
    """A plain-text table of one evaluation."""
    g = ev["greedy"]
    lines = [
        f"{name}: greedy path {g['steps']} steps, risk {g['risk']:g}, risk/cell {g['risk_per_cell']:.3f}"
        + ("" if g["reached_goal"] else " (does not reach the goal)"),
        f"{'wind':>6} {'success':>9} {'holes':>9} {'steps':>8} {'risk':>8}   (exact; Monte-Carlo)",
    ]
    for w, e in ev["wind"].items():
        x = e["exact"]
        row = f"{w:>6} {x['success_rate']:>9.4f} {x['hole_rate']:>9.4f} {x['mean_steps']:>8.2f} {x['mean_risk']:>8.2f}"
        if "monte_carlo" in e:
            m = e["monte_carlo"]
            row += f"   ({m['success_rate']:.4f}, {m['hole_rate']:.4f}, {m['mean_steps']:.2f}, {m['mean_risk']:.2f})"
        lines.append(row)
    return "\n".join(lines)


# ---- learning --------------------------------------------------------------------------------


def learn_reward(
    world: eirl.GridWorld,
    demos: eirl.Demonstrations,
    method: str = "max-margin",
    gamma: float = 0.9,
    epsilon: float = 1e-3,
    max_iter: int = 50,
) -> ApprenticeshipRecord:
    """Apprenticeship learning from ``demos`` (default features); a JSON-ready record of it."""
    if len(demos) == 0:
        raise ValueError("no demonstrations to learn from (none qualified?)")
    res = eirl.apprenticeship(world, demos, method=method, gamma=gamma, epsilon=epsilon, max_iter=max_iter)
    return {
        "method": method,
        "gamma": gamma,
        "epsilon": epsilon,
        "max_iter": max_iter,
        "features": list(FEATURE_NAMES),
        "w": res.w.tolist(),
        "status": res.status,
        "iterations": res.iterations,
        "margins": list(res.margins),
        "mu_expert": res.mu_expert.tolist(),
        "distance": res.distance,
        "solver_times": list(res.solver_times),
        "total_time": res.total_time,
        "state_reward": res.state_reward().tolist(),
        "policy": res.policy().tolist(),
        "demonstrations": len(demos),
    }


#: MCE IRL defaults (``eirl.mce_irl``): discounted, no L2, stop at a gradient norm of 1e-6.
MCE_DEFAULTS: dict[str, Any] = {"gamma": 0.9, "l2": 0.0, "grad_tol": 1e-6, "max_iter": 500}


def learn_reward_mce(
    world: eirl.GridWorld,
    demos: eirl.Demonstrations,
    gamma: float = MCE_DEFAULTS["gamma"],
    l2: float = MCE_DEFAULTS["l2"],
    grad_tol: float = MCE_DEFAULTS["grad_tol"],
    max_iter: int = MCE_DEFAULTS["max_iter"],
) -> MceRecord:
    """Maximum-causal-entropy IRL from ``demos`` (default features); a JSON-ready record of it
    with the keys of :func:`learn_reward` that both methods share (``w``, ``status``,
    ``iterations``, ``mu_expert``, ``distance`` = ‖μ_E − μ‖, ``state_reward``, ``policy``)."""
    if len(demos) == 0:
        raise ValueError("no demonstrations to learn from (none qualified?)")
    res = eirl.mce_irl(world, demos, gamma=gamma, l2=l2, grad_tol=grad_tol, max_iter=max_iter)
    gap = res.mu_expert - res.mu_learner
    return {
        "method": "mce",
        "gamma": gamma,
        "l2": l2,
        "grad_tol": grad_tol,
        "max_iter": max_iter,
        "features": list(FEATURE_NAMES),
        "w": res.w.tolist(),
        "status": res.status,
        "iterations": res.iterations,
        "grad_norm": res.grad_norm,
        "history": {k: v.tolist() for k, v in res.history.items()},
        "mu_expert": res.mu_expert.tolist(),
        "mu_learner": res.mu_learner.tolist(),
        "distance": float(np.linalg.norm(gap)),
        "total_time": res.total_time,
        "state_reward": res.state_reward().tolist(),
        "policy": res.greedy_policy().tolist(),
        "demonstrations": len(demos),
    }


def state_reward_from_weights(grid: eirl.GridMap, weights: dict[str, Any]) -> np.ndarray:
    """R(s) = wᵀφ(s) on ``grid`` from a ``weights.json`` record (default features; ``eirl.state_reward``)."""
    raw = weights.get("w")
    if not isinstance(raw, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in raw):
        raise ValueError(f"weights must be a list of finite numbers, got {raw!r}"[:200])
    try:
        return np.asarray(eirl.state_reward(grid, [float(x) for x in raw]), dtype=np.float64)
    except eirl.InvalidInputError as e:
        raise ValueError(f"the weights do not fit the default features: {e}") from None


# ---- subcommands -----------------------------------------------------------------------------


def _map_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--map", default="8x8", help="8x8, 4x4, random:SIZE:P:SEED or a file of S F H G rows")


def add_parser(sub: Any) -> None:
    """Registers ``eirl irl``, ``eirl plan`` and ``eirl evaluate``."""
    p = sub.add_parser("irl", help="learn reward weights from demonstrations (MCAP)", description=__doc__)
    p.add_argument("demos", type=Path, help="demonstration set (MCAP, from eirl record or eirl demo)")
    _map_arg(p)
    add_out_args(p, "eirl-irl")
    p.add_argument(
        "--method",
        choices=("max-margin", "projection", "mce"),
        default="max-margin",
        help="apprenticeship learning (max-margin, projection) or maximum-causal-entropy IRL (mce)",
    )
    p.add_argument("--gamma", type=float, default=0.9)
    p.add_argument("--epsilon", type=float, default=1e-3, help="stop when the margin t <= epsilon")
    p.add_argument("--max-iter", type=count_arg(1), default=None, help="iteration cap (default 50; mce: 500)")
    p.add_argument("--l2", type=float, default=0.0, help="mce: L2 regularisation of w (default 0)")
    p.add_argument("--grad-tol", type=float, default=1e-6, help="mce: stop when the gradient norm <= this")
    p.add_argument("--all", action="store_true", help="learn from every trajectory, not only qualified ones")
    p.set_defaults(func=run_irl)

    p = sub.add_parser("plan", help="a policy and its greedy path", description=__doc__)
    _map_arg(p)
    p.add_argument("--method", choices=METHODS, default="eirl")
    p.add_argument("--weights", type=Path, help="weights.json from eirl irl (method eirl)")
    p.add_argument("--demos", type=Path, help="expert demonstrations (MCAP) for lam > 0")
    p.add_argument("--lam", type=float, default=0.0, help="expert dependency in [0, 1] (default 0)")
    p.add_argument("--episodes", type=count_arg(1), default=Q_DEFAULTS["episodes"])
    p.add_argument("--seed", type=seed_arg, default=0)
    add_out_file(p, "--out", "policy.json", "policy file")
    p.set_defaults(func=run_plan)

    p = sub.add_parser("evaluate", help="evaluate a policy under wind", description=__doc__)
    _map_arg(p)
    p.add_argument("--policy", type=Path, help="policy.json from eirl plan")
    p.add_argument("--method", choices=METHODS, help="plan with this method instead of --policy")
    p.add_argument("--weights", type=Path, help="weights.json (method eirl)")
    p.add_argument("--episodes", type=count_arg(1), default=Q_DEFAULTS["episodes"])
    p.add_argument("--winds", type=parse_winds, default=WINDS, help="wind levels (default 0,0.1,0.2,0.3)")
    p.add_argument(
        "--rollouts", type=count_arg(0), default=10_000, help="Monte-Carlo rollouts per wind (0: exact only)"
    )
    p.add_argument("--seed", type=seed_arg, default=0)
    add_out_file(p, "--json", None, "also write the table as JSON here")
    p.set_defaults(func=run_evaluate)


def _positive(name: str, value: int) -> None:
    if value <= 0:
        raise ValueError(f"--{name} must be positive, got {value}")


def run_irl(args: argparse.Namespace) -> int:
    """``eirl irl``."""
    check_out_dir(args.out, args.force)
    grid = eirl.GridMap.load(args.map)
    world = eirl.GridWorld(grid)
    mce = args.method == "mce"
    max_iter = args.max_iter if args.max_iter is not None else (MCE_DEFAULTS["max_iter"] if mce else 50)
    _positive("max-iter", max_iter)
    demos = load_demos(args.demos, world)
    used = demos if args.all else demos.qualified(world)
    if len(used) == 0:
        raise ValueError(f"none of the {len(demos)} trajectories in {args.demos} qualified (use --all)")
    rec: dict[str, Any]
    if mce:
        rec = dict(learn_reward_mce(world, used, args.gamma, args.l2, args.grad_tol, max_iter))
        title = "Maximum-causal-entropy IRL"
        stop = f"gradient norm {rec['grad_norm']:.3g}"
    else:
        rec = dict(learn_reward(world, used, args.method, args.gamma, args.epsilon, max_iter))
        title = "Apprenticeship learning"
        stop = f"last margin t = {rec['margins'][-1]:.3g}"
    rec.update(map=grid.to_rows(), source=str(args.demos), trajectories=len(demos), qualified_only=not args.all)
    path = greedy_path(world, np.asarray(rec["policy"]))
    risk = eirl.path_risk(grid, path)
    lines = [
        f"# {title}",
        "",
        f"{len(used)} of {len(demos)} trajectories from `{args.demos}` "
        f"({'qualified' if not args.all else 'all'}), {args.method}, γ = {args.gamma}.",
        f"Status **{rec['status']}** after {rec['iterations']} iterations; {stop}; ‖μ_E − μ‖ = {rec['distance']:.3g}.",
        "",
        "| feature | w |",
        "|---|---|",
        *[f"| {n} | {w:+.4f} |" for n, w in zip(FEATURE_NAMES, rec["w"])],
        "",
        f"The learned policy's greedy path: {len(path) - 1} steps, risk {risk:g}.",
        "",
        "```",
        grid.render(path=path, color=False),
        "```",
        "",
    ]
    with atomic_dir(args.out, args.force) as tmp:
        write_atomic(tmp / "weights.json", json.dumps(rec, indent=1) + "\n")
        write_atomic(tmp / "report.md", "\n".join(lines))
    print("\n".join(lines[2:4]))
    print(f"wrote {args.out / 'weights.json'} and {args.out / 'report.md'}")
    return 0


def _policy_for(args: argparse.Namespace, grid: eirl.GridMap) -> tuple[np.ndarray, dict[str, Any]]:
    method = args.method
    settings = q_settings(args.episodes, args.seed)
    if method != "eirl" and args.weights is not None:
        raise ValueError(f"--weights is for --method eirl, not {method}")
    # `!= 0.0` holds for NaN too: no value of --lam is silently ignored.
    if method != "eirl" and (getattr(args, "lam", 0.0) != 0.0 or getattr(args, "demos", None) is not None):
        raise ValueError(f"--lam and --demos are for --method eirl, not {method}")
    if method == "astar":
        return plan_astar(grid), {"method": "astar"}
    if method == "shaped":
        _positive("episodes", args.episodes)
        return plan_shaped(grid, settings), {"method": "shaped", "reward": SHAPED, "q_learning": settings}
    if args.weights is None:
        raise ValueError("--method eirl needs --weights (from eirl irl)")
    _positive("episodes", args.episodes)
    weights = read_json(args.weights, "weights")
    reward = state_reward_from_weights(grid, weights)
    lam = float(getattr(args, "lam", 0.0))
    demos = None
    if getattr(args, "demos", None) is not None:
        world = eirl.GridWorld(grid)
        demos = load_demos(args.demos, world).qualified(world)
    policy = plan_eirl(grid, reward, settings, demos, lam)
    return policy, {"method": "eirl", "weights": str(args.weights), "lam": lam, "q_learning": settings}


def run_plan(args: argparse.Namespace) -> int:
    """``eirl plan``."""
    grid = eirl.GridMap.load(args.map)
    policy, meta = _policy_for(args, grid)
    world = eirl.GridWorld(grid)
    path = greedy_path(world, policy)
    risk = eirl.path_risk(grid, path)
    rec = dict(
        meta,
        map=grid.to_rows(),
        policy=policy.tolist(),
        path=path,
        steps=len(path) - 1,
        risk=risk,
        reached_goal=path[-1] in grid.goals,
    )
    write_file(args.out, json.dumps(rec, indent=1) + "\n", args.force)
    print(grid.render(path=path, color=False))
    print(f"{meta['method']}: {len(path) - 1} steps, risk {risk:g}; wrote {args.out}")
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    """``eirl evaluate``."""
    grid = eirl.GridMap.load(args.map)
    if args.rollouts < 0:
        raise ValueError(f"--rollouts must be >= 0, got {args.rollouts}")
    if (args.policy is None) == (args.method is None):
        raise ValueError("give exactly one of --policy FILE or --method NAME")
    if args.policy is not None:
        rec = read_json(args.policy, "policy")
        policy = np.asarray(rec.get("policy", []))
        if policy.shape != (grid.n_states,) or policy.dtype.kind not in "iu" or np.any((policy < 0) | (policy > 3)):
            raise ValueError(f"policy file {args.policy} does not hold {grid.n_states} actions in 0..3 for this map")
        name = str(rec.get("method", "policy"))
    else:
        policy, meta = _policy_for(args, grid)
        name = meta["method"]
    ev = evaluate_policy(grid, policy.astype(np.int64), args.winds, args.rollouts, args.seed)
    print(table_text(name, ev))
    if args.json is not None:
        write_file(args.json, json.dumps(dict(ev, method=name, seed=args.seed), indent=1) + "\n", args.force)
    return 0
