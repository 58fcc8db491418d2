"""Majority-vote commands (issue 5): ``votes`` on ``simulate_operators`` and
``DecoderChannel``, the demo's ``--votes`` and its recorded accuracy, against the exact plurality
probability."""

from __future__ import annotations

import json
import os
import pickle
from itertools import product
from pathlib import Path

import eirl
import numpy as np
import pytest
from eirl.cli import main

ROOT = Path(__file__).resolve().parent.parent
FIXTURE_MODEL = ROOT / "tests" / "fixtures" / "decoder" / "pruned.safetensors"
M = np.array([[0.55, 0.25, 0.15, 0.05], [0.20, 0.50, 0.20, 0.10], [0.10, 0.30, 0.45, 0.15], [0.30, 0.05, 0.05, 0.60]])


def brute_plurality(row: np.ndarray, target: int, votes: int) -> float:
    """Every sequence of ``votes`` classes; the earliest-drawn of the tied classes wins."""
    total = 0.0
    for seq in product(range(len(row)), repeat=votes):
        counts = np.bincount(seq, minlength=len(row))
        winner = next(s for s in seq if counts[s] == counts.max())
        total += float(np.prod(row[list(seq)])) * (winner == target)
    return total


def test_vote_accuracy_matches_brute_force() -> None:
    for votes in (1, 2, 3, 4, 5):
        got = eirl.vote_accuracy(M, votes).per_action
        want = [brute_plurality(M[a], a, votes) for a in range(4)]
        assert np.allclose(got, want, atol=1e-12)


def test_votes_one_is_the_default_and_votes_are_recorded() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    plain = eirl.simulate_operators(world, operators=2, trials=3, channel=M, seed=4)
    one = eirl.simulate_operators(world, operators=2, trials=3, channel=M, seed=4, votes=1)
    assert [plain.steps(t) for t in range(len(plain))] == [one.steps(t) for t in range(len(one))]
    assert all(st["votes"] is None for t in range(len(one)) for st in one.steps(t))
    five = eirl.simulate_operators(world, operators=2, trials=3, channel=M, seed=4, votes=5)
    steps = [st for t in range(len(five)) for st in five.steps(t)]
    assert steps and all(st["votes"] == 5 for st in steps)
    again = eirl.simulate_operators(world, operators=2, trials=3, channel=M, seed=4, votes=5)
    assert [again.steps(t) for t in range(len(again))] == [five.steps(t) for t in range(len(five))]
    with pytest.raises(eirl.EirlError, match="votes 0"):
        eirl.simulate_operators(world, channel=M, votes=0)
    # Written and read back through MCAP with the optional field.
    back = pickle.loads(pickle.dumps(five))  # pickling goes through the MCAP bytes
    assert [st["votes"] for st in back.steps(0)] == [5] * len(back.steps(0))


def test_measured_accuracy_matches_the_exact_probability() -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    demos = eirl.simulate_operators(world, operators=5, trials=40, channel=M, seed=9, votes=3)
    hits = np.zeros(4)
    seen = np.zeros(4)
    for t in range(len(demos)):
        for st in demos.steps(t):
            seen[st["intended"]] += 1
            hits[st["intended"]] += st["a"] == st["intended"]
    exact = eirl.vote_accuracy(M, 3).per_action
    for a in range(4):
        if seen[a] >= 200:
            se = np.sqrt(exact[a] * (1 - exact[a]) / seen[a])
            assert abs(hits[a] / seen[a] - exact[a]) < 5 * se, (a, hits[a] / seen[a], exact[a])


