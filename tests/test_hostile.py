"""Hostile input, by the classes of issue 15: each case runs in its own process, in its own empty
folder, under an address-space cap (``RLIMIT_AS``) and a timeout, so that a panic, an abort or a
hang is seen as such instead of taking the test runner down. Each case must end in the typed error
it names, a ``KeyboardInterrupt`` (exit 130 for the CLI) when it is interrupted, or the right
result, and leave nothing behind but the files it set up (or the outputs it is meant to write).

``python tests/test_hostile.py`` runs every case and prints the counts (tried, clean typed error,
right result, panics, aborts, hangs, wrong outcome, partial files); pytest runs each case as a test.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from helpers import sigint_default

ROOT = Path(__file__).resolve().parent.parent
FIXTURE_MODEL = ROOT / "tests" / "fixtures" / "decoder" / "pruned.safetensors"
#: The address-space cap of every case: far above what a right answer needs, far below what the
#: unchecked sizes of issue 15 asked for (10 GB to exabytes).
MEMORY_CAP = 3 << 30
#: Seconds a case may take (generous: the machine may be busy).
TIMEOUT = 90.0
#: Seconds between a case saying it started its long call and the Ctrl-C.
INTERRUPT_AFTER = 1.0

PRELUDE = """
import json, sys
import numpy as np
import eirl
def _report(d):
    sys.stdout.write("\\n@@RESULT " + json.dumps(d) + "\\n")
    sys.stdout.flush()
def started():
    sys.stdout.write("\\n@@STARTED\\n")
    sys.stdout.flush()
grid8 = eirl.GridMap.builtin("8x8")
world8 = eirl.GridWorld(grid8)
try:
{body}
    _report({{"outcome": "value", "value": repr(result)[:300]}})
except BaseException as e:
    _report({{"outcome": "raised", "type": type(e).__name__,
             "mro": [c.__name__ for c in type(e).__mro__], "msg": str(e)[:400]}})
