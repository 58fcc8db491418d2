"""``eirl demo``: the whole EIRL pipeline on the built-in 8x8 map, with embedded defaults.

1. Command channel: the decoder channel — real EEG through the decoder shipped with eirl: each
   intended action picks a window of the decoder's held-out recordings (the 80 recordings it
   never trained on, shipped with eirl; ``--bonn DIR`` or ``EIRL_BONN_DIR`` reads the same
   recordings from a Bonn folder) of the class mapped to the action, and the decoded class's
   action is executed. ``--channel confusion`` samples the executed action from the decoder's
   measured cross-validation confusion matrix instead (also the fallback for a decoder without
   stored held-out recordings), ``--channel perfect`` executes every intended action. The output
   says which. Each command is decided by a plurality vote over ``--votes`` (default 5) decoded
   windows of the intended class (ties: the largest summed logit): with one window the shipped
   decoder executes the intended action 71.2 % of the time (per action 89.8, 75.7, 62.1, 57.2
   %), with 5 consecutive windows 76.3 % (98.2, 79.3, 68.3, 59.4 %; 3 windows: 74.3 %, 7: 77.8
   %). results.json records the expected and the measured per-command accuracy of each run, per
   action too. ``--votes 1`` is the paper.
2. Simulated operators (5 operators x 10 trials, the paper's protocol: 6 trials with wind, then
   4 with wind on with probability 0.5), or a demonstration set given with ``--demos FILE``.
3. Qualification (reached the goal, no wind push, shortest length).
4. Max-margin apprenticeship learning (Clarabel) on the default features. With ``--irl mce``
   also maximum-causal-entropy IRL (``eirl.mce_irl``), whose reward then drives EIRL; the report
   shows both methods side by side (weights, feature-expectation gap, greedy path, risk).
5. EIRL Q-learning at λ = 0, 0.5 and 1; Q-learning on the shaped reward; A*.
6. Evaluation of every method and of the experts: the greedy path (steps, risk, risk per cell)
   and, under wind 0, 0.1, 0.2, 0.3, success, hole rate, mean steps and mean risk, exactly and
   from 10,000 seeded rollouts.
7. The output folder (built next to ``--out`` and renamed into place): ``results.json``,
   ``report.md``, ``report.html``, PNG figures, MCAP files of the demonstrations and of sample
   evaluation rollouts.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any, cast

import numpy as np

import eirl

from . import eeg, stages
from .results import (
    ChannelInfo,
    Context,
    DemoSummary,
    IrlComparison,
    MethodResult,
    QualifiedSummary,
    Results,
    RiskReduction,
    RolloutsInfo,
    Spread,
)

#: Embedded defaults of the demo (docs/method.md §8 and §10; the paper's protocol).
DEFAULTS: dict[str, Any] = {
    "map": "8x8",
    "operators": 5,
    "trials": 10,
    "windy_trials": 6,
    "wind": 0.1,
    "temperature": 0.05,
    "risk_penalty": 0.5,
    "apprenticeship": {"method": "max-margin", "gamma": 0.9, "epsilon": 1e-3, "max_iter": 50},
    "irl": "max-margin",
    "lambdas": (0.0, 0.5, 1.0),
    "winds": stages.WINDS,
    "rollouts": 10_000,
    "sample_rollouts": 10,
    "task": "ABCD",
    "pool_fold": 0,
    "pool_protocol": "segment",
    "min_qualified": 3,
    "headline_lambda": 0.5,
    "votes": 5,
    "vote_mode": "consecutive",
    "hop": 64,
}
#: Display names of the methods, in table order.
LABELS: dict[str, str] = {
    "experts": "Experts",
    "eirl_lam0": "EIRL (λ = 0)",
    "eirl_lam0.5": "EIRL (λ = 0.5)",
    "eirl_lam1": "EIRL (λ = 1)",
    "q_learning": "Q-learning (shaped)",
    "astar": "A*",
    "risk_neutral": "Risk-neutral control (EIRL λ = 0.5)",
}
#: Seeds of shaped Q-learning's spread on the demo map (seed, seed + 1, …).
SHAPED_SEEDS = 5


def eirl_key(lam: float) -> str:
    """The results key of EIRL at expert dependency ``lam``."""
    return f"eirl_lam{lam:g}"


def add_parser(sub: Any) -> None:
    """Registers ``eirl demo``."""
    p = sub.add_parser(
        "demo",
        help="run the whole pipeline on the built-in 8x8 map",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    stages.add_out_args(p, "eirl-out")
    p.add_argument(
        "--bonn",
        type=Path,
        help="read the decoder's held-out recordings from this Bonn folder instead of the EEG pool "
        "shipped with eirl (default: $EIRL_BONN_DIR)",
    )
    p.add_argument("--wind", type=float, default=DEFAULTS["wind"], help="wind probability of the trials (0.1)")
    p.add_argument("--seed", type=stages.seed_arg, default=0, help="seed of every random step (default 0)")
    p.add_argument("--demos", type=Path, help="use this demonstration set (MCAP) instead of simulated operators")
    p.add_argument(
        "--decoder", type=Path, help="decoder model (default: $EIRL_DECODER, else the one shipped with eirl)"
    )
    p.add_argument(
        "--channel",
        choices=("auto", "decoder", "confusion", "perfect"),
        default="auto",
        help="command channel (auto: the decoder on real EEG when the decoder has a pool, else confusion)",
    )
    p.add_argument(
        "--votes",
        type=stages.count_arg(0),
        default=DEFAULTS["votes"],
        help="decoded windows per command, the plurality class executed (default 5; 1 = the paper)",
    )
    p.add_argument(
        "--vote-mode",
        choices=("consecutive", "independent"),
        default=DEFAULTS["vote_mode"],
        help="decoder channel: vote over consecutive windows of one recording, 64 samples apart, as an "
        "online decoder decides (default), or over independently picked windows",
    )
    p.add_argument(
        "--episodes", type=stages.count_arg(1), default=stages.Q_DEFAULTS["episodes"], help="Q-learning episodes"
    )
    p.add_argument(
        "--rollouts", type=stages.count_arg(0), default=DEFAULTS["rollouts"], help="Monte-Carlo rollouts per wind"
    )
    p.add_argument(
        "--irl",
        choices=("max-margin", "mce"),
        default=DEFAULTS["irl"],
        help="the reward EIRL plans on: max-margin apprenticeship learning (default) or "
        "maximum-causal-entropy IRL (mce; the report then compares both)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=run)


class Progress:
    """Stage lines on stderr: ``[eirl demo 1.23 s] what``."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.t0 = time.perf_counter()

    def __call__(self, what: str) -> None:
        if not self.quiet:
            print(f"[eirl demo {time.perf_counter() - self.t0:6.2f} s] {what}", file=sys.stderr, flush=True)

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0


