"""The schema of ``eirl demo``'s results: what ``results.json`` holds and what the report reads.

One set of typed dictionaries, shared by the code that builds the results (:mod:`eirl.stages`
evaluates and learns, :mod:`eirl.demo` runs the pipeline) and the code that reads them
(:mod:`eirl.report`). They are :class:`typing.TypedDict` s, so a result is a plain ``dict`` at
run time and ``results.json`` is ``json.dumps`` of :class:`Results` (keys as named here; wind
levels are keys such as ``"0.1"``); a type checker holds every builder and reader to these
names. Optional keys live in the ``total=False`` base classes.

The top level, :class:`Results`::

    eirl_version, settings, map            the run's version, settings and map (risk levels)
    channel                                the command channel and what it did (ChannelInfo)
    demonstrations, qualified              all trajectories and the expert set (DemoSummary)
    apprenticeship [, mce, irl_comparison] the learned reward(s)
    methods                                per method: label, policy, greedy path, figures under
                                           wind, risk reduction against Q-learning (MethodResult)
    risk_neutral_control, context          the controls of docs/method.md §11
    headline                               the key of the method the report leads with
    decoder_cv                             the decoder's cross-validation table, or None
    rollouts, seconds_pipeline, figures    the sample rollout files, timing, figures drawn
"""

from __future__ import annotations

from typing import Any, TypedDict

__all__ = [
    "ApprenticeshipRecord",
    "ChannelInfo",
    "Context",
    "DemoSummary",
    "Exact",
    "Greedy",
    "IrlComparison",
    "MapInfo",
    "MceRecord",
    "MethodResult",
    "MonteCarlo",
    "PolicyEvaluation",
    "QualifiedSummary",
    "Results",
    "RiskReduction",
    "RolloutsInfo",
    "Spread",
    "WindEntry",
]


class Greedy(TypedDict):
    """A deterministic policy's path on the wind-free map from the start."""

    path: list[int]
    steps: int
    reached_goal: bool
    #: Path risk R (docs/method.md §7) and R per occupied cell.
    risk: float
    risk_per_cell: float


class Exact(TypedDict):
    """A policy's figures under one wind level (``eirl.Evaluation``), computed exactly."""

    success_rate: float
    hole_rate: float
    truncation_rate: float
    mean_steps: float
    mean_risk: float


class MonteCarlo(Exact):
    """The same from ``rollouts`` seeded Monte-Carlo rollouts, with standard errors."""

    rollouts: int
    success_se: float
    hole_se: float
    steps_se: float
    risk_se: float
    seed: int


class _WindEntry(TypedDict):
    exact: Exact


class WindEntry(_WindEntry, total=False):
    """One wind level: exact figures, and Monte-Carlo ones when rollouts were run."""

    monte_carlo: MonteCarlo


class PolicyEvaluation(TypedDict):
    """What :func:`eirl.stages.evaluate_policy` returns: the greedy path and, per wind level
    (``"0.1"`` …), the figures under that wind."""

    greedy: Greedy
    wind: dict[str, WindEntry]


class RiskReduction(TypedDict):
    """100 (Q-learning − method) / Q-learning of the greedy path's R and, per wind level, of the
    exact mean risk; None where it is undefined (no goal, or Q-learning's risk is 0)."""

    greedy: float | None
    wind: dict[str, float | None]


class MethodResult(PolicyEvaluation):
    """One compared method (``results["methods"][key]``)."""

    label: str
    settings: dict[str, Any]
    policy: list[int]
    risk_reduction_vs_q_learning_pct: RiskReduction


class _DemoSummary(TypedDict):
    trajectories: int
    reached_goal: int
    wind_pushed: int
    mean_steps: float | None
    mean_risk: float | None
    #: Per trajectory: risk of the cells occupied and number of steps.
    risks: list[float]
    steps: list[int]


class DemoSummary(_DemoSummary, total=False):
    """Counts, steps and risks of a demonstration set; in the results also where it came from
    (``source``) and the MCAP file written (``file``)."""

    source: str
    file: str


