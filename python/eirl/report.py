"""The report of ``eirl demo``: ``results.json``, ``report.md``, a self-contained ``report.html``
and the PNG figures, all built from one :class:`eirl.results.Results` — every number and claim in the report is
computed from the run.

The report is a list of blocks (headings, paragraphs, tables, figures, preformatted text)
rendered twice, as Markdown and as HTML (figures inlined as base64 PNGs), so the two always
agree. It opens with the run's result in one sentence and the paths figure; then the channel, the
claims, Table 2 (the risk-level map), the demonstrations and the learned reward, Table 3 (the
method comparison, with the risk reduction against Q-learning in percent, split in two so it fits
a page: 3a the greedy paths, 3b the exact figures under wind), Table 1 (the decoder's
cross-validation table), the other figures, the greedy paths and the files; the long Monte-Carlo
table comes last.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

import numpy as np

import eirl

from .results import MethodResult, Results
from .stages import write_atomic

Block = tuple[Any, ...]
#: The comparison's wind levels shown in Table 3 (docs/method.md §10).
TABLE_WINDS = ("0.1", "0.2", "0.3")


def pct(x: float | None) -> str:
    """A reduction in percent, or ``n/a``."""
    return "n/a" if x is None else f"{x:.1f} %"


def fmt(x: float, digits: int = 3) -> str:
    return f"{x:.{digits}f}"


# ---- figures ---------------------------------------------------------------------------------


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> None:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    write_atomic(path, buf.getvalue())


def fig_paths(path: Path, grid: eirl.GridMap, methods: dict[str, MethodResult]) -> None:
    """The map (holes dark, goal green) with each method's greedy path, cells coloured by risk value."""
    plt = _plt()
    from matplotlib.colors import ListedColormap

    rows = grid.to_rows()
    nr, nc = grid.rows, grid.cols
    base = np.array([[{"H": 1, "G": 2}.get(ch, 0) for ch in r] for r in rows])
    cmap = ListedColormap(["#f4f7fb", "#404040", "#7bc67b"])
    keys = list(methods)
    cols = 3
    nrow = (len(keys) + cols - 1) // cols
    fig, axes = plt.subplots(nrow, cols, figsize=(3.4 * cols, 3.5 * nrow), squeeze=False)
    sc = None
    top = max(4, 2 * int(grid.risk_levels().max()))
    for ax, key in zip(axes.flat, keys):
        m = methods[key]
        ax.imshow(base, cmap=cmap, vmin=0, vmax=2)
        p = m["greedy"]["path"]
        ys = [s // nc for s in p]
        xs = [s % nc for s in p]
        risk = [2 * grid.risk_levels()[y, x] for y, x in zip(ys, xs)]
        ax.plot(xs, ys, color="#555555", lw=1, zorder=1)
        sc = ax.scatter(xs, ys, c=risk, cmap="RdYlGn_r", vmin=0, vmax=top, s=70, edgecolors="k", zorder=2)
        g = m["greedy"]
        goal = "" if g["reached_goal"] else " (no goal)"
        ax.set_title(f"{m['label']}\n{g['steps']} steps, R = {g['risk']:g}{goal}", fontsize=9)
        ax.set_xticks(range(nc))
        ax.set_yticks(range(nr))
        ax.tick_params(labelsize=6)
        sr, sc_ = divmod(grid.start, nc)
        ax.text(sc_, sr, "S", ha="center", va="center", fontsize=7, color="b", zorder=3)
    for ax in list(axes.flat)[len(keys) :]:
        ax.axis("off")
    if sc is not None:
        cb = fig.colorbar(sc, ax=axes.ravel().tolist(), shrink=0.6)
        cb.set_label("cell risk value (2 × level)")
    _save(fig, path)
    plt.close(fig)


def fig_wind(path: Path, methods: dict[str, MethodResult]) -> None:
    """Success rate and mean risk against wind per method (lines: exact; markers: Monte-Carlo)."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for m in methods.values():
        winds = sorted(m["wind"], key=float)
        x = [float(w) for w in winds]
        for ax, field in ((a1, "success_rate"), (a2, "mean_risk")):
            (line,) = ax.plot(x, [m["wind"][w]["exact"][field] for w in winds], marker="", label=m["label"])  # type: ignore[literal-required]
            mc = [m["wind"][w].get("monte_carlo", {}).get(field) for w in winds]
            if all(v is not None for v in mc):
                ax.plot(x, mc, ls="none", marker="o", ms=4, color=line.get_color())
    a1.set_xlabel("wind probability p_w")
    a1.set_ylabel("success rate")
    a2.set_xlabel("wind probability p_w")
    a2.set_ylabel("mean path risk")
    a1.legend(fontsize=7)
    a1.set_title("success under wind (line exact, dots Monte-Carlo)", fontsize=9)
    a2.set_title("mean risk under wind", fontsize=9)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def fig_pruning(path: Path, cv: dict[str, Any]) -> bool:
    """Accuracy (mean ± std over folds) against pruning rate per protocol; False when no data."""
    series = []
    for protocol, table in cv.get("tables", {}).items():
        pts = []
        for key, row in table.items():
            rate = 0.0 if key == "dense" else float(key)
            if isinstance(row, dict) and "accuracy_mean" in row:
                pts.append((rate, 100 * row["accuracy_mean"], 100 * row.get("accuracy_std", 0.0)))
        if pts:
            series.append((protocol, sorted(pts)))
    if not series:
        return False
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 3.6))
    for protocol, pts in series:
        r, a, s = zip(*pts)
        ax.errorbar(r, a, yerr=s, marker="o", capsize=3, label=f"{protocol} protocol")
    ax.set_xlabel("pruning rate p")
    ax.set_ylabel("accuracy (%)")
    ax.set_title(f"decoder {cv.get('task') or ''}: accuracy against pruning rate", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return True


# ---- the report ------------------------------------------------------------------------------


def claims(results: Results) -> list[str]:
    """The paper's claims, checked on this run's numbers."""
    ms = results["methods"]
    q = ms["q_learning"]["greedy"]
    ex = ms["experts"]["greedy"]
    out = []
    for key, m in ms.items():
        if not key.startswith("eirl"):
            continue
        g = m["greedy"]
        if not g["reached_goal"]:
            out.append(f"{m['label']}: the greedy path does not reach the goal ({g['steps']} steps); no comparison.")
            continue
        if not q["reached_goal"]:
            out.append(f"Q-learning's greedy path does not reach the goal; {m['label']} is not compared with it.")
            continue
        if key == "eirl_lam1":
            out.append(
                f"{m['label']}: λ = 1 follows the experts wherever they went, so it copies them by construction "
                "and is no evidence of a learned reward."
            )
            continue
        red = m["risk_reduction_vs_q_learning_pct"]["greedy"]
        verdict = "more than half" if red is not None and red > 50 else "not more than half"
        out.append(
            f"{m['label']}: greedy path of {g['steps']} steps and risk R = {g['risk']:g} against Q-learning's "
            f"{q['steps']} steps and R = {q['risk']:g} — a risk reduction of {pct(red)} ({verdict}); "
            f"{'the same' if g['steps'] == q['steps'] else 'a different'} path length; "
            f"{'equal to' if g['risk'] == ex['risk'] else 'different from'} the experts' R = {ex['risk']:g}."
        )
    out += context_claims(results)
    return out


def context_claims(results: Results) -> list[str]:
    """What the demonstrated-map result does and does not show (docs/method.md §11), from the run."""
    ctx = results.get("context")
    if not ctx:
        return []
    ms = results["methods"]
    head = ms[results["headline"]]["greedy"]
    a, q = ctx["astar_orders"], ctx["shaped_q_seeds"]
    out = [
        "What this map does not show: the simulated operators are risk-averse on the very risk-level features the "
        "reward is fitted on, so EIRL matching the experts here checks that the reward learning recovers a known "
        "preference; it is not evidence that EIRL is safer than the baselines. The test is transfer to maps nobody "
        "demonstrated on: `eirl transfer` (docs/transfer.md).",
        f"Tie-breaking: the map has {ctx['shortest_paths']} equally short paths; A* over the 24 move orders gives "
        f"R = {a['min']:g} to {a['max']:g} (mean {a['mean']:.1f}), shaped Q-learning over {len(q['runs'])} seeds "
        + ("reaches no goal" if q["mean"] is None else f"R = {q['min']:g} to {q['max']:g} (mean {q['mean']:.1f})")
        + " — compare EIRL with these spreads, not with one order or seed.",
    ]
    rn = ms.get("risk_neutral")
    if rn is None and results.get("risk_neutral_control", {}).get("note"):
        out.append(f"Risk-neutral control (operators with risk penalty 0): {results['risk_neutral_control']['note']}.")
    if rn is not None:
        g = rn["greedy"]
        s = rn["settings"]
        verdict = (
            "does not reach the goal"
            if not g["reached_goal"]
            else f"takes a path of R = {g['risk']:g}"
            + (
                " — as safe as the headline, so this map cannot tell learning from set-up"
                if g["risk"] <= head["risk"]
                else f", riskier than the headline's R = {head['risk']:g}: the safety comes from the operators' preference"
            )
        )
        out.append(
            f"Risk-neutral control (operators with risk penalty 0, whose demonstrations have mean R = "
            f"{s['mean_demo_risk']:.1f}): the same pipeline {verdict}."
        )
    return out


def headline(results: Results) -> str:
    """The run's result in one sentence: the headline method's greedy path against the baselines'."""
    ms = results["methods"]
    h = ms[results["headline"]]
    g = h["greedy"]

    def risk(key: str) -> str:
        p = ms[key]["greedy"]
        return f"R = {p['risk']:g}" + ("" if p["reached_goal"] else ", no goal")

    others = "; ".join(f"{ms[k]['label']} {risk(k)}" for k in ("astar", "experts") if k in ms)
    run = f"{results['channel']['kind']} channel, seed {results['settings']['seed']}"
    if not g["reached_goal"]:
        return f"**{h['label']}: the greedy path does not reach the goal** ({g['steps']} steps; {others}; {run})."
    base = f" against {risk('q_learning')} for Q-learning on the shaped reward" if "q_learning" in ms else ""
    red = h["risk_reduction_vs_q_learning_pct"]["greedy"]
    return (
        f"**{h['label']} reaches the goal in {g['steps']} steps with path risk R = {g['risk']:g}**{base} "
        f"(a reduction of {pct(red)}); {others} ({run})."
    )


def table3(results: Results) -> tuple[list[Block], list[Block]]:
    """Table 3 as two tables narrow enough for a page — the greedy path on the wind-free map (with
    the tie-breaking spreads) and the exact figures under wind, one row per method and wind level —
    and its Monte-Carlo companion."""
    ms = results["methods"]
    winds = [w for w in next(iter(ms.values()))["wind"] if all(w in m["wind"] for m in ms.values())]
    rows = []
    for m in ms.values():
        g = m["greedy"]
        rows.append(
            [
                m["label"] + ("" if g["reached_goal"] else " (no goal)"),
                str(g["steps"]),
                f"{g['risk']:g}",
                fmt(g["risk_per_cell"]),
                pct(m["risk_reduction_vs_q_learning_pct"]["greedy"]),
            ]
        )
    ctx = results.get("context")
    if ctx:
        for key, label in (
            ("astar_orders", "A*, all 24 move orders"),
            ("shaped_q_seeds", "Q-learning (shaped), seeds"),
        ):
            c = ctx[key]  # type: ignore[literal-required]
            if c["mean"] is None:
                continue
            steps = sorted({r["steps"] for r in c["runs"]})
            rows.append(
                [
                    f"{label} ({len(c['runs'])} runs): min / mean / max",
                    "/".join(map(str, steps)),
                    f"{c['min']:g} / {c['mean']:.1f} / {c['max']:g}",
                    "",
                    "",
                ]
            )
    wind_rows = []
    for m in ms.values():
        for w in winds:
            x = m["wind"][w]["exact"]
            red = m["risk_reduction_vs_q_learning_pct"]["wind"].get(w)
            wind_rows.append(
                [
                    m["label"],
                    w,
                    fmt(x["success_rate"]),
                    fmt(x["hole_rate"]),
                    fmt(x["mean_steps"], 2),
                    fmt(x["mean_risk"], 2),
                    pct(red),
                ]
            )
    exact: list[Block] = [
        ("h3", "Table 3a — greedy path on the wind-free map"),
        ("table", ["method", "steps", "R", "R/cell", "R vs Q-learning"], rows),
        ("h3", "Table 3b — under wind, computed exactly"),
        ("table", ["method", "wind", "success", "holes", "mean steps", "mean risk", "risk vs Q-learning"], wind_rows),
    ]
    mc_rows = []
    mc_head = ["method", "wind", "rollouts", "seed", "success", "± se", "holes", "steps", "risk", "± se"]
    for m in ms.values():
        for w, entry in m["wind"].items():
            mc = entry.get("monte_carlo")
            if mc is None:
                continue
            mc_rows.append(
                [
                    m["label"],
                    w,
                    str(mc["rollouts"]),
                    str(mc["seed"]),
                    fmt(mc["success_rate"], 4),
                    fmt(mc["success_se"], 4),
                    fmt(mc["hole_rate"], 4),
                    fmt(mc["mean_steps"], 2),
                    fmt(mc["mean_risk"], 2),
                    fmt(mc["risk_se"], 2),
                ]
            )
    mc_blocks: list[Block] = [("table", mc_head, mc_rows)] if mc_rows else [("p", "No Monte-Carlo rollouts were run.")]
    return exact, mc_blocks


def table2(results: Results) -> list[Block]:
    """Table 2: the map's risk level of every cell, and the level → value legend with counts."""
    rows = results["map"]["rows"]
    levels = results["map"]["risk_levels"]
    head = [""] + [str(c) for c in range(len(rows[0]))]
    body = []
    for r, (line, lv) in enumerate(zip(rows, levels)):
        body.append([str(r)] + [ch if ch == "H" else f"{ch} {lv[c]}" for c, ch in enumerate(line)])
    counts: dict[int, int] = {}
    for line, lv in zip(rows, levels):
        for ch, level in zip(line, lv):
            if ch != "H":
                counts[level] = counts.get(level, 0) + 1
    legend = [[str(k), str(2 * k), str(v)] for k, v in sorted(counts.items())]
    return [
        ("table", head, body),
        ("p", "Risk level = holes among the 4 neighbours; risk value = 2 × level:"),
        ("table", ["level", "value", "cells"], legend),
    ]


def table1(cv: dict[str, Any] | None) -> list[Block]:
    """Table 1: the decoder's cross-validation accuracy (mean ± std over folds) per pruning rate."""
    if not cv or not cv.get("tables"):
        return [("p", "No decoder cross-validation metrics were found (no decoder model, or none stored in it).")]
    tables = cv["tables"]
    protocols = list(tables)
    keys: list[str] = []
    for t in tables.values():
        keys += [k for k in t if k not in keys]
    head = ["pruning rate", *[f"{p} protocol" for p in protocols], "nonzero / total"]
    body = []
    for k in keys:
        row = [k + (" (this decoder)" if k == cv.get("model_rate") else "")]
        nz = None
        for p in protocols:
            r = tables[p].get(k)
            if isinstance(r, dict) and "accuracy_mean" in r:
                row.append(f"{100 * r['accuracy_mean']:.1f} ± {100 * r.get('accuracy_std', 0.0):.1f} %")
                nz = r.get("nonzero_total") or nz
            else:
                row.append("—")
        row.append(f"{nz[0]} / {nz[1]}" if nz else ("dense" if k == "dense" else "—"))
        body.append(row)
    src = f"From `{cv['source']}`" + (f", made by `{cv['command']}`" if cv.get("command") else "") + "."
    return [("p", src), ("table", head, body)]


def irl_blocks(results: Results) -> list[Block]:
    """Max-margin apprenticeship learning and MCE IRL side by side (``eirl demo --irl mce``)."""
    cmp, ap, mce = results["irl_comparison"], results["apprenticeship"], results["mce"]
    names = {"max-margin": "max-margin", "mce": "MCE IRL"}
    return [
        ("h2", "IRL methods side by side"),
        (
            "p",
            f"Maximum-causal-entropy IRL (L-BFGS on the MCE dual, γ = {mce['gamma']}, L2 {mce['l2']:g}) "
            f"ended **{mce['status']}** after {mce['iterations']} iterations with gradient norm "
            f"{mce['grad_norm']:.3g}; its reward drives the EIRL planners below. Greedy paths are on the "
            "wind-free map.",
        ),
        (
            "table",
            ["feature", "w (max-margin)", "w (MCE)", "μ_E"],
            [
                [n, f"{a:+.4f}", f"{b:+.4f}", f"{m:.4f}"]
                for n, a, b, m in zip(ap["features"], ap["w"], mce["w"], ap["mu_expert"])
            ],
        ),
        (
            "table",
            ["method", "status", "iterations", "‖μ_E − μ‖", "greedy steps", "greedy risk", "reached goal"],
            [
                [
                    names[k],
                    c["status"],
                    str(c["iterations"]),
                    f"{c['distance']:.3g}",
                    str(c["steps"]),
                    f"{c['risk']:g}",
                    "yes" if c["reached_goal"] else "no",
                ]
                for k, c in cmp.items()
            ],
        ),
    ]


def blocks(results: Results, grid: eirl.GridMap, figures: dict[str, str]) -> list[Block]:
    """The report, as blocks."""
    s = results["settings"]
    ch = results["channel"]
    d, q = results["demonstrations"], results["qualified"]
    ap = results["apprenticeship"]
    captions = {
        "paths.png": "Each method's greedy path on the map, cells coloured by risk value.",
        "wind.png": "Success rate and mean risk against wind, per method.",
        "pruning.png": "Decoder accuracy against pruning rate (Fig. 8).",
    }

    def figure(name: str) -> Block:
        if name in figures:
            return ("img", name, captions[name])
        return ("p", f"({captions[name]} Not drawn: {figures.get('_why_' + name, 'no data')}.)")

    out: list[Block] = [
        ("h1", "EIRL demo report"),
        ("p", headline(results)),
        figure("paths.png"),
        (
            "p",
            f"eirl {results['eirl_version']}, seed {s['seed']}, map {s['map']}, trial wind {s['wind']:g}, "
            f"{s['episodes']} Q-learning episodes, {s['rollouts']} Monte-Carlo rollouts per wind level; "
            f"pipeline time {results.get('seconds_pipeline', 0.0):.2f} s.",
        ),
        ("p", f"**Command channel: {ch['kind']}.** {ch['note']}."),
    ]
    if "matrix" in ch:
        names = ch.get("decoder", {}).get("class_names") or [str(i) for i in range(len(ch["matrix"]))]
        out.append(
            (
                "p",
                "The confusion channel's matrix (row: the intended action's class; column: the decoded "
                f"class; cross-validation protocol {ch.get('protocol') or 'unknown'}):",
            )
        )
        out.append(
            (
                "table",
                ["class", *[str(j) for j in range(len(names))]],
                [[f"{i}: {n}", *[f"{p:.2f}" for p in row]] for i, (n, row) in enumerate(zip(names, ch["matrix"]))],
            )
        )
    if "pool_accuracy" in ch:
        out.append(
            (
                "p",
                f"The decoder classified {100 * ch['pool_accuracy']:.1f} % of the {ch['windows']} non-overlapping "
                "windows of its held-out pool correctly.",
            )
        )
    if "votes" in ch:
        votes = ch["votes"]
        text = (
            f"Each command is decided by a plurality vote over {votes} decoded window(s) "
            "(evidence accumulation, as P300 spellers average repetitions; 1 = the paper's one window per command)."
        )
        ea = ch.get("expected_accuracy")
        if ea:
            basis = (
                "exactly, over every recording and start the channel can pick"
                if ch.get("vote_mode") == "consecutive"
                else f"from the {'pool' if ch['kind'] == 'decoder' else 'confusion channel'}'s confusion matrix"
            )
            text += (
                f" Computed {basis}, the per-command accuracy (executed = intended, "
                f"mean over the four actions) is {100 * ea['one_window_mean']:.1f} % with one window and "
                f"{100 * ea['mean']:.1f} % with {votes} (per action: "
                + ", ".join(f"{100 * x:.1f} %" for x in ea["per_action"])
                + ")."
            )
            modes = ea.get("by_vote_mode")
            if modes and votes > 1:
                text += (
                    f" With {votes} votes over consecutive windows of one recording (as an online decoder votes) "
                    f"it is {100 * modes['consecutive']:.1f} %; over independently picked windows "
                    f"{100 * modes['independent']:.1f} % (this run: {ch.get('vote_mode')})."
                )
        out.append(("p", text))
    if ch.get("executed", {}).get("rate") is not None:
        e = ch["executed"]
        out.append(
            (
                "p",
                f"During the trials {e['misdecoded']} of {e['steps']} commands "
                f"({100 * e['rate']:.1f} %) executed an action other than the intended one "
                f"(measured per-command accuracy {100 * (1 - e['rate']):.1f} %).",
            )
        )
    out += [("h2", "Claims, checked on this run"), ("ul", claims(results))]
    out += [("h2", "Table 2 — risk levels of the map"), *table2(results)]
    out += [
        ("h2", "Demonstrations and qualification"),
        (
            "p",
            f"{d['trajectories']} trajectories ({d['source']}): {d['reached_goal']} reached the goal, "
            f"{d['wind_pushed']} were pushed by wind; mean {d['mean_steps']:.2f} steps, mean risk {d['mean_risk']:.2f}. "
            f"{q['strict']} met the qualification rule (goal, no wind push, shortest length); the expert set "
            f"({q['rule']}) has {q['trajectories']} trajectories: mean {q['mean_steps']:.2f} steps, "
            f"mean risk {q['mean_risk']:.2f}." + (f" Note: {q['note']}." if q.get("note") else ""),
        ),
        ("h2", "Apprenticeship learning"),
        (
            "p",
            f"{ap['method']} on {ap['demonstrations']} qualified trajectories, γ = {ap['gamma']}, ε = {ap['epsilon']}: "
            f"status **{ap['status']}** after {ap['iterations']} iterations, last margin t = {ap['margins'][-1]:.3g}, "
            f"‖μ_E − μ‖ = {ap['distance']:.3g}.",
        ),
        (
            "table",
            ["feature", "w", "μ_E"],
            [[n, f"{w:+.4f}", f"{m:.4f}"] for n, w, m in zip(ap["features"], ap["w"], ap["mu_expert"])],
        ),
    ]
    if "irl_comparison" in results:
        out += irl_blocks(results)
    exact, mc = table3(results)
    out += [
        ("h2", "Table 3 — method comparison"),
        (
            "p",
            "Greedy path on the wind-free map (steps, risk R, R per cell, risk reduction against "
            "Q-learning on the shaped reward) and, under wind, success rate, hole rate, mean steps and "
            "mean risk computed exactly (absorbing Markov chain), with the mean risk's reduction against "
            "Q-learning. The same from seeded Monte-Carlo rollouts closes the report.",
        ),
        *exact,
        ("h2", "Table 1 — the decoder's cross-validation"),
        *table1(results.get("decoder_cv")),
        ("h2", "Figures"),
        figure("wind.png"),
        figure("pruning.png"),
    ]
    out.append(("h2", "Greedy paths"))
    for m in results["methods"].values():
        out.append(("pre", f"{m['label']}:\n" + grid.render(path=m["greedy"]["path"], color=False)))
    files = [
        "results.json",
        "report.md",
        "report.html",
        *sorted(k for k in figures if not k.startswith("_")),
        d["file"],
        q["file"],
        f"{results['rollouts']['folder']}/<method>.mcap",
    ]
    r = results["rollouts"]
    out += [
        ("h2", "Files"),
        (
            "p",
            f"MCAP files (open in Foxglove or the Python `mcap` package): all demonstrations, the qualified "
            f"ones, and {r['per_method']} evaluation rollouts per method under wind {r['wind']:g} "
            f"(seeds {r['seeds'][0]}…{r['seeds'][-1]}).",
        ),
        ("ul", [f"`{f}`" for f in files]),
        ("h2", "Table 3 under wind, from seeded Monte-Carlo rollouts"),
        *mc,
    ]
    return out


def to_markdown(bl: list[Block]) -> str:
    lines: list[str] = []
    for b in bl:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            lines += ["#" * int(kind[1]) + " " + b[1], ""]
        elif kind == "p":
            lines += [b[1], ""]
        elif kind == "ul":
            lines += [f"- {x}" for x in b[1]] + [""]
        elif kind == "table":
            head, rows = b[1], b[2]
            lines.append("| " + " | ".join(head) + " |")
            lines.append("|" + "---|" * len(head))
            lines += ["| " + " | ".join(r) + " |" for r in rows]
            lines.append("")
        elif kind == "img":
            lines += [f"![{b[2]}]({b[1]})", "", f"*{b[2]}*", ""]
        elif kind == "pre":
            lines += ["```", b[1], "```", ""]
    return "\n".join(lines)


def _inline(text: str) -> str:
    """Markdown ``**bold**`` and `` `code` `` of a paragraph, as HTML (the rest escaped)."""
    out, parts = [], html.escape(text).split("`")
    for i, part in enumerate(parts):
        if i % 2:
            out.append(f"<code>{part}</code>")
        else:
            bits = part.split("**")
            out.append("".join(f"<b>{x}</b>" if j % 2 else x for j, x in enumerate(bits)))
    return "".join(out)


def to_html(bl: list[Block], folder: Path, title: str = "EIRL demo report") -> str:
    body: list[str] = []
    for b in bl:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            body.append(f"<{kind}>{html.escape(b[1])}</{kind}>")
        elif kind == "p":
            body.append(f"<p>{_inline(b[1])}</p>")
        elif kind == "ul":
            body.append("<ul>" + "".join(f"<li>{_inline(x)}</li>" for x in b[1]) + "</ul>")
        elif kind == "table":
            head = "".join(f"<th>{html.escape(h)}</th>" for h in b[1])
            rows = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in b[2])
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        elif kind == "img":
            data = base64.b64encode((folder / b[1]).read_bytes()).decode("ascii")
            body.append(
                f'<figure><img alt="{html.escape(b[2])}" src="data:image/png;base64,{data}">'
                f"<figcaption>{html.escape(b[2])}</figcaption></figure>"
            )
        elif kind == "pre":
            body.append(f"<pre>{html.escape(b[1])}</pre>")
    style = (
        "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}"
        "table{border-collapse:collapse;margin:.6em 0;font-size:.85em}td,th{border:1px solid #bbb;"
        "padding:2px 6px;text-align:right}th{background:#eef}td:first-child{text-align:left}"
        "pre{background:#f6f6f6;padding:.5em;display:inline-block;margin:.3em 1em .3em 0}img{max-width:100%}"
    )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>' + html.escape(title) + "</title>"
        f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )


