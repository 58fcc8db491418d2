"""The transfer benchmark (``eirl transfer`` / ``eirl.transfer``): schema, invariants that hold
whatever the numbers, reproducibility, and bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import eirl
import pytest
from helpers import sigint_default

SMALL = ["random:8:0.8:200-201", "random:12:0.8:200"]
FAST = dict(
    winds=(0.0, 0.2),
    shaped_seeds=2,
    episodes=3_000,
    channels=[{"name": "perfect", "accuracy": 1.0}, {"name": "0.6", "accuracy": 0.6}],
)
METHODS = {"eirl", "eirl_q", "eirl_fixed_gamma", "astar", "shaped_q", "shaped_vi", "oracle", "risk_neutral", "onehot"}


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "eirl.cli", "transfer", *args], cwd=cwd, capture_output=True, text=True, timeout=600
    )


@pytest.fixture(scope="module")
def small() -> eirl.TransferResult:
    return eirl.transfer(SMALL, **FAST)


def test_schema_of_the_result(small: eirl.TransferResult) -> None:
    d = small.to_dict()
    assert set(d) == {"settings", "source", "maps", "summary"}
    assert len(d["maps"]) == 3
    for m in d["maps"]:
        assert {"map", "size", "shortest", "methods"} <= set(m)
        assert set(m["methods"]) == METHODS
        for name, r in m["methods"].items():
            for key in ("reached_goal", "steps", "risk", "risk_per_cell", "evd", "winds"):
                assert key in r, (name, key)
            assert set(r["winds"]) == {"0", "0.2"}
            assert set(r["winds"]["0.2"]) >= {"success", "hole", "mean_risk"}
        assert {"min", "mean", "max"} <= set(m["methods"]["astar"]["orders"])
        assert set(m["channels"]) == {"perfect", "0.6"}
    assert {s["size"] for s in d["summary"]["sizes"]} == {8, 12}
    assert [t["name"] for t in d["summary"]["targets"]][0] == "reach"
    # The typed result round-trips through its JSON.
    assert eirl.TransferResult.from_dict(json.loads(small.to_json())).to_dict() == d


def test_invariants(small: eirl.TransferResult) -> None:
    for m in small.maps:
        grid = eirl.GridMap.parse(m.map)
        assert m.shortest == len(eirl.astar(grid)) - 1
        assert abs(m.methods["oracle"].evd) < 1e-6  # the ceiling, up to solver tolerance
        # EVD against A*'s own shortfall: A* scores 1 on it by definition, the oracle 0.
        a = m.methods["astar"]
        if m.v_star - m.v_astar > 1e-9:
            assert a.normalized_evd_astar == pytest.approx(1.0, abs=1e-6)
            assert abs(m.methods["oracle"].normalized_evd_astar) < 1e-4
        else:
            assert a.normalized_evd_astar is None
        o = m.methods["astar"].orders
        assert o["min"] <= o["mean"] <= o["max"]
        assert len(o["risks"]) == 24
        for name, r in m.methods.items():
            assert r.risk == eirl.path_risk(grid, r.path), name
            assert r.risk_per_cell == pytest.approx(r.risk / len(r.path))
            assert r.evd > -1e-6, name  # nothing beats the oracle on the operators' reward
            assert r.winds["0"].success == (1.0 if r.reached_goal else r.winds["0"].success)
            for w in r.winds.values():
                assert w.success + w.hole + w.truncation == pytest.approx(1.0)
    # The perfect channel of the sweep is the headline source: the same w, so μ_E error 0.
    perfect = next(c for c in small.source["channels"] if c["channel"]["name"] == "perfect")
    assert perfect["reward"]["mu_error"] == pytest.approx(0.0, abs=1e-12)
    assert perfect["reward"]["w"] == small.source["rewards"][0]["w"]


def test_threads_do_not_change_the_numbers(small: eirl.TransferResult) -> None:
    one = eirl.transfer(SMALL, jobs=1, **FAST)
    assert one.to_dict() == small.to_dict()


def test_the_fixed_horizon_is_reported_beside(small: eirl.TransferResult) -> None:
    fixed = eirl.transfer(SMALL[:1], horizon="fixed", **dict(FAST, channels=[]))
    for m in fixed.maps:
        assert m.gamma == 0.9 and m.scale == 1.0
    for m in small.maps:
        assert m.gamma == pytest.approx(0.9 ** (14 / m.shortest))


def test_cli_writes_the_same_file_for_the_same_seed(tmp_path: Path) -> None:
    args = [
        "--maps",
        "random:8:0.8:300",
        "--winds",
        "0,0.1",
        "--shaped-seeds",
        "1",
        "--episodes",
        "2000",
        "--no-channels",
        "--quiet",
    ]
    for out in ("a", "b"):
        r = cli(*args, "--out", out, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
    a, b = (tmp_path / "a" / "results.json").read_bytes(), (tmp_path / "b" / "results.json").read_bytes()
    assert a == b
    assert {"report.md", "report.html", "timings.json"} <= {p.name for p in (tmp_path / "a").iterdir()}
    html = (tmp_path / "a" / "report.html").read_text(encoding="utf-8")
    assert "EIRL transfer benchmark" in html


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--maps", "random:16:0.8"], "random:SIZE:P:SEED"),
        (["--maps", "random:16:0.8:9-3"], "inverted"),
        (["--maps", "random:100000:0.8:1"], "outside 2..=1024"),
        (["--maps", "random:16:1.7:1"], "frozen fraction"),
        (["--maps", "no/such/map.txt"], "no such map file"),
        (["--winds", "0,1.5"], "wind"),
        (["--winds", "0,1"], "below 1"),
        (["--shaped-seeds", "0"], "at least 1"),
        (["--seed", "-1"], "seed"),
        (["--demos", "missing.mcap"], "does not exist"),
    ],
)
def test_cli_bad_input_is_one_line_and_leaves_nothing(tmp_path: Path, args: list[str], needle: str) -> None:
    r = cli(*args, "--out", "out", "--quiet", cwd=tmp_path)
    assert r.returncode == 2, r.stdout + r.stderr
    assert needle in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "out").exists()
    assert list(tmp_path.iterdir()) == []


def test_demonstrations_that_do_not_fit_the_source_map(tmp_path: Path) -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("4x4"))
    eirl.Demonstrations.from_actions(world, ["RRDDDR"]).save(tmp_path / "d.mcap")
    r = cli("--demos", "d.mcap", "--maps", "random:8:0.8:1", "--out", "out", "--quiet", cwd=tmp_path)
    assert r.returncode == 2 and "trajectory" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


def test_demonstrations_from_a_file_are_the_source(tmp_path: Path) -> None:
    grid = eirl.GridMap.builtin("8x8")
    world = eirl.GridWorld(grid)
    demos = eirl.Demonstrations.from_actions(world, ["RRRRRRRDDDDDDD", "RRRRRRDRDDDDDD", "RRRRRRDDRDDDDD"])
    res = eirl.transfer(["random:8:0.8:400"], demos=demos, **dict(FAST, channels=[]))
    eirl_r = res.source["rewards"][0]
    assert eirl_r["channel"] == "file" and eirl_r["experts"] == 3 and eirl_r["rule"] == "strict"


def test_cli_never_replaces_a_folder_holding_user_files(tmp_path: Path) -> None:
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("x")
    r = cli(
        "--maps",
        "random:8:0.8:1",
        "--no-channels",
        "--episodes",
        "500",
        "--shaped-seeds",
        "1",
        "--out",
        "mine",
        "--quiet",
        cwd=tmp_path,
    )
    assert r.returncode == 2 and "--force" in r.stderr, r.stderr
    assert (tmp_path / "mine" / "notes.txt").read_text() == "x"


def test_the_python_example_of_the_docs_runs(capsys: pytest.CaptureFixture[str]) -> None:
    import re

    docs = Path(__file__).resolve().parents[1] / "docs" / "transfer.md"
    blocks = re.findall(r"```python\n(.*?)```", docs.read_text(encoding="utf-8"), flags=re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, str(docs), "exec"), {})
    assert "risk_vs_astar" in capsys.readouterr().out


def test_training_maps_are_pooled_and_must_be_held_out() -> None:
    res = eirl.transfer(["random:8:0.8:410"], train_maps=["random:8:0.8:600-601"], **dict(FAST, channels=[]))
    eirl_r = res.source["rewards"][0]
    assert eirl_r["source_maps"] == 3 and eirl_r["trajectories"] == 150
    assert eirl_r["source_length"] == 14  # the 8x8's: one time scale whatever the training maps
    assert res.source["rewards"][2]["source_maps"] == 1  # one-hot features exist per map only
    with pytest.raises(ValueError, match="also a target map"):
        eirl.transfer(["random:8:0.8:600"], train_maps=["random:8:0.8:600-601"], **dict(FAST, channels=[]))


def test_ctrl_c_stops_the_run_and_leaves_nothing(tmp_path: Path) -> None:
    import signal
    import time

    proc = subprocess.Popen(
        [sys.executable, "-m", "eirl.cli", "transfer", "--out", "out", "--no-channels"],
        cwd=tmp_path,
        preexec_fn=sigint_default,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 120
        # Wait for the first progress line (the maps are being planned), then interrupt.
        assert proc.stderr is not None
        while time.monotonic() < deadline and "maps" not in proc.stderr.readline():
            pass
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert not (tmp_path / "out").exists()
    assert [p.name for p in tmp_path.iterdir()] == []


def test_mce_is_a_reward_method_of_the_benchmark() -> None:
    res = eirl.transfer(["random:8:0.8:420"], method="mce", **dict(FAST, channels=[]))
    assert res.settings["method"] == "mce"
    assert res.source["rewards"][0]["status"] in ("converged", "max_iterations")
    with pytest.raises(ValueError, match="one map"):
        eirl.transfer(["random:8:0.8:420"], method="mce", train_maps=["random:8:0.8:601"], **dict(FAST, channels=[]))


@pytest.mark.parametrize("maps", [["8x8"], ["random:16:0.8:100", "8x8"]])
def test_a_target_that_is_the_source_map_is_refused(tmp_path: Path, maps: list[str]) -> None:
    r = cli("--maps", *maps, "--no-channels", "--out", "t", cwd=tmp_path)
    assert r.returncode != 0 and "held-out" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "t").exists()
    # The same map written to a file is the same map.
    (tmp_path / "src.map").write_text("\n".join(eirl.GridMap.load("random:12:0.8:7").to_rows()) + "\n")
    r = cli("--source-map", "src.map", "--maps", "random:12:0.8:7", "--no-channels", "--out", "t", cwd=tmp_path)
    assert r.returncode != 0 and "held-out" in r.stderr, r.stderr
