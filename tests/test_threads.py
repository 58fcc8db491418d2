"""Python threads sharing eirl objects (issue 22): 8 threads × 50 rounds on each shared object
finish within a deadline (no deadlock between a binding's locks and the GIL) and give what one
thread gives (ARCHITECTURE.md, "Lock discipline").

Each case runs in a child process (``python tests/test_threads.py CASE``) that the test kills at
the deadline: a thread that blocks on a lock while holding the GIL stops the whole interpreter,
the joining thread included, so only another process can tell a deadlock."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import eirl
import numpy as np
import pytest
from eirl import eeg

THREADS = 8
ROUNDS = 50
# Generous: CI has 2 cores; a deadlock is forever, a slow run is seconds.
DEADLINE = 120.0


def in_threads(work: Callable[[int, int], Any], threads: int = THREADS, rounds: int = ROUNDS) -> list[list[Any]]:
    """``work(thread, round)`` for every round in each of ``threads`` daemon threads started
    together: each thread's results in order. Fails if a thread is still running at the deadline
    (a deadlock) or raised."""
    results: list[list[Any]] = [[] for _ in range(threads)]
    errors: list[BaseException] = []
    start = threading.Barrier(threads)

    def body(i: int) -> None:
        try:
            start.wait()
            for r in range(rounds):
                results[i].append(work(i, r))
        except BaseException as e:
            errors.append(e)

    pool = [threading.Thread(target=body, args=(i,), daemon=True) for i in range(threads)]
    for t in pool:
        t.start()
    deadline = time.monotonic() + DEADLINE
    for t in pool:
        t.join(timeout=max(0.0, deadline - time.monotonic()))
    alive = sum(t.is_alive() for t in pool)
    assert alive == 0, f"{alive} of {threads} threads still running after {DEADLINE} s: deadlock"
    if errors:
        raise errors[0]
    return results


def _decoder() -> eirl.Decoder:
    return eirl.Decoder.load(eeg.shipped_decoder_path())


def _channel(decoder: eirl.Decoder, pool: eeg.Pool) -> eirl.DecoderChannel:
    return eirl.DecoderChannel.from_recordings(decoder, pool.signals, pool.labels, pool.ids, seed=5, votes=3)


def case_decoder_channel() -> None:
    """The deadlock of issue 22: `send` held the channel's locks across the GIL. Every send draws
    from the channel's one seeded stream, so the threads' sends (of one intended action) together
    are, as a multiset, one thread's sends; `accuracy` and `pooled_confusion` run between them."""
    decoder = _decoder()
    pool = eeg.load_pool(decoder)
    sends = THREADS * ROUNDS * 8 // 10
    alone = _channel(decoder, pool)
    want_sends = sorted(alone.send(2) for _ in range(sends))
    want_acc = alone.accuracy().per_action
    want_conf = alone.pooled_confusion()

    shared = _channel(decoder, pool)

    def work(i: int, r: int) -> Any:
        if r % 10 == 3:
            return ("acc", shared.accuracy().per_action)
        if r % 10 == 7:
            return ("conf", shared.pooled_confusion())
        return ("send", shared.send(2))

    got = [x for xs in in_threads(work) for x in xs]
    assert sorted(x[1] for x in got if x[0] == "send") == want_sends
    assert all(x[1] == want_acc for x in got if x[0] == "acc")
    assert all(x[1] == want_conf for x in got if x[0] == "conf")


def case_decoder() -> None:
    decoder = _decoder()
    pool = eeg.load_pool(decoder)
    windows, _, _ = pool.windows()
    windows = windows[:64]
    want_one = [decoder.predict(w) for w in windows]
    want_batch = decoder.predict_batch(windows[:8]).tolist()
    want_logits = decoder.logits(windows[:8])

    def work(i: int, r: int) -> Any:
        k = (i * ROUNDS + r) % len(windows)
        if r % 5 == 0:
            return ("batch", decoder.predict_batch(windows[:8]).tolist(), decoder.logits(windows[:8]))
        return ("one", k, decoder.predict(windows[k]))

    for xs in in_threads(work):
        for x in xs:
            if x[0] == "one":
                assert x[2] == want_one[x[1]]
            else:
                assert x[1] == want_batch and np.array_equal(x[2], want_logits)


