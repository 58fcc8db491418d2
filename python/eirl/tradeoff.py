"""The trade-off benchmark (``eirl transfer --protocol tradeoff``, docs/transfer.md).

Operators who trade path length for risk demonstrate on random source maps; max-margin,
projection and maximum-causal-entropy IRL each recover the trade-off; the learned reward is
planned on held-out maps and scored by the operator's own regret, against A*, shaped planners,
the sign-only reward and the best single hand-written guess, over source seeds. The science is
``eirl_irl::transfer::tradeoff`` in Rust; this module holds the options, the report and the
command line.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import _eirl, stages

METHODS = ("max-margin", "projection", "mce")


def defaults() -> dict[str, Any]:
    """The default settings (``TradeoffConfig::default()``)."""
    return json.loads(_eirl.tradeoff_defaults())


def parse_seeds(text: str) -> list[int]:
    """``0-9`` or ``0,3,5`` (or a mix) as a list of seeds in [0, 2^64)."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        a, _, b = part.partition("-")
        try:
            lo, hi = int(a), int(b or a)
        except ValueError:
            raise ValueError(
                f"--source-seeds {text!r}: write FIRST-LAST or a comma-separated list of whole numbers"
            ) from None
        if not (0 <= lo <= hi < 2**64):
            raise ValueError(f"--source-seeds {part!r}: a range FIRST-LAST with 0 <= FIRST <= LAST < 2^64")
        if hi - lo >= 10_000 or len(out) + hi - lo >= 10_000:
            raise ValueError(f"--source-seeds {text!r}: at most 10,000 seeds")
        out.extend(range(lo, hi + 1))
    if not out:
        raise ValueError("--source-seeds: give at least one seed")
    return out


def parse_risks(text: str) -> list[float]:
    """``0,0.01,0.3,3`` as a list of risk aversions (each finite and >= 0)."""
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(
            f"--operator-risk {text!r}: write a comma-separated list of numbers, e.g. 0,0.01,0.3,3"
        ) from None
    if not vals or any(not (0.0 <= v <= 1e6) for v in vals):
        raise ValueError(f"--operator-risk {text!r}: each risk aversion must be a number in [0, 1e6]")
    return vals


def config(
    *,
    operator_risk: Sequence[float] | None = None,
    temperature: float = 0.02,
    misspecified: bool = True,
    source_seeds: Sequence[int] | None = None,
    methods: Sequence[str] | None = None,
    fixed_method: str | None = None,
    maps: Sequence[str] | None = None,
    train_maps: Sequence[str] = (),
    episodes: int | None = None,
    paper_protocol: bool = True,
    **overrides: Any,
) -> dict[str, Any]:
    """The settings of a run: the defaults with what is given replaced.

    ``operator_risk`` lists the level-feature types (``ρ``); with ``misspecified`` the
    near-hole control type (``near2``, ``ρ = 0.3``) is added.
    """
    cfg = defaults()
    if operator_risk is not None:
        ops = [
            {"name": f"rho={r:g}", "risk_per_level": r, "temperature": temperature, "feature": "level"}
            for r in operator_risk
        ]
        if misspecified:
            ops.append({"name": "near2:rho=0.3", "risk_per_level": 0.3, "temperature": temperature, "feature": "near2"})
        cfg["operators"] = ops
    if source_seeds is not None:
        cfg["source_seeds"] = list(source_seeds)
    if methods is not None:
        cfg["methods"] = list(methods)
        if fixed_method is None and cfg["fixed_method"] not in cfg["methods"]:
            cfg["fixed_method"] = cfg["methods"][0]
    if fixed_method is not None:
        cfg["fixed_method"] = fixed_method
    if maps is not None:
        cfg["maps"] = list(maps)
    cfg["train_maps"] = list(train_maps)
    if episodes is not None:
        cfg["episodes"] = episodes
    cfg["paper_protocol"] = paper_protocol
    cfg.update(overrides)
    return cfg


def _learn_seed(cfg_json: str, seed: int, threads: int) -> str:
    """One executor unit: the runs of one source seed (JSON)."""
    cfg = json.loads(cfg_json)
    cfg["source_seeds"] = [seed]
    return _eirl.tradeoff_learn(json.dumps(cfg), threads)


