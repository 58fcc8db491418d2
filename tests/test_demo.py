"""``eirl demo`` end to end: on the confusion channel, on the decoder channel with the Bonn data
(skipped when absent), and from a demonstration file. Every file is written, ``results.json`` is
complete and agrees with ``report.md``, the EIRL policy's greedy path is no riskier than
reward-shaped Q-learning's, and outputs appear atomically."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import eirl
import numpy as np
import pytest
from eirl.cli import main

ROOT = Path(__file__).resolve().parent.parent
FIXTURE_MODEL = ROOT / "tests" / "fixtures" / "decoder" / "pruned.safetensors"
SHIPPED = sorted(ROOT.glob("models/*/decoder.safetensors"))
# The confusion-channel runs use the shipped decoder's measured cross-validation confusion
# matrix (76.4 % per window), the channel the README's numbers are about, and are compared with
# the numbers `scripts/readme_numbers.py` committed in docs/readme_numbers.json for the same
# flags (which tests/test_readme_numbers.py checks against the README).
MODEL = ROOT / "models" / "abcd-p0.6" / "decoder.safetensors"
NUMBERS = ROOT / "docs" / "readme_numbers.json"
METHODS = ("experts", "eirl_lam0", "eirl_lam0.5", "eirl_lam1", "q_learning", "astar", "risk_neutral")
WINDS = ("0", "0.1", "0.2", "0.3")
FILES = ("results.json", "report.md", "report.html", "paths.png", "wind.png", "demonstrations.mcap", "qualified.mcap")


def bonn_dir() -> Path | None:
    root = Path(os.environ.get("EIRL_BONN_DIR", ROOT.parent / "shared" / "data" / "bonn"))
    return root if (root / "Z").is_dir() else None


def run_demo(out: Path, *extra: str) -> dict[str, Any]:
    status = main(["demo", "--out", str(out), "--quiet", *extra])
    assert status == 0
    return json.loads((out / "results.json").read_text())


@pytest.fixture(scope="module")
def confusion_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("confusion") / "out"
    env_bonn = os.environ.pop("EIRL_BONN_DIR", None)
    try:
        results = run_demo(out, "--decoder", str(MODEL), "--channel", "confusion")
    finally:
        if env_bonn is not None:
            os.environ["EIRL_BONN_DIR"] = env_bonn
    return out, results


def check_complete(out: Path, results: dict[str, Any]) -> None:
    for name in FILES:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    for key in METHODS:
        assert (out / "rollouts" / f"{key}.mcap").is_file()
    leftovers = [p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.")]
    assert leftovers == []
    s = results["settings"]
    assert s["operators"] == 5 and s["trials"] == 10 and s["windy_trials"] == 6
    assert s["rollouts"] == 10_000 and s["episodes"] == 60_000 and s["seed"] == 0
    assert set(results["methods"]) == set(METHODS)
    for key, m in results["methods"].items():
        g = m["greedy"]
        assert g["steps"] == len(g["path"]) - 1
        assert g["risk"] == eirl.path_risk(eirl.GridMap.builtin("8x8"), g["path"])
        assert g["risk_per_cell"] == pytest.approx(g["risk"] / len(g["path"]))
        assert set(m["wind"]) == set(WINDS)
        for w in WINDS:
            exact, mc = m["wind"][w]["exact"], m["wind"][w]["monte_carlo"]
            assert mc["rollouts"] == 10_000 and mc["seed"] == 0
            total = exact["success_rate"] + exact["hole_rate"] + exact["truncation_rate"]
            assert total == pytest.approx(1.0, abs=1e-9)
            # Monte-Carlo within 5 standard errors of the exact value.
            assert abs(mc["success_rate"] - exact["success_rate"]) <= 5 * mc["success_se"] + 1e-9, (key, w)
        assert "settings" in m and len(m["policy"]) == 64
    assert results["demonstrations"]["trajectories"] == 50
    assert results["apprenticeship"]["status"] in ("converged", "max_iterations", "stalled")
    assert len(results["apprenticeship"]["w"]) == 6


def check_report(out: Path, results: dict[str, Any]) -> None:
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for title in ("Table 1", "Table 2", "Table 3"):
        assert title in md and title in html
    # Every method's rows of Table 3 (3a: greedy path, 3b: exact under wind) carry the numbers of
    # results.json.
    table3a = md[md.index("### Table 3a") :].split("###")[1]
    table3b = md[md.index("### Table 3b") :].split("\n## ")[0]
    for m in results["methods"].values():
        g = m["greedy"]
        label = m["label"] + ("" if g["reached_goal"] else " (no goal)")
        row = next(line for line in table3a.splitlines() if line.startswith(f"| {label} |"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[1] == str(g["steps"]) and cells[2] == f"{g['risk']:g}"
        assert cells[3] == f"{g['risk_per_cell']:.3f}"
        red = m["risk_reduction_vs_q_learning_pct"]["greedy"]
        assert cells[4] == ("n/a" if red is None else f"{red:.1f} %")
        e = m["wind"]["0.2"]["exact"]
        row = next(line for line in table3b.splitlines() if line.startswith(f"| {m['label']} | 0.2 |"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[2] == f"{e['success_rate']:.3f}" and cells[5] == f"{e['mean_risk']:.2f}"
        red = m["risk_reduction_vs_q_learning_pct"]["wind"]["0.2"]
        assert cells[6] == ("n/a" if red is None else f"{red:.1f} %")
    # The result and the paths figure come first, the Monte-Carlo table last.
    head = results["methods"][results["headline"]]
    first = md[: md.index("**Command channel")]
    assert head["label"] in first and f"R = {head['greedy']['risk']:g}" in first and "(paths.png)" in first
    assert md.rindex("## ") == md.index("## Table 3 under wind, from seeded Monte-Carlo rollouts")
    # No table is wider than the Monte-Carlo table's ten columns (Table 3 had 17).
    assert max(len(line.split("|")) - 2 for line in md.splitlines() if line.startswith("|")) <= 10
    a = results["apprenticeship"]
    assert f"status **{a['status']}** after {a['iterations']} iterations" in md
    assert f"**Command channel: {results['channel']['kind']}.**" in md
    # The HTML is self-contained: images are inlined, nothing is fetched.
    assert "data:image/png;base64," in html
    assert not re.search(r"""(src|href)=["'](?!data:)""", html)


