"""Training of the SSGCNet EEG decoder in torch (the ``train`` extra).

The pieces, one per module: :mod:`.bonn` (the Bonn loader), :mod:`.model` (SSGCNet with the O(N·n)
WNFG graph convolution), :mod:`.admm` (ADMM pruning and masked retraining), :mod:`.folds` (the two
cross-validation protocols), :mod:`.export` (the Rust model format), :mod:`.sweep` (training runs,
cross-validation and the pruning sweep) and :mod:`.cli` (the ``eirl train-decoder`` command).
Everything runs on the CPU; ``torch.set_num_threads(1)`` is the default of the command.
"""

from typing import Any

from .bonn import CLASS_NAMES, SETS, TASKS, BonnError, load_task

_TORCH_NAMES = ("SSGCNet", "graph_conv", "spectrum")


def __getattr__(name: str) -> Any:
    """The torch parts, imported on first use (so that the Bonn loader and the ``eirl`` tool
    start without importing torch)."""
    if name in _TORCH_NAMES:
        from . import model

        return getattr(model, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["CLASS_NAMES", "SETS", "TASKS", "BonnError", "SSGCNet", "graph_conv", "load_task", "spectrum"]