# ---- the decoder and the command channel -----------------------------------------------------


def find_decoder(explicit: Path | None) -> Path:
    """The decoder model to use: ``explicit``, ``$EIRL_DECODER``, or the one shipped in the wheel."""
    if explicit is not None:
        if not explicit.is_file():
            raise FileNotFoundError(f"decoder model {explicit} does not exist")
        return explicit
    env = os.environ.get("EIRL_DECODER")
    if env:
        if not Path(env).is_file():
            raise FileNotFoundError(f"EIRL_DECODER={env} does not exist")
        return Path(env)
    return eeg.shipped_decoder_path()


def row_stochastic(counts: np.ndarray) -> np.ndarray:
    """A confusion matrix of counts as row probabilities (an empty row: the identity row)."""
    m = np.asarray(counts, dtype=np.float64)
    sums = m.sum(axis=1, keepdims=True)
    eye = np.eye(m.shape[0])
    return np.where(sums > 0, m / np.maximum(sums, 1e-300), eye)


def build_channel(
    kind: str,
    bonn: Path | None,
    decoder_path: Path | None,
    seed: int,
    log: Progress,
    votes: int = 1,
    vote_mode: str = DEFAULTS["vote_mode"],
    describe: bool = True,
) -> tuple[Any, dict[str, Any]]:
    """The channel for ``simulate_operators`` and a JSON-ready description of it; with
    ``describe=False`` (a second run on the same channel) only its kind and decoder, without
    the pool's accuracy and the exact vote accuracies, which cost a decode of the whole pool."""
    decoder = eirl.Decoder.load(decoder_path) if decoder_path is not None else None
    info: dict[str, Any] = {}
    if decoder is not None:
        info["decoder"] = {
            "path": "shipped with eirl" if decoder_path == eeg.shipped_decoder_path() else str(decoder_path),
            "task": decoder.task,
            "classes": decoder.classes,
            "class_names": decoder.class_names,
            "class_to_action": decoder.class_to_action,
            "pruning_rate": decoder.pruning_rate,
            "nonzero_weights": list(decoder.nonzero_weights),
            "trained_on": decoder.metrics.get("trained_on"),
        }
    pool, no_pool = None, None
    if decoder is not None and kind in ("auto", "decoder"):
        try:
            pool = eeg.load_pool(decoder, bonn)
        except (eeg.PoolError, eeg.BonnError) as e:
            if kind == "decoder":
                raise
            no_pool = str(e)
    if kind == "auto":
        kind = "decoder" if pool is not None else ("confusion" if decoder is not None else "perfect")
    if kind in ("decoder", "confusion") and decoder is None:
        raise FileNotFoundError(f"the {kind} channel needs a decoder model: give --decoder or set EIRL_DECODER")
    info["kind"] = kind
    info["votes"] = votes
    if kind == "perfect":
        info["note"] = "perfect channel: every intended action is executed (no decoder model)"
        return "perfect", info
    assert decoder is not None
    if kind == "confusion":
        counts = decoder.confusion
        if counts is None:
            raise ValueError(f"decoder {decoder_path} stores no confusion matrix for the confusion channel")
        matrix = row_stochastic(counts)
        why = f"no EEG pool for this decoder ({no_pool})" if no_pool else "the confusion channel was asked for"
        info.update(
            matrix=matrix.tolist(),
            counts=np.asarray(counts).tolist(),
            protocol=decoder.metrics.get("confusion_protocol"),
            note=f"{why}: the confusion channel samples each executed action from the decoder's measured "
            "cross-validation confusion matrix; no EEG is decoded",
        )
        cta = decoder.class_to_action
        expected_accuracy(info, eirl.vote_accuracy(matrix, 1, cta), eirl.vote_accuracy(matrix, votes, cta))
        return matrix, info
    assert pool is not None
    log(f"decoder channel: {len(pool.ids)} held-out {pool.task} recordings ({pool.source})")
    hop = DEFAULTS["hop"]

    def channel_of(mode: str) -> eirl.DecoderChannel:
        return eirl.DecoderChannel.from_recordings(
            decoder, pool.signals, pool.labels, pool.ids, seed=seed, votes=votes, hop=hop, vote_mode=mode
        )

    channel = channel_of(vote_mode)
    if not describe:
        info.update(task=pool.task, vote_mode=vote_mode, hop=hop)
        return channel, info
    # The non-overlapping windows the model's held-out accuracy is measured on.
    windows, labels, recordings = pool.windows(decoder.window)
    predicted = decoder.predict_batch(windows)
    c = decoder.classes
    confusion = np.zeros((c, c), dtype=np.int64)
    np.add.at(confusion, (labels, predicted), 1)
    trained_on = decoder.metrics.get("trained_on")
    source = "the EEG pool shipped with eirl" if pool.source == "packaged" else f"the Bonn folder {pool.source}"
    how = (
        f"votes over {votes} consecutive windows t, t + {hop}, … of that recording (an online decoder's "
        "consecutive decisions)"
        if vote_mode == "consecutive"
        else f"votes over {votes} windows, each of its own recording and start (independent picks)"
    )
    note = (
        f"decoder channel on real EEG: each intended action picks (seeded) one of the decoder's {len(pool.ids)} "
        f"held-out {pool.task} recordings ({source}) of the class mapped to it and a start t on a {hop}-sample "
        f"grid; the decoder classifies the window and the decoded class's action is executed"
        + (f"; {how}" if votes > 1 else "")
    )
    note += "; " + pool_seen_note(decoder.metrics, recordings, trained_on)
    info.update(
        task=pool.task,
        bonn=None if pool.source == "packaged" else pool.source,
        pool=pool.describe(),
        vote_mode=vote_mode,
        hop=hop,
        windows=len(windows),
        windows_per_action=channel.windows_per_action,
        pool_accuracy=float(np.mean(predicted == labels)),
        pool_confusion=confusion.tolist(),
        note=note,
    )
    # Exact, in Rust (DecoderChannel.accuracy): consecutive votes by enumerating every (recording,
    # start) the channel can pick; independent votes by the multinomial plurality rule on the
    # pooled confusion of the picks, ties split evenly (the channel breaks them by summed logits).
    expected_accuracy(
        info,
        channel.accuracy(1),
        channel.accuracy(votes),
        tie_note="ties go to the largest summed logit; computed with ties split evenly",
    )
    other = "independent" if vote_mode == "consecutive" else "consecutive"
    info["expected_accuracy"]["by_vote_mode"] = {
        vote_mode: info["expected_accuracy"]["mean"],
        other: channel_of(other).accuracy(votes).overall,
    }
    return channel, info