def case_online_decoder() -> None:
    """Every push is one unit: the stream is the chunk repeated 400 times whatever the order, so
    the threads' decisions together are one thread's."""
    decoder = _decoder()
    pool = eeg.load_pool(decoder)
    chunk = pool.signals[0, :192]

    def key(d: eirl.Decision) -> tuple[int, int, int, int | None, bytes]:
        return (d.end, d.index, d.window_class, d.command, d.logits.tobytes())

    alone = eirl.OnlineDecoder(decoder, hop=64, votes=3)
    want = [key(d) for _ in range(THREADS * ROUNDS) for d in alone.push(chunk)]
    shared = eirl.OnlineDecoder(decoder, hop=64, votes=3)

    def work(i: int, r: int) -> list[Any]:
        out = [key(d) for d in shared.push(chunk)]
        assert shared.samples_seen % 192 == 0 and shared.hop == 64
        repr(shared)
        return out

    got = sorted(k for xs in in_threads(work) for out in xs for k in out)
    assert got == sorted(want)
    assert shared.samples_seen == alone.samples_seen and shared.decisions == alone.decisions


def case_world() -> None:
    """Solves that hold the world detached while other threads step its built-in episode: the
    non-frozen world failed such a step as "already borrowed"."""
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), is_slippery=True, wind=0.1)
    r = world.state_rewards()
    _, policy = eirl.value_iteration(world, gamma=0.95)
    want_v = eirl.soft_value_iteration(world, r, horizon=20)[0]
    want_d = eirl.state_occupancy(world, np.full((world.n_states, 4), 0.25), horizon=50)
    want_e = eirl.evaluate(world, policy).success_rate
    want_s = [world.sample_step(s % world.n_states, s % 4, s) for s in range(ROUNDS)]

    def work(i: int, r_: int) -> Any:
        kind = i % 4
        if kind == 0:
            obs, _ = world.reset(seed=r_)
            step = world.step(r_ % 4)
            assert 0 <= obs < world.n_states and 0 <= step[0] < world.n_states
            world.render()
            return None
        if kind == 1:
            return ("v", np.array_equal(eirl.soft_value_iteration(world, r, horizon=20)[0], want_v))
        if kind == 2:
            d = eirl.state_occupancy(world, np.full((world.n_states, 4), 0.25), horizon=50)
            return ("d", np.array_equal(d, want_d), eirl.evaluate(world, policy).success_rate == want_e)
        return ("s", world.sample_step(r_ % world.n_states, r_ % 4, r_) == want_s[r_])

    for xs in in_threads(work):
        for x in xs:
            assert x is None or all(x[1:]), x
    assert 0 <= world.state < world.n_states


def case_demonstrations() -> None:
    # The operators' simulation adds wind 0.1 (its transitions are valid only under it).
    world = eirl.GridWorld(eirl.GridMap.builtin("4x4")).with_wind(0.1)
    demos = eirl.simulate_operators(world, operators=2, trials=4, seed=3)
    want_states = [demos.states(i) for i in range(len(demos))]
    want_q = len(demos.qualified(world))
    want_w = eirl.mce_irl(world, demos, max_iter=5).w

    def work(i: int, r: int) -> Any:
        k = r % len(demos)
        if r % 10 == 9:
            return ("mce", np.array_equal(eirl.mce_irl(world, demos, max_iter=5).w, want_w))
        demos.validate(world)
        return ("d", demos.states(k) == want_states[k], len(demos.qualified(world)) == want_q)

    for xs in in_threads(work):
        for x in xs:
            assert all(x[1:]), x


CASES: dict[str, Callable[[], None]] = {
    "decoder_channel": case_decoder_channel,
    "decoder": case_decoder,
    "online_decoder": case_online_decoder,
    "world": case_world,
    "demonstrations": case_demonstrations,
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_threads_share(case: str) -> None:
    # The child imports the eirl this process imported (an installed wheel or a source tree).
    here = str(Path(eirl.__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [here, os.environ.get("PYTHONPATH")])))
    try:
        done = subprocess.run(
            [sys.executable, __file__, case], capture_output=True, text=True, env=env, timeout=DEADLINE + 30
        )
    except subprocess.TimeoutExpired:
        pytest.fail(f"{THREADS} threads on one {case} still running after {DEADLINE + 30} s: deadlock")
    assert done.returncode == 0 and done.stdout.strip().endswith("ok"), (done.stdout, done.stderr[-3000:])


if __name__ == "__main__":
    CASES[sys.argv[1]]()
    print("ok")
