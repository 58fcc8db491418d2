"""The trade-off benchmark (``eirl transfer --protocol tradeoff``): the default run reproduces the
README's paragraph, its headline survives relative noise of 1e-6 on w, the schema, the same bytes
for a seed and any thread count, and bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from eirl import tradeoff

ROOT = Path(__file__).resolve().parents[1]
SMALL = dict(
    operator_risk=[0.0, 0.3],
    misspecified=False,
    source_seeds=[0, 1],
    maps=["random:16:0.7:500-501"],
    episodes=2_000,
    paper_protocol=False,
    source_maps=2,
    trials=10,
)


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "eirl.cli", "transfer", *args], cwd=cwd, capture_output=True, text=True, timeout=900
    )


@pytest.fixture(scope="module")
def default() -> dict[str, Any]:
    """The default benchmark, run once (about a minute and a half on two cores)."""
    return tradeoff.run_benchmark(tradeoff.defaults())


@pytest.fixture(scope="module")
def small() -> dict[str, Any]:
    return tradeoff.run_benchmark(tradeoff.config(**SMALL))


def test_the_readme_paragraph_is_the_default_runs(default: dict[str, Any]) -> None:
    text = " ".join((ROOT / "README.md").read_text().split())
    want = tradeoff.readme_paragraph(default)
    assert want in text, f"the README's trade-off paragraph no longer matches the default run; it is now:\n{want}"


def test_the_default_run_meets_what_the_readme_says_it_meets(default: dict[str, Any]) -> None:
    t = {x["name"]: x for x in default["summary"]["targets"]}
    # The claims the README makes as met (a missed one is quoted as missed, never hidden).
    for name in ("regret", "epic", "goal", "risk_neutral_control"):
        assert t[name]["met"], t[name]
    # Missed and said so: no family tried on development maps costs a fixed guess 0.2.
    assert not t["discriminates"]["met"] and t["discriminates"]["value"] > 0.1
    # Every method is reported for every operator type and seed, failures by seed with a cause.
    s = default["settings"]
    assert len(default["runs"]) == len(s["operators"]) * len(s["source_seeds"]) * len(s["methods"])
    assert len(s["source_seeds"]) >= 10
    for r in default["summary"]["runs"]:
        for seed, why in r["failed_seeds"]:
            assert why and seed in s["source_seeds"]


def test_no_headline_rests_on_a_tie_below_solver_tolerance(default: dict[str, Any]) -> None:
    p = default["perturbation"]
    assert p["rel"] == 1e-6 and len(p["values"]) == 10
    fixed = default["settings"]["fixed_method"]
    # The headline's interval: the widest of the fixed method's per-type intervals over seeds.
    widths = [
        r["regret"]["interval"]["hi"] - r["regret"]["interval"]["lo"]
        for r in default["summary"]["runs"]
        if r["method"] == fixed and r["regret"]["interval"]["n"] > 1
    ]
    assert p["max_shift"] <= max(max(widths) / 2, 1e-9), (p, widths)


def test_the_oracle_is_the_ceiling_and_astar_the_reference(default: dict[str, Any]) -> None:
    for m in default["maps"]:
        b = m["baselines"]
        for op in default["settings"]["operators"]:
            name = op["name"]
            assert b[f"oracle:{name}"]["regret"][name] in (None, 0.0) or abs(b[f"oracle:{name}"]["regret"][name]) < 1e-9
            if name not in m["astar_optimal"]:
                assert abs(b["astar"]["regret"][name] - 1.0) < 1e-9
        assert {"astar", "shaped_vi", "shaped_q", "sign_only", "best_guess"} <= set(b)
        assert len(m["astar_orders_risk_per_cell"]) == 24


def test_schema_of_a_run(small: dict[str, Any]) -> None:
    assert set(small) == {"settings", "runs", "maps", "summary", "paper", "perturbation"}
    run = small["runs"][0]
    assert {"operator", "source_seed", "method", "learned", "features", "targets", "source_maps"} <= set(run)
    assert set(run["operator"]) >= {"risk_per_level", "temperature"}
    assert run["features"] == ["task", "risk"]
    assert len(run["learned"]["w"]) == 2
    for t in run["targets"]:
        assert set(t) >= {"map", "reached_goal", "path", "regret", "epic"}
        if t["reached_goal"]:
            assert t["path"][0] == 0
    assert {"runs", "baselines", "best_guess", "targets"} <= set(small["summary"])
    # Held out: no target is one of the source maps.
    sources = {s for r in small["runs"] for s in r["source_maps"]}
    assert not sources & {m["map"] for m in small["maps"]}


def test_the_same_seed_gives_the_same_bytes_on_any_thread_count(small: dict[str, Any]) -> None:
    cfg = json.dumps(tradeoff.config(**SMALL))
    one = tradeoff._eirl.tradeoff_run(cfg, 1)
    assert json.loads(one) == small
    assert tradeoff._eirl.tradeoff_run(cfg, 2) == one


def test_the_command_line_writes_results_and_a_report(tmp_path: Path) -> None:
    r = cli(
        "--protocol", "tradeoff", "--operator-risk", "0,0.3", "--source-seeds", "0-1", "--methods", "mce",
        "--maps", "random:12:0.7:500", "--episodes", "1000", "--no-paper", "--out", "t", cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    res = json.loads((tmp_path / "t" / "results.json").read_text())
    assert [o["risk_per_level"] for o in res["settings"]["operators"]] == [0.0, 0.3, 0.3]
    assert res["settings"]["source_seeds"] == [0, 1]
    assert "target regret" in r.stdout and (tmp_path / "t" / "report.md").exists()
    assert {"rho_hat.png", "regret.png"} <= {p.name for p in (tmp_path / "t").iterdir()}
    # The defaults of every trade-off option (no --methods, --operator-risk, --source-seeds).
    r = cli(
        "--protocol",
        "tradeoff",
        "--maps",
        "random:12:0.7:500",
        "--episodes",
        "500",
        "--no-paper",
        "--out",
        "d",
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "d" / "results.json").read_text())["settings"]
    assert d["methods"] == ["max-margin", "projection", "mce"] and d["source_seeds"] == list(range(10))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--operator-risk", "-1"], "--operator-risk"),
        (["--operator-risk", "x"], "--operator-risk"),
        (["--source-seeds", "5-3"], "--source-seeds"),
        (["--methods", "svm"], "--methods"),
    ],
)
def test_bad_options_are_one_line_errors(tmp_path: Path, args: list[str], message: str) -> None:
    r = cli("--protocol", "tradeoff", *args, "--out", "t", cwd=tmp_path)
    assert r.returncode != 0
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "t").exists()


def test_trade_off_options_need_the_protocol(tmp_path: Path) -> None:
    r = cli("--operator-risk", "0,1", "--out", "t", cwd=tmp_path)
    assert r.returncode != 0 and "--protocol tradeoff" in r.stderr


def test_a_target_that_is_a_source_map_is_refused(small: dict[str, Any]) -> None:
    first = small["runs"][0]["source_maps"][0]
    with pytest.raises(Exception, match="not held out"):
        tradeoff.run_benchmark(tradeoff.config(**{**SMALL, "maps": [first]}))


def test_the_process_executor_gives_the_same_bytes(small: dict[str, Any]) -> None:
    got = tradeoff.run_benchmark(tradeoff.config(**SMALL), jobs=2, executor="process")
    assert json.dumps(got, sort_keys=True) == json.dumps(small, sort_keys=True)


def test_runs_that_do_not_fit_the_settings_are_refused(small: dict[str, Any]) -> None:
    cfg = json.dumps(tradeoff.config(**SMALL))
    with pytest.raises(Exception, match="one run per"):
        tradeoff._eirl.tradeoff_finish(cfg, json.dumps(small["runs"][:-1]))


def test_a_mistyped_ray_address_is_a_prompt_one_line_error() -> None:
    import time

    from eirl.train.executors import check_reachable

    start = time.monotonic()
    with pytest.raises(ValueError, match="HOST:PORT"):
        check_reachable("bogus")
    with pytest.raises(ConnectionError, match="nothing answers"):
        check_reachable("127.0.0.1:1", timeout=5)
    assert time.monotonic() - start < 30


def test_explicit_source_maps_and_the_goal_only_expert_set() -> None:
    cfg = tradeoff.config(**{**SMALL, "train_maps": ["random:10:0.7:900-901"], "expert_set": "goal"})
    res = tradeoff.run_benchmark(cfg)
    for r in res["runs"]:
        assert r["source_maps"] == ["random:10:0.7:900", "random:10:0.7:901"]
        assert r["trajectories"] == r["reached_goal"]  # only the goal-reaching trials are kept
    mce = [r for r in res["runs"] if r["method"] == "mce" and r["operator"]["risk_per_level"] == 0.3]
    assert all(r["learned"]["rho_hat"] > 0 for r in mce)


def test_ctrl_c_stops_the_benchmark_promptly_and_writes_nothing(tmp_path: Path) -> None:
    import signal
    import time

    from helpers import sigint_default

    proc = subprocess.Popen(
        [sys.executable, "-m", "eirl.cli", "transfer", "--protocol", "tradeoff", "--out", "out"],
        cwd=tmp_path,
        preexec_fn=sigint_default,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stderr is not None
        assert "trade-off benchmark" in proc.stderr.readline()  # the learning has started
        time.sleep(1.0)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        waited = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert waited < 15, f"Ctrl-C took {waited:.1f} s"  # 2 s on an idle machine; CI's 2 cores may be busy
    assert [p.name for p in tmp_path.iterdir()] == []