def pool_seen_note(metrics: dict[str, Any], pool_recordings: np.ndarray, trained_on: Any) -> str:
    """Whether the pool's windows are unseen by the decoder, from the recording ids the model
    stores as held out (``metrics["holdout"]["recordings"]``), never from its description text."""
    holdout = metrics.get("holdout")
    held = set(holdout.get("recordings", [])) if isinstance(holdout, dict) else set()
    pool = [int(r) for r in pool_recordings]
    if held and all(r in held for r in pool):
        return f"all {len(set(pool))} pool recordings are among the model's held-out recordings: unseen by it"
    seen = sum(r not in held for r in pool)
    return (
        f"{seen} of {len(pool)} pool windows come from recordings the model was trained on "
        f"({trained_on or 'its training set is not recorded'}), so they are not unseen by it"
    )


def expected_accuracy(
    info: dict[str, Any], one: eirl.VoteAccuracy, k: eirl.VoteAccuracy, tie_note: str | None = None
) -> None:
    """Records the per-command accuracy (executed == intended) with one window and with ``k.votes``
    windows per command, per action and averaged over the four actions (computed in Rust:
    ``DecoderChannel.accuracy`` / ``eirl.vote_accuracy``)."""
    info["expected_accuracy"] = {
        "votes": k.votes,
        "per_action": k.per_action,
        "mean": k.overall,
        "one_window_per_action": one.per_action,
        "one_window_mean": one.overall,
    }
    if tie_note:
        info["expected_accuracy"]["note"] = tie_note


