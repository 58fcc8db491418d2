"""LSL loopback: the sample-to-decision latency of ``eirl stream``'s path (issue 12).

    EIRL_BONN_DIR=... python benches/python/bench_lsl_latency.py [--seconds 30] [--chunk 4]

A pylsl outlet in a thread replays Bonn recordings (set Z; a random walk without the data) at
real time, ``--chunk`` samples per push, each push stamped with the LSL clock when it is made (so
the stamp of a chunk's last sample is when that sample became available, the earlier ones
back-dated by the nominal rate, as an amplifier's driver does). The consumer is
``eirl.stream.LslSource`` + ``eirl.OnlineDecoder`` (hop 64): the latency of a decision is the
LSL clock right after ``push`` returned minus the stamp of the window's last sample — transport,
the inlet's wait, the binding and the decode. Prints p50 / p90 / p99 / max. The machine may be
shared; the tail is the noisy part.
"""

from __future__ import annotations

import argparse
import os
import threading
import time
import uuid
from pathlib import Path

import eirl
import numpy as np
import pylsl
from eirl.stream import BONN_RATE, LslSource

ROOT = Path(__file__).resolve().parents[2]


def samples() -> np.ndarray:
    root = os.environ.get("EIRL_BONN_DIR")
    if root and (Path(root) / "Z").is_dir():
        return np.concatenate([np.loadtxt(Path(root) / "Z" / f"Z{i:03d}.txt", dtype=np.float32) for i in range(1, 6)])
    return np.cumsum(np.random.default_rng(0).integers(-40, 41, size=20_000)).astype(np.float32)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", type=Path, default=ROOT / "models" / "abcd-p0.6" / "decoder.safetensors")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--chunk", type=int, default=4)
    args = ap.parse_args()
    x = samples()[: int(args.seconds * BONN_RATE)]
    name = f"eirl-bench-{uuid.uuid4().hex[:8]}"
    outlet = pylsl.StreamOutlet(pylsl.StreamInfo(name, "EEG", 1, BONN_RATE, "float32", name), chunk_size=args.chunk)
    stop = threading.Event()

    def produce() -> None:
        outlet.wait_for_consumers(30)  # noqa: F821 (deleted only after the thread ends)
        time.sleep(0.3)
        t0 = time.monotonic()
        for at in range(0, x.size, args.chunk):
            due = t0 + (at + args.chunk) / BONN_RATE
            time.sleep(max(0.0, due - time.monotonic()))
            if stop.is_set():
                return
            outlet.push_chunk(x[at : at + args.chunk, None].tolist(), pylsl.local_clock())  # noqa: F821

    thread = threading.Thread(target=produce, daemon=True)
    thread.start()
    source = LslSource(name, BONN_RATE, timeout=10)
    online = eirl.OnlineDecoder(eirl.Decoder.load(args.model), hop=64)
    latency, decode = [], []
    seen = 0
    try:
        for chunk in source.chunks():
            made = online.push(chunk.samples)
            now = pylsl.local_clock()
            assert chunk.stamps is not None
            for d in made:
                latency.append(now - float(chunk.stamps[d.end - 1 - seen]))
                decode.append(d.decode_time)
            seen += chunk.samples.size
            if seen >= x.size:
                break
    finally:
        stop.set()
        source.close()
        thread.join(timeout=5)
        del outlet
    lat = np.array(latency) * 1e6
    q = np.percentile(lat, [50, 90, 99])
    print(
        f"LSL loopback ({x.size} samples at {BONN_RATE} Hz, {args.chunk} per push, hop 64, {lat.size} decisions): "
        f"sample-to-decision latency p50 {q[0]:.0f} µs, p90 {q[1]:.0f} µs, p99 {q[2]:.0f} µs, max {lat.max():.0f} µs; "
        f"of it, decode p50 {np.median(decode) * 1e6:.0f} µs"
    )


if __name__ == "__main__":
    main()
