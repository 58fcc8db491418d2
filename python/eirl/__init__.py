"""EIRL: EEG-based inverse reinforcement learning for safe, human-like path planning.

The engines are Rust (the ``eirl._eirl`` extension); this package re-exports them.
"""

from ._eirl import (
    Decoder,
    DecoderError,
    DemonstrationError,
    EirlError,
    GridMap,
    GridWorld,
    GridWorldError,
    InvalidInputError,
    MapError,
    McapError,
    ModelFileError,
    PlanningError,
    SolverError,
    WindowError,
    __version__,
    graph_conv,
    path_risk,
    wnfg,
)

__all__ = [
    "Decoder",
    "DecoderError",
    "DemonstrationError",
    "EirlError",
    "GridMap",
    "GridWorld",
    "GridWorldError",
    "InvalidInputError",
    "MapError",
    "McapError",
    "ModelFileError",
    "PlanningError",
    "SolverError",
    "WindowError",
    "__version__",
    "graph_conv",
    "path_risk",
    "wnfg",
]