# ---- the pipeline ----------------------------------------------------------------------------


def demos_summary(grid: eirl.GridMap, demos: eirl.Demonstrations) -> DemoSummary:
    """Counts, steps and risks of a demonstration set."""
    steps, risks, goal, pushed = [], [], 0, 0
    for i in range(len(demos)):
        states = demos.states(i)
        meta = demos.metadata(i)
        steps.append(meta["n_steps"])
        risks.append(grid.occupancy_risk(states))
        goal += states[-1] in grid.goals
        pushed += bool(meta["wind_pushed"])
    return {
        "trajectories": len(demos),
        "reached_goal": goal,
        "wind_pushed": pushed,
        "mean_steps": float(np.mean(steps)) if steps else None,
        "mean_risk": float(np.mean(risks)) if risks else None,
        "risks": risks,
        "steps": steps,
    }


def qualify(
    world: eirl.GridWorld, demos: eirl.Demonstrations
) -> tuple[eirl.Demonstrations, dict[str, Any], eirl.GridWorld]:
    """The expert set, the rule that chose it, and the world to learn on.

    The qualified trajectories (goal, no wind push, shortest length, docs/method.md §8) when at least
    ``min_qualified`` qualify. A noisy channel rarely gives a shortest path, so then the length
    rule is relaxed to the shortest observed — the ``min_qualified`` shortest trajectories (and
    any as short as the last of them) — among, in turn: the trajectories that reached the goal
    with no wind push; those that reached the goal (learned on the world with the trials' wind,
    the only one that explains the pushes). Long wandering demonstrations are left out because
    they teach max-margin a reward that pays for staying on the ice (seed 0 with one vote: every
    goal-reaching demonstration, 16 to 32 steps, gave a learned policy that never enters G). The
    rule used is recorded; with no trajectory at the goal there is nothing to learn from (error).
    The rule is ``eirl.expert_set`` (Rust, shared with ``eirl transfer``); this adds the report's note."""
    need = DEFAULTS["min_qualified"]
    chosen, rule, strict, learn_world, at_goal, calm = eirl.expert_set(world, demos, need)
    info: dict[str, Any] = {"strict": strict, "min_qualified": need}
    if rule == "strict":
        return chosen, dict(info, rule="strict: goal, no wind push, shortest length"), world
    cut = max(len(chosen.states(i)) - 1 for i in range(len(chosen)))
    why = f"only {strict} trajectories met the strict rule (fewer than {need})"
    if rule == "relaxed_calm":
        note = (
            f"{why}: the expert set is the {len(chosen)} shortest ({cut} steps or fewer) of the "
            f"{calm} trajectories that reached the goal with no wind push"
        )
        return chosen, dict(info, rule="relaxed: goal, no wind push, shortest observed", note=note), world
    note = (
        f"{why} and {calm} reached the goal unpushed: the expert set is the {len(chosen)} shortest "
        f"({cut} steps or fewer) of the {at_goal} trajectories that reached the goal, wind pushes "
        f"included, learned on the world with wind {learn_world.wind:g}"
    )
    return chosen, dict(info, rule="relaxed: goal, shortest observed", note=note), learn_world


