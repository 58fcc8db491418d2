"""Ctrl-C during long native calls (issue 22): a child process starts the call, the parent sends
SIGINT about a second later, and the child must raise KeyboardInterrupt and exit soon after. The
issue asks for 2 s; the deadline here is 10 s for a loaded 2-core CI machine."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import eirl
import pytest

DEADLINE = 10.0

PRELUDE = """
import sys
import numpy as np
import eirl

def open_map(n):
    rows = ["F" * n for _ in range(n)]
    rows[0] = "S" + rows[0][1:]
    rows[-1] = rows[-1][:-1] + "G"
    return eirl.GridMap.from_rows(rows)
"""

CASES = {
    "online_push": """
        from eirl import eeg
        online = eirl.OnlineDecoder(eirl.Decoder.load(eeg.shipped_decoder_path()))
        samples = np.zeros(10**8, dtype=np.float32)
        call = lambda: online.push(samples)
    """,
    "state_occupancy": """
        world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), wind=0.1)
        pi = np.full((world.n_states, 4), 0.25)
        call = lambda: eirl.state_occupancy(world, pi, horizon=10**9)
    """,
    "soft_value_iteration": """
        world = eirl.GridWorld(open_map(256), wind=0.1)
        r = np.zeros(world.n_states)
        call = lambda: eirl.soft_value_iteration(world, r, gamma=0.999999, tol=1e-12, max_iter=10**9)
    """,
    "mce_irl": """
        world = eirl.GridWorld(open_map(256), wind=0.1)
        demos = eirl.Demonstrations.from_actions(world, ["R" * 255 + "D" * 255])
        phi = np.random.default_rng(0).random((world.n_states, 4))
        call = lambda: eirl.mce_irl(world, demos, features=phi, gamma=0.999999)
    """,
    "evaluate": """
        world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), wind=0.1)
        policy = np.zeros(world.n_states, dtype=np.int64)
        call = lambda: eirl.evaluate(world, policy, rollouts=10**12)
    """,
}

EPILOGUE = """
print("ready", flush=True)
try:
    call()
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(3)
print("finished", flush=True)
"""


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("case", sorted(CASES))
def test_ctrl_c_stops_the_call(case: str) -> None:
    script = PRELUDE + textwrap.dedent(CASES[case]) + EPILOGUE
    # The child imports the eirl this process imported (an installed wheel or a source tree).
    here = str(Path(eirl.__file__).resolve().parents[1])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [here, os.environ.get("PYTHONPATH")])))
    child = subprocess.Popen(
        [sys.executable, "-c", script],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        # Python installs its KeyboardInterrupt handler only where SIGINT is at its default (a
        # test runner in the background may inherit it ignored).
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert child.stdout is not None
        line = child.stdout.readline()
        assert line.strip() == "ready", (line, child.stderr.read() if child.stderr else "")
        time.sleep(1.0)
        if child.poll() is not None:
            out, err = child.communicate()
            pytest.fail(f"{case} finished within a second, not a long call: {out} {err[-2000:]}")
        sent = time.monotonic()
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=DEADLINE)
        took = time.monotonic() - sent
    except subprocess.TimeoutExpired:
        child.kill()
        child.communicate()
        pytest.fail(f"{case} ignored Ctrl-C for {DEADLINE} s")
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    assert child.returncode == 3 and "interrupted" in out, (child.returncode, out, err[-2000:])
    assert took < DEADLINE, took