"""


@dataclass
class Case:
    """One hostile input: Python code (assigning ``result``) or a CLI argv."""

    id: str
    cls: int
    code: str = ""
    argv: list[str] = field(default_factory=list)
    #: The exception class name (anywhere in the MRO) a Python case must raise; None: a value.
    raises: str | None = None
    #: A Python case's expected ``repr(result)`` (default "True": the code checks its result).
    value: str = "True"
    #: A CLI case's exit status, and needles its one error line must hold.
    rc: int = 2
    needles: tuple[str, ...] = ()
    #: Send Ctrl-C once the case has started (Python: it calls ``started()``; CLI: after a delay).
    interrupt: bool = False
    #: Files the case sets up (name → bytes, or a callable writing it), and files it may create.
    setup: dict[str, Any] = field(default_factory=dict)
    creates: tuple[str, ...] = ()
    env: dict[str, str] = field(default_factory=dict)


def _demos_bytes(rows: list[str] | None = None, actions: tuple[str, ...] = ("RRRRRRRDDDDDDD",)) -> bytes:
    import eirl

    grid = eirl.GridMap.builtin("8x8") if rows is None else eirl.GridMap.from_rows(rows)
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "d.mcap"
        eirl.Demonstrations.from_actions(eirl.GridWorld(grid), list(actions)).save(p)
        return p.read_bytes()


def DEMOS(path: Path) -> None:
    path.write_bytes(_demos_bytes())


def _mcap_bytes(trials: list[tuple[dict[str, object], list[dict[str, object]], int]]) -> bytes:
    """An MCAP file of ``(metadata, steps, n_steps)`` trials on the channels of
    :meth:`eirl.Demonstrations.save`, written with the independent ``mcap`` package: files that
    ``eirl`` itself refuses to write (steps the map cannot produce, counts that lie)."""
    import io

    from mcap.writer import Writer

    buf = io.BytesIO()
    writer = Writer(buf)
    writer.start()
    channel = {
        topic: writer.register_channel(topic, "json", writer.register_schema(name, "jsonschema", b"{}"))
        for topic, name in (("/eirl/episode", "eirl.Episode"), ("/eirl/step", "eirl.Step"))
    }
    time = 0
    for episode, (meta, steps, n_steps) in enumerate(trials):
        records = [("/eirl/episode", {"episode": episode, **meta, "n_steps": n_steps})]
        records += [("/eirl/step", {"episode": episode, "t": t, **st}) for t, st in enumerate(steps)]
        for topic, payload in records:
            writer.add_message(channel[topic], log_time=time, data=json.dumps(payload).encode(), publish_time=time)
            time += 1
    writer.finish()
    return buf.getvalue()


def _claims_2_40_steps() -> bytes:
    """A small MCAP file whose 2000 episode records each claim 2**40 steps (and hold none)."""
    meta = {"operator": "x", "trial": 0, "wind": 0.0}
    return _mcap_bytes([(meta, [], 2**40)] * 2000)


def _model_with_action(action: int) -> bytes:
    """The fixture decoder with class 3 mapped to ``action`` in its metadata."""
    raw = FIXTURE_MODEL.read_bytes()
    n = int.from_bytes(raw[:8], "little")
    header = json.loads(raw[8 : 8 + n])
    cfg = json.loads(header["__metadata__"]["config"])
    cfg["class_to_action"][3] = action
    header["__metadata__"]["config"] = json.dumps(cfg)
    text = json.dumps(header).encode()
    text += b" " * (-len(text) % 8)
    return len(text).to_bytes(8, "little") + text + raw[8 + n :]


def _sparse(size: int) -> Any:
    def make(path: Path) -> None:
        with open(path, "wb") as f:
            f.truncate(size)

    return make


CASES: list[Case] = [
    # ---- 2: Rust panics reaching Python -------------------------------------------------------
    Case("random-2**32", 2, "eirl.GridMap.random(2**32)", raises="TooLargeError"),
    Case("random-2**31", 2, "eirl.GridMap.random(2**31, 0.8, 0)", raises="TooLargeError"),
    Case("random-2**64", 2, "eirl.GridMap.random(2**64)", raises="OverflowError"),
    Case("parse-random-2**32", 2, 'eirl.GridMap.parse("random:4294967296:0.8:0")', raises="TooLargeError"),
    Case("operators-2**60", 2, "eirl.simulate_operators(world8, operators=2**60, trials=2)", raises="TooLargeError"),
    Case(
        "operators-trials-2**40",
        2,
        "eirl.simulate_operators(world8, operators=2**40, trials=2**40)",
        raises="TooLargeError",
    ),
    Case(
        "cli-map-random-2**32",
        2,
        argv=["plan", "--map", "random:4294967296:0.8:0", "--method", "astar"],
        needles=("over the limit",),
    ),
    # ---- 3: aborts on unchecked sizes ---------------------------------------------------------
    Case("one-hot-256", 3, "eirl.one_hot_features(eirl.GridMap.random(256, 0.8, 0))", raises="TooLargeError"),
    Case(
        "one-hot-64-ok",
        3,
        "f = eirl.one_hot_features(eirl.GridMap.random(64, 0.8, 0))\n"
        "result = f.shape == (4096, 4096) and bool(f.sum() == 4096)",
    ),
    Case("operators-10**9", 3, "eirl.simulate_operators(world8, operators=10**9)", raises="TooLargeError"),
    Case("wnfg-n-50000", 3, "eirl.wnfg(np.zeros(10**6, np.float32), n=50000)", raises="TooLargeError"),
    Case("parse-random-100000", 3, 'eirl.GridMap.parse("random:100000:0.8:1")', raises="TooLargeError"),
    Case("random-2049", 3, "eirl.GridMap.random(2049, 0.8, 0)", raises="TooLargeError"),
    Case(
        "from-rows-9M-cells",
        3,
        'eirl.GridMap.from_rows(["S" + "F" * 3000] + ["F" * 2999 + "G"] * 3000)',
        raises="TooLargeError",
    ),
    Case(
        "votes-4e9",
        3,
        "eirl.simulate_operators(world8, operators=1, trials=1, votes=4_000_000_000)",
        raises="TooLargeError",
    ),
    Case(
        "decoder-channel-votes-4e9",
        3,
        f"d = eirl.Decoder.load({str(FIXTURE_MODEL)!r})\n"
        "eirl.DecoderChannel(d, np.zeros((4, d.window), np.float32), np.arange(4), votes=4_000_000_000)",
        raises="TooLargeError",
    ),
    Case(
        "rollout-max-steps-10**12",
        3,
        "w = eirl.GridWorld(grid8, max_steps=10**12)\neirl.rollout(w, [0] * 64)",
        raises="TooLargeError",
    ),
    Case(
        "rollout-max-steps-10**12-reaches-goal",
        3,
        "w = eirl.GridWorld(grid8, max_steps=10**12)\n"
        "s, a, o = eirl.rollout(w, eirl.astar_policy(grid8))\nresult = (o, len(a)) == ('goal', 14)",
    ),
    Case(
        "shortest-paths-limit-10**9",
        3,
        'eirl.enumerate_shortest_paths(eirl.GridMap.parse("random:64:1.0:0"), limit=10**9)',
        raises="TooLargeError",
    ),
    Case("shortest-paths-8x8-ok", 3, "result = len(eirl.enumerate_shortest_paths(grid8, limit=10**9)) == 107"),
    Case(
        "mcap-claims-2**40-steps",
        3,
        'eirl.Demonstrations.load("claims.mcap")',
        raises="McapError",
        setup={"claims.mcap": lambda p: p.write_bytes(_claims_2_40_steps())},
    ),
    Case(
        "mcap-sparse-2GB",
        3,
        'eirl.Demonstrations.load("big.mcap")',
        raises="McapError",
        setup={"big.mcap": _sparse(2 << 30)},
    ),
    Case(
        "model-sparse-300MB",
        3,
        'eirl.Decoder.load("big.safetensors")',
        raises="TooLargeError",
        setup={"big.safetensors": _sparse(300 << 20)},
    ),
    Case("random-1024-ok", 3, "m = eirl.GridMap.random(1024, 0.8, 1)\nresult = m.n_states == 1 << 20"),
    # ---- 4: Ctrl-C in long native calls -------------------------------------------------------
    Case(
        "ctrl-c-q-learning",
        4,
        "started()\neirl.q_learning(world8, episodes=10**12)",
        raises="KeyboardInterrupt",
        interrupt=True,
    ),
    Case(
        "ctrl-c-evaluate-rollouts",
        4,
        "started()\neirl.evaluate(world8, eirl.astar_policy(grid8), rollouts=10**12)",
        raises="KeyboardInterrupt",
        interrupt=True,
    ),
    Case(
        "ctrl-c-exact-evaluate",
        4,
        "w = eirl.GridWorld(grid8, max_steps=10**12)\nstarted()\neirl.evaluate(w, [0] * 64)",
        raises="KeyboardInterrupt",
        interrupt=True,
    ),
    Case(
        "ctrl-c-rollout",
        4,
        "w = eirl.GridWorld(grid8, max_steps=10**12, is_slippery=True)\nstarted()\neirl.rollout(w, [0] * 64)",
        raises=("KeyboardInterrupt|TooLargeError"),
        interrupt=True,
    ),
    Case(
        "ctrl-c-apprenticeship",
        4,
        "d = eirl.Demonstrations.from_actions(world8, ['RRRRRRRDDDDDDD'])\nstarted()\n"
        "eirl.apprenticeship(world8, d, inner='q_learning', q_episodes=10**12)",
        raises="KeyboardInterrupt",
        interrupt=True,
    ),
    Case(
        "ctrl-c-value-iteration",
        4,
        "w = eirl.GridWorld(eirl.GridMap.random(128, 0.8, 7), is_slippery=True, wind=0.1)\nstarted()\n"
        "eirl.value_iteration(w, 1 - 1e-9, 1e-300, max_iter=10**12)",
        raises="KeyboardInterrupt",
        interrupt=True,
    ),
    Case(
        "ctrl-c-random-map",
        4,
        "started()\neirl.GridMap.random(2048, 0.3, 0)",
        raises="KeyboardInterrupt",
        interrupt=True,
    ),
    Case(
        "ctrl-c-cli-plan",
        4,
        argv=["plan", "--method", "shaped", "--episodes", str(10**12), "--out", "p.json"],
        rc=130,
        interrupt=True,
        needles=("interrupted",),
    ),
    Case(
        "ctrl-c-cli-evaluate",
        4,
        argv=["evaluate", "--method", "astar", "--rollouts", str(10**12), "--winds", "0.1", "--json", "e.json"],
        rc=130,
        interrupt=True,
        needles=("interrupted",),
    ),
    # ---- 5: the A* policy is linear -----------------------------------------------------------
    Case(
        "astar-policy-1024", 5, "p = eirl.astar_policy(eirl.GridMap.random(1024, 0.8, 1))\nresult = len(p) == 1 << 20"
    ),
    Case(
        "cli-evaluate-astar-1024",
        5,
        argv=["evaluate", "--map", "random:1024:0.8:1", "--method", "astar", "--winds", "0", "--rollouts", "100"],
        rc=0,
    ),
    # ---- 6: CLI validation before any output --------------------------------------------------
    *[
        Case(f"cli-{cmd}-seed-{seed}", 6, argv=[cmd, *extra, "--seed", seed], needles=("seed",))
        for cmd, extra in (("plan", ["--method", "astar"]), ("evaluate", ["--method", "astar"]), ("demo", []))
        for seed in ("-1", str(2**64), "1e3")
    ],
    Case("cli-record-seed-2**64", 6, argv=["record", "--seed", str(2**64)], needles=("seed",)),
    Case(
        "cli-weights-dict",
        6,
        argv=["plan", "--method", "eirl", "--weights", "w.json"],
        needles=("weights",),
        setup={"w.json": b'{"w": {"a": 1}}'},
    ),
    Case(
        "cli-weights-bools",
        6,
        argv=["plan", "--method", "eirl", "--weights", "w.json"],
        needles=("weights",),
        setup={"w.json": b'{"w": [true, false, 1, 2, 3, 4]}'},
    ),
    Case(
        "cli-weights-nested",
        6,
        argv=["plan", "--method", "eirl", "--weights", "w.json"],
        needles=("weights",),
        setup={"w.json": b'{"w": [[1], [2]]}'},
    ),
    Case(
        "cli-policy-big-ints",
        6,
        argv=["evaluate", "--policy", "p.json"],
        needles=("policy",),
        setup={"p.json": json.dumps({"policy": [2**70] * 64}).encode()},
    ),
    Case("cli-episodes-huge", 6, argv=["plan", "--method", "shaped", "--episodes", str(10**30)], needles=("episodes",)),
    Case("cli-rollouts-negative", 6, argv=["evaluate", "--method", "astar", "--rollouts", "-1"], needles=("rollouts",)),
    Case("cli-demo-votes-0", 6, argv=["demo", "--votes", "0"], needles=("votes",)),
    Case(
        "cli-irl-max-iter-0",
        6,
        argv=["irl", "d.mcap", "--max-iter", "0"],
        needles=("max-iter",),
        setup={"d.mcap": DEMOS},
    ),
    *[
        Case(f"cli-train-{name}", 6, argv=["train-decoder", *opt, "--out", "dec"], needles=needles)
        for name, opt, needles in (
            ("folds-0", ["--folds", "0"], ("folds",)),
            ("folds-1", ["--folds", "1"], ("folds",)),
            ("rates-1.5", ["--rates", "1.5"], ("rates",)),
            ("protocols-bogus", ["--protocols", "bogus"], ("protocols",)),
            ("n-0", ["--n", "0"], ("--n",)),
            ("export-rate-2", ["--export-rate", "2"], ("export-rate",)),
            ("holdout-9", ["--export-holdout-fold", "9"], ("holdout",)),
            ("no-data", ["--data", "nowhere"], ("nowhere",)),
        )
    ],
    Case(
        "cli-train-without-tqdm",
        6,
        argv=["train-decoder", "--out", "dec"],
        needles=("train", "tqdm"),
        env={"EIRL_HOSTILE_BLOCK": "tqdm"},
    ),
    Case(
        "cli-train-without-torch",
        6,
        argv=["train-decoder", "--out", "dec"],
        needles=("torch", "pip install 'eirl[train]'"),
        env={"EIRL_HOSTILE_BLOCK": "torch"},
    ),
    # ---- 1: output folders --------------------------------------------------------------------
    Case(
        "cli-irl-out-user-folder",
        1,
        argv=["irl", "d.mcap", "--all", "--out", "mydata"],
        needles=("--force",),
        setup={"d.mcap": DEMOS, "mydata/notes.txt": b"x\n"},
    ),
    Case(
        "cli-demo-out-user-folder",
        1,
        argv=["demo", "--channel", "perfect", "--out", "mydata"],
        needles=("--force",),
        setup={"mydata/notes.txt": b"x\n"},
    ),
    Case(
        "cli-irl-out-dot",
        1,
        argv=["irl", "d.mcap", "--all", "--out", ".", "--force"],
        needles=("current folder",),
        setup={"d.mcap": DEMOS},
    ),
    Case(
        "cli-irl-out-file",
        1,
        argv=["irl", "d.mcap", "--all", "--out", "f"],
        needles=("not a folder",),
        setup={"d.mcap": DEMOS, "f": b"mine"},
    ),
    Case(
        "cli-irl-out-new",
        1,
        argv=["irl", "d.mcap", "--all", "--out", "new"],
        rc=0,
        setup={"d.mcap": DEMOS},
        creates=("new",),
    ),
    Case(
        "cli-train-out-user-folder",
        1,
        argv=["train-decoder", "--out", "mydata"],
        needles=("--force",),
        setup={"mydata/notes.txt": b"x\n"},
    ),
    # ---- 7: concurrent saves ------------------------------------------------------------------
    Case(
        "four-threads-save-one-path",
        7,
        textwrap.dedent("""\
        import threading
        sets = [eirl.Demonstrations.from_actions(world8, ["R" * k + "RRRRRRRDDDDDDD"[k:]]) for k in range(4)]
        errors = []
        def save(d):
            try:
                for _ in range(25):
                    d.save("same.mcap")
            except BaseException as e:
                errors.append(e)
        ts = [threading.Thread(target=save, args=(d,)) for d in sets]
        [t.start() for t in ts]
        [t.join() for t in ts]
        back = eirl.Demonstrations.load("same.mcap")
        result = errors == [] and len(back) == 1
    """),
        creates=("same.mcap",),
    ),
    # ---- 8: validation on entry ---------------------------------------------------------------
    Case(
        "guide-other-map",
        8,
        "d = eirl.Demonstrations.from_actions(eirl.GridWorld(eirl.GridMap.builtin('4x4')), ['RRDDDR'])\n"
        "eirl.q_learning(eirl.GridWorld(eirl.GridMap.parse('random:8:1.0:0')), episodes=10, guide=d)",
        raises="DemonstrationError",
    ),
    Case(
        "guide-impossible-steps",
        8,
        'eirl.q_learning(world8, episodes=10, guide=eirl.Demonstrations.load("bad.mcap"))',
        raises="DemonstrationError",
        setup={"bad.mcap": lambda p: _write_impossible(p)},
    ),
    Case(
        "guide-ok",
        8,
        "d = eirl.Demonstrations.from_actions(world8, ['RRRRRRRDDDDDDD'])\n"
        "q = eirl.q_learning(world8, episodes=2000, guide=d, lam=1.0, seed=0, state_reward=[1.0] * 63 + [10.0])\n"
        "result = list(q.policy()[[0, 1, 2]]) == [2, 2, 2]",
    ),
    Case(
        "model-class-to-action-9",
        8,
        'eirl.Decoder.load("m.safetensors")',
        raises="ModelFileError",
        setup={"m.safetensors": lambda p: p.write_bytes(_model_with_action(9))},
    ),
    Case(
        "model-class-to-action-3-ok",
        8,
        'result = eirl.Decoder.load("m.safetensors").action(3) == 3',
        setup={"m.safetensors": lambda p: p.write_bytes(_model_with_action(3))},
    ),
    Case(
        "reward-1e308-state",
        8,
        "eirl.q_learning(world8, episodes=10, state_reward=[1e308] * 64)",
        raises="InvalidInputError",
    ),
    Case("reward-1e308-schedule", 8, "eirl.GridWorld(grid8, reward=(1e308, -1e308, 0.0))", raises="InvalidInputError"),
    Case(
        "reward-inf-vi", 8, "eirl.value_iteration(world8, state_reward=[float('inf')] * 64)", raises="InvalidInputError"
    ),
    Case(
        "reward-1e100-finite",
        8,
        "q = eirl.q_learning(world8, episodes=100, state_reward=[1e100] * 64)\nresult = bool(np.all(np.isfinite(q.q)))",
    ),
    # ---- the transfer benchmark (issue 9's bad input) ----------------------------------------------
    *[
        Case(f"cli-transfer-{name}", 6, argv=["transfer", *extra, "--out", "t"], needles=needles)
        for name, extra, needles in [
            ("spec-malformed", ["--maps", "random:16:0.8"], ("random:SIZE:P:SEED",)),
            ("spec-inverted", ["--maps", "random:16:0.8:9-3"], ("inverted",)),
            ("spec-huge", ["--maps", "random:100000:0.8:1"], ("outside",)),
            ("spec-2**64-seeds", ["--maps", f"random:8:0.8:0-{2**64}"], ("seed",)),
            ("spec-too-many", ["--maps", f"random:8:0.8:0-{10**9}"], ("at most",)),
            ("wind-1", ["--winds", "0,1"], ("below 1",)),
            ("wind-nan", ["--winds", "nan"], ("wind",)),
            ("seed-2**64", ["--seed", str(2**64)], ("seed",)),
            ("jobs-negative", ["--jobs", "-1"], ("jobs",)),
            (
                "train-overlap",
                ["--maps", "random:8:0.8:5", "--train-maps", "random:8:0.8:5", "--no-channels"],
                ("also a target map",),
            ),
            (
                "mce-pooled",
                [
                    "--maps",
                    "random:8:0.8:5",
                    "--method",
                    "mce",
                    "--train-maps",
                    "random:8:0.8:6",
                    "--no-channels",
                    "--episodes",
                    "100",
                    "--shaped-seeds",
                    "1",
                ],
                ("one map",),
            ),
        ]
    ],
    Case("transfer-spec-api", 6, 'eirl.transfer(["random:8:0.8:7-2"])', raises="InvalidInputError"),
    Case(
        "ctrl-c-cli-transfer",
        4,
        argv=["transfer", "--no-channels", "--quiet", "--out", "t"],
        rc=130,
        interrupt=True,
        needles=("interrupted",),
    ),
]


def _write_impossible(path: Path) -> None:
    """A demonstration set on the 8x8 whose one step jumps from the start to the goal."""
    meta = {"operator": "x", "trial": 0, "wind": 0.0}
    step = {"s": 0, "a": 2, "s_next": 63, "wind_pushed": False}
    path.write_bytes(_mcap_bytes([(meta, [step], 1)]))


CHILD_CLI = """
import os, sys
block = os.environ.get("EIRL_HOSTILE_BLOCK")
if block:
    sys.modules[block] = None  # as if the package were not installed
