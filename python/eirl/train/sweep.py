"""Training runs: dense pre-training, ADMM, masked retraining, cross-validation and the sweep.

Within one fold the dense pre-training is shared by every pruning rate (each rate starts from a copy
of the fold's dense model). Accuracy is always the final-epoch test accuracy of the fold (no epoch
is selected on the test fold).

Learning-rate schedules (``TrainParams.admm_lr_schedule`` and ``retrain_lr_schedule``): ``constant``
(Adam at ``lr`` throughout) or ``cosine`` (per step, lr·½(1 + cos(π·t/T)) over the phase's T steps,
decaying from ``lr`` to ~0 at its last step, so the final epoch's weights are a settled point rather
than one noisy Adam step at full lr). Dense pre-training is always constant.
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch.nn import functional as F
from tqdm import tqdm

from .admm import Admm, hard_prune, masked_step, nonzero_counts
from .folds import folds
from .model import SSGCNet

#: The learning-rate schedules of the ADMM and masked-retraining phases.
LR_SCHEDULES = ("constant", "cosine")

#: The pruning rates of method.md §4.
RATES = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99)


@dataclass
class TrainParams:
    """Training settings. Defaults: the authors' (Adam, lr 1.5e-3, batch 32, 30/30/30 epochs, ρ 1e-2)."""

    epochs_dense: int = 30
    epochs_admm: int = 30
    epochs_retrain: int = 30
    lr: float = 1.5e-3
    batch: int = 32
    rho: float = 1e-2
    rho_growth: float = 1.0
    n: int = 10
    domain: str = "time"
    scaling: str = "raw"
    seed: int = 0
    admm_lr_schedule: str = "constant"
    retrain_lr_schedule: str = "cosine"
    #: Re-estimate the BatchNorm running statistics after masked retraining (off by default; the
    #: committed sweeps ran without it, see models/sweep-a-e/README.md).
    recalibrate_bn: bool = False
    progress: bool = True

    def check(self) -> None:
        """Raises ValueError on unusable settings, before any work."""
        if min(self.epochs_dense, self.epochs_admm, self.epochs_retrain) < 0:
            raise ValueError("epoch counts must be >= 0")
        if self.lr <= 0 or self.batch < 1:
            raise ValueError(f"lr {self.lr} must be > 0 and batch {self.batch} >= 1")
        for name in ("admm_lr_schedule", "retrain_lr_schedule"):
            if getattr(self, name) not in LR_SCHEDULES:
                raise ValueError(f"{name} {getattr(self, name)!r} is not one of {LR_SCHEDULES}")

    def settings(self) -> dict[str, Any]:
        """The settings as a JSON-able dict."""
        d = asdict(self)
        d.pop("progress")
        return d


def _epochs(
    model: SSGCNet,
    x: torch.Tensor,
    y: torch.Tensor,
    epochs: int,
    p: TrainParams,
    gen: torch.Generator,
    desc: str,
    admm: Admm | None = None,
    masks: dict[str, torch.Tensor] | None = None,
    schedule: str = "constant",
) -> list[float]:
    """Runs ``epochs`` epochs of Adam (with the ADMM penalty or the masks); mean loss per epoch.

    ``schedule`` is one of :data:`LR_SCHEDULES` (see the module doc).
    """
    if schedule not in LR_SCHEDULES:
        raise ValueError(f"lr schedule {schedule!r} is not one of {LR_SCHEDULES}")
    opt = torch.optim.Adam(model.parameters(), lr=p.lr)
    step = masked_step(model, masks, opt) if masks is not None else opt.step
    total_steps = max(1, epochs * math.ceil(len(x) / p.batch))
    t = 0
    losses = []
    bar = tqdm(range(epochs), desc=desc, disable=not p.progress, leave=False, mininterval=2.0)
    for _ in bar:
        model.train()
        order = torch.randperm(len(x), generator=gen)
        total, count = 0.0, 0
        for b in range(0, len(x), p.batch):
            idx = order[b : b + p.batch]
            if len(idx) < 2:  # BatchNorm needs two samples
                continue
            if schedule == "cosine":
                for group in opt.param_groups:
                    frac = min(t, total_steps) / total_steps
                    group["lr"] = p.lr * 0.5 * (1.0 + math.cos(math.pi * frac))
            t += 1
            opt.zero_grad()
            loss = F.cross_entropy(model(x[idx]), y[idx])
            total += loss.item() * len(idx)
            count += len(idx)
            if admm is not None:
                loss = loss + admm.penalty()
            loss.backward()
            step()
        if admm is not None:
            admm.update()
        losses.append(total / max(count, 1))
        bar.set_postfix(loss=f"{losses[-1]:.4f}")
    return losses


@torch.no_grad()
def evaluate(model: SSGCNet, x: torch.Tensor, y: torch.Tensor, classes: int) -> tuple[float, np.ndarray]:
    """Eval-mode accuracy and confusion matrix (rows true, columns predicted)."""
    model.eval()
    pred = torch.cat([model(x[b : b + 512]).argmax(1) for b in range(0, len(x), 512)])
    conf = np.zeros((classes, classes), dtype=np.int64)
    np.add.at(conf, (y.numpy(), pred.numpy()), 1)
    return float((pred == y).float().mean()), conf


