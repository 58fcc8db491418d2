"""``eirl.OnlineDecoder.push`` from Python, per decision (issue 12's target: p99 < 300 µs).

    EIRL_BONN_DIR=... python benches/python/bench_online.py [--model PATH] [--hop 64] [--rounds 5]

Replays Bonn recordings (set Z, Z001-Z010, when ``EIRL_BONN_DIR`` is set; else a random walk) in
hop-sized chunks and times each ``push`` that returns one decision (the call, the float32 view,
the Decision object), beside the decode time the Rust side measures inside the same call: their
difference is the cost of crossing into Python. One thread; the machine may be shared, so the
tail (p99) is the noisy part.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import eirl
import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def samples() -> tuple[np.ndarray, str]:
    root = os.environ.get("EIRL_BONN_DIR")
    if root and (Path(root) / "Z").is_dir():
        x = [np.loadtxt(Path(root) / "Z" / f"Z{i:03d}.txt", dtype=np.float32) for i in range(1, 11)]
        return np.concatenate(x), "bonn Z001-Z010"
    rng = np.random.default_rng(0)
    return np.cumsum(rng.integers(-40, 41, size=40_000)).astype(np.float32), "random walk"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", type=Path, default=ROOT / "models" / "abcd-p0.6" / "decoder.safetensors")
    ap.add_argument("--hop", type=int, default=64)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    decoder = eirl.Decoder.load(args.model)
    x, what = samples()
    push_t, decode_t = [], []
    for _ in range(args.rounds):
        online = eirl.OnlineDecoder(decoder, hop=args.hop)
        online.push(x[: decoder.window - args.hop])
        chunks = [x[i : i + args.hop] for i in range(decoder.window - args.hop, x.size - args.hop + 1, args.hop)]
        for chunk in chunks:
            t = time.perf_counter()
            (d,) = online.push(chunk)
            push_t.append(time.perf_counter() - t)
            decode_t.append(d.decode_time)
    push, decode = np.array(push_t) * 1e6, np.array(decode_t) * 1e6
    p = lambda v, q: float(np.percentile(v, q))  # noqa: E731
    print(
        f"OnlineDecoder.push from Python ({what}, window {decoder.window}, hop {args.hop}, {push.size} decisions): "
        f"push p50 {p(push, 50):.1f} µs, p99 {p(push, 99):.1f} µs, max {push.max():.1f} µs "
        f"(target p99 < 300 µs); of it, Rust decode-and-decide p50 {p(decode, 50):.1f} µs, p99 {p(decode, 99):.1f} µs"
    )


if __name__ == "__main__":
    main()
