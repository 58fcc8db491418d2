"""Export of a trained SSGCNet to the Rust model format (read by ``eirl_graph::Decoder``).

A safetensors file. Tensors (float32, torch ``state_dict`` names): ``theta`` (N), ``conv{i}.weight``
(out, in, k), ``conv{i}.bias``, ``bn{i}.weight|bias|running_mean|running_var`` for i = 1..5 (bn5
follows fc1), ``fc1.weight`` (64, 32·N/16), ``fc1.bias``, ``fc2.weight`` (C, 64), ``fc2.bias``.
A pruned tensor X (pruning rate > 0) is stored as ``X.mask`` (uint8, its entries' nonzero flags
packed little-endian: bit b of byte i is entry 8i + b of the row-major tensor) and ``X.values``
(float32, its nonzero entries in row-major order); its shape is in the metadata.

Metadata (all strings): ``format`` = "eirl-ssgcnet", ``format_version`` = "1", ``config`` (JSON:
task, classes, class_names, window, n, domain, scaling, class_to_action, pruning_rate, bn_eps,
shapes of the masked tensors) and ``metrics`` (JSON: the cross-validation table, the confusion
matrix, per-class recall, the training settings).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.numpy import save_file

from .model import PRUNABLE, SSGCNet

FORMAT = "eirl-ssgcnet"
FORMAT_VERSION = "1"
#: Four-class default: class i -> action i (0 LEFT, 1 DOWN, 2 RIGHT, 3 UP; Gymnasium's order).
DEFAULT_ACTIONS: dict[int, list[int | None]] = {4: [0, 1, 2, 3]}


def pack_mask(t: np.ndarray) -> np.ndarray:
    """The little-endian packed nonzero flags of ``t`` (row-major)."""
    return np.packbits(t.reshape(-1) != 0, bitorder="little")


def tensors_of(model: SSGCNet, sparse: bool) -> tuple[dict[str, np.ndarray], dict[str, list[int]]]:
    """The tensors to store and the shapes of the masked ones."""
    out: dict[str, np.ndarray] = {}
    shapes: dict[str, list[int]] = {}
    for name, t in model.state_dict().items():
        if name.endswith("num_batches_tracked"):
            continue
        a = np.ascontiguousarray(t.detach().cpu().numpy().astype(np.float32))
        if sparse and name in PRUNABLE:
            flat = a.reshape(-1)
            out[f"{name}.mask"] = pack_mask(a)
            out[f"{name}.values"] = np.ascontiguousarray(flat[flat != 0])
            shapes[name] = list(a.shape)
        else:
            out[name] = a
    return out, shapes


def export(
    model: SSGCNet,
    path: str | Path,
    *,
    task: str,
    class_names: list[str],
    pruning_rate: float,
    metrics: dict[str, Any] | None = None,
    class_to_action: list[int | None] | None = None,
    sparse: bool | None = None,
) -> Path:
    """Writes ``model`` (eval-mode statistics) atomically to ``path``; returns the path.

    ``sparse`` (default: pruning_rate > 0) stores the pruned tensors as mask + values.
    """
    path = Path(path)
    if len(class_names) != model.classes:
        raise ValueError(f"{len(class_names)} class names for {model.classes} classes")
    if class_to_action is None:
        # The grid has four moves: a fifth class (ABCDE's E) moves nowhere (null in the file).
        class_to_action = DEFAULT_ACTIONS.get(model.classes, [c if c < 4 else None for c in range(model.classes)])
    if len(class_to_action) != model.classes:
        raise ValueError(f"class_to_action has {len(class_to_action)} entries for {model.classes} classes")
    sparse = pruning_rate > 0 if sparse is None else sparse
    tensors, shapes = tensors_of(model, sparse)
    config = {
        "task": task,
        "classes": model.classes,
        "class_names": class_names,
        "window": model.window,
        "n": model.n,
        "domain": model.domain,
        "scaling": model.scaling,
        "class_to_action": class_to_action,
        "pruning_rate": pruning_rate,
        "bn_eps": next(m.eps for m in model.modules() if isinstance(m, torch.nn.BatchNorm1d)),
        "masked_shapes": shapes,
    }
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "config": json.dumps(config),
        "metrics": json.dumps(metrics or {}),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".safetensors", dir=path.parent)
    os.close(fd)
    try:
        save_file(tensors, tmp, metadata=meta)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_torch(path: str | Path) -> SSGCNet:
    """Reads a model file back into an eval-mode :class:`SSGCNet` (for parity tests)."""
    from safetensors import safe_open

    with safe_open(str(path), framework="np") as f:
        meta = f.metadata()
        cfg = json.loads(meta["config"])
        arrays = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 (a safetensors file, not a dict)
    model = SSGCNet(cfg["classes"], cfg["window"], cfg["n"], cfg["domain"], cfg["scaling"])
    state = {}
    for name, shape in cfg["masked_shapes"].items():
        numel = int(np.prod(shape))
        flags = np.unpackbits(arrays.pop(f"{name}.mask"), bitorder="little")[:numel].astype(bool)
        dense = np.zeros(numel, dtype=np.float32)
        dense[flags] = arrays.pop(f"{name}.values")
        state[name] = torch.from_numpy(dense.reshape(shape))
    state.update({k: torch.from_numpy(v.copy()) for k, v in arrays.items()})
    model.load_state_dict(state, strict=False)
    return model.eval()