def channel_stats(demos: eirl.Demonstrations) -> dict[str, Any]:
    """How often the executed action differed from the intended one, over every step."""
    total = differ = 0
    seen, hit = [0] * 4, [0] * 4
    for i in range(len(demos)):
        for st in demos.steps(i):
            if st["intended"] is not None:
                total += 1
                differ += st["intended"] != st["a"]
                seen[st["intended"]] += 1
                hit[st["intended"]] += st["intended"] == st["a"]
    return {
        "intended_per_action": seen,
        "accuracy_per_action": [h / n if n else None for h, n in zip(hit, seen)],
        "steps": total,
        "misdecoded": differ,
        "rate": differ / total if total else None,
        "accuracy": 1.0 - differ / total if total else None,
    }


def reduction(base: float, value: float) -> float | None:
    """100 (base − value) / base, the risk reduction in percent (None when base is 0)."""
    return 100.0 * (base - value) / base if base > 0 else None


def pipeline(args: argparse.Namespace, log: Progress) -> tuple[Results, dict[str, Any]]:
    """Runs every stage; returns the results (JSON-ready) and the objects the writers need."""
    if not 0.0 <= args.wind <= 1.0:
        raise ValueError(f"--wind {args.wind} is not a probability in [0, 1]")
    if args.episodes <= 0 or args.rollouts < 0:
        raise ValueError(f"--episodes must be positive and --rollouts >= 0 (got {args.episodes}, {args.rollouts})")
    if args.votes < 1:
        raise ValueError(f"--votes {args.votes} must be at least 1")
    grid = eirl.GridMap.load(DEFAULTS["map"])
    world = eirl.GridWorld(grid)
    seed = args.seed
    bonn = (
        args.bonn
        if args.bonn is not None
        else (Path(os.environ["EIRL_BONN_DIR"]) if os.environ.get("EIRL_BONN_DIR") else None)
    )
    irl = getattr(args, "irl", DEFAULTS["irl"])
    settings: dict[str, Any] = dict(
        DEFAULTS,
        wind=args.wind,
        seed=seed,
        episodes=args.episodes,
        rollouts=args.rollouts,
        votes=args.votes,
        irl=irl,
        vote_mode=getattr(args, "vote_mode", DEFAULTS["vote_mode"]),
    )
    settings["q_learning"] = stages.q_settings(args.episodes, seed)
    # Built key by key in results.json's order; the schema is eirl.results.Results.
    results: Results = {"eirl_version": eirl.__version__, "settings": settings}  # type: ignore[typeddict-item]
    results["map"] = {"name": DEFAULTS["map"], "rows": grid.to_rows(), "risk_levels": grid.risk_levels().tolist()}

    decoder_path = find_decoder(args.decoder)
    if args.demos is not None:
        log(f"reading the demonstrations {args.demos}")
        demos = stages.load_demos(args.demos, world)
        results["channel"] = {"kind": "file", "note": f"demonstrations read from {args.demos}; no channel simulated"}
        if decoder_path is not None:
            results["channel"]["decoder"] = {"path": str(decoder_path)}
        source = str(args.demos)
    else:
        kind = args.channel
        channel, info = build_channel(kind, bonn, decoder_path, seed, log, args.votes, args.vote_mode)
        results["channel"] = cast(ChannelInfo, info)
        log(f"channel: {info['kind']}")
        log(f"simulating {DEFAULTS['operators']} operators x {DEFAULTS['trials']} trials (wind {args.wind})")
        demos = eirl.simulate_operators(
            world,
            operators=DEFAULTS["operators"],
            trials=DEFAULTS["trials"],
            channel=channel,
            seed=seed,
            temperature=DEFAULTS["temperature"],
            risk_penalty=DEFAULTS["risk_penalty"],
            wind=args.wind,
            windy_trials=DEFAULTS["windy_trials"],
            class_map=info.get("decoder", {}).get("class_to_action") if info["kind"] == "confusion" else None,
            votes=args.votes,
        )
        results["channel"]["executed"] = channel_stats(demos)
        source = "simulated operators"
    qualified, rule, learn_world = qualify(world, demos)
    results["demonstrations"] = DemoSummary(**demos_summary(grid, demos), source=source, file="demonstrations.mcap")
    results["qualified"] = cast(QualifiedSummary, dict(demos_summary(grid, qualified), file="qualified.mcap", **rule))
    log(f"{len(qualified)} of {len(demos)} trajectories qualified ({rule['rule']})")

    ap = DEFAULTS["apprenticeship"]
    log(f"apprenticeship learning ({ap['method']})")
    learned = stages.learn_reward(learn_world, qualified, ap["method"], ap["gamma"], ap["epsilon"], ap["max_iter"])
    results["apprenticeship"] = learned
    reward = np.asarray(learned["state_reward"])
    if irl == "mce":
        log("maximum-causal-entropy IRL")
        mce = stages.learn_reward_mce(learn_world, qualified)
        results["mce"] = mce
        results["irl_comparison"] = irl_comparison(grid, {"max-margin": learned, "mce": mce})
        reward = np.asarray(mce["state_reward"])

    policies: dict[str, np.ndarray] = {"experts": eirl.expert_policy(learn_world, qualified)}
    method_settings: dict[str, dict[str, Any]] = {
        "experts": {"kind": "the qualified demonstrations' most frequent action per visited state, A* elsewhere"}
    }
    qs = settings["q_learning"]
    for lam in DEFAULTS["lambdas"]:
        log(f"EIRL Q-learning, λ = {lam:g} ({args.episodes} episodes)")
        policies[eirl_key(lam)] = stages.plan_eirl(grid, reward, qs, qualified, lam)
        method_settings[eirl_key(lam)] = {"kind": "EIRL Q-learning on R = wᵀφ", "lam": lam, "q_learning": qs}
    log(f"Q-learning on the shaped reward {stages.SHAPED} ({args.episodes} episodes)")
    policies["q_learning"] = stages.plan_shaped(grid, qs)
    method_settings["q_learning"] = {
        "kind": "Q-learning on the shaped reward",
        "reward": stages.SHAPED,
        "q_learning": qs,
    }
    policies["astar"] = stages.plan_astar(grid)
    method_settings["astar"] = {"kind": "A*: Manhattan heuristic, holes as walls, unit cost, order LDRU, closed loop"}
    log("risk-neutral control: the same pipeline with operators whose risk penalty is 0")
    neutral, neutral_info = risk_neutral_control(world, args, bonn, decoder_path, log)
    if neutral is not None:
        policies["risk_neutral"] = neutral
        method_settings["risk_neutral"] = neutral_info
    else:
        log(f"risk-neutral control: {neutral_info['note']}")
    results["risk_neutral_control"] = neutral_info

    log(
        f"evaluating {len(policies)} policies under wind {', '.join(f'{w:g}' for w in DEFAULTS['winds'])} "
        f"(exact and {args.rollouts} rollouts)"
    )
    evaluated = {
        key: stages.evaluate_policy(grid, pol, DEFAULTS["winds"], args.rollouts, seed) for key, pol in policies.items()
    }
    base = evaluated["q_learning"]
    methods: dict[str, MethodResult] = {}
    for key, ev in evaluated.items():
        both = ev["greedy"]["reached_goal"] and base["greedy"]["reached_goal"]
        red = RiskReduction(
            greedy=reduction(base["greedy"]["risk"], ev["greedy"]["risk"]) if both else None,
            wind={
                w: reduction(base["wind"][w]["exact"]["mean_risk"], e["exact"]["mean_risk"])
                for w, e in ev["wind"].items()
            },
        )
        methods[key] = MethodResult(
            label=LABELS[key],
            settings=method_settings[key],
            policy=policies[key].tolist(),
            greedy=ev["greedy"],
            wind=ev["wind"],
            risk_reduction_vs_q_learning_pct=red,
        )
    results["methods"] = methods
    log(f"the map in context: A* over the 24 move orders, shaped Q-learning over {SHAPED_SEEDS} seeds")
    results["context"] = map_context(grid, qs)
    results["headline"] = eirl_key(DEFAULTS["headline_lambda"])
    results["decoder_cv"] = decoder_cv(decoder_path)
    return results, {"grid": grid, "world": world, "demos": demos, "qualified": qualified, "policies": policies}


