"""Training of the SSGCNet EEG decoder in torch (the ``train`` extra).

The pieces, one per module: :mod:`.bonn` (the Bonn loader), :mod:`.model` (SSGCNet with the O(N·n)
WNFG graph convolution), :mod:`.admm` (ADMM pruning and masked retraining), :mod:`.folds` (the two
cross-validation protocols), :mod:`.export` (the Rust model format), :mod:`.sweep` (training runs,
cross-validation and the pruning sweep) and :mod:`.cli` (the ``eirl train-decoder`` command).
Everything runs on the CPU; ``torch.set_num_threads(1)`` is the default of the command.
"""

from .bonn import CLASS_NAMES, SETS, TASKS, BonnError, load_task
from .model import SSGCNet, graph_conv, spectrum

__all__ = ["CLASS_NAMES", "SETS", "TASKS", "BonnError", "load_task", "SSGCNet", "graph_conv", "spectrum"]