class QualifiedSummary(DemoSummary, total=False):
    """The expert set: its summary, how many met the strict rule, the rule used and why."""

    strict: int
    min_qualified: int
    rule: str
    note: str


class _ApprenticeshipRecord(TypedDict):
    method: str
    gamma: float
    epsilon: float
    max_iter: int
    features: list[str]
    w: list[float]
    status: str
    iterations: int
    margins: list[float]
    mu_expert: list[float]
    distance: float
    solver_times: list[float]
    total_time: float
    state_reward: list[float]
    policy: list[int]
    demonstrations: int


class ApprenticeshipRecord(_ApprenticeshipRecord, total=False):
    """Apprenticeship learning (:func:`eirl.stages.learn_reward`)."""


class MceRecord(TypedDict):
    """Maximum-causal-entropy IRL (:func:`eirl.stages.learn_reward_mce`)."""

    method: str
    gamma: float
    l2: float
    grad_tol: float
    max_iter: int
    features: list[str]
    w: list[float]
    status: str
    iterations: int
    grad_norm: float
    history: dict[str, list[float]]
    mu_expert: list[float]
    mu_learner: list[float]
    distance: float
    total_time: float
    state_reward: list[float]
    policy: list[int]
    demonstrations: int


class IrlComparison(TypedDict):
    """One IRL method's outcome and the greedy path of its learned policy."""

    status: str
    iterations: int
    distance: float
    w: list[float]
    steps: int
    risk: float
    reached_goal: bool
    path: list[int]


class _ChannelInfo(TypedDict):
    kind: str
    note: str


class ChannelInfo(_ChannelInfo, total=False):
    """The command channel (``kind``: perfect, confusion, decoder or file) and what it did.

    ``matrix`` (confusion), ``decoder`` (the model's path, class names, class → action), ``protocol``,
    ``pool`` (the held-out recordings: source, ids, per class), ``vote_mode`` and ``hop``,
    ``pool_accuracy`` and ``windows`` (decoder: the non-overlapping windows of the pool),
    ``votes`` and ``expected_accuracy`` (plurality voting; ``by_vote_mode``: consecutive and
    independent), ``executed`` (measured: intended vs executed per step)."""

    matrix: list[list[float]]
    decoder: dict[str, Any]
    protocol: str | None
    pool: dict[str, Any]
    vote_mode: str
    hop: int
    pool_accuracy: float
    windows: int
    votes: int
    expected_accuracy: dict[str, Any]
    executed: dict[str, Any]


class Spread(TypedDict):
    """Path risks over several runs (move orders or seeds): the runs and min / mean / max (None
    when no run reached the goal)."""

    runs: list[dict[str, Any]]
    min: float | None
    mean: float | None
    max: float | None


class Context(TypedDict):
    """What tie-breaking alone does on the map (docs/method.md §11)."""

    shortest_paths: int
    astar_orders: Spread
    shaped_q_seeds: Spread


class MapInfo(TypedDict):
    """The map: its name, rows and every cell's risk level."""

    name: str
    rows: list[str]
    risk_levels: list[list[int]]


class RolloutsInfo(TypedDict):
    """The sample rollouts written as MCAP: folder, rollouts per method, wind and seeds."""

    folder: str
    per_method: int
    wind: float
    seeds: list[int]


class _Results(TypedDict):
    eirl_version: str
    settings: dict[str, Any]
    map: MapInfo
    channel: ChannelInfo
    demonstrations: DemoSummary
    qualified: QualifiedSummary
    apprenticeship: ApprenticeshipRecord
    methods: dict[str, MethodResult]
    risk_neutral_control: dict[str, Any]
    context: Context
    headline: str
    decoder_cv: dict[str, Any] | None


class Results(_Results, total=False):
    """``results.json``: everything ``eirl demo`` measured (see the module docstring)."""

    mce: MceRecord
    irl_comparison: dict[str, IrlComparison]
    rollouts: RolloutsInfo
    seconds_pipeline: float
    figures: list[str]