def test_decoder_channel_votes() -> None:
    decoder = eirl.Decoder.load(FIXTURE_MODEL)
    rng = np.random.default_rng(7)
    windows = (rng.normal(size=(48, decoder.window)) * 50).astype(np.float32)
    labels = np.arange(48) % decoder.classes
    channel = eirl.DecoderChannel(decoder, windows, labels, seed=1, votes=5)
    assert channel.votes == 5 and "votes=5" in repr(channel)
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    demos = eirl.simulate_operators(world, operators=2, trials=2, channel=channel, seed=3)
    steps = [st for t in range(len(demos)) for st in demos.steps(t)]
    assert all(st["votes"] == 5 and st["a"] == decoder.action(st["decoded"]) for st in steps)
    one = eirl.DecoderChannel(decoder, windows, labels, seed=1)
    base = eirl.simulate_operators(world, operators=2, trials=2, channel=one, seed=3)
    same = eirl.simulate_operators(world, operators=2, trials=2, channel=channel, seed=3, votes=1)
    assert [base.steps(t) for t in range(len(base))] == [same.steps(t) for t in range(len(same))]
    executed, window, decoded = channel.send(2)
    assert executed == decoder.action(decoded) and 0 <= window < 48
    with pytest.raises(eirl.InvalidInputError, match="votes 0"):
        eirl.DecoderChannel(decoder, windows, labels, votes=0)


def test_demo_records_votes_and_accuracy(tmp_path: Path) -> None:
    env_bonn = os.environ.pop("EIRL_BONN_DIR", None)
    try:
        out = tmp_path / "out"
        status = main(
            [
                "demo",
                "--out",
                str(out),
                "--quiet",
                "--decoder",
                str(FIXTURE_MODEL),
                "--votes",
                "3",
                "--rollouts",
                "100",
                "--episodes",
                "2000",
            ]
        )
    finally:
        if env_bonn is not None:
            os.environ["EIRL_BONN_DIR"] = env_bonn
    assert status == 0
    results = json.loads((out / "results.json").read_text())
    ch = results["channel"]
    assert ch["votes"] == 3 and results["settings"]["votes"] == 3
    assert ch["executed"]["accuracy"] == pytest.approx(1 - ch["executed"]["rate"])
    assert ch["expected_accuracy"]["votes"] == 3
    assert "plurality vote over 3" in (out / "report.md").read_text()
    assert main(["demo", "--out", str(tmp_path / "bad"), "--quiet", "--votes", "0"]) != 0


def test_record_channel_votes() -> None:
    from eirl.record import Channel

    decoder = eirl.Decoder.load(FIXTURE_MODEL)
    rng = np.random.default_rng(0)
    windows = np.round(np.cumsum(rng.normal(0, 20, size=(40, decoder.window)), axis=1)).astype(np.float32)
    labels = np.arange(40) % decoder.classes
    channel = Channel(decoder, windows, labels, seed=3, votes=3)
    for intended in [0, 1, 2, 3] * 3:
        executed, window, decoded = channel.send(intended)
        assert decoder.action(int(labels[window])) == intended  # the first window: of the intended class
        assert executed == decoder.action(decoded)


def _recordings(decoder: eirl.Decoder) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    recs = np.round(np.cumsum(rng.normal(0, 20, size=(8, 256 + 64 * 6)), axis=1)).astype(np.float32)
    return recs, np.arange(8) % decoder.classes, np.arange(8) + 40


def test_recording_channel_votes_over_consecutive_windows() -> None:
    """Each command's window id names a recording of the intended class and a start on the hop
    grid; the channel's exact accuracy equals this test's own enumeration with predict_batch."""
    decoder = eirl.Decoder.load(FIXTURE_MODEL)
    recs, labels, ids = _recordings(decoder)
    k, hop = 3, 64
    ch = eirl.DecoderChannel.from_recordings(decoder, recs, labels, ids, seed=2, votes=k)
    assert (ch.votes, ch.vote_mode, ch.hop, len(ch)) == (k, "consecutive", 64, 8)
    for i in range(50):
        a = i % 4
        executed, window, decoded = ch.send(a)
        rec, t = eirl.DecoderChannel.window_of(window)
        r = int(np.flatnonzero(ids == rec)[0])
        assert decoder.action(int(labels[r])) == a and t % hop == 0 and t + 256 + (k - 1) * hop <= recs.shape[1]
        assert executed == decoder.action(decoded)
    # Reference: every start of every recording, plurality of its k windows (ties by summed logits).
    starts = (recs.shape[1] - 256 - (k - 1) * hop) // hop + 1
    want = np.zeros(4)
    for a in range(4):
        mine = [r for r in range(8) if decoder.action(int(labels[r])) == a]
        for r in mine:
            wins = np.stack([recs[r, j * hop : j * hop + 256] for j in range(starts + k - 1)])
            cls, logits = decoder.predict_batch(wins), decoder.logits(wins)
            right = 0
            for t in range(starts):
                c, lg = cls[t : t + k], logits[t : t + k].astype(np.float64).sum(axis=0)
                counts = np.bincount(c, minlength=decoder.classes)
                tied = [x for x in dict.fromkeys(c.tolist()) if counts[x] == counts.max()]
                winner = tied[0]
                for x in tied[1:]:
                    if lg[x] > lg[winner]:
                        winner = x
                right += decoder.action(winner) == a
            want[a] += right / starts / len(mine)
    acc = ch.accuracy()
    assert acc.exact and acc.vote_mode == "consecutive" and acc.votes == k
    assert np.allclose(acc.per_action, want, atol=1e-12) and acc.overall == pytest.approx(want.mean(), abs=1e-12)
    # The simulator runs the channel and records the windows.
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    demos = eirl.simulate_operators(world, operators=1, trials=2, channel=ch, seed=1)
    steps = [st for t in range(len(demos)) for st in demos.steps(t)]
    assert steps and all(eirl.DecoderChannel.window_of(st["window"])[0] in ids for st in steps)