def irl_comparison(grid: eirl.GridMap, learned: dict[str, Any]) -> dict[str, IrlComparison]:
    """Per IRL method: status, iterations, ‖μ_E − μ‖ and the greedy path of its learned policy
    on the wind-free map (steps, risk, whether it reached the goal)."""
    world = eirl.GridWorld(grid)
    out: dict[str, IrlComparison] = {}
    for name, rec in learned.items():
        path = stages.greedy_path(world, np.asarray(rec["policy"]))
        out[name] = {
            "status": rec["status"],
            "iterations": rec["iterations"],
            "distance": rec["distance"],
            "w": rec["w"],
            "steps": len(path) - 1,
            "risk": grid.occupancy_risk(path),
            "reached_goal": path[-1] in grid.goals,
            "path": path,
        }
    return out


def risk_neutral_control(
    world: eirl.GridWorld, args: argparse.Namespace, bonn: Path | None, decoder_path: Path | None, log: Progress
) -> tuple[np.ndarray | None, dict[str, Any]]:
    """The control that could contradict the headline: the whole pipeline (same channel, seed,
    qualification, apprenticeship, EIRL at the headline λ) with operators whose risk penalty is 0.
    With demonstrations from a file there is no channel to reuse: the perfect channel is used.
    When none of its trajectories reaches the goal there is nothing to learn: no policy, and the
    note says why."""
    grid = world.map
    if args.demos is not None:
        channel, info = "perfect", {"kind": "perfect", "votes": 1}
    else:
        channel, info = build_channel(
            args.channel,
            bonn,
            decoder_path,
            args.seed,
            log,
            args.votes,
            getattr(args, "vote_mode", DEFAULTS["vote_mode"]),
            describe=False,
        )
    demos = eirl.simulate_operators(
        world,
        operators=DEFAULTS["operators"],
        trials=DEFAULTS["trials"],
        channel=channel,
        seed=args.seed,
        temperature=DEFAULTS["temperature"],
        risk_penalty=0.0,
        wind=args.wind,
        windy_trials=DEFAULTS["windy_trials"],
        class_map=info.get("decoder", {}).get("class_to_action") if info["kind"] == "confusion" else None,
        votes=args.votes,
    )
    try:
        qualified, rule, learn_world = qualify(world, demos)
    except ValueError as e:
        return None, {"kind": "control", "channel": info["kind"], "note": f"not run: {e}"}
    ap = DEFAULTS["apprenticeship"]
    learned = stages.learn_reward(learn_world, qualified, ap["method"], ap["gamma"], ap["epsilon"], ap["max_iter"])
    lam = DEFAULTS["headline_lambda"]
    policy = stages.plan_eirl(
        grid, np.asarray(learned["state_reward"]), stages.q_settings(args.episodes, args.seed), qualified, lam
    )
    summary = demos_summary(grid, demos)
    return policy, {
        "kind": "control: EIRL Q-learning, the whole pipeline with operators of risk penalty 0",
        "lam": lam,
        "channel": info["kind"],
        "trajectories": summary["trajectories"],
        "mean_demo_risk": summary["mean_risk"],
        "qualified": len(qualified),
        "rule": rule["rule"],
        "w": learned["w"],
    }