def check_safety(results: dict[str, Any]) -> None:
    """EIRL (λ = 0 and the headline λ = 0.5) reaches the goal no riskier than shaped Q-learning.
    (λ = 1 is reported, not asserted: under full expert reliance the experts' actions are the only
    ones tried at the states they visited, and the greedy extraction may prefer an untried one.)"""
    q = results["methods"]["q_learning"]["greedy"]
    assert q["reached_goal"]
    assert results["headline"] == "eirl_lam0.5"
    for lam in ("0", "0.5"):
        g = results["methods"][f"eirl_lam{lam}"]["greedy"]
        assert g["reached_goal"], lam
        assert g["risk"] <= q["risk"], (lam, g["risk"], q["risk"])


def committed_numbers(out: Path, results: dict[str, Any], name: str) -> None:
    """The run's summary (as ``scripts/readme_numbers.py`` takes it) equals the committed one."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("readme_numbers", ROOT / "scripts" / "readme_numbers.py")
    assert spec is not None and spec.loader is not None
    numbers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(numbers)
    want = json.loads(NUMBERS.read_text(encoding="utf-8"))["runs"][name]
    got = numbers.rounded(numbers.summary([], results, out))
    for key in set(want) - {"command"}:
        assert got[key] == want[key], (name, key, got[key], want[key])


def test_confusion_channel_end_to_end(confusion_run: tuple[Path, dict[str, Any]]) -> None:
    out, results = confusion_run
    assert results["channel"]["kind"] == "confusion"
    assert "confusion channel" in results["channel"]["note"]
    # The shipped decoder's measured matrix, not a perfect channel.
    counts = np.asarray(eirl.Decoder.load(MODEL).confusion, dtype=float)
    m = np.asarray(results["channel"]["matrix"])
    assert np.allclose(m, counts / counts.sum(axis=1, keepdims=True)) and not np.allclose(m, np.eye(len(m)))
    check_complete(out, results)
    check_report(out, results)
    check_safety(results)
    assert "confusion channel" in (out / "report.md").read_text()
    # The README's numbers for seed 0 with 5 votes: 1 strict expert, so the relaxed set of the 4
    # shortest of the 14 push-free goal-reaching trajectories; EIRL 4, shaped Q-learning 16, A* 18.
    committed_numbers(out, results, "confusion_seed0_votes5")
    q = results["qualified"]
    assert (q["strict"], q["trajectories"], q["rule"]) == (1, 4, "relaxed: goal, no wind push, shortest observed")
    risks = {k: m["greedy"]["risk"] for k, m in results["methods"].items()}
    assert (risks["eirl_lam0"], risks["eirl_lam0.5"], risks["q_learning"], risks["astar"]) == (4, 4, 16, 18)
    assert round(100 * results["channel"]["expected_accuracy"]["mean"], 1) == 89.6


def test_mcap_outputs_read_back(confusion_run: tuple[Path, dict[str, Any]]) -> None:
    out, results = confusion_run
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    demos = eirl.Demonstrations.load(out / "demonstrations.mcap")
    assert len(demos) == results["demonstrations"]["trajectories"]
    qualified = eirl.Demonstrations.load(out / "qualified.mcap")
    assert len(qualified) == results["qualified"]["trajectories"]
    qualified.validate(world.with_wind(results["settings"]["wind"]))
    roll = eirl.Demonstrations.load(out / "rollouts" / "eirl_lam0.5.mcap")
    assert len(roll) == results["rollouts"]["per_method"]
    assert roll.metadata(0)["seed"] == results["rollouts"]["seeds"][0]
    mcap = pytest.importorskip("mcap.reader")
    with open(out / "demonstrations.mcap", "rb") as f:
        topics = {ch.topic for ch in mcap.make_reader(f).get_summary().channels.values()}
    assert "/eirl/step" in topics


def test_same_seed_same_results(confusion_run: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    _, first = confusion_run
    second = run_demo(tmp_path / "again", "--decoder", str(MODEL), "--channel", "confusion", "--rollouts", "2000")
    for key in METHODS:
        assert second["methods"][key]["policy"] == first["methods"][key]["policy"]
        assert second["methods"][key]["wind"]["0.1"]["exact"] == first["methods"][key]["wind"]["0.1"]["exact"]


def test_out_is_replaced_whole_and_failures_leave_nothing(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "stale.txt").write_text("old")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n not really")
    assert main(["demo", "--out", str(out), "--quiet", "--demos", str(bad)]) == 2
    assert (out / "stale.txt").read_text() == "old"  # the old folder is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.mcap", "out"]
    # A folder holding a file EIRL did not write is replaced only with --force.
    assert main(["demo", "--out", str(out), "--quiet", "--channel", "perfect"]) == 2
    assert (out / "stale.txt").read_text() == "old"
    run_demo(out, "--channel", "perfect", "--rollouts", "500", "--episodes", "20000", "--force")
    assert not (out / "stale.txt").exists() and (out / "results.json").is_file()
    # --force moves the user's folder aside, never deletes it (eirl.outputs).
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names[:2] == ["bad.mcap", "out"] and len(names) == 3 and names[2].startswith("out.replaced-")
    assert (tmp_path / names[2] / "stale.txt").read_text() == "old"


def test_demos_from_a_file(tmp_path: Path) -> None:
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    demos = eirl.Demonstrations.from_actions(world, ["RRRRRRRDDDDDDD", "RRRRRRDRDDDDDD", "RRRRRDRRDDDDDD"])
    demos.save(tmp_path / "experts.mcap")
    results = run_demo(tmp_path / "out", "--demos", str(tmp_path / "experts.mcap"), "--rollouts", "1000")
    assert results["channel"]["kind"] == "file"
    assert results["demonstrations"]["trajectories"] == 3
    assert results["qualified"]["trajectories"] == 3
    assert results["methods"]["experts"]["greedy"]["risk"] == 4
    check_safety(results)


def test_relaxed_expert_set_keeps_the_shortest_observed(tmp_path: Path) -> None:
    """No trajectory is a shortest path: the experts are the three shortest (ties included), not
    every goal-reaching one, so a long wandering demonstration does not teach loitering."""
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    paths = ["L" * k + "RRRRRRRDDDDDDD" for k in (1, 2, 2, 3, 9)]
    eirl.Demonstrations.from_actions(world, paths).save(tmp_path / "wander.mcap")
    results = run_demo(tmp_path / "out", "--demos", str(tmp_path / "wander.mcap"), "--rollouts", "200")
    q = results["qualified"]
    assert q["strict"] == 0 and q["rule"] == "relaxed: goal, no wind push, shortest observed"
    assert q["trajectories"] == 3 and sorted(q["steps"]) == [15, 16, 16]
    assert "3 shortest (16 steps or fewer) of the 5" in q["note"]
    assert results["methods"]["eirl_lam0"]["greedy"]["steps"] == 14
    assert results["methods"]["experts"]["greedy"]["steps"] == 14  # the way on, not the wall bumps
    assert results["methods"]["eirl_lam1"]["greedy"]["steps"] == 14


@pytest.mark.skipif(bonn_dir() is None, reason="the Bonn EEG data is not at ../shared/data/bonn (EIRL_BONN_DIR)")
@pytest.mark.skipif(not SHIPPED, reason="no shipped decoder under models/ (the fixture decoder is untrained)")
def test_decoder_channel_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "out"
    results = run_demo(out, "--bonn", str(bonn_dir()), "--decoder", str(SHIPPED[0]))
    ch = results["channel"]
    assert ch["kind"] == "decoder" and ch["vote_mode"] == "consecutive" and ch["hop"] == 64
    # The pool: the decoder's 80 held-out recordings, read from the Bonn folder here.
    assert len(ch["pool"]["recordings"]) == sum(ch["windows_per_action"]) == 80 and ch["windows"] == 1280
    assert ch["pool"]["recordings"] == sorted(eirl.Decoder.load(SHIPPED[0]).metrics["holdout"]["recordings"])
    assert 0.0 <= ch["pool_accuracy"] <= 1.0
    modes = ch["expected_accuracy"]["by_vote_mode"]
    assert modes["consecutive"] == ch["expected_accuracy"]["mean"] and 0.25 < modes["independent"] <= 1.0
    demos = eirl.Demonstrations.load(out / "demonstrations.mcap")
    step = demos.steps(0)[0]
    assert step["window"] is not None and step["decoded"] is not None and step["intended"] is not None
    recording, start = eirl.DecoderChannel.window_of(step["window"])
    assert recording in ch["pool"]["recordings"] and start % 64 == 0
    check_complete(out, results)
    check_report(out, results)
    check_safety(results)
    assert "decoder channel" in (out / "report.md").read_text()


def test_a_failure_while_writing_leaves_no_partial_output(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from eirl import report

    def boom(*args: Any) -> None:
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(report, "fig_wind", boom)
    with pytest.raises(RuntimeError, match="disk on fire"):
        main(["demo", "--out", str(tmp_path / "out"), "--quiet", "--channel", "perfect", "--rollouts", "100"])
    assert list(tmp_path.iterdir()) == []


# ---- the decoder channel (eirl.DecoderChannel) ------------------------------------------------


@pytest.fixture(scope="module")
def pool() -> tuple[eirl.Decoder, np.ndarray, np.ndarray, np.ndarray]:
    decoder = eirl.Decoder.load(FIXTURE_MODEL)
    rng = np.random.default_rng(7)
    windows = (rng.normal(size=(48, decoder.window)) * 50).astype(np.float32)
    labels = np.arange(48) % decoder.classes
    ids = 1000 + 3 * np.arange(48)
    return decoder, windows, labels, ids


def test_decoder_channel_drives_the_operators(pool: tuple[eirl.Decoder, np.ndarray, np.ndarray, np.ndarray]) -> None:
    decoder, windows, labels, ids = pool
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    channel = eirl.DecoderChannel(decoder, windows, labels, seed=1, ids=ids)
    assert len(channel) == 48 and sum(channel.windows_per_action) == 48 and channel.seed == 1
    demos = eirl.simulate_operators(world, operators=2, trials=3, channel=channel, seed=5)
    demos.validate(world.with_wind(0.1))
    index = {int(i): k for k, i in enumerate(ids)}
    seen = 0
    for t in range(len(demos)):
        for st in demos.steps(t):
            k = index[st["window"]]  # a window of the pool ...
            assert decoder.action(int(labels[k])) == st["intended"]  # ... of a class mapped to the intent
            assert st["decoded"] == decoder.predict(windows[k])  # decoded by the real decoder
            assert st["a"] == decoder.action(st["decoded"])  # whose action is executed
            seen += 1
    assert seen > 0
    again = eirl.simulate_operators(world, operators=2, trials=3, channel=channel, seed=5)
    assert [again.steps(t) for t in range(len(again))] == [demos.steps(t) for t in range(len(demos))]
    other = eirl.DecoderChannel(decoder, windows, labels, seed=2, ids=ids)
    moved = eirl.simulate_operators(world, operators=2, trials=3, channel=other, seed=5)
    picks = [s["window"] for t in range(len(moved)) for s in moved.steps(t)]
    assert picks != [s["window"] for t in range(len(demos)) for s in demos.steps(t)]


def test_decoder_channel_send(pool: tuple[eirl.Decoder, np.ndarray, np.ndarray, np.ndarray]) -> None:
    decoder, windows, labels, ids = pool
    channel = eirl.DecoderChannel(decoder, windows, labels, seed=3, ids=ids)
    for intended in range(4):
        executed, window, decoded = channel.send(intended)
        k = int(np.flatnonzero(ids == window)[0])
        assert decoder.action(int(labels[k])) == intended
        assert decoded == decoder.predict(windows[k]) and executed == decoder.action(decoded)
    with pytest.raises(eirl.InvalidInputError, match="intended action 7"):
        channel.send(7)


def test_decoder_channel_bad_input(pool: tuple[eirl.Decoder, np.ndarray, np.ndarray, np.ndarray]) -> None:
    decoder, windows, labels, ids = pool
    with pytest.raises(eirl.WindowError, match="samples"):
        eirl.DecoderChannel(decoder, windows[:, :100], labels)
    nan = windows.copy()
    nan[3, 5] = np.nan
    with pytest.raises(eirl.WindowError, match="window 3"):
        eirl.DecoderChannel(decoder, nan, labels)
    with pytest.raises(eirl.InvalidInputError, match="labels"):
        eirl.DecoderChannel(decoder, windows, labels[:-1])
    with pytest.raises(eirl.InvalidInputError, match="label 9"):
        eirl.DecoderChannel(decoder, windows, np.where(labels == 0, 9, labels))
    with pytest.raises(eirl.InvalidInputError, match="action 2"):
        eirl.DecoderChannel(decoder, windows, np.where(labels == 2, 0, labels))
    with pytest.raises(eirl.InvalidInputError, match="negative"):
        eirl.DecoderChannel(decoder, windows, labels, ids=-ids)
    with pytest.raises(ValueError):
        eirl.DecoderChannel(decoder, windows, labels, ids=ids[:3])


def test_table1_and_fig8_from_the_sweep_beside_the_model(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import shutil

    monkeypatch.delenv("EIRL_BONN_DIR", raising=False)  # the fixture decoder on real EEG reaches no goal

    model_dir = tmp_path / "model"
    model_dir.mkdir()
    shutil.copy(FIXTURE_MODEL, model_dir / "decoder.safetensors")
    accuracy = {"dense": 0.81, "0.6": 0.77, "0.9": 0.70}
    table = {
        key: {"accuracy_mean": a, "accuracy_std": 0.02, "fold_accuracy": [a] * 5, "nonzero_total": [100, 1000]}
        for key, a in accuracy.items()
    }
    table["dense"]["nonzero_total"] = None
    metrics = {"task": "ABCD", "command": "eirl train-decoder --task ABCD", "cv": {"segment": {"table": table}}}
    (model_dir / "metrics.json").write_text(json.dumps(metrics))
    out = tmp_path / "out"
    results = run_demo(out, "--decoder", str(model_dir / "decoder.safetensors"), "--rollouts", "200")
    assert results["decoder_cv"]["tables"]["segment"]["0.6"]["accuracy_mean"] == 0.77
    assert (out / "pruning.png").is_file() and "pruning.png" in results["figures"]
    md = (out / "report.md").read_text()
    assert "| 0.6 (this decoder) | 77.0 ± 2.0 % | 100 / 1000 |" in md
    assert "| dense | 81.0 ± 2.0 % | dense |" in md
    assert "eirl train-decoder --task ABCD" in md


def test_confusion_channel_with_one_vote(tmp_path: Path) -> None:
    """The paper's one window per command on the shipped decoder's confusion matrix: the run
    completes (no operator path is strict, so the relaxed set is used and said so) and gives
    the committed numbers, EIRL's risk 4 against 16 and 18 among them."""
    out = tmp_path / "out"
    env_bonn = os.environ.pop("EIRL_BONN_DIR", None)
    try:
        results = run_demo(out, "--decoder", str(MODEL), "--channel", "confusion", "--votes", "1", "--rollouts", "1000")
    finally:
        if env_bonn is not None:
            os.environ["EIRL_BONN_DIR"] = env_bonn
    assert results["channel"]["kind"] == "confusion" and results["channel"]["votes"] == 1
    assert results["qualified"]["rule"] in (out / "report.md").read_text()
    for name in FILES:
        assert (out / name).is_file()
    committed_numbers(out, results, "confusion_seed0_votes1")
    check_safety(results)
    assert results["methods"]["eirl_lam0.5"]["greedy"]["risk"] == 4


