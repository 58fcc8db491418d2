"""EIRL: EEG-based inverse reinforcement learning for safe, human-like path planning.

The engines are Rust (the ``eirl._eirl`` extension); this package re-exports them.
"""

from typing import Any as _Any

from ._eirl import (
    ApprenticeshipResult,
    Decision,
    Decoder,
    DecoderChannel,
    DecoderError,
    DemonstrationError,
    Demonstrations,
    EirlError,
    Evaluation,
    GridMap,
    GridWorld,
    GridWorldError,
    InvalidInputError,
    MapError,
    McapError,
    MceResult,
    ModelFileError,
    OnlineDecoder,
    PlanningError,
    QLearningResult,
    SolverError,
    TooLargeError,
    ValueIterationResult,
    VoteAccuracy,
    WindowError,
    __version__,
    apprenticeship,
    astar,
    astar_policy,
    count_shortest_paths,
    enumerate_shortest_paths,
    epic,
    evd,
    evaluate,
    expert_policy,
    expert_set,
    default_features,
    eirl_plan,
    feature_expectations,
    graph_conv,
    mce_irl,
    one_hot_features,
    path_risk,
    rollout,
    rollout_demonstrations,
    select_demonstrations,
    value_iteration,
    simulate_operators,
    soft_value_iteration,
    state_occupancy,
    state_reward,
    vote_accuracy,
    wnfg,
)
from ._eirl import q_learning as _q_learning

__all__ = [
    "ApprenticeshipResult",
    "Decision",
    "Decoder",
    "DecoderChannel",
    "DecoderError",
    "DemonstrationError",
    "Demonstrations",
    "EirlError",
    "Evaluation",
    "GridMap",
    "GridWorld",
    "GridWorldError",
    "InvalidInputError",
    "MapError",
    "McapError",
    "MceResult",
    "ModelFileError",
    "OnlineDecoder",
    "PlanningError",
    "QLearningResult",
    "SolverError",
    "TooLargeError",
    "ValueIterationResult",
    "VoteAccuracy",
    "WindowError",
    "__version__",
    "apprenticeship",
    "astar",
    "astar_policy",
    "count_shortest_paths",
    "enumerate_shortest_paths",
    "epic",
    "evd",
    "evaluate",
    "expert_policy",
    "expert_set",
    "default_features",
    "eirl_plan",
    "feature_expectations",
    "graph_conv",
    "mce_irl",
    "one_hot_features",
    "path_risk",
    "q_learning",
    "rollout",
    "rollout_demonstrations",
    "select_demonstrations",
    "value_iteration",
    "simulate_operators",
    "soft_value_iteration",
    "state_occupancy",
    "state_reward",
    "vote_accuracy",
    "wnfg",
    "transfer",
    "TransferResult",
]



def q_learning(
    world: GridWorld,
    episodes: int = 60_000,
    alpha: float = 0.1,
    gamma: float = 0.9,
    epsilon: float = 0.1,
    seed: int = 0,
    state_reward: _Any = None,
    epsilon_end: float | None = None,
    epsilon_decay: str | None = None,
    max_steps: int | None = None,
    guide: Demonstrations | None = None,
    lam: float = 0.5,
) -> QLearningResult:
    """Tabular Q-learning (``eirl._eirl.q_learning``: alpha, gamma, epsilon-greedy from the start
    state, seeded). With ``guide`` (``Demonstrations``) it is the EIRL planner ``eirl_plan`` with
    expert dependency ``lam``; without, ``lam`` is unused."""
    args = dict(episodes=episodes, alpha=alpha, gamma=gamma, epsilon=epsilon, seed=seed, epsilon_end=epsilon_end,
                epsilon_decay=epsilon_decay, max_steps=max_steps, state_reward=state_reward)  # fmt: skip
    if guide is None:
        return _q_learning(world, **args)
    return eirl_plan(world, guide, lam=lam, **args)


# The transfer benchmark (Python front end on ``eirl_irl::transfer``); imported last because it
# uses the names above.
from .benchmark import TransferResult, transfer  # noqa: E402
