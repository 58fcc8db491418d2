"""The README's numbers about ``eirl demo`` come from something that runs:
``scripts/readme_numbers.py`` re-run here gives the committed ``docs/readme_numbers.json``
exactly, and every README sentence that quotes it says what the file says.

When the demo changes, run ``python scripts/readme_numbers.py`` and commit the file; then a
failure here prints the sentence the README should say and the README sentence closest to it.
The sentences are below (:data:`CLAIMS`), each built from the file."""

from __future__ import annotations

import difflib
import importlib.util
import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent
FILE = ROOT / "docs" / "readme_numbers.json"
WORDS = {0: "none", 1: "only one", 2: "two", 3: "three"}


def numbers() -> dict[str, Any]:
    return json.loads(FILE.read_text(encoding="utf-8"))


def script() -> Any:
    spec = importlib.util.spec_from_file_location("readme_numbers", ROOT / "scripts" / "readme_numbers.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def pct(x: float) -> str:
    return f"{100 * x:.1f}"


def one(values: list[Any], what: str) -> Any:
    """The single value a sentence states for several runs (a sentence cannot state two)."""
    if len(set(values)) != 1:
        raise AssertionError(f"the README states one {what} for several runs, but the runs give {values}")
    return values[0]


def headline(d: dict[str, Any]) -> str:
    runs = [d["runs"][f"seed{s}_votes{v}"] for s in (0, 1, 2) for v in (5, 1)]
    g = {k: [r["greedy"][k] for r in runs] for k in ("experts", "eirl_lam0", "eirl_lam0.5", "q_learning", "astar")}
    for k, rows in g.items():
        assert all(row["reached_goal"] for row in rows), k
    steps = one([row["steps"] for k in ("experts", "eirl_lam0", "eirl_lam0.5") for row in g[k]], "path length")
    risk = one([row["risk"] for k in ("experts", "eirl_lam0", "eirl_lam0.5") for row in g[k]], "EIRL risk")
    q = one([row["risk"] for row in g["q_learning"]], "shaped Q-learning risk")
    a = one([row["risk"] for row in g["astar"]], "A* risk")
    return (
        f"For seeds 0–2, with five votes or one, EIRL (λ = 0 and 0.5) takes the experts' {steps}-step path of "
        f"risk {risk:g} against {q:g} for reward-shaped Q-learning and {a:g} for A*"
    )


def lam1(d: dict[str, Any]) -> str:
    runs = [d["runs"][f"seed{s}_votes{v}"] for s in (0, 1, 2) for v in (5, 1)]
    same = all(r["greedy"]["eirl_lam1"] == r["greedy"]["experts"] for r in runs)
    took = "takes it too" if same else "does not always take it"
    return (
        f"(λ = 1 {took}, but it follows the experts' own actions wherever they went, so it copies them by construction"
    )


def accuracy(d: dict[str, Any]) -> str:
    a = d["vote_accuracy"]
    modes = d["runs"]["seed0_votes5"]["expected_accuracy"]["by_vote_mode"]
    assert modes["consecutive"] == a["5"]["mean"], modes
    return (
        f"the exact per-command accuracy is {pct(a['1']['mean'])} % with one window, {pct(a['3']['mean'])} % with "
        f"three and {pct(a['5']['mean'])} % with five consecutive windows ({pct(modes['independent'])} % if the five "
        "were picked independently"
    )


def qualification(d: dict[str, Any]) -> str:
    r = [d["runs"][f"seed{s}_votes5"] for s in (0, 1, 2)]
    n = one([x["demonstrations"]["trajectories"] for x in r], "trajectory count")
    strict = one([x["qualified"]["strict"] for x in r], "strict count for seeds 0-2")
    assert all(x["qualified"]["rule"] == "relaxed: goal, no wind push, shortest observed" for x in r)
    pushed = ", ".join(str(x["demonstrations"]["wind_pushed"]) for x in r)
    experts = ", ".join(str(x["qualified"]["experts"]) for x in r)
    calm = ", ".join(str(x["demonstrations"]["reached_goal_unpushed"]) for x in r)
    return (
        f"with five votes, wind pushes {pushed} of the {n} trajectories of seeds 0, 1, 2 and "
        f"{WORDS.get(strict, strict)} qualifies strictly (goal, no push, shortest length), so the demo falls back to "
        f"the {experts} shortest of the {calm} goal-reaching, push-free ones and says so in its report"
    )


def context(d: dict[str, Any]) -> str:
    p = d["runs"]["perfect_seed0"]
    a = p["context"]["astar_orders"]
    return (
        f"A* alone gives risk {a['min']:g} to {a['max']:g} (mean {a['mean']:g}) over its 24 move orders, and the "
        f"risk-neutral control (the same pipeline with operators who do not mind risk) takes a path of risk "
        f"{p['greedy']['risk_neutral']['risk']:g} (perfect channel, seed 0"
    )


def demo_help(d: dict[str, Any]) -> str:
    a = d["vote_accuracy"]
    one_, five = a["1"]["per_action"], a["5"]["per_action"]
    return (
        f"with one window the shipped decoder executes the intended action {pct(a['1']['mean'])} % of the time "
        f"(per action {', '.join(pct(x) for x in one_)} %), with 5 consecutive windows {pct(a['5']['mean'])} % "
        f"({', '.join(pct(x) for x in five)} %; 3 windows: {pct(a['3']['mean'])} %, 7: {pct(a['7']['mean'])} %)"
    )


#: (where, the sentence built from the file): README.md, or the ``eirl demo --help`` text.
CLAIMS: dict[str, tuple[str, Callable[[dict[str, Any]], str]]] = {
    "vote accuracy": ("README.md", accuracy),
    "qualification counts": ("README.md", qualification),
    "headline risks": ("README.md", headline),
    "lambda 1 is no evidence": ("README.md", lam1),
    "map context": ("README.md", context),
    "demo help: vote accuracy": ("eirl demo --help", demo_help),
}


def text_of(where: str) -> str:
    if where == "README.md":
        text = (ROOT / "README.md").read_text(encoding="utf-8")
    else:
        from eirl import demo

        text = demo.__doc__ or ""
    return re.sub(r"\s+", " ", text)


def closest(text: str, want: str) -> str:
    """The stretch of ``text`` most like ``want``: for the failure message."""
    words, n = text.split(" "), len(want.split(" "))
    spans = [" ".join(words[i : i + n]) for i in range(0, max(1, len(words) - n + 1))]
    best = difflib.get_close_matches(want, spans, n=1, cutoff=0.0)
    return best[0] if best else ""


@pytest.mark.parametrize("name", CLAIMS)
def test_the_readme_says_what_the_file_says(name: str) -> None:
    where, build = CLAIMS[name]
    text = text_of(where)
    try:
        want = build(numbers())
    except (AssertionError, KeyError) as e:
        raise AssertionError(
            f"{where} ({name}): docs/readme_numbers.json no longer fits the sentence as written ({e!r}); rewrite "
            f"the sentence, and its template {build.__name__}() in tests/test_readme_numbers.py"
        ) from e
    assert want in text, (
        f"{where} ({name}) should say:\n  {want}\nThe closest it says:\n  {closest(text, want)}\n"
        "(the numbers are docs/readme_numbers.json's; regenerate it with python scripts/readme_numbers.py)"
    )


def test_the_script_gives_the_committed_file() -> None:
    """Every ``eirl demo`` run of the script again (about a minute): the same file, byte for byte."""
    mod = script()
    fresh = mod.dump(mod.generate(log=False))
    committed = FILE.read_text(encoding="utf-8")
    if fresh != committed:
        diff = "".join(
            difflib.unified_diff(committed.splitlines(True), fresh.splitlines(True), "committed", "fresh", n=1)
        )
        raise AssertionError(f"docs/readme_numbers.json is not what the script gives; regenerate it:\n{diff[:4000]}")


def test_the_file_covers_every_run_the_readme_quotes() -> None:
    d = numbers()
    assert d["generated_by"] == "python scripts/readme_numbers.py"
    for s in (0, 1, 2):
        for v in (5, 1):
            r = d["runs"][f"seed{s}_votes{v}"]
            assert r["votes"] == v and r["command"] == f"eirl demo --seed {s} --votes {v}"
    assert set(d["vote_accuracy"]) == {"1", "3", "5", "7"}
    assert d["runs"]["perfect_seed0"]["channel"] == "perfect"
    assert d["runs"]["confusion_seed0_votes5"]["channel"] == "confusion"