def test_table3_puts_the_demo_map_in_context(tmp_path: Path) -> None:
    """The A* spread over the 24 orders, shaped Q-learning over seeds and the risk-neutral control
    are in results.json and in the report, so tie-breaking is not mistaken for a finding."""
    results = run_demo(tmp_path / "out", "--channel", "perfect")
    ctx = results["context"]
    a = ctx["astar_orders"]
    assert len(a["runs"]) == 24 and a["min"] <= a["mean"] <= a["max"]
    grid = eirl.GridMap.builtin("8x8")
    assert {r["risk"] for r in a["runs"]} <= {eirl.path_risk(grid, p) for p in eirl.enumerate_shortest_paths(grid)}
    assert ctx["shortest_paths"] == 107
    assert len(ctx["shaped_q_seeds"]["runs"]) == 5
    rn = results["methods"]["risk_neutral"]
    assert rn["settings"]["lam"] == 0.5
    # The control could have come out as safe as the headline; it does not.
    assert rn["greedy"]["risk"] > results["methods"][results["headline"]]["greedy"]["risk"]
    # The figures the README quotes (perfect channel, seed 0).
    assert (a["min"], a["mean"], a["max"]) == (4, 11, 18)
    assert rn["greedy"]["risk"] == 20
    report = (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    assert "A*, all 24 move orders" in report and "Risk-neutral control" in report
    assert "What this map does not show" in report


def test_the_pool_note_reads_the_held_out_ids_not_the_description() -> None:
    from eirl.demo import pool_seen_note

    metrics = {"holdout": {"recordings": [1, 2, 3]}, "trained_on": "all recordings except fold 0"}
    assert "unseen by it" in pool_seen_note(metrics, np.array([1, 1, 2, 3]), metrics["trained_on"])
    assert "not unseen" not in pool_seen_note(metrics, np.array([1, 2]), metrics["trained_on"])
    note = pool_seen_note(metrics, np.array([1, 4, 4]), metrics["trained_on"])
    assert note.startswith("2 of 3 pool windows") and "not unseen" in note
    assert "not unseen" in pool_seen_note({}, np.array([5]), "all recordings")
