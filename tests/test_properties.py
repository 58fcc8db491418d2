"""Property-based tests (hypothesis) of the three parsers that read what users hand in: the map
parser, the MCAP demonstration reader and the decoder model loader. Whatever the input, each gives
a value that satisfies its invariants or raises its typed error (an ``eirl.EirlError``) — never
another exception, never a panic. ``EIRL_HYPOTHESIS_EXAMPLES`` sets the examples per test (default
60; ``make fuzz`` runs many more)."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import eirl
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir

# Whatever hypothesis stores goes to a temporary folder, removed at exit, not to tests/.
_HOME = tempfile.TemporaryDirectory(prefix="eirl-hypothesis-")
set_hypothesis_home_dir(_HOME.name)

ROOT = Path(__file__).resolve().parent.parent
FIXTURE_MODEL = (ROOT / "tests" / "fixtures" / "decoder" / "pruned.safetensors").read_bytes()
EXAMPLES = int(os.environ.get("EIRL_HYPOTHESIS_EXAMPLES", "60"))
SETTINGS = settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,  # no .hypothesis folder left behind
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

PIECES = st.sampled_from(["S", "F", "H", "G", "\n", "/", "#", " ", "random:", ":", "8x8", "4x4", "x", "é"])
NUMBERS = st.one_of(st.integers(-10, 10**25).map(str), st.floats(allow_nan=True).map(repr))
MAPLIKE = st.lists(st.one_of(PIECES, NUMBERS), max_size=60).map("".join)
# Any text, without hypothesis's Unicode tables (building them took a minute on this machine).
CHARS = st.integers(0, 0x10FFFF).filter(lambda c: not 0xD800 <= c < 0xE000).map(chr)
TEXT = st.lists(CHARS, max_size=200).map("".join)


def _check_map(m: eirl.GridMap) -> None:
    rows = m.to_rows()
    assert m.n_states == m.rows * m.cols == sum(len(r) for r in rows)
    assert "".join(rows).count("S") == 1 and len(m.goals) >= 1
    assert eirl.GridMap.from_rows(rows) == m


@SETTINGS
@given(st.one_of(TEXT, MAPLIKE))
def test_map_parser_gives_a_map_or_a_map_error(text: str) -> None:
    try:
        m = eirl.GridMap.parse(text)
    except eirl.InvalidInputError as e:  # MapError, TooLargeError
        assert str(e)
    else:
        _check_map(m)
    try:
        m = eirl.GridMap.from_rows(text.split("\n"))
    except eirl.InvalidInputError as e:
        assert str(e)
    else:
        _check_map(m)


@SETTINGS
@given(st.integers(-5, 2**70), st.floats(allow_nan=True), st.integers(-5, 2**70))
def test_random_map_specs(size: int, p: float, seed: int) -> None:
    try:
        m = eirl.GridMap.parse(f"random:{size}:{p!r}:{seed}")
    except eirl.InvalidInputError:
        return
    assert m.rows == m.cols == size and 0 < p <= 1


def _valid_mcap() -> bytes:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    demos = eirl.Demonstrations.from_actions(world, ["RRRRRRRDDDDDDD", "RRRRRRDRDDDDDD", "RRRD"])
    return bytes(demos.__reduce__()[1][0])


VALID_MCAP = _valid_mcap()


def _load(data: bytes) -> eirl.Demonstrations:
    """``Demonstrations.load`` of a file holding ``data`` (the file removed afterwards)."""
    with tempfile.TemporaryDirectory(prefix="eirl-prop-") as tmp:
        path = Path(tmp) / "d.mcap"
        path.write_bytes(data)
        return eirl.Demonstrations.load(path)


def _mutate(data: bytes, flips: list[tuple[int, int]], cut: int | None, claim: tuple[int, int] | None) -> bytes:
    b = bytearray(data)
    for i, x in flips:
        b[i % len(b)] ^= x
    if claim is not None:
        at = claim[0] % (len(b) - 8)
        b[at : at + 8] = claim[1].to_bytes(8, "little")
    if cut is not None:
        del b[cut % (len(b) + 1) :]
    return bytes(b)


MUTATION = (
    st.lists(st.tuples(st.integers(0, 10**6), st.integers(1, 255)), max_size=8),
    st.none() | st.integers(0, 10**6),
    st.none() | st.tuples(st.integers(0, 10**6), st.sampled_from([2**64 - 1, 2**40, 2**32, 0])),
)


@SETTINGS
@given(*MUTATION)
def test_mcap_reader_gives_demonstrations_or_an_mcap_error(
    flips: list[tuple[int, int]], cut: int | None, claim: tuple[int, int] | None
) -> None:
    try:
        demos = _load(_mutate(VALID_MCAP, flips, cut, claim))
    except eirl.McapError as e:
        assert str(e)
        return
    for i in range(len(demos)):
        assert len(demos.states(i)) == len(demos.actions(i)) + 1
        assert all(0 <= a < 4 for a in demos.actions(i))


@SETTINGS
@given(st.binary(max_size=2048))
def test_mcap_reader_on_arbitrary_bytes(data: bytes) -> None:
    with pytest.raises(eirl.McapError):
        _load(b"\x89MCAP0\r\n" + data)


def _check_decoder(d: eirl.Decoder) -> None:
    assert all(0 <= d.action(c) < 4 for c in range(d.classes))


@SETTINGS
@given(*MUTATION)
def test_model_loader_gives_a_decoder_or_a_model_file_error(
    flips: list[tuple[int, int]], cut: int | None, claim: tuple[int, int] | None
) -> None:
    try:
        d = eirl.Decoder.from_bytes(_mutate(FIXTURE_MODEL, flips, cut, claim))
    except eirl.ModelFileError as e:
        assert str(e)
    else:
        _check_decoder(d)


@SETTINGS
@given(
    st.sampled_from(["classes", "window", "n", "class_to_action", "pruning_rate", "bn_eps", "domain", "scaling"]),
    st.one_of(
        st.integers(-(2**70), 2**70),
        st.floats(allow_nan=True),
        st.lists(st.integers(-10, 2**64), max_size=6),
        st.lists(CHARS, max_size=10).map("".join),
        st.none(),
    ),
)
def test_model_loader_with_any_config_value(key: str, value: object) -> None:
    n = int.from_bytes(FIXTURE_MODEL[:8], "little")
    header = json.loads(FIXTURE_MODEL[8 : 8 + n])
    cfg = json.loads(header["__metadata__"]["config"])
    cfg[key] = value
    header["__metadata__"]["config"] = json.dumps(cfg)
    text = json.dumps(header).encode()
    try:
        d = eirl.Decoder.from_bytes(len(text).to_bytes(8, "little") + text + FIXTURE_MODEL[8 + n :])
    except eirl.ModelFileError as e:
        assert str(e)
    else:
        _check_decoder(d)
