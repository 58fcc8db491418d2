"""The two five-fold cross-validation protocols of docs/method.md §5.

- ``window``: stratified folds over windows (the paper's; windows of one recording fall in both
  train and test, which is optimistic);
- ``segment``: grouped folds, all windows of a recording in one fold, stratified by class (honest).
"""

from __future__ import annotations

import numpy as np

PROTOCOLS = ("window", "segment")


def folds(labels: np.ndarray, recordings: np.ndarray, protocol: str, k: int = 5, seed: int = 0) -> np.ndarray:
    """The fold index (0..k-1) of every window, seeded and stratified by class."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; expected one of {PROTOCOLS}")
    if k < 2:
        raise ValueError(f"fold count {k} must be at least 2")
    rng = np.random.default_rng(seed)
    fold = np.empty(len(labels), dtype=np.int64)
    for c in np.unique(labels):
        members = np.flatnonzero(labels == c)
        if protocol == "window":
            units = rng.permutation(members)
            if len(units) < k:
                raise ValueError(f"class {c} has {len(units)} windows, fewer than {k} folds")
            fold[units] = np.arange(len(units)) % k
        else:
            recs = rng.permutation(np.unique(recordings[members]))
            if len(recs) < k:
                raise ValueError(f"class {c} has {len(recs)} recordings, fewer than {k} folds")
            for i, r in enumerate(recs):
                fold[members[recordings[members] == r]] = i % k
    return fold
