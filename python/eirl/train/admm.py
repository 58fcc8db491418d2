"""ADMM pruning and masked retraining (docs/method.md §4).

For each pruned tensor W_l (conv and linear weights, :data:`.model.PRUNABLE`) with auxiliary Z_l
and scaled dual U_l:

- W-step: one epoch of Adam on f(W) + Σ_l (ρ/2)‖W_l − Z_l + U_l‖²;
- Z-step: Z_l ← the projection of W_l + U_l: keep its largest-magnitude (1 − p) share;
- U-step: U_l ← U_l + W_l − Z_l.

Then hard pruning (mask_l = the kept entries of W_l) and retraining with the masks enforced: the
gradients of pruned entries are zeroed before every Adam step, so their weights and Adam moments stay
exactly zero (the retraining optimiser is fresh), and the weights are re-masked after each step.
The BatchNorm scales are not pruned (our choice; the authors prune them too).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import torch
from torch import nn

from .model import PRUNABLE


def kept_count(numel: int, rate: float) -> int:
    """The number of entries a tensor of ``numel`` entries keeps at pruning rate ``rate``.

    round((1 − p)·numel), at least 1 (a layer never loses all its weights).
    """
    if not 0.0 <= rate < 1.0:
        raise ValueError(f"pruning rate {rate} is outside [0, 1)")
    return max(1, min(numel, round((1.0 - rate) * numel)))


def top_mask(w: torch.Tensor, rate: float) -> torch.Tensor:
    """A boolean mask of the largest-magnitude (1 − p) share of ``w`` (exactly :func:`kept_count`)."""
    k = kept_count(w.numel(), rate)
    flat = w.detach().abs().flatten()
    idx = torch.topk(flat, k, largest=True, sorted=False).indices
    mask = torch.zeros_like(flat, dtype=torch.bool)
    mask[idx] = True
    return mask.view_as(w)


def project(w: torch.Tensor, rate: float) -> torch.Tensor:
    """The Euclidean projection of ``w`` onto {card ≤ (1 − p)·|w|}: its top share, the rest zero."""
    return torch.where(top_mask(w, rate), w, torch.zeros_like(w))


def prunable(model: nn.Module) -> dict[str, nn.Parameter]:
    """The pruned parameters of ``model`` by name."""
    params = dict(model.named_parameters())
    return {name: params[name] for name in PRUNABLE}


class Admm:
    """The ADMM state (Z, U, ρ) for the pruned tensors of one model at one rate."""

    def __init__(self, model: nn.Module, rate: float, rho: float = 1e-2, rho_growth: float = 1.0) -> None:
        if rho <= 0 or rho_growth < 1.0:
            raise ValueError(f"admm needs rho > 0 and rho_growth >= 1, got {rho} and {rho_growth}")
        self.rate, self.rho, self.rho_growth = rate, rho, rho_growth
        self.params = prunable(model)
        self.z = {n: project(p.detach().clone(), rate) for n, p in self.params.items()}
        self.u = {n: torch.zeros_like(p) for n, p in self.params.items()}

    def penalty(self) -> torch.Tensor:
        """Σ_l (ρ/2)‖W_l − Z_l + U_l‖², added to the loss in the W-step."""
        terms = [((p - self.z[n] + self.u[n]) ** 2).sum() for n, p in self.params.items()]
        return 0.5 * self.rho * torch.stack(terms).sum()

    @torch.no_grad()
    def update(self) -> None:
        """The Z- and U-steps after one W-step epoch, then ρ ← ρ·growth."""
        for n, p in self.params.items():
            self.z[n] = project(p + self.u[n], self.rate)
            self.u[n] = self.u[n] + p - self.z[n]
        self.rho *= self.rho_growth


@torch.no_grad()
def hard_prune(model: nn.Module, rate: float) -> dict[str, torch.Tensor]:
    """Zeroes all but the top (1 − p) share of each pruned tensor; returns the masks."""
    masks = {}
    for n, p in prunable(model).items():
        masks[n] = top_mask(p, rate)
        p.mul_(masks[n])
    return masks


def masked_step(
    model: nn.Module, masks: dict[str, torch.Tensor], optimizer: torch.optim.Optimizer
) -> Callable[[], None]:
    """A function that runs ``optimizer.step()`` with the masks enforced (see the module doc)."""
    params = prunable(model)

    def step() -> None:
        for n, p in params.items():
            if p.grad is not None:
                p.grad.mul_(masks[n])
        optimizer.step()
        with torch.no_grad():
            for n, p in params.items():
                p.mul_(masks[n])

    return step


def nonzero_counts(tensors: Iterable[tuple[str, torch.Tensor]]) -> tuple[int, int]:
    """(nonzero entries, total entries) of the pruned tensors among ``tensors``."""
    nz = total = 0
    for n, t in tensors:
        if n in PRUNABLE:
            nz += int((t != 0).sum())
            total += t.numel()
    return nz, total
