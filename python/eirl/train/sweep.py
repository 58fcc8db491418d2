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
from dataclasses import asdict, dataclass, replace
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

#: The pruning rates of docs/method.md §4.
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
    #: Re-estimate the BatchNorm running statistics after masked retraining (default on: the
    #: momentum averages left by training can be far from the pruned network's statistics, which
    #: collapsed A-E at p >= 0.9 to chance before, see models/sweep-a-e/README.md).
    recalibrate_bn: bool = True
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


def train_dense(
    x: torch.Tensor, y: torch.Tensor, classes: int, p: TrainParams, seed: int
) -> tuple[SSGCNet, list[float]]:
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
    la = _epochs(model, x, y, p.epochs_admm, p, gen, f"admm p={rate}", admm=admm, schedule=p.admm_lr_schedule)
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


def run_fold(
    windows: np.ndarray,
    labels: np.ndarray,
    recordings: np.ndarray,
    protocol: str,
    fold_index: int,
    rates: list[float],
    p: TrainParams,
    k: int = 5,
) -> dict[str, Any]:
    """One fold of k-fold CV: the dense model and every rate trained on the other folds.

    Returns ``{"accuracy": {key: float}, "confusion": {key: array}, "nonzero": {rate key: [nz, total]},
    "losses": {key: ...}}`` with keys "dense" and f"{rate:g}". Seeds depend only on ``p.seed``,
    ``fold_index`` and each rate's place in ``rates``, so a fold gives the same numbers whichever
    process runs it (see :func:`run_split`).
    """
    return run_split(windows, labels, folds(labels, recordings, protocol, k, p.seed), fold_index, rates, p)


def run_split(
    windows: np.ndarray, labels: np.ndarray, fold: np.ndarray, fold_index: int, rates: list[float], p: TrainParams
) -> dict[str, Any]:
    """:func:`run_fold` on a fold assignment computed beforehand (``fold[i]`` the fold of window i).

    The dense model's seed is ``p.seed * 1000 + fold_index * 100``, rate i's ``+ 1 + i``; the
    protocol does not enter (its fold assignment does).
    """
    classes = int(labels.max()) + 1
    x_all, y_all = torch.from_numpy(windows), torch.from_numpy(labels)
    tr, te = np.flatnonzero(fold != fold_index), np.flatnonzero(fold == fold_index)
    if len(te) == 0 or len(tr) == 0:
        raise ValueError(f"fold {fold_index} leaves {len(tr)} training and {len(te)} test windows")
    xt, yt, xe, ye = x_all[tr], y_all[tr], x_all[te], y_all[te]
    seed = p.seed * 1000 + fold_index * 100
    dense, ld = train_dense(xt, yt, classes, p, seed)
    a, c = evaluate(dense, xe, ye, classes)
    out: dict[str, Any] = {"accuracy": {"dense": a}, "confusion": {"dense": c}, "nonzero": {}, "losses": {"dense": ld}}
    for i, r in enumerate(rates):
        model, lr = prune(dense, xt, yt, r, p, seed + 1 + i)
        a, c = evaluate(model, xe, ye, classes)
        key = f"{r:g}"
        out["accuracy"][key] = a
        out["confusion"][key] = c
        out["nonzero"][key] = list(nonzero_counts(model.state_dict().items()))
        out["losses"][key] = lr
    return out


def _fold_unit(
    windows: np.ndarray,
    labels: np.ndarray,
    fold_of: dict[str, np.ndarray],
    protocol: str,
    fold_index: int,
    rates: list[float],
    p: TrainParams,
) -> dict[str, Any]:
    """One (protocol, fold) unit of the sweep, as the executors call it (the arrays shared)."""
    return run_split(windows, labels, fold_of[protocol], fold_index, rates, p)


def unit_key(protocol: str, fold_index: int) -> str:
    """The key that names a (protocol, fold) unit in progress and error messages."""
    return f"{protocol}/fold{fold_index}"


def _summarise(protocol: str, k: int, runs: list[dict[str, Any]], rates: list[float], classes: int) -> dict[str, Any]:
    """The CV table of one protocol from its fold runs (in fold order)."""
    table = {}
    for key in ["dense", *[f"{r:g}" for r in rates]]:
        acc = [run["accuracy"][key] for run in runs]
        cm = np.zeros((classes, classes), dtype=np.int64)
        for run in runs:
            cm += run["confusion"][key]
        table[key] = {
            "accuracy_mean": float(np.mean(acc)),
            "accuracy_std": float(np.std(acc)),
            "fold_accuracy": acc,
            "confusion": cm.tolist(),
            "recall": (cm.diagonal() / np.maximum(cm.sum(1), 1)).tolist(),
            "nonzero_total": runs[-1]["nonzero"].get(key),
        }
    losses = {f"fold{f}": run["losses"] for f, run in enumerate(runs)}
    return {"protocol": protocol, "folds": k, "folds_run": len(runs), "table": table, "losses": losses}


def cross_validate_all(
    windows: np.ndarray,
    labels: np.ndarray,
    recordings: np.ndarray,
    protocols: list[str],
    rates: list[float],
    p: TrainParams,
    k: int = 5,
    fold_limit: int | None = None,
    jobs: int = 1,
    threads: int = 1,
    executor: str | None = None,
    ray_address: str | None = None,
) -> dict[str, dict[str, Any]]:
    """k-fold CV of the dense model and every rate under each protocol, as {protocol: result}.

    The folds of each protocol are computed once here; the (protocol, fold) units run on
    ``executor`` (:mod:`.executors`: ``serial``, ``process`` with ``jobs`` spawned workers of
    ``threads`` torch threads each, or ``ray``, a local cluster of ``jobs`` CPUs or the one at
    ``ray_address``); ``None`` is ``process`` when ``jobs`` > 1, else ``serial``. One progress bar
    over the units. The numbers are the same on every executor, since each unit's seeds depend
    only on ``p.seed`` and its fold. A unit failing twice raises
    :class:`.executors.UnitsFailed` naming it, after the other units ran.
    """
    from .executors import run_units

    p.check()
    if jobs < 1:
        raise ValueError(f"jobs {jobs} must be >= 1")
    if executor is None:
        executor = "process" if jobs > 1 else "serial"
    classes = int(labels.max()) + 1
    fold_of = {protocol: folds(labels, recordings, protocol, k, p.seed) for protocol in protocols}
    quiet = p if executor == "serial" else replace(p, progress=False)
    units = {
        unit_key(protocol, f): (protocol, f, list(rates), quiet)
        for protocol in protocols
        for f in range(fold_limit or k)
    }
    done = run_units(
        _fold_unit,
        (windows, labels, fold_of),
        units,
        executor=executor,
        jobs=jobs,
        threads=threads,
        address=ray_address,
        progress=p.progress,
        desc="CV folds",
    )
    return {
        protocol: _summarise(protocol, k, [done[unit_key(protocol, f)] for f in range(fold_limit or k)], rates, classes)
        for protocol in protocols
    }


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
    return cross_validate_all(windows, labels, recordings, [protocol], rates, p, k, fold_limit)[protocol]
