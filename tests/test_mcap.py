"""Demonstrations as MCAP: Rust writes, the Python ``mcap`` package reads, Rust reads back; bad files."""

import json
from pathlib import Path

import eirl
import pytest

mcap_reader = pytest.importorskip("mcap.reader")

EXPERTS = ["RRRRRRRDDDDDDD", "DRRRRRRRDDDDDD"]


def test_round_trip_through_the_python_mcap_package(tmp_path: Path) -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    demos = eirl.simulate_operators(world, operators=2, trials=3, seed=5)
    path = tmp_path / "demos.mcap"
    demos.save(path)
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == {"/eirl/episode", "/eirl/step"}
        assert all(c.message_encoding == "json" for c in topics.values())
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["eirl.Step"].encoding == "jsonschema"
        assert json.loads(schemas["eirl.Step"].data)["title"] == "eirl.Step"
        assert any(c.compression == "zstd" for c in summary.chunk_indexes)
        episodes, steps = [], []
        for _schema, channel, message in reader.iter_messages():
            (episodes if channel.topic == "/eirl/episode" else steps).append(json.loads(message.data))
    assert len(episodes) == len(demos) == 6
    for i, ep in enumerate(episodes):
        assert ep["episode"] == i
        assert ep["operator"] == demos.metadata(i)["operator"]
        assert ep["n_steps"] == len(demos.actions(i))
        mine = [st for st in steps if st["episode"] == i]
        assert [st["a"] for st in mine] == demos.actions(i)
        assert [mine[0]["s"]] + [st["s_next"] for st in mine] == demos.states(i)
    back = eirl.Demonstrations.load(path)
    assert len(back) == 6
    for i in range(6):
        assert back.steps(i) == demos.steps(i)
        assert back.metadata(i) == demos.metadata(i)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demos.mcap"]


def test_truncated_and_corrupt_files_raise_mcap_error(tmp_path: Path) -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    path = tmp_path / "d.mcap"
    eirl.Demonstrations.from_actions(world, EXPERTS).save(path)
    data = path.read_bytes()
    for cut in [0, 5, len(data) // 2, len(data) - 3]:
        bad = tmp_path / f"cut{cut}.mcap"
        bad.write_bytes(data[:cut])
        with pytest.raises(eirl.McapError):
            eirl.Demonstrations.load(bad)
    corrupt = bytearray(data)
    for i in range(60, 200):
        corrupt[i] ^= 0xFF
    bad = tmp_path / "corrupt.mcap"
    bad.write_bytes(bytes(corrupt))
    with pytest.raises(eirl.McapError):
        eirl.Demonstrations.load(bad)
    with pytest.raises(eirl.McapError):
        eirl.Demonstrations.load(tmp_path / "missing.mcap")
    assert issubclass(eirl.McapError, ValueError) and issubclass(eirl.McapError, eirl.EirlError)


def test_invalid_trajectories_from_a_foreign_map(tmp_path: Path) -> None:
    big = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    path = tmp_path / "d.mcap"
    eirl.Demonstrations.from_actions(big, EXPERTS).save(path)
    demos = eirl.Demonstrations.load(path)
    demos.validate(big)
    small = eirl.GridWorld(eirl.GridMap.builtin("4x4"))
    with pytest.raises(eirl.DemonstrationError, match="trajectory 0, step 3"):
        demos.validate(small)


#: The trials in ``fixtures/record-python-writer.mcap``, written by the plain (unchunked) MCAP
#: writer ``eirl record`` had before it used :meth:`eirl.Demonstrations.from_steps`.
RECORDED = [
    (
        {"operator": "ana", "trial": 0, "wind": 0.0, "seed": 0},
        [{"s": 0, "a": 2, "s_next": 1, "wind_pushed": False}, {"s": 1, "a": 2, "s_next": 2, "wind_pushed": False}],
    ),
    (
        {"operator": "ana", "trial": 1, "wind": 0.3, "seed": 1},
        [
            {"s": 0, "a": 1, "s_next": 9, "wind_pushed": True, "intended": 1, "window": 17, "decoded": 3, "votes": 5},
            {"s": 9, "a": 2, "s_next": 10, "wind_pushed": False, "intended": 0, "window": 4, "decoded": 0},
        ],
    ),
]


def _full(step: dict[str, object]) -> dict[str, object]:
    return {"intended": None, "window": None, "decoded": None, "votes": None, **step}


def test_files_of_the_former_python_writer_still_load() -> None:
    demos = eirl.Demonstrations.load(Path(__file__).parent / "fixtures" / "record-python-writer.mcap")
    assert len(demos) == len(RECORDED)
    for i, (meta, steps) in enumerate(RECORDED):
        assert demos.metadata(i) == dict(meta, n_steps=len(steps), wind_pushed=any(st["wind_pushed"] for st in steps))
        assert demos.steps(i) == [_full(st) for st in steps]
    demos.validate(eirl.GridWorld(eirl.GridMap.builtin("8x8"), wind=0.3))


def test_from_steps_builds_what_load_reads_and_checks_the_steps(tmp_path: Path) -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), wind=0.3)
    demos = eirl.Demonstrations.from_steps(world, RECORDED)
    demos.save(tmp_path / "d.mcap")
    back = eirl.Demonstrations.load(tmp_path / "d.mcap")
    old = eirl.Demonstrations.load(Path(__file__).parent / "fixtures" / "record-python-writer.mcap")
    for i in range(len(RECORDED)):
        assert back.steps(i) == demos.steps(i) == old.steps(i)
        assert back.metadata(i) == demos.metadata(i) == old.metadata(i)
    calm = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    with pytest.raises(eirl.DemonstrationError, match="trajectory 1"):
        eirl.Demonstrations.from_steps(calm, RECORDED)  # the push is impossible without wind
    with pytest.raises(eirl.InvalidInputError, match="trajectory 0 step 1 lacks `s_next`"):
        eirl.Demonstrations.from_steps(world, [(RECORDED[0][0], [RECORDED[0][1][0], {"s": 1, "a": 2}])])
    with pytest.raises(eirl.InvalidInputError, match="`a` = 300 does not fit"):
        eirl.Demonstrations.from_steps(world, [(RECORDED[0][0], [dict(RECORDED[0][1][0], a=300)])])
    with pytest.raises(eirl.DemonstrationError, match="trajectory 0"):
        eirl.Demonstrations.from_steps(world, [(RECORDED[0][0], [dict(RECORDED[0][1][0], a=7)])])
    with pytest.raises(eirl.InvalidInputError, match="trajectory 0 lacks `wind`"):
        eirl.Demonstrations.from_steps(world, [({"operator": "x", "trial": 0}, RECORDED[0][1])])
    with pytest.raises(eirl.DemonstrationError):
        eirl.Demonstrations.from_steps(world, [])
