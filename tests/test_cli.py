"""The stage subcommands ``eirl irl``, ``eirl plan`` and ``eirl evaluate`` on user inputs, and every
bad input through the CLI: a one-line error on stderr, exit status 2, never a traceback, never a
partial output."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import eirl
import pytest
from eirl.cli import main

ROOT = Path(__file__).resolve().parent.parent
FIXTURE_MODEL = ROOT / "tests" / "fixtures" / "decoder" / "pruned.safetensors"
SAFE = ["RRRRRRRDDDDDDD", "RRRRRRDRDDDDDD", "RRRRRDRRDDDDDD", "RRRRDRRRDDDDDD", "RRRRRRDDRDDDDD"]


def cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        rc = main(argv)
    except SystemExit as e:  # argparse usage errors
        rc = int(e.code or 0)
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    demos = tmp_path / "experts.mcap"
    eirl.Demonstrations.from_actions(world, SAFE).save(demos)
    good = demos.read_bytes()
    paths = {"demos": demos, "tmp": tmp_path}
    paths["truncated"] = tmp_path / "truncated.mcap"
    paths["truncated"].write_bytes(good[: len(good) // 2])
    paths["corrupt"] = tmp_path / "corrupt.mcap"
    paths["corrupt"].write_bytes(b"this is not an mcap file at all" * 10)
    paths["model"] = tmp_path / "corrupt.safetensors"
    paths["model"].write_bytes(b"\x08\x00\x00\x00\x00\x00\x00\x00{garbage")
    paths["map"] = tmp_path / "map.txt"
    paths["map"].write_text("SFFF\nFHFH\nFFFH\nHFFG\n")
    paths["badmap"] = tmp_path / "badmap.txt"
    paths["badmap"].write_text("SFFF\nFHXH\nFFFH\nHFFG\n")
    paths["ragged"] = tmp_path / "ragged.txt"
    paths["ragged"].write_text("SFFF\nFHF\nFFFG\n")
    paths["notjson"] = tmp_path / "weights.json"
    paths["notjson"].write_text("{not json")
    paths["shortw"] = tmp_path / "short.json"
    paths["shortw"].write_text(json.dumps({"w": [1.0, 2.0]}))
    paths["badpolicy"] = tmp_path / "policy.json"
    paths["badpolicy"].write_text(json.dumps({"policy": [0, 1, 7]}))
    return paths


def test_irl_plan_evaluate_chain(files: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    tmp = files["tmp"]
    rc, out, err = cli(["irl", str(files["demos"]), "--out", str(tmp / "irl")], capsys)
    assert rc == 0, err
    weights = json.loads((tmp / "irl" / "weights.json").read_text())
    assert weights["status"] == "converged" and len(weights["w"]) == 6
    assert weights["trajectories"] == 5
    assert "Apprenticeship learning" in (tmp / "irl" / "report.md").read_text()

    rc, out, err = cli(
        [
            "plan",
            "--method",
            "eirl",
            "--weights",
            str(tmp / "irl" / "weights.json"),
            "--out",
            str(tmp / "planned.json"),  # not the fixture's own policy.json (never replaced)
            "--episodes",
            "30000",
        ],
        capsys,
    )
    assert rc == 0, err
    plan = json.loads((tmp / "planned.json").read_text())
    assert plan["reached_goal"] and plan["steps"] == 14 and plan["risk"] == 4
    assert "risk 4" in out

    rc, out, err = cli(
        [
            "plan",
            "--method",
            "eirl",
            "--weights",
            str(tmp / "irl" / "weights.json"),
            "--demos",
            str(files["demos"]),
            "--lam",
            "0.5",
            "--out",
            str(tmp / "guided.json"),
        ],
        capsys,
    )
    assert rc == 0, err
    assert json.loads((tmp / "guided.json").read_text())["risk"] == 4

    rc, out, err = cli(
        ["evaluate", "--policy", str(tmp / "planned.json"), "--rollouts", "2000", "--json", str(tmp / "ev.json")],
        capsys,
    )
    assert rc == 0, err
    ev = json.loads((tmp / "ev.json").read_text())
    assert set(ev["wind"]) == {"0", "0.1", "0.2", "0.3"}
    assert ev["wind"]["0"]["exact"]["success_rate"] == pytest.approx(1.0)
    assert ev["wind"]["0.3"]["monte_carlo"]["rollouts"] == 2000
    assert "success" in out


def test_maps_from_files_and_random_specs(files: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    tmp = files["tmp"]
    rc, out, err = cli(["evaluate", "--map", str(files["map"]), "--method", "astar", "--rollouts", "0"], capsys)
    assert rc == 0, err
    assert "astar: greedy path 6 steps" in out
    rc, out, err = cli(["plan", "--map", "random:16:0.8:3", "--method", "astar", "--out", str(tmp / "a.json")], capsys)
    assert rc == 0, err
    rec = json.loads((tmp / "a.json").read_text())
    assert rec["reached_goal"] and len(rec["policy"]) == 256
    rc, out, err = cli(
        ["plan", "--map", "4x4", "--method", "shaped", "--episodes", "20000", "--out", str(tmp / "s.json")], capsys
    )
    assert rc == 0, err
    assert json.loads((tmp / "s.json").read_text())["reached_goal"]


BAD: list[tuple[str, list[str], str]] = [
    ("missing map file", ["plan", "--map", "{tmp}/nope.txt", "--method", "astar"], "does not exist"),
    ("malformed map", ["plan", "--map", "{badmap}", "--method", "astar"], "'X'"),
    ("ragged map", ["evaluate", "--map", "{ragged}", "--method", "astar"], "row"),
    ("bad random spec", ["plan", "--map", "random:abc", "--method", "astar"], "random:SIZE:P:SEED"),
    ("unknown built-in map", ["plan", "--map", "9x9", "--method", "astar"], "map character"),
    ("unknown method", ["plan", "--method", "dijkstra"], "invalid choice"),
    ("missing mcap", ["irl", "{tmp}/nope.mcap"], "does not exist"),
    ("corrupt mcap", ["irl", "{corrupt}"], "mcap"),
    ("truncated mcap", ["irl", "{truncated}"], "mcap"),
    ("demos for another map", ["irl", "{demos}", "--map", "4x4"], "trajectory"),
    ("unknown irl method", ["irl", "{demos}", "--method", "magic"], "invalid choice"),
    ("corrupt model", ["demo", "--out", "{tmp}/o", "--decoder", "{model}", "--channel", "confusion"], ""),
    ("missing model", ["demo", "--out", "{tmp}/o", "--decoder", "{tmp}/nope.safetensors"], "does not exist"),
    ("corrupt demos for demo", ["demo", "--out", "{tmp}/o", "--demos", "{corrupt}"], "mcap"),
    ("unknown channel", ["demo", "--channel", "telepathy"], "invalid choice"),
    ("wind out of range", ["demo", "--out", "{tmp}/o", "--wind", "2", "--channel", "perfect"], "--wind"),
    (
        "missing bonn folder",
        ["demo", "--out", "{tmp}/o", "--bonn", "{tmp}/nobonn", "--channel", "decoder"],
        "bonn root",
    ),
    (
        "decoder without a pool",
        ["demo", "--out", "{tmp}/o", "--decoder", "{fixture}", "--channel", "decoder"],
        "no held-out recording ids",
    ),
    ("bad wind list", ["evaluate", "--method", "astar", "--winds", "0.1,abc"], "wind list"),
    ("wind list out of range", ["evaluate", "--method", "astar", "--winds", "0.1,1.5"], "wind list"),
    ("weights not json", ["plan", "--method", "eirl", "--weights", "{notjson}"], "not JSON"),
    ("weights of the wrong length", ["plan", "--method", "eirl", "--weights", "{shortw}"], "weights"),
    ("eirl without weights", ["plan", "--method", "eirl"], "--weights"),
    ("lam for another method", ["plan", "--method", "astar", "--lam", "nan"], "--lam and --demos"),
    ("demos for another method", ["plan", "--method", "shaped", "--demos", "{demos}"], "--lam and --demos"),
    ("policy of the wrong shape", ["evaluate", "--policy", "{badpolicy}"], "actions"),
    ("policy and method", ["evaluate", "--policy", "{badpolicy}", "--method", "astar"], "exactly one"),
    ("negative rollouts", ["evaluate", "--method", "astar", "--rollouts", "-5"], "rollouts"),
    ("unknown command", ["fly"], "invalid choice"),
    ("not an integer", ["demo", "--seed", "abc"], "invalid int"),
]


@pytest.mark.parametrize(("case", "argv", "needle"), BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_one_line_and_exit_2(
    case: str, argv: list[str], needle: str, files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    subs = {k: str(v) for k, v in files.items()} | {"fixture": str(FIXTURE_MODEL)}
    argv = [a.format(**subs) for a in argv]
    rc, out, err = cli(argv, capsys)
    assert rc == 2, (case, out, err)
    # The demo's progress lines ("[eirl demo ...]") may precede the error.
    lines = [line for line in err.strip().splitlines() if not line.startswith("[eirl demo")]
    assert len(lines) == 1, err
    assert lines[0].startswith("eirl") and "error:" in lines[0]
    assert needle.lower() in lines[0].lower(), lines[0]
    assert "Traceback" not in err
    leftovers = [p.name for p in files["tmp"].iterdir() if p.name == "o" or p.name.startswith(".o.")]
    assert leftovers == []


def test_bad_input_in_a_real_process(files: dict[str, Path]) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "eirl.cli", "irl", str(files["truncated"])],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


#: Every integer option of every command, with a value out of its range (negative, past 64 bits).
BAD_INTS: list[tuple[list[str], str]] = [
    *[
        ([cmd, *extra, "--seed", v], "seed")
        for cmd, extra in (
            ("demo", []),
            ("plan", ["--method", "astar"]),
            ("evaluate", ["--method", "astar"]),
            ("transfer", []),
        )
        for v in ("-1", str(2**64))
    ],
    *[
        ([cmd, *extra, opt, v], opt)
        for cmd, extra in (("demo", []), ("plan", ["--method", "shaped"]))
        for opt in ("--episodes",)
        for v in ("-1", str(2**64))
    ],
    *[(["demo", opt, v], opt) for opt in ("--votes", "--rollouts") for v in ("-1", str(2**64))],
    *[(["evaluate", "--method", "astar", "--rollouts", v], "rollouts") for v in ("-1", str(2**64))],
    *[(["irl", "{demos}", "--max-iter", v], "max-iter") for v in ("-1", str(2**64))],
    *[(["transfer", opt, v], opt) for opt in ("--episodes", "--shaped-seeds", "--jobs") for v in ("-1", str(2**64))],
]
TRAIN_BAD_INTS: list[tuple[list[str], str]] = [
    *[
        (["train-decoder", opt, v], opt)
        for opt in (
            "--seed",
            "--folds",
            "--fold-limit",
            "--recordings-per-set",
            "--epochs-dense",
            "--epochs-admm",
            "--epochs-retrain",
            "--batch",
            "--n",
            "--threads",
            "--jobs",
        )
        for v in ("-1", str(2**64))
    ],
    (["train-decoder", "--seed", str(2**32)], "--seed"),
    (["train-decoder", "--export-holdout-fold", "-1"], "holdout"),
]


def check_one_line(argv: list[str], needle: str, files: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    argv = [a.format(**{k: str(v) for k, v in files.items()}) for a in argv]
    rc, out, err = cli([*argv, "--out", str(files["tmp"] / "o")], capsys)
    assert rc == 2, (argv, out, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert needle.lstrip("-") in err, err
    assert not (files["tmp"] / "o").exists()


@pytest.mark.parametrize(("argv", "needle"), BAD_INTS, ids=[" ".join(a) for a, _ in BAD_INTS])
def test_every_integer_option_out_of_range_is_a_one_line_error(
    argv: list[str], needle: str, files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    check_one_line(argv, needle, files, capsys)


@pytest.mark.parametrize(("argv", "needle"), TRAIN_BAD_INTS, ids=[" ".join(a) for a, _ in TRAIN_BAD_INTS])
def test_every_train_decoder_integer_out_of_range_is_a_one_line_error(
    argv: list[str], needle: str, files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("torch")
    check_one_line(argv, needle, files, capsys)


def test_train_decoder_without_data_names_the_option(
    files: dict[str, Path], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("torch")
    monkeypatch.delenv("EIRL_BONN_DIR", raising=False)
    check_one_line(["train-decoder"], "--data DIR or set EIRL_BONN_DIR", files, capsys)
