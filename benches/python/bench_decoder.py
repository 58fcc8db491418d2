"""The EEG decoder side by side: eirl (Rust) against torch's eval forward and numpy.

    python benches/python/bench_decoder.py [--model models/abcd-p0.6/decoder.safetensors]
                                           [--dense PATH] [--json OUT]

Measures (best of several repeats, median inside each): one-window latency (torch on one thread,
eirl on one core), batch-256 throughput (torch with 2 threads, eirl with rayon on the machine's
cores), the WNFG build (numpy O(N·n), the fair peer, and the all-pairs O(N²) one) and the graph
convolution per window (numpy O(N·n) shifts, the fair peer, and a dense A) against numpy, and the
model file sizes. Synthetic integer windows of Bonn-like scale; no data needed.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def timeit(fn: Callable[[], object], repeat: int = 7, min_time: float = 0.2) -> float:
    """Best over ``repeat`` runs of the median per-call time, in seconds."""
    fn()
    n, t0 = 1, time.perf_counter()
    while time.perf_counter() - t0 < min_time / 10:
        fn()
        n += 1
    best = float("inf")
    for _ in range(repeat):
        samples = []
        for _ in range(5):
            t = time.perf_counter()
            for _ in range(max(1, n // 5)):
                fn()
            samples.append((time.perf_counter() - t) / max(1, n // 5))
        best = min(best, statistics.median(samples))
    return best


def numpy_wnfg(x: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The all-pairs numpy CSR WNFG: every (i, j) pair tested, those within the field kept,
    O(N²) (kept beside the O(N·n) one to show what the naive version costs)."""
    big_n = len(x)
    i, j = np.indices((big_n, big_n))
    d = np.abs(i - j)
    keep = (d >= 1) & (d <= n)
    rows, cols = np.nonzero(keep)
    data = (x[rows] - x[cols]) / np.abs(rows - cols)
    indptr = np.concatenate([[0], np.cumsum(keep.sum(1))])
    return indptr, cols, data.astype(np.float32)


