"""EIRL: EEG-based inverse reinforcement learning for safe, human-like path planning."""

from ._eirl import EirlError, __version__

__all__ = ["EirlError", "__version__"]