from eirl.cli import build_parser, main
if os.environ.get("EIRL_HOSTILE_STARTED"):
    build_parser()  # every subcommand module imported: what is left is main's own work
    sys.stdout.write("\\n@@STARTED\\n")
    sys.stdout.flush()
sys.exit(main(sys.argv[1:]))
"""


def _limits() -> None:
    sigint_default()  # the Ctrl-C cases: SIGINT at its default, whatever the runner had
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def _listing(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*")}


@dataclass
class Outcome:
    kind: str  # "error", "value", "panic", "abort", "hang", "wrong"
    partial: list[str]
    detail: str


def run_case(case: Case, workdir: Path) -> Outcome:
    """Runs ``case`` in ``workdir`` (empty) in a capped subprocess and classifies what happened."""
    for name, content in case.setup.items():
        p = workdir / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if callable(content):
            content(p)
        else:
            p.write_bytes(content)
    before = _listing(workdir)
    if case.argv:
        cmd = [sys.executable, "-c", CHILD_CLI, *case.argv]
    else:
        body = textwrap.indent(case.code, "    ")
        if "result" not in case.code:
            body += "\n    result = None"
        cmd = [sys.executable, "-c", PRELUDE.format(body=body)]
    env = dict(os.environ, PYTHONUNBUFFERED="1", RAYON_NUM_THREADS="2", **case.env)
    if case.interrupt and case.argv:
        env["EIRL_HOSTILE_STARTED"] = "1"
    proc = subprocess.Popen(
        cmd, cwd=workdir, stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=_limits, env=env
    )
    try:
        if case.interrupt:
            # Ctrl-C only once the child says it is about to start its long call (the CLI: once
            # its modules are imported), however long a busy machine takes to get there.
            assert proc.stdout is not None
            deadline = time.monotonic() + TIMEOUT
            line = b""
            while time.monotonic() < deadline and b"@@STARTED" not in line:
                line = proc.stdout.readline()
                if not line and proc.poll() is not None:
                    break
            time.sleep(INTERRUPT_AFTER)
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        try:
            out_b, err_b = proc.communicate(timeout=TIMEOUT)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            return Outcome("hang", [], f"no result in {TIMEOUT:g} s")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()
    out, err = out_b.decode("utf-8", "replace"), err_b.decode("utf-8", "replace")
    after = _listing(workdir)
    allowed = set(case.creates) | {p2 for c in case.creates for p2 in after if p2.startswith(c + "/")}
    partial = sorted(after - before - allowed)
    if proc.returncode < 0:
        return Outcome("abort", partial, f"killed by signal {-proc.returncode}: {err[-500:]}")
    if "PanicException" in out + err or "panicked at" in err:
        return Outcome("panic", partial, (out + err)[-800:])
    if case.argv:
        lines = [ln for ln in err.strip().splitlines() if not ln.startswith("[eirl demo")]
        if proc.returncode != case.rc:
            return Outcome("wrong", partial, f"exit {proc.returncode}, expected {case.rc}: {err[-800:]}")
        if "Traceback" in err:
            return Outcome("wrong", partial, f"a traceback: {err[-800:]}")
        if case.rc == 0:
            return Outcome("value", partial, out[-200:])
        if len(lines) != 1 or not lines[0].startswith("eirl"):
            return Outcome("wrong", partial, f"not one line: {err[-800:]}")
        missing = [n for n in case.needles if n.lower() not in lines[0].lower()]
        if missing:
            return Outcome("wrong", partial, f"{missing} not in {lines[0]!r}")
        return Outcome("error", partial, lines[0])
    results = [ln for ln in out.splitlines() if ln.startswith("@@RESULT ")]
    if not results:
        return Outcome("wrong", partial, f"no result (exit {proc.returncode}): {err[-800:]}")
    res = json.loads(results[-1][len("@@RESULT ") :])
    if res["outcome"] == "raised":
        wanted = (case.raises or "").split("|")
        if case.raises and any(w in res["mro"] for w in wanted):
            return Outcome("error", partial, f"{res['type']}: {res['msg']}")
        return Outcome("wrong", partial, f"raised {res['type']}: {res['msg']}")
    if case.raises is None and res["value"] == case.value:
        return Outcome("value", partial, res["value"])
    return Outcome("wrong", partial, f"value {res['value']}, expected {case.raises or case.value}")


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile_case(case: Case, tmp_path: Path) -> None:
    result = run_case(case, tmp_path)
    assert result.kind in ("error", "value"), f"class {case.cls} {case.id}: {result.kind}: {result.detail}"
    assert result.partial == [], f"{case.id} left {result.partial}"
    expected = "error" if (case.raises or (case.argv and case.rc != 0)) else "value"
    assert result.kind == expected, result.detail


def main() -> int:
    """Runs every case; prints one line per case and the counts."""
    counts = dict.fromkeys(("tried", "error", "value", "panic", "abort", "hang", "wrong", "partial"), 0)
    started = time.monotonic()
    for case in CASES:
        with tempfile.TemporaryDirectory(prefix="eirl-hostile-") as tmp:
            r = run_case(case, Path(tmp))
        counts["tried"] += 1
        counts[r.kind] += 1
        counts["partial"] += bool(r.partial)
        flag = "" if r.kind in ("error", "value") and not r.partial else "   <-- FAIL"
        print(f"[{case.cls}] {case.id:42} {r.kind:6} {r.detail[:110]!r}{flag}")
    print(
        f"\ntried {counts['tried']}, clean typed error {counts['error']}, right result {counts['value']}, "
        f"panics {counts['panic']}, aborts {counts['abort']}, hangs {counts['hang']}, "
        f"wrong outcome {counts['wrong']}, partial files {counts['partial']} "
        f"({time.monotonic() - started:.0f} s)"
    )
    bad = counts["panic"] + counts["abort"] + counts["hang"] + counts["wrong"] + counts["partial"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