def numpy_wnfg_vectorised(x: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The O(N·n) numpy CSR WNFG a user would write: the 2n neighbours of every sample at once
    (offsets −n … −1, 1 … n, so each row's columns come out sorted), edges past the ends dropped."""
    big_n = len(x)
    offsets = np.concatenate([np.arange(-n, 0), np.arange(1, n + 1)])
    cols = np.arange(big_n)[:, None] + offsets[None, :]
    keep = (cols >= 0) & (cols < big_n)
    rows = np.nonzero(keep)[0]
    cols = cols[keep]
    data = (x[rows] - x[cols]) / np.abs(offsets)[np.nonzero(keep)[1]]
    indptr = np.concatenate([[0], np.cumsum(keep.sum(1))])
    return indptr, cols, data.astype(np.float32)


def numpy_graph_conv_dense(x: np.ndarray, theta: np.ndarray, n: int) -> np.ndarray:
    """θᵀA with A built densely (the O(N²) way)."""
    big_n = len(x)
    i, j = np.indices((big_n, big_n))
    d = np.abs(i - j)
    a = np.where((d >= 1) & (d <= n), (x[:, None] - x[None, :]) / np.maximum(d, 1), 0.0)
    return theta @ a


def numpy_graph_conv_shifts(x: np.ndarray, theta: np.ndarray, n: int) -> np.ndarray:
    """The O(N·n) fused form with numpy shifts (the torch layer's algorithm)."""
    xp, tp = np.pad(x, n), np.pad(theta, n)
    h = np.zeros_like(x)
    big_n = len(x)
    for k in range(1, n + 1):
        lo, hi = slice(n - k, n - k + big_n), slice(n + k, n + k + big_n)
        h += (tp[lo] * (xp[lo] - x) + tp[hi] * (xp[hi] - x)) / k
    return h


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    default_model = ROOT / "models" / "abcd-p0.6" / "decoder.safetensors"
    if not default_model.exists():
        default_model = ROOT / "tests" / "fixtures" / "decoder" / "pruned.safetensors"
    ap.add_argument("--model", type=Path, default=default_model)
    ap.add_argument("--dense", type=Path, default=ROOT / "tests" / "fixtures" / "decoder" / "dense.safetensors")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()

    import eirl
    import torch
    from eirl.train.export import load_torch

    rng = np.random.default_rng(0)
    windows = np.round(np.cumsum(rng.normal(0, 20, (256, 256)), axis=1)).astype(np.float32)
    one = windows[0]
    results: dict[str, float] = {}
    rows: list[tuple[str, str, float, float]] = []

    dec = eirl.Decoder.load(args.model)
    net = load_torch(args.model)
    with torch.no_grad():
        ref = net(torch.from_numpy(windows)).numpy()
    assert np.array_equal(dec.predict_batch(windows), ref.argmax(1)), "rust and torch disagree"

    torch.set_num_threads(1)
    x1 = torch.from_numpy(one[None, :])
    with torch.no_grad():
        t_torch1 = timeit(lambda: net(x1).argmax(1))
    t_rust1 = timeit(lambda: dec.predict(one))
    rows.append(("one window (1 core)", "torch eval / eirl.predict", t_torch1, t_rust1))

    torch.set_num_threads(2)
    xb = torch.from_numpy(windows)
    with torch.no_grad():
        t_torchb = timeit(lambda: net(xb).argmax(1), repeat=5)
    t_rustb = timeit(lambda: dec.predict_batch(windows), repeat=5)
    rows.append(("batch 256 (2 threads)", "torch eval / eirl.predict_batch", t_torchb, t_rustb))
    torch.set_num_threads(1)

    x64 = one.astype(np.float64)
    theta = rng.normal(1.0, 0.3, 256)
    theta32 = theta.astype(np.float32)
    # Both numpy builds give eirl's graph (checked before timing).
    ours = eirl.wnfg(one, 10)
    for build in (numpy_wnfg, numpy_wnfg_vectorised):
        got = build(x64, 10)
        assert all(np.array_equal(a, b) for a, b in zip(got[:2], ours[:2])), build.__name__
        assert np.allclose(got[2], ours[2], rtol=1e-6), build.__name__
    t_np_wnfg = timeit(lambda: numpy_wnfg(x64, 10))
    t_np_vec = timeit(lambda: numpy_wnfg_vectorised(x64, 10))
    t_rs_wnfg = timeit(lambda: eirl.wnfg(one, 10))
    rows.append(("WNFG CSR build, n=10", "numpy O(N·n) / eirl.wnfg", t_np_vec, t_rs_wnfg))
    rows.append(("WNFG CSR build, n=10", "numpy all pairs O(N²) / eirl.wnfg", t_np_wnfg, t_rs_wnfg))
    t_np_dense = timeit(lambda: numpy_graph_conv_dense(x64, theta, 10))
    t_np_shift = timeit(lambda: numpy_graph_conv_shifts(x64, theta, 10))
    t_rs_conv = timeit(lambda: eirl.graph_conv(one, theta32, 10))
    rows.append(("graph conv θᵀA, n=10", "numpy dense A / eirl.graph_conv", t_np_dense, t_rs_conv))
    rows.append(("graph conv θᵀA, n=10", "numpy shifts / eirl.graph_conv", t_np_shift, t_rs_conv))

    print(f"model: {args.model} (pruning {dec.pruning_rate}, nonzero {dec.nonzero_weights})")
    print(f"machine: {os.cpu_count()} cpus, torch {torch.__version__}, numpy {np.__version__}")
    print(f"{'what':26} {'peer / eirl':34} {'peer':>12} {'eirl':>12} {'ratio':>8}")
    for what, pair, peer, ours in rows:
        print(f"{what:26} {pair:34} {peer * 1e6:10.1f}µs {ours * 1e6:10.1f}µs {peer / ours:7.1f}×")
        results[f"{what} | {pair}"] = {"peer_s": peer, "eirl_s": ours, "ratio": peer / ours}  # type: ignore[assignment]
    sizes = {"dense": args.dense.stat().st_size, "model": args.model.stat().st_size}
    for p in sorted(ROOT.glob("models/*/decoder.safetensors")):
        sizes[str(p.relative_to(ROOT))] = p.stat().st_size
    print("file sizes (bytes):", json.dumps(sizes))
    if args.json:
        args.json.write_text(json.dumps({"rows": results, "sizes": sizes}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