def map_context(grid: eirl.GridMap, qs: dict[str, Any]) -> Context:
    """What tie-breaking alone does on this map: A*'s path risk over all 24 move orders, shaped
    Q-learning's over :data:`SHAPED_SEEDS` seeds, and the number of shortest paths."""
    from itertools import permutations

    orders = ["".join(p) for p in permutations("LDRU")]
    astar = []
    for o in orders:
        path = eirl.astar(grid, order=o)
        astar.append({"order": o, "steps": len(path) - 1, "risk": eirl.path_risk(grid, path)})
    world = eirl.GridWorld(grid)
    shaped = []
    for k in range(SHAPED_SEEDS):
        settings = dict(qs, seed=int(qs["seed"]) + k)
        path = stages.greedy_path(world, stages.plan_shaped(grid, settings))
        reached = path[-1] in grid.goals
        shaped.append(
            {
                "seed": settings["seed"],
                "steps": len(path) - 1,
                "reached_goal": reached,
                "risk": eirl.path_risk(grid, path),
            }
        )

    def spread(rows: list[dict[str, Any]]) -> Spread:
        risks = [r["risk"] for r in rows if r.get("reached_goal", True)]
        if not risks:
            return {"runs": rows, "min": None, "mean": None, "max": None}
        return {"runs": rows, "min": min(risks), "mean": float(np.mean(risks)), "max": max(risks)}

    return {
        "shortest_paths": int(eirl.count_shortest_paths(grid)),
        "astar_orders": spread(astar),
        "shaped_q_seeds": spread(shaped),
    }