def write(folder: Path, results: Results, grid: eirl.GridMap) -> None:
    """Writes the figures, ``results.json``, ``report.md`` and ``report.html`` into ``folder``."""
    figures: dict[str, str] = {}
    try:
        _plt()
    except ImportError as e:
        for name in ("paths.png", "wind.png", "pruning.png"):
            figures["_why_" + name] = f"matplotlib is not installed ({e})"
    else:
        fig_paths(folder / "paths.png", grid, results["methods"])
        figures["paths.png"] = "paths.png"
        fig_wind(folder / "wind.png", results["methods"])
        figures["wind.png"] = "wind.png"
        if fig_pruning(folder / "pruning.png", results.get("decoder_cv") or {}):
            figures["pruning.png"] = "pruning.png"
        else:
            figures["_why_pruning.png"] = "no decoder cross-validation metrics"
    results["figures"] = sorted(k for k in figures if not k.startswith("_"))
    bl = blocks(results, grid, figures)
    write_atomic(folder / "results.json", json.dumps(results, indent=1, ensure_ascii=False) + "\n")
    write_atomic(folder / "report.md", to_markdown(bl))
    write_atomic(folder / "report.html", to_html(bl, folder))


def summary_lines(results: Results) -> list[str]:
    """A short plain-text Table 3 for the terminal."""
    ms = results["methods"]
    head = f"{'method':<22}{'steps':>6}{'R':>6}{'R/cell':>8}{'vs Q':>9}" + "".join(
        f"{'succ@' + w:>10}" for w in TABLE_WINDS
    )
    ch = results["channel"]
    lines = [f"channel: {ch['kind']} — {ch['note']}"]
    if "votes" in ch:
        acc = ch.get("executed", {}).get("accuracy")
        lines.append(
            f"votes per command: {ch['votes']}"
            + (f", measured per-command accuracy {100 * acc:.1f} %" if acc is not None else "")
        )
    lines += [head, "-" * len(head)]
    for m in ms.values():
        g = m["greedy"]
        row = f"{m['label']:<22}{g['steps']:>6}{g['risk']:>6g}{g['risk_per_cell']:>8.3f}"
        row += f"{pct(m['risk_reduction_vs_q_learning_pct']['greedy']):>9}"
        row += "".join(f"{m['wind'][w]['exact']['success_rate']:>10.3f}" for w in TABLE_WINDS if w in m["wind"])
        lines.append(row)
    return lines
