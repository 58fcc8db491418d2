"""``eirl.OnlineDecoder``: a recording pushed in random chunk sizes gives the classes and logits of
``Decoder.predict_batch`` / ``Decoder.logits`` on the windows ending at ``window``, ``+ hop``, ...;
commands are the plurality (ties: summed logit, then earliest) of consecutive runs of ``votes``,
checked against a brute force written here; bad samples and settings are typed errors."""

from __future__ import annotations

import os
from pathlib import Path

import eirl
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "models" / "abcd-p0.6" / "decoder.safetensors"
FIXTURE = ROOT / "tests" / "fixtures" / "decoder" / "pruned.safetensors"


def bonn_dir() -> Path | None:
    root = Path(os.environ.get("EIRL_BONN_DIR", ROOT.parent / "shared" / "data" / "bonn"))
    return root if (root / "Z").is_dir() else None


def recording(seed: int = 0) -> np.ndarray:
    """Bonn Z001 when the data is present, else an integer random walk of the same length."""
    root = bonn_dir()
    if root is not None:
        return np.loadtxt(root / "Z" / "Z001.txt", dtype=np.float32)
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.integers(-40, 41, size=4097)).astype(np.float32)


def models() -> list[eirl.Decoder]:
    paths = [FIXTURE] + ([SHIPPED] if SHIPPED.exists() else [])
    return [eirl.Decoder.load(p) for p in paths]


def brute_plurality(classes: list[int], logits: np.ndarray) -> int:
    counts = {c: classes.count(c) for c in classes}
    sums = logits.astype(np.float64).sum(axis=0)
    return max(dict.fromkeys(classes), key=lambda c: (counts[c], sums[c], -classes.index(c)))


@pytest.mark.parametrize("votes", [1, 3])
@pytest.mark.parametrize("hop", [64, 100])
def test_random_chunks_give_the_offline_decisions(hop: int, votes: int) -> None:
    x = recording()
    rng = np.random.default_rng(hop * 10 + votes)
    for decoder in models():
        online = eirl.OnlineDecoder(decoder, hop=hop, votes=votes)
        decisions: list[eirl.Decision] = []
        at = 0
        while at < x.size:
            size = int(rng.integers(1, 700))
            chunk = x[at : at + size]
            # any real dtype is accepted: some chunks as float64 or int32
            decisions += online.push(chunk.astype([np.float32, np.float64, np.int32][at % 3]))
            at += size
        n = decoder.window
        ends = list(range(n, x.size + 1, hop))
        assert [d.end for d in decisions] == ends
        assert [d.index for d in decisions] == list(range(len(ends)))
        windows = np.stack([x[e - n : e] for e in ends])
        classes = decoder.predict_batch(windows)
        logits = decoder.logits(windows)
        assert [d.window_class for d in decisions] == classes.tolist()
        np.testing.assert_allclose(np.stack([d.logits for d in decisions]), logits, rtol=1e-5, atol=1e-5)
        for i, d in enumerate(decisions):
            if (i + 1) % votes == 0:
                run = slice(i + 1 - votes, i + 1)
                assert d.command == brute_plurality(classes[run].tolist(), logits[run])
            else:
                assert d.command is None
            assert 0 < d.decode_time < 1.0
        assert online.samples_seen == x.size and online.decisions == len(ends)


def test_first_decision_and_reset() -> None:
    decoder = models()[0]
    online = eirl.OnlineDecoder(decoder)
    assert (online.hop, online.votes, online.window) == (64, 1, decoder.window)
    x = recording()
    assert online.push(x[: decoder.window - 1]) == []
    (first,) = online.push(x[decoder.window - 1 : decoder.window])
    assert first.end == decoder.window and first.command == first.window_class
    online.reset()
    assert (online.samples_seen, online.next_end) == (0, decoder.window)
    assert online.push(x[: decoder.window])[0].window_class == first.window_class


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.array([1.0, np.nan]), "stream sample 11 is not finite"),
        (np.array([np.inf]), "not finite"),
        (np.array([1 + 2j]), "dtype complex128"),
        (np.array([True, False]), "dtype bool"),
        (np.array(["a"]), "dtype <U1"),
        (np.zeros((4, 2)), "shape"),
        (np.zeros((2, 2, 1)), "shape"),
    ],
)
def test_bad_samples_are_window_errors_and_change_nothing(bad: np.ndarray, match: str) -> None:
    decoder = models()[0]
    online = eirl.OnlineDecoder(decoder)
    online.push(np.zeros(10))
    with pytest.raises(eirl.WindowError, match=match):
        online.push(bad)
    assert online.samples_seen == 10


def test_a_column_is_one_channel() -> None:
    decoder = models()[0]
    x = recording()[:600]
    a = eirl.OnlineDecoder(decoder).push(x)
    b = eirl.OnlineDecoder(decoder).push(x[:, None])
    assert [d.window_class for d in a] == [d.window_class for d in b]


@pytest.mark.parametrize("hop, votes", [(0, 1), (10_000, 1), (64, 0)])
def test_bad_settings_are_invalid_input(hop: int, votes: int) -> None:
    with pytest.raises(eirl.InvalidInputError, match="hop|votes"):
        eirl.OnlineDecoder(models()[0], hop=hop, votes=votes)
    with pytest.raises(OverflowError):
        eirl.OnlineDecoder(models()[0], hop=-1)