def decoder_cv(decoder_path: Path | None) -> dict[str, Any] | None:
    """The decoder's cross-validation table: the sweep in ``metrics.json`` beside the model when
    present (every pruning rate), else the table stored in the model (its own rate)."""
    if decoder_path is None:
        return None
    sweep = decoder_path.parent / "metrics.json"
    if sweep.is_file():
        try:
            m = json.loads(sweep.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ValueError(f"decoder metrics {sweep} are not JSON: {e}") from e
        if isinstance(m, dict) and isinstance(m.get("cv"), dict):
            tables = {p: v.get("table", {}) for p, v in m["cv"].items() if isinstance(v, dict)}
            rate = f"{eirl.Decoder.load(decoder_path).pruning_rate:g}"
            return {
                "source": str(sweep),
                "task": m.get("task"),
                "command": m.get("command"),
                "tables": tables,
                "model_rate": rate,
            }
    metrics = eirl.Decoder.load(decoder_path).metrics
    cv = metrics.get("cv")
    if not isinstance(cv, dict) or not cv:
        return {"source": str(decoder_path), "tables": {}}
    rate = f"{eirl.Decoder.load(decoder_path).pruning_rate:g}"
    tables = {p: {rate: row} for p, row in cv.items() if isinstance(row, dict)}
    return {"source": str(decoder_path), "tables": tables, "model_rate": rate}


def write_outputs(out_dir: Path, results: Results, objs: dict[str, Any], seed: int, log: Progress) -> None:
    """Every file of the output folder, into ``out_dir`` (a fresh folder)."""
    from . import report

    objs["demos"].save(out_dir / "demonstrations.mcap")
    objs["qualified"].save(out_dir / "qualified.mcap")
    roll = out_dir / "rollouts"
    roll.mkdir()
    n = DEFAULTS["sample_rollouts"]
    wind = results["settings"]["wind"]
    seeds = [seed * 1_000_003 + i for i in range(n)]
    windy = objs["world"].with_wind(wind)
    for key, pol in objs["policies"].items():
        d = eirl.rollout_demonstrations(windy, pol, seeds, operator=key)
        d.save(roll / f"{key}.mcap")
    results["rollouts"] = RolloutsInfo(folder="rollouts", per_method=n, wind=wind, seeds=seeds)
    results["seconds_pipeline"] = log.elapsed()
    log("figures and report")
    report.write(out_dir, results, objs["grid"])


def run(args: argparse.Namespace) -> int:
    """Runs the demo: the pipeline, then the output folder, atomically."""
    stages.check_out_dir(args.out, args.force)
    stages.require_module("matplotlib", "train", "eirl demo's report")
    log = Progress(args.quiet)
    results, objs = pipeline(args, log)
    with stages.atomic_dir(args.out, args.force) as tmp:
        write_outputs(tmp, results, objs, args.seed, log)
    from .report import summary_lines

    print("\n".join(summary_lines(results)))
    print(f"wrote {args.out}/ (report.md, report.html, results.json) in {log.elapsed():.2f} s")
    return 0
