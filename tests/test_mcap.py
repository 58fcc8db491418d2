"""Demonstrations as MCAP: Rust writes, the Python ``mcap`` package reads, Rust reads back; bad files."""

import json
from pathlib import Path

import pytest

import eirl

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
