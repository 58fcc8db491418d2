"""``eirl transfer``: does the learned reward carry to maps nobody demonstrated on?

Learn ``w`` where the operators demonstrated (by default the demo's simulated operators on the
built-in 8x8, or ``--demos FILE``), then on held-out maps (default ``random:N:0.8:100-119`` for
N = 16, 32, 64: seeds the method never saw) plan with it and compare with fair baselines and
controls: A* over all 24 move orders, shaped Q-learning over seeds and shaped value iteration,
the oracle (the operators' own reward), the risk-neutral control (the whole pipeline with risk
penalty 0), the one-hot reward (cannot transfer), and the same reward learned through command
channels from perfect to near chance ("what decoding accuracy buys").

Every random step is seeded; the science is in Rust (``eirl_irl::transfer``); this module parses
the options, shows progress, types the result (:class:`TransferResult`) and writes the output
folder: ``results.json`` (schema in ``docs/transfer.md``), ``report.md`` and a self-contained
``report.html`` with figures.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import eirl

from . import _eirl, stages
from . import tradeoff as _tradeoff

#: The default held-out maps: 20 seeds at each of three sizes, none used to learn or to choose
#: the planning rule (that was chosen on seeds 0-19, see ARCHITECTURE.md).
DEFAULT_MAPS = ("random:16:0.8:100-119", "random:32:0.8:100-119", "random:64:0.8:100-119")
#: Winds of the exact evaluation (0 is the wind-free check).
DEFAULT_WINDS = (0.0, 0.1, 0.2, 0.3)
#: Channel accuracies of the sweep besides the shipped decoder (1 and 5 votes).
SWEEP_ACCURACIES = (1.0, 0.9, 0.6, 0.4)
#: Planning rules on a target map (ARCHITECTURE.md): the default, the paper's fixed γ, and the
#: ablation that scales the discount alone.
HORIZONS = ("time_scaled", "fixed", "discount_only")
#: How the reward is learned: apprenticeship learning (max-margin, projection) or
#: maximum-causal-entropy IRL (mce, one source map).
REWARD_METHODS = ("max-margin", "projection", "mce")
#: Method names, in report order, with their labels.
LABELS: dict[str, str] = {
    "eirl": "EIRL (VI, time-scaled)",
    "eirl_q": "EIRL (Q-learning)",
    "eirl_fixed_gamma": "EIRL (VI, fixed γ = 0.9)",
    "astar": "A* (RDLU)",
    "astar_orders": "A* (mean of 24 orders)",
    "shaped_q": "shaped Q (seed 0)",
    "shaped_q_seeds": "shaped Q (mean of seeds)",
    "shaped_vi": "shaped VI",
    "oracle": "oracle (operators' reward)",
    "risk_neutral": "risk-neutral control",
    "onehot": "one-hot reward",
}


# ---- the typed result ------------------------------------------------------------------------


@dataclass(frozen=True)
class WindResult:
    """Exact evaluation of a policy under one wind."""

    success: float
    hole: float
    truncation: float
    mean_steps: float
    mean_risk: float


@dataclass(frozen=True)
class MethodResult:
    """One method on one map (``orders``: A*'s spread over the 24 move orders; ``seeds``: shaped
    Q-learning's spread over seeds)."""

    reached_goal: bool
    steps: int
    steps_per_shortest: float
    risk: float
    risk_per_cell: float
    evd: float | None
    normalized_evd: float | None
    v_start: float | None
    winds: dict[str, WindResult]
    path: list[int]
    orders: dict[str, Any] | None = None
    seeds: dict[str, Any] | None = None
    normalized_evd_astar: float | None = None

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MethodResult:
        return cls(**dict(d, winds={k: WindResult(**v) for k, v in d["winds"].items()}))


@dataclass(frozen=True)
class MapResult:
    """One held-out map: its spec, side, shortest path, the planning rule's γ and scale there,
    V* and V^uniform under the operators' reward, and every method."""

    map: str
    size: int
    shortest: int
    gamma: float
    scale: float
    v_star: float
    v_uniform: float
    methods: dict[str, MethodResult]
    channels: dict[str, MethodResult]
    v_astar: float | None = None

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MapResult:
        return cls(
            **dict(
                d,
                methods={k: MethodResult.from_dict(v) for k, v in d["methods"].items()},
                channels={k: MethodResult.from_dict(v) for k, v in d["channels"].items()},
            )
        )


@dataclass
class TransferResult:
    """The benchmark's result, the same content as ``results.json``."""

    settings: dict[str, Any]
    source: dict[str, Any]
    maps: list[MapResult]
    summary: dict[str, Any]
    timings: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The content of ``results.json``: everything but the timings (which differ between
        runs, so that the same seed gives the same file)."""
        d = asdict(self)
        d.pop("timings")
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1, ensure_ascii=False) + "\n"

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TransferResult:
        return cls(
            settings=d["settings"],
            source=d["source"],
            maps=[MapResult.from_dict(m) for m in d["maps"]],
            summary=d["summary"],
            timings=d.get("timings", {}),
        )

    def target(self, name: str) -> dict[str, Any]:
        """One of ``summary["targets"]`` by name."""
        for t in self.summary["targets"]:
            if t["name"] == name:
                return dict(t)
        raise KeyError(name)


# ---- inputs ----------------------------------------------------------------------------------


def expand_maps(specs: Sequence[str]) -> list[str]:
    """Every single-map spec of ``specs`` (``random:N:p:A-B`` expanded), checked."""
    out: list[str] = []
    for spec in specs:
        out += _eirl.transfer_expand(spec)
    if not out:
        raise ValueError("no target maps given")
    return out


def decoder_channels(decoder: eirl.Decoder | None) -> list[dict[str, Any]]:
    """The channels of the accuracy sweep: perfect, 0.9, the shipped decoder's measured confusion
    matrix with 1 and 5 votes (when a decoder is found), 0.6 and 0.4 (mixed toward chance)."""
    from .demo import row_stochastic

    out: list[dict[str, Any]] = [{"name": "perfect", "accuracy": 1.0}, {"name": "0.9", "accuracy": 0.9}]
    if decoder is not None and decoder.confusion is not None:
        m = row_stochastic(decoder.confusion).tolist()
        for votes in (1, 5):
            out.append(
                {"name": f"decoder-{votes}", "matrix": m, "class_to_action": decoder.class_to_action, "votes": votes}
            )
    out += [{"name": f"{a:g}", "accuracy": a} for a in SWEEP_ACCURACIES if a not in (1.0, 0.9)]
    return out


def check_train_maps(specs: Sequence[str], train_maps: Sequence[str], method: str) -> list[str]:
    """The expanded training maps, checked: disjoint from the targets, and none with mce."""
    train = expand_maps(train_maps) if train_maps else []
    overlap = sorted(set(train) & set(specs))
    if overlap:
        raise ValueError(f"training map {overlap[0]} is also a target map: the benchmark needs held-out maps")
    if train and method == "mce":
        raise ValueError("maximum-causal-entropy IRL (--method mce) learns on one map: drop --train-maps")
    return train


def check_held_out(specs: Sequence[str], source_map: str, train: Sequence[str]) -> None:
    """Refuses a target map that is the source map or a training map (compared cell by cell, so
    ``8x8`` and a file holding the same rows are the same map): it would not be held out."""
    import re

    sources: dict[tuple[str, ...], str] = {}
    for spec in [source_map, *train]:
        sources.setdefault(tuple(eirl.GridMap.load(spec).to_rows()), spec)
    sides = {len(rows) for rows in sources}
    for spec in specs:
        m = re.fullmatch(r"random:(\d+):.*", spec)
        if m and int(m.group(1)) not in sides:
            continue  # a random map of another size cannot be a source map
        try:
            rows = tuple(eirl.GridMap.load(spec).to_rows())
        except (OSError, ValueError):
            continue  # a bad target is reported by the benchmark's own reader, in its words
        if rows in sources:
            raise ValueError(
                f"target map {spec} is the same map as the source {sources[rows]}: the benchmark needs held-out "
                "maps (drop it from --maps, or choose another --source-map)"
            )


class Progress:
    """A progress bar on stderr (``[####......] 12/60 maps``); silent when ``quiet``."""

    def __init__(self, total: int, quiet: bool, what: str = "maps") -> None:
        self.total, self.quiet, self.what = total, quiet, what
        self.t0 = time.perf_counter()
        self.tty = sys.stderr.isatty()

    def __call__(self, done: int) -> None:
        if self.quiet:
            return
        width = 30
        fill = int(width * done / max(self.total, 1))
        line = (
            f"[eirl transfer] [{'#' * fill}{'.' * (width - fill)}] {done}/{self.total} {self.what} "
            f"{time.perf_counter() - self.t0:6.1f} s"
        )
        if self.tty:
            print("\r" + line, end="\n" if done >= self.total else "", file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)

    def note(self, text: str) -> None:
        if not self.quiet:
            print(f"[eirl transfer] {text}", file=sys.stderr, flush=True)


# ---- the benchmark ---------------------------------------------------------------------------


def transfer(
    maps: Sequence[str] = DEFAULT_MAPS,
    winds: Sequence[float] = DEFAULT_WINDS,
    *,
    demos: eirl.Demonstrations | None = None,
    source_map: str = "8x8",
    train_maps: Sequence[str] = (),
    method: str = "max-margin",
    horizon: str = "time_scaled",
    channels: Sequence[dict[str, Any]] | None = None,
    decoder: eirl.Decoder | None = None,
    shaped_seeds: int = 5,
    episodes: int = 60_000,
    seed: int = 0,
    jobs: int = 0,
    paths: bool = True,
    progress: Callable[[int], None] | None = None,
    chunk: int = 4,
) -> TransferResult:
    """Runs the transfer benchmark and returns its typed result.

    ``maps``: specs (``random:N:p:SEED``, ``random:N:p:A-B``, a built-in name or a map file);
    ``train_maps``: more maps the simulated operators demonstrate on, pooled with ``source_map``
    (disjoint from ``maps``);
    ``demos``: learn from these demonstrations (on ``source_map``) instead of the simulated
    operators; ``channels``: the accuracy sweep (default :func:`decoder_channels` of ``decoder``;
    ``[]`` skips it); ``horizon``: ``time_scaled`` (default, the rule of ARCHITECTURE.md) or
    ``fixed`` (the paper's γ = 0.9 everywhere); ``jobs``: threads over maps (0: all cores; the
    numbers do not depend on it)."""
    if horizon not in HORIZONS:
        raise ValueError(f"unknown horizon {horizon!r}: use one of {', '.join(HORIZONS)}")
    if method not in REWARD_METHODS:
        raise ValueError(f"unknown reward method {method!r}: use one of {', '.join(REWARD_METHODS)}")
    for name, v, lo in (
        ("shaped_seeds", shaped_seeds, 1),
        ("episodes", episodes, 1),
        ("jobs", jobs, 0),
        ("chunk", chunk, 1),
    ):
        if not isinstance(v, int) or v < lo:
            raise ValueError(f"{name} must be a whole number >= {lo}, got {v!r}")
    if not isinstance(seed, int) or not 0 <= seed < 2**64:
        raise ValueError(f"seed must be a whole number in [0, 2^64), got {seed!r}")
    winds = tuple(float(w) for w in winds)
    if not winds or any(not (0.0 <= w < 1.0) for w in winds):
        raise ValueError(f"winds {winds} must be probabilities in [0, 1)")
    specs = expand_maps(maps)
    t0 = time.perf_counter()
    sweep = list(decoder_channels(decoder) if channels is None else channels)
    train = check_train_maps(specs, train_maps, method)
    check_held_out(specs, source_map, train)
    source_cfg = {"map": source_map, "train_maps": train, "method": method, "seed": seed}
    channel = {"name": "file"} if demos is not None else {"name": "perfect"}
    src = json.loads(_eirl.transfer_learn(json.dumps(source_cfg), json.dumps(channel), json.dumps(sweep), demos))
    t_learn = time.perf_counter() - t0
    setup = {
        "rewards": src["rewards"],
        "channels": [c["reward"] for c in src["channels"] if c["reward"] is not None],
        "operator": {"goal": 10.0, "hole": -10.0, "step": -0.1, "risk_per_level": 0.5},
        "horizon": horizon,
        "winds": list(winds),
        "shaped_seeds": shaped_seeds,
        "episodes": episodes,
        "paths": paths,
    }
    reports: list[dict[str, Any]] = []
    setup_json = json.dumps(setup)
    step = max(chunk, jobs or os.cpu_count() or 1)
    phases: dict[str, float] = {}
    for i in range(0, len(specs), step):
        for r in json.loads(_eirl.transfer_maps(setup_json, specs[i : i + step], jobs)):
            for k, v in r.pop("seconds", {}).items():
                phases[k] = phases.get(k, 0.0) + v
            reports.append(r)
        if progress is not None:
            progress(len(reports))
    t_maps = time.perf_counter() - t0 - t_learn
    summary = json.loads(_eirl.transfer_summary(json.dumps(reports)))
    settings = {
        "maps": list(maps),
        "map_count": len(specs),
        "winds": list(winds),
        "source_map": source_map,
        "train_maps": list(train_maps),
        "demos": "file" if demos is not None else "simulated operators (5 x 10, the demo's protocol, perfect channel)",
        "method": method,
        "horizon": horizon,
        "gamma0": 0.9,
        "shaped_seeds": shaped_seeds,
        "episodes": episodes,
        "seed": seed,
        "operator_reward": setup["operator"],
        "eirl_version": eirl.__version__,
    }
    timings: dict[str, Any] = {
        "learn_s": t_learn,
        "maps_s": t_maps,
        "total_s": time.perf_counter() - t0,
        "threads": jobs or os.cpu_count() or 1,
        "phases_thread_s": dict(sorted(phases.items(), key=lambda kv: -kv[1])),
    }
    result = TransferResult(settings, src, [MapResult.from_dict(r) for r in reports], summary, timings)
    return result


# ---- the report ------------------------------------------------------------------------------


def _f(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def _ci(i: dict[str, Any] | None, digits: int = 3) -> str:
    if not i or i.get("mean") is None:
        return "n/a"
    if i["n"] < 2:
        return _f(i["mean"], digits)
    return f"{i['mean']:.{digits}f} [{i['lo']:.{digits}f}, {i['hi']:.{digits}f}]"


def _figures(folder: Path, res: TransferResult) -> dict[str, str]:
    """risk per cell vs size, success vs wind, EVD vs channel accuracy (PNG), or why not."""
    from .report import _plt, _save

    try:
        plt = _plt()
    except ImportError as e:
        return {"_why": f"matplotlib is not installed ({e}); pip install matplotlib for figures"}
    out: dict[str, str] = {}

    def finish(fig: Any, ax: Any, xlabel: str, ylabel: str, name: str, caption: str, legend: bool = True) -> None:
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        if legend:
            ax.legend(fontsize=7)
        fig.tight_layout()
        _save(fig, folder / name)
        plt.close(fig)
        out[name] = caption

    sizes = res.summary["sizes"]
    xs = [s["size"] for s in sizes]
    show = ["eirl", "eirl_q", "astar_orders", "shaped_q_seeds", "shaped_vi", "oracle", "risk_neutral"]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for name in show:
        ys, lo, hi = [], [], []
        for s in sizes:
            i = s["methods"].get(name, {}).get("risk_per_cell", {})
            ys.append(i.get("mean") if i.get("mean") is not None else np.nan)
            lo.append(i.get("lo") if i.get("lo") is not None else np.nan)
            hi.append(i.get("hi") if i.get("hi") is not None else np.nan)
        if not np.all(np.isnan(ys)):
            ax.errorbar(
                xs, ys, yerr=[np.subtract(ys, lo), np.subtract(hi, ys)], marker="o", capsize=3, label=LABELS[name]
            )
    ax.set_xscale("log", base=2)
    ax.set_xticks(xs, [str(x) for x in xs])
    finish(
        fig,
        ax,
        "map side (held-out maps)",
        "risk per cell (goal-reaching maps; 95 % CI)",
        "risk_vs_size.png",
        "Risk per cell of the greedy wind-free path against map side, mean over held-out maps with 95 % intervals.",
    )
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    winds = sorted(res.summary["all"]["methods"]["eirl"]["winds"], key=float)
    for name in show:
        m = res.summary["all"]["methods"].get(name)
        if not m or not m["winds"]:
            continue
        ys = [m["winds"][w]["success"]["mean"] for w in winds]
        ax.plot([float(w) for w in winds], ys, marker="o", label=LABELS[name])
    finish(
        fig,
        ax,
        "wind probability",
        "exact success rate (mean over held-out maps)",
        "success_vs_wind.png",
        "Exact success rate under wind, mean over every held-out map.",
    )
    rows = channel_rows(res)
    pts = [
        (r["accuracy"], r["normalized_evd"])
        for r in rows
        if r["accuracy"] is not None and r["normalized_evd"] is not None
    ]
    if pts:
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for r in rows:
            if r["accuracy"] is None or r["normalized_evd"] is None:
                continue
            i = r["nevd_interval"]
            err = [
                [r["normalized_evd"] - (i["lo"] or r["normalized_evd"])],
                [(i["hi"] or r["normalized_evd"]) - r["normalized_evd"]],
            ]
            ax.errorbar([r["accuracy"]], [r["normalized_evd"]], yerr=err, marker="o", capsize=3)
            ax.annotate(
                r["name"], (r["accuracy"], r["normalized_evd"]), fontsize=7, xytext=(4, 4), textcoords="offset points"
            )
        finish(
            fig,
            ax,
            "measured command accuracy of the channel (executed = intended)",
            "normalised EVD on held-out maps",
            "evd_vs_accuracy.png",
            "Normalised EVD on the held-out maps against the channel's measured command accuracy.",
            legend=False,
        )
    return out


def channel_rows(res: TransferResult) -> list[dict[str, Any]]:
    """Per channel of the sweep: measured accuracy, yield, μ_E error, and over the held-out maps
    (``summary["channels"]``) reach, risk per cell, normalised EVD and success under wind 0.1."""
    out = []
    for c in res.source["channels"]:
        name = c["channel"]["name"]
        r = c["reward"]
        s = res.summary["channels"].get(name)
        w1 = s["winds"].get("0.1", {}).get("success") if s else None
        out.append(
            {
                "name": name,
                "accuracy": c["executed_accuracy"],
                "trajectories": c["trajectories"],
                "experts": r["experts"] if r else 0,
                "strict": r["strict"] if r else 0,
                "rule": r["rule"] if r else None,
                "mu_error": r["mu_error"] if r else None,
                "reached_goal": s["reached_goal"] if s else None,
                "risk_per_cell": s["risk_per_cell"] if s else None,
                "nevd_interval": s["normalized_evd"] if s else None,
                "normalized_evd": s["normalized_evd"]["mean"] if s else None,
                "success_0.1": w1,
                "note": c["note"],
            }
        )
    return out


def _method_table(size: dict[str, Any], winds: list[str]) -> tuple[list[str], list[list[str]]]:
    head = ["method", "reached goal", "steps / shortest", "risk per cell", "normalised EVD"]
    head += [f"success @ {w}" for w in winds]
    rows = []
    for name, label in LABELS.items():
        m = size["methods"].get(name)
        if m is None:
            continue
        row = [
            label,
            f"{100 * m['reached_goal']:.0f} %",
            _ci(m["steps_per_shortest"]),
            _ci(m["risk_per_cell"]),
            _ci(m["normalized_evd"]),
        ]
        row += [_ci(m["winds"][w]["success"]) if w in m["winds"] else "n/a" for w in winds]
        rows.append(row)
    return head, rows


def claims(res: TransferResult) -> list[str]:
    """What the run shows, read off its own numbers."""
    out = []
    for t in res.summary["targets"]:
        out.append(f"**{'met' if t['met'] else 'MISSED'}** — {t['rule']}: measured {_f(t['value'])}.")
    rn = res.summary["all"]["methods"].get("risk_neutral")
    if rn is not None:
        rpc = rn["risk_per_cell"]["mean"]
        out.append(
            f"The risk-neutral control reaches the goal on {100 * rn['reached_goal']:.0f} % of the maps"
            + ("" if rpc is None else f", at risk per cell {rpc:.3f}")
            + f", normalised EVD {_f(rn['normalized_evd']['mean'])}; EIRL: "
            + f"{100 * res.summary['all']['methods']['eirl']['reached_goal']:.0f} %, "
            + f"{_f(res.summary['all']['methods']['eirl']['risk_per_cell']['mean'])}, "
            + f"{_f(res.summary['all']['methods']['eirl']['normalized_evd']['mean'])}."
        )
    return out


def blocks(res: TransferResult, figures: dict[str, str]) -> list[Any]:
    """The report as blocks (rendered by :mod:`eirl.report` as Markdown and HTML)."""
    s = res.settings
    src = res.source["rewards"]
    eirl_r = next(r for r in src if r["name"] == "eirl")
    winds = [w for w in sorted(res.summary["all"]["methods"]["eirl"]["winds"], key=float) if float(w) > 0]
    bl: list[Any] = [
        ("h1", "EIRL transfer benchmark"),
        (
            "p",
            f"The reward was learned on the `{s['source_map']}` map from {eirl_r['experts']} expert trajectories "
            f"({eirl_r['rule']}) of {eirl_r['trajectories']} ({s['demos']}), {s['method']} at γ₀ = {s['gamma0']}; it is "
            f"planned on {s['map_count']} held-out maps ({', '.join(f'`{m}`' for m in s['maps'])}) by the "
            f"`{s['horizon']}` rule, wind-free, and evaluated exactly under wind.",
        ),
        ("h2", "Targets, checked on this run"),
        ("ul", claims(res)),
    ]
    if "risk_vs_size.png" in figures:
        bl.append(("img", "risk_vs_size.png", figures["risk_vs_size.png"]))
    elif "_why" in figures:
        bl.append(("p", f"No figures: {figures['_why']}."))
    for size in res.summary["sizes"]:
        head, rows = _method_table(size, winds)
        bl += [("h2", f"{size['size']} × {size['size']} ({size['maps']} maps)"), ("table", head, rows)]
        p = size["paired"]
        bl.append(
            (
                "p",
                "Paired per map, risk per cell (maps where both reach the goal): EIRL − A* (mean of orders) "
                f"{_ci(p['eirl-astar_orders']['difference'])}, ratio {_f(p['eirl-astar_orders']['ratio'])}; "
                f"EIRL − shaped Q (mean of seeds) {_ci(p['eirl-shaped_q_seeds']['difference'])}, ratio "
                f"{_f(p['eirl-shaped_q_seeds']['ratio'])}; risk-neutral / shaped Q ratio "
                f"{_f(p['risk_neutral-shaped_q_seeds']['ratio'])}.",
            )
        )
    if "success_vs_wind.png" in figures:
        bl.append(("img", "success_vs_wind.png", figures["success_vs_wind.png"]))
    rows = channel_rows(res)
    if rows:
        bl += [
            ("h2", "What decoding accuracy buys"),
            (
                "p",
                "The same operators demonstrate through command channels from perfect to near chance (matrices "
                "mixed toward chance, and the shipped decoder's measured confusion matrix with 1 and 5 votes); "
                "each learned reward is planned on every held-out map by value iteration.",
            ),
            (
                "table",
                [
                    "channel",
                    "measured accuracy",
                    "experts / trajectories",
                    "rule",
                    "‖μ_E − μ_E(perfect)‖",
                    "reached goal",
                    "risk per cell",
                    "normalised EVD",
                    "success @ 0.1",
                ],
                [
                    [
                        r["name"],
                        _f(r["accuracy"]),
                        f"{r['experts']} / {r['trajectories']}",
                        str(r["rule"] or r["note"] or "n/a"),
                        _f(r["mu_error"]),
                        "n/a" if r["reached_goal"] is None else f"{100 * r['reached_goal']:.0f} %",
                        _ci(r["risk_per_cell"]),
                        _ci(r["nevd_interval"]),
                        _ci(r["success_0.1"]),
                    ]
                    for r in rows
                ],
            ),
        ]
        if "evd_vs_accuracy.png" in figures:
            bl.append(("img", "evd_vs_accuracy.png", figures["evd_vs_accuracy.png"]))
    bl += [
        ("h2", "How to read it"),
        (
            "ul",
            [
                "The oracle plans on the operators' own reward: its EVD is 0 and it is the ceiling of what IRL can recover.",
                "The risk-neutral control runs the whole pipeline with operators whose risk penalty is 0; if it came "
                "out as safe as EIRL, the benchmark would be measuring the maps, not the learning.",
                "The one-hot reward is the 8x8 per-cell reward resampled to the target map: it cannot transfer.",
                "A* returns one of many equally short paths by tie-breaking; its spread over the 24 move orders "
                "is the fair reference (`astar_orders`), the paper's right-first order RDLU one of them.",
                "EIRL at the paper's fixed γ = 0.9 is shown beside the time-scaled rule (docs/transfer.md).",
                f"Timings (also in `timings.json`, not in `results.json`): learning {res.timings.get('learn_s', 0):.1f} s, "
                f"maps {res.timings.get('maps_s', 0):.1f} s wall; summed over threads: "
                + ", ".join(f"{k} {v:.1f} s" for k, v in res.timings.get("phases_thread_s", {}).items())
                + ".",
            ],
        ),
    ]
    return bl


def write(folder: Path, res: TransferResult) -> None:
    """``results.json``, ``report.md``, ``report.html`` and the figures, into ``folder``."""
    from .report import to_html, to_markdown

    figures = _figures(folder, res)
    bl = blocks(res, figures)
    stages.write_atomic(folder / "results.json", res.to_json())
    stages.write_atomic(folder / "timings.json", json.dumps(res.timings, indent=1) + "\n")
    stages.write_atomic(folder / "report.md", to_markdown(bl))
    stages.write_atomic(folder / "report.html", to_html(bl, folder, title="EIRL transfer benchmark"))


# ---- the command line ------------------------------------------------------------------------


def add_parser(sub: Any) -> None:
    """Registers ``eirl transfer``."""
    p = sub.add_parser(
        "transfer",
        help="does the learned reward transfer to unseen maps?",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--protocol",
        choices=("paper", "tradeoff"),
        default="paper",
        help="paper: the paper's operators on the 8x8 (default); tradeoff: operators who trade length for risk, "
        "over source seeds and IRL methods (docs/transfer.md)",
    )
    p.add_argument(
        "--maps",
        nargs="+",
        default=None,
        help="target maps: random:N:P:SEED, random:N:P:FIRST-LAST, a built-in name or a map file",
    )
    p.add_argument(
        "--operator-risk",
        type=_tradeoff.parse_risks,
        default=None,
        help="tradeoff: the operators' risk aversions per level (default 0,0.01,0.05,0.3,1, plus the near2 control)",
    )
    p.add_argument(
        "--source-seeds", type=_tradeoff.parse_seeds, default=None, help="tradeoff: source seeds (default 0-9)"
    )
    p.add_argument(
        "--methods",
        type=lambda t: [m.strip() for m in t.split(",") if m.strip()],
        default=None,
        help="tradeoff: IRL methods, comma-separated (default max-margin,projection,mce)",
    )
    p.add_argument("--fixed-method", default=None, help="tradeoff: the method fixed in advance (default mce)")
    p.add_argument("--no-paper", action="store_true", help="tradeoff: skip the paper-protocol row")
    p.add_argument(
        "--expert-set",
        choices=("all", "goal"),
        default=None,
        help="tradeoff: learn from every trajectory (all, default) or only those that reached the goal",
    )
    p.add_argument(
        "--executor",
        choices=("serial", "process", "ray"),
        default=None,
        help="tradeoff: where the source seeds are learned: serial (threads here, default), process "
        "(--jobs processes) or ray (a local cluster of --jobs CPUs, or --ray-address); the same bytes",
    )
    p.add_argument("--ray-address", default=None, help="tradeoff: join this Ray cluster (HOST:PORT or 'auto')")
    p.add_argument(
        "--winds", type=stages.parse_winds, default=DEFAULT_WINDS, help="wind levels (default 0,0.1,0.2,0.3)"
    )
    p.add_argument("--demos", type=Path, help="learn from this demonstration set (MCAP) on --source-map")
    p.add_argument("--source-map", default="8x8", help="the map the demonstrations are on (default 8x8)")
    p.add_argument(
        "--train-maps",
        nargs="+",
        default=[],
        help="more maps the simulated operators demonstrate on, pooled with --source-map (specs)",
    )
    p.add_argument(
        "--method",
        choices=REWARD_METHODS,
        default="max-margin",
        help="how the reward is learned (default max-margin; mce: one source map)",
    )
    p.add_argument(
        "--horizon",
        choices=HORIZONS,
        default="time_scaled",
        help="planning rule on a target map (default time_scaled; fixed: the paper's γ = 0.9; "
        "discount_only: the ablation)",
    )
    p.add_argument("--decoder", type=Path, help="decoder model for the channel sweep (default: the shipped one)")
    p.add_argument("--no-channels", action="store_true", help="skip the decoding-accuracy sweep")
    p.add_argument("--shaped-seeds", type=int, default=5, help="seeds of shaped Q-learning (default 5)")
    p.add_argument("--episodes", type=int, default=60_000, help="Q-learning episodes (default 60,000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the operators and the learning (default 0)")
    p.add_argument("--jobs", type=int, default=0, help="threads over maps (default: all cores; same numbers)")
    stages.add_out_args(p, "eirl-transfer")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``eirl transfer``: validates every option, runs, then writes the folder atomically."""
    from .demo import find_decoder

    tradeoff_only = (
        "operator_risk",
        "source_seeds",
        "methods",
        "fixed_method",
        "executor",
        "ray_address",
        "expert_set",
    )
    if args.protocol == "tradeoff":
        from .train.cli import check_executor

        if args.executor is not None:
            check_executor(args)
        elif args.ray_address is not None:
            raise ValueError("--ray-address needs --executor ray")
        return _tradeoff.run(args)
    given = [n for n in tradeoff_only if getattr(args, n) is not None] + (["no_paper"] if args.no_paper else [])
    if given:
        flags = ", ".join("--" + n.replace("_", "-") for n in given)
        raise ValueError(f"{flags} belong to the trade-off protocol: add --protocol tradeoff")
    if args.maps is None:
        args.maps = list(DEFAULT_MAPS)
    for name in ("shaped_seeds", "episodes"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
        if getattr(args, name) >= 2**63:
            raise ValueError(f"--{name.replace('_', '-')} {getattr(args, name)} is outside 1..2**63-1")
    if not 0 <= args.jobs < 2**16:
        raise ValueError(f"--jobs must be in 0..65535 (0: all cores), got {args.jobs}")
    if not 0 <= args.seed < 2**64:
        raise ValueError(f"--seed must be in [0, 2^64), got {args.seed}")
    if any(w >= 1.0 for w in args.winds):
        raise ValueError(f"--winds {args.winds}: a wind must be below 1")
    specs = expand_maps(args.maps)
    check_held_out(specs, args.source_map, check_train_maps(specs, args.train_maps, args.method))
    stages.check_out_dir(args.out, args.force)  # before the long run, not after
    source = eirl.GridMap.load(args.source_map)
    demos = stages.load_demos(args.demos, eirl.GridWorld(source)) if args.demos is not None else None
    decoder = None
    if not args.no_channels:
        path = find_decoder(args.decoder)
        decoder = eirl.Decoder.load(path) if path is not None else None
    bar = Progress(len(specs), args.quiet)
    bar.note(f"learning on {args.source_map}, then {len(specs)} held-out maps")
    res = transfer(
        args.maps,
        args.winds,
        demos=demos,
        source_map=args.source_map,
        train_maps=args.train_maps,
        method=args.method,
        horizon=args.horizon,
        channels=[] if args.no_channels else None,
        decoder=decoder,
        shaped_seeds=args.shaped_seeds,
        episodes=args.episodes,
        seed=args.seed,
        jobs=args.jobs,
        progress=bar,
    )
    with stages.atomic_dir(args.out, args.force) as tmp:
        write(tmp, res)
    for line in claims(res):
        print(line.replace("**", ""))
    print(f"wrote {args.out}/ (report.md, report.html, results.json) in {res.timings['total_s']:.1f} s")
    return 0