def test_recording_channel_independent_accuracy_bounds_and_pooled_confusion() -> None:
    decoder = eirl.Decoder.load(FIXTURE_MODEL)
    recs, labels, ids = _recordings(decoder)
    ch = eirl.DecoderChannel.from_recordings(decoder, [r for r in recs], labels, ids, votes=3, vote_mode="independent")
    pooled = np.array(ch.pooled_confusion())
    assert pooled.shape == (4, decoder.classes) and np.allclose(pooled.sum(axis=1), 1)
    acc = ch.accuracy()
    # Independent votes from the pooled confusion: every sequence of 3 picks, ties split evenly.
    for a in range(4):
        split = 0.0
        for seq in product(range(decoder.classes), repeat=3):
            counts = np.bincount(seq, minlength=decoder.classes)
            tied = np.flatnonzero(counts == counts.max())
            split += float(np.prod(pooled[a, list(seq)])) * np.mean([decoder.action(int(c)) == a for c in tied])
        assert acc.per_action[a] == pytest.approx(split, abs=1e-12)
        assert acc.lower[a] - 1e-12 <= acc.per_action[a] <= acc.upper[a] + 1e-12
    one = ch.accuracy(1)
    assert one.exact and np.allclose(one.per_action, [pooled[a, a] for a in range(4)], atol=1e-12)


def test_recording_channel_bad_input() -> None:
    decoder = eirl.Decoder.load(FIXTURE_MODEL)
    recs, labels, ids = _recordings(decoder)
    make = eirl.DecoderChannel.from_recordings
    with pytest.raises(eirl.InvalidInputError, match="hop 0"):
        make(decoder, recs, labels, ids, hop=0)
    with pytest.raises(eirl.InvalidInputError, match="vote mode"):
        make(decoder, recs, labels, ids, vote_mode="majority")
    with pytest.raises(eirl.InvalidInputError, match="labels"):
        make(decoder, recs, labels[:-1], ids)
    with pytest.raises(eirl.InvalidInputError, match="ids"):
        make(decoder, recs, labels, ids[:3])
    with pytest.raises(eirl.InvalidInputError, match="action 3"):
        make(decoder, recs, np.where(labels == 3, 0, labels), ids)
    with pytest.raises(eirl.WindowError, match="fewer than"):
        make(decoder, [recs[0][:200], *recs[1:]], labels, ids)
    nan = recs.copy()
    nan[4, 17] = np.inf
    with pytest.raises(eirl.WindowError, match="sample 17"):
        make(decoder, nan, labels, ids)
    with pytest.raises(eirl.InvalidInputError, match="consecutive windows"):
        make(decoder, recs, labels, ids, votes=50)
    with pytest.raises(eirl.InvalidInputError, match="negative"):
        make(decoder, recs, labels, -ids)
    with pytest.raises(eirl.InvalidInputError, match="2-D float array"):
        make(decoder, "not samples", labels, ids)