def run_benchmark(
    cfg: dict[str, Any],
    jobs: int = 0,
    executor: str = "serial",
    address: str | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Runs the benchmark on ``cfg`` (see :func:`config`) and returns ``results.json``'s content.

    ``serial`` runs everything here on ``jobs`` threads (0: all cores). ``process`` and ``ray``
    learn each source seed as its own unit (``jobs`` worker processes, or Ray tasks on the local
    or ``address`` cluster), then finish here; every executor gives the same bytes.
    """
    text = json.dumps(cfg)
    if executor == "serial":
        return json.loads(_eirl.tradeoff_run(text, jobs))
    from .train.executors import run_units

    units = {seed: (seed, 1) for seed in cfg["source_seeds"]}
    done = run_units(
        _learn_seed, (text,), units, executor=executor, jobs=max(jobs, 1), address=address,
        progress=progress, desc="source seeds",
    )  # fmt: skip
    runs = [r for seed in cfg["source_seeds"] for r in json.loads(done[seed])]
    return json.loads(_eirl.tradeoff_finish(text, json.dumps(runs), jobs))


def _f(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def _spread(s: dict[str, Any]) -> str:
    iv = s["interval"]
    if s["median"] is None:
        return "n/a"
    return f"{s['median']:.3f} (mean {iv['mean']:.3f}, 95 % [{iv['lo']:.3f}, {iv['hi']:.3f}], n {iv['n']})"


def claims(res: dict[str, Any]) -> list[str]:
    """The headline in a few lines, from the run's own numbers."""
    s = res["summary"]
    fixed = res["settings"]["fixed_method"]
    g, worst = s["best_guess"]
    lines = [f"best single guess: rho_g = {g:.4g}, its worst regret over the types with rho > 0: {worst:.3f}"]
    for r in s["runs"]:
        if r["method"] == fixed:
            lines.append(
                f"{fixed} {r['operator']}: regret {_spread(r['regret'])}; rho_hat median {_f(r['rho_hat']['median'], 4)}"
            )
    for t in s["targets"]:
        lines.append(f"target {t['name']}: {'met' if t['met'] else 'MISSED'} ({_f(t['value'])}): {t['rule']}")
    if res["paper"]:
        reached = [p["reached_goal"] for p in res["paper"]]
        lines.append(
            f"paper protocol over {len(reached)} seeds: goal reached on {min(reached):.0%}-{max(reached):.0%} of the maps "
            "(it identifies the sign of the risk preference only)"
        )
    return lines


def report_md(res: dict[str, Any]) -> str:
    """``report.md``: the tables of the run."""
    s = res["summary"]
    out = [
        "# EIRL trade-off benchmark",
        "",
        "Regret under each operator's own utility (0: its own choice, 1: as bad as A*).",
        "",
    ]
    out += [
        "| operator | method | regret (median over seeds) | max EPIC (worst seed) | rho_hat | failed seeds |",
        "|---|---|---|---|---|---|",
    ]
    for r in s["runs"]:
        out.append(
            f"| {r['operator']} | {r['method']} | {_spread(r['regret'])} | {_f(r['epic_max']['max'])} | "
            f"{_f(r['rho_hat']['median'], 4)} [{_f(r['rho_hat']['min'], 4)}, {_f(r['rho_hat']['max'], 4)}] | {len(r['failed_seeds'])} |"
        )
    out += ["", "| baseline | operator | mean regret over maps | reached |", "|---|---|---|---|"]
    for b in s["baselines"]:
        out.append(
            f"| {b['baseline']} | {b['operator']} | {_f(b['regret']['interval']['mean'])} | {b['reached_goal']:.0%} |"
        )
    out += ["", "## Targets", ""] + [
        f"- **{t['name']}**: {'met' if t['met'] else 'missed'} ({_f(t['value'])}): {t['rule']}" for t in s["targets"]
    ]
    if res["paper"]:
        out += ["", "## The paper's protocol", "", "| seed | reached | mean regret (rho = 0.5) |", "|---|---|---|"]
        out += [f"| {p['seed']} | {p['reached_goal']:.0%} | {_f(p['mean_regret'])} |" for p in res["paper"]]
    return "\n".join(out) + "\n"


def figures(folder: Path, res: dict[str, Any]) -> list[str]:
    """``rho_hat.png`` (learned against true trade-off, every seed and method) and ``regret.png``
    (each operator type's regret: the fixed method's median over seeds beside the baselines'),
    into ``folder``; the names written (none without matplotlib)."""
    from .report import _plt, _save

    try:
        plt = _plt()
    except ImportError:
        return []
    ops = [o for o in res["settings"]["operators"] if o["risk_per_level"] > 0 and o["feature"] == "level"]
    fig, ax = plt.subplots(figsize=(5.2, 4.2))
    for k, m in enumerate(res["settings"]["methods"]):
        xs, ys = [], []
        for r in res["runs"]:
            rho = (r["learned"] or {}).get("rho_hat")
            if r["method"] == m and r["operator"]["feature"] == "level" and r["operator"]["risk_per_level"] > 0 and rho:
                xs.append(r["operator"]["risk_per_level"] * (1 + 0.06 * (k - 1)))
                ys.append(max(rho, 1e-6))
        ax.scatter(xs, ys, s=14, alpha=0.6, label=m)
    lo, hi = min(o["risk_per_level"] for o in ops), max(o["risk_per_level"] for o in ops)
    ax.plot([lo / 2, hi * 2], [lo / 2, hi * 2], color="grey", lw=0.8, ls="--", label="ρ̂ = ρ")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("operator's trade-off ρ (reward per risk level)")
    ax.set_ylabel("learned ρ̂ (each source seed; ≤ 0 drawn at 1e-6)")
    ax.legend(fontsize=8)
    _save(fig, folder / "rho_hat.png")
    plt.close(fig)
    fixed = res["settings"]["fixed_method"]
    rows = {(r["operator"], r["method"]): r for r in res["summary"]["runs"]}
    base = {(b["baseline"], b["operator"]): b for b in res["summary"]["baselines"]}
    series = [(f"{fixed} (median over seeds)", lambda o: rows[(o, fixed)]["regret"]["median"])]
    for name in ("best_guess", "sign_only", "astar"):
        series.append((name, lambda o, n=name: base[(n, o)]["regret"]["interval"]["mean"]))
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    width = 0.8 / len(series)
    for k, (label, get) in enumerate(series):
        vals = [get(o["name"]) or 0.0 for o in ops]
        ax.bar([i + k * width for i in range(len(ops))], vals, width, label=label)
    ax.set_xticks([i + 0.4 - width / 2 for i in range(len(ops))], [o["name"] for o in ops])
    ax.set_ylabel("regret (0: the operator's choice, 1: A*)")
    ax.legend(fontsize=8)
    _save(fig, folder / "regret.png")
    plt.close(fig)
    return ["rho_hat.png", "regret.png"]


def run(args: Any) -> int:
    """``eirl transfer --protocol tradeoff``."""
    if args.episodes < 1 or args.episodes >= 2**63:
        raise ValueError(f"--episodes must be in 1..2**63-1, got {args.episodes}")
    if not 0 <= args.jobs < 2**16:
        raise ValueError(f"--jobs must be in 0..65535 (0: all cores), got {args.jobs}")
    for m in args.methods or []:
        if m not in METHODS:
            raise ValueError(f"--methods: unknown method {m!r}; use {', '.join(METHODS)}")
    cfg = config(
        operator_risk=args.operator_risk,
        source_seeds=args.source_seeds,
        methods=args.methods,
        fixed_method=args.fixed_method,
        maps=args.maps,
        train_maps=args.train_maps,
        episodes=args.episodes,
        paper_protocol=not args.no_paper,
        **({"expert_set": args.expert_set} if args.expert_set else {}),
    )
    stages.check_out_dir(args.out, args.force)
    if not args.quiet:
        n = len(cfg["operators"]) * len(cfg["source_seeds"]) * len(cfg["methods"])
        print(
            f"trade-off benchmark: {n} runs (operators x seeds x methods) ...",
            flush=True,
            file=sys.stderr,
        )
    start = time.perf_counter()
    executor = getattr(args, "executor", None) or "serial"
    res = run_benchmark(cfg, args.jobs, executor, getattr(args, "ray_address", None), progress=not args.quiet)
    elapsed = time.perf_counter() - start
    with stages.atomic_dir(args.out, args.force) as tmp:
        stages.write_atomic(Path(tmp) / "results.json", json.dumps(res, indent=1, sort_keys=True) + "\n")
        stages.write_atomic(Path(tmp) / "timings.json", json.dumps({"total_s": elapsed}) + "\n")
        names = figures(Path(tmp), res)
        stages.write_atomic(Path(tmp) / "report.md", report_md(res) + "".join(f"\n![{n}]({n})\n" for n in names))
    for line in claims(res):
        print(line)
    print(f"wrote {args.out}/ (report.md, results.json, figures) in {elapsed:.1f} s")
    return 0


def readme_paragraph(res: dict[str, Any]) -> str:
    """The README's trade-off paragraph, written from a result of the default benchmark (the
    README quotes it verbatim; ``tests/test_tradeoff.py`` checks it against a fresh run)."""
    s = res["summary"]
    fixed = res["settings"]["fixed_method"]
    g, worst_guess = s["best_guess"]
    t = {x["name"]: x for x in s["targets"]}
    rows = {(r["operator"], r["method"]): r for r in s["runs"]}
    averse = [o for o in res["settings"]["operators"] if o["risk_per_level"] > 0 and o["feature"] == "level"]
    per_type = ", ".join(
        f"ρ = {o['risk_per_level']:g}: {rows[(o['name'], fixed)]['regret']['median']:.3f} "
        f"(ρ̂ {rows[(o['name'], fixed)]['rho_hat']['median']:.3g})"
        for o in averse
    )
    others = []
    for m in res["settings"]["methods"]:
        if m == fixed:
            continue
        w = max(rows[(o["name"], m)]["regret"]["median"] or 0.0 for o in averse)
        others.append(f"{m} {w:.3f}")
    mis = next((o for o in res["settings"]["operators"] if o["feature"] == "near2"), None)
    mis_text = ""
    if mis is not None:
        r = rows[(mis["name"], fixed)]
        mis_text = (
            f" The misspecification control (an operator who minds holes two steps away, which the features "
            f"cannot express) degrades {fixed} to a regret of {r['regret']['median']:.3f}."
        )
    paper = res["paper"]
    paper_text = ""
    if paper:
        reached = sorted(p["reached_goal"] for p in paper)
        failed = [p["seed"] for p in paper if p["reached_goal"] == 0]
        paper_text = (
            f" The paper's protocol (ρ = 0.5 at γ 0.9 on the 8×8, qualified trajectories) identifies only the sign "
            f"of the risk preference: over {len(paper)} seeds its plans reach the goal on "
            f"{100 * reached[0]:.0f}–{100 * reached[-1]:.0f} % of the maps"
            + (f", and on none for seeds {', '.join(map(str, failed))}." if failed else ".")
        )
    n_seeds = len(res["settings"]["source_seeds"])
    return (
        f"On {len(res['maps'])} held-out maps (`{'`, `'.join(res['settings']['maps'])}`) and {n_seeds} source seeds, "
        f"{fixed} (fixed in advance) has a worst regret of {t['regret']['value']:.3f} over the risk-averse types "
        f"(median over seeds; {per_type}), against {worst_guess:.3f} for the best single hand-written guess "
        f"(ρ_g = {g:.3g}, chosen on the held-out maps themselves; "
        f"{'at or above' if t['discriminates']['met'] else 'below'} the 0.2 a discriminating benchmark should cost "
        f"a fixed guess) and 1 for A*; the other methods' worst: "
        f"{', '.join(others)}. EPIC to the true reward is at most {t['epic']['value']:.3f} "
        f"({'met' if t['epic']['met'] else 'missing'} the 0.15 target), the goal is reached on "
        f"{100 * t['goal']['value']:.0f} % of the maps A* reaches, and the risk-neutral control plans risk-blind "
        f"(risk per cell {t['risk_neutral_control']['value']:.3f}, "
        f"{'within' if t['risk_neutral_control']['met'] else 'outside'} A*'s interval over orders). Relative noise "
        f"of 1e-6 on w moves the headline by {res['perturbation']['max_shift']:.1g}.{mis_text}{paper_text}"
    )