def train_dense(x: torch.Tensor, y: torch.Tensor, classes: int, p: TrainParams, seed: int) -> tuple[SSGCNet, list[float]]:
    """A freshly initialised SSGCNet after ``epochs_dense`` epochs."""
    torch.manual_seed(seed)
    model = SSGCNet(classes, x.shape[1], p.n, p.domain, p.scaling)
    gen = torch.Generator().manual_seed(seed)
    losses = _epochs(model, x, y, p.epochs_dense, p, gen, "dense")
    return model, losses


def prune(
    dense: SSGCNet, x: torch.Tensor, y: torch.Tensor, rate: float, p: TrainParams, seed: int
) -> tuple[SSGCNet, dict[str, list[float]]]:
    """A copy of ``dense`` after ADMM at ``rate``, hard pruning and masked retraining."""
    model = copy.deepcopy(dense)
    gen = torch.Generator().manual_seed(seed)
    admm = Admm(model, rate, p.rho, p.rho_growth)
    la = _epochs(
        model, x, y, p.epochs_admm, p, gen, f"admm p={rate}", admm=admm, schedule=p.admm_lr_schedule
    )
    masks = hard_prune(model, rate)
    lr = _epochs(
        model, x, y, p.epochs_retrain, p, gen, f"retrain p={rate}", masks=masks, schedule=p.retrain_lr_schedule
    )
    if p.recalibrate_bn:
        recalibrate_bn(model, x, gen, batch=p.batch)
    return model, {"admm": la, "retrain": lr}


@torch.no_grad()
def recalibrate_bn(model: SSGCNet, x: torch.Tensor, gen: torch.Generator, batches: int = 200, batch: int = 32) -> None:
    """Re-estimates every BatchNorm's running statistics: reset, then ``batches`` training-mode
    forward passes on shuffled batches with a cumulative average; no weight changes."""
    bns = [m for m in model.modules() if isinstance(m, torch.nn.BatchNorm1d)]
    momenta = [m.momentum for m in bns]
    for m in bns:
        m.reset_running_stats()
        m.momentum = None
    model.train()
    for _ in range(batches):
        model(x[torch.randperm(len(x), generator=gen)[: max(2, batch)]])
    for m, mom in zip(bns, momenta):
        m.momentum = mom
    model.eval()


def cross_validate(
    windows: np.ndarray,
    labels: np.ndarray,
    recordings: np.ndarray,
    protocol: str,
    rates: list[float],
    p: TrainParams,
    k: int = 5,
    fold_limit: int | None = None,
) -> dict[str, Any]:
    """k-fold CV of the dense model and every rate; per-fold accuracies, summed confusions, sizes."""
    p.check()
    classes = int(labels.max()) + 1
    fold = folds(labels, recordings, protocol, k, p.seed)
    x_all, y_all = torch.from_numpy(windows), torch.from_numpy(labels)
    keys = ["dense", *[f"{r:g}" for r in rates]]
    acc: dict[str, list[float]] = {key: [] for key in keys}
    conf = {key: np.zeros((classes, classes), dtype=np.int64) for key in keys}
    nonzero: dict[str, list[int]] = {}
    losses: dict[str, Any] = {}
    for f in tqdm(range(fold_limit or k), desc=f"{protocol} folds", disable=not p.progress):
        tr, te = np.flatnonzero(fold != f), np.flatnonzero(fold == f)
        xt, yt, xe, ye = x_all[tr], y_all[tr], x_all[te], y_all[te]
        seed = p.seed * 1000 + f * 100
        dense, ld = train_dense(xt, yt, classes, p, seed)
        a, c = evaluate(dense, xe, ye, classes)
        acc["dense"].append(a)
        conf["dense"] += c
        losses[f"fold{f}"] = {"dense": ld}
        for i, r in enumerate(rates):
            model, lr = prune(dense, xt, yt, r, p, seed + 1 + i)
            a, c = evaluate(model, xe, ye, classes)
            acc[f"{r:g}"].append(a)
            conf[f"{r:g}"] += c
            nonzero[f"{r:g}"] = list(nonzero_counts(model.state_dict().items()))
            losses[f"fold{f}"][f"{r:g}"] = lr
    table = {}
    for key in keys:
        cm = conf[key]
        table[key] = {
            "accuracy_mean": float(np.mean(acc[key])),
            "accuracy_std": float(np.std(acc[key])),
            "fold_accuracy": acc[key],
            "confusion": cm.tolist(),
            "recall": (cm.diagonal() / np.maximum(cm.sum(1), 1)).tolist(),
            "nonzero_total": nonzero.get(key),
        }
    return {"protocol": protocol, "folds": k, "folds_run": fold_limit or k, "table": table, "losses": losses}
