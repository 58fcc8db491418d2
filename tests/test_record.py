"""``eirl record``: scripted key presses through a pseudo-terminal and through a pipe, the MCAP
it saves (read back with ``eirl.Demonstrations.load``), and its bad options."""

from __future__ import annotations

import fcntl
import os
import select
import subprocess
import sys
import termios
import time
from pathlib import Path

import eirl
import pytest
from helpers import sigint_default

ROOT = Path(__file__).resolve().parent.parent
FIXTURE_MODEL = ROOT / "tests" / "fixtures" / "decoder" / "pruned.safetensors"
ARROW = {"L": b"\x1b[D", "D": b"\x1b[B", "R": b"\x1b[C", "U": b"\x1b[A"}
SAFE = "RRRRRRRDDDDDDD"  # the deterministic 8x8's shortest path of risk 4
needs_demonstrations = pytest.mark.skipif(
    not hasattr(eirl, "Demonstrations"), reason="eirl.Demonstrations is not built into this extension"
)


def bonn_dir() -> Path | None:
    root = Path(os.environ.get("EIRL_BONN_DIR", ROOT.parent / "shared" / "data" / "bonn"))
    return root if (root / "Z").is_dir() else None


def command(*args: str) -> list[str]:
    return [sys.executable, "-m", "eirl.cli", "record", *args]


def controlling_tty() -> None:
    """In the child: a new session whose controlling terminal is its standard input (the pty),
    so that Ctrl-C there raises SIGINT as in a real terminal (SIGINT at its default)."""
    sigint_default()
    os.setsid()
    fcntl.ioctl(0, termios.TIOCSCTTY, 0)


def drive_pty(args: list[str], keys: list[bytes], cwd: Path, timeout: float = 60.0) -> tuple[int, str, str]:
    """Runs ``eirl record`` on a pseudo-terminal, sends ``keys`` once its first screen is up,
    and returns (exit status, everything it drew, stderr). Checks that the terminal's mode
    after the run is the mode before it."""
    master, slave = os.openpty()
    proc: subprocess.Popen[bytes] | None = None
    err = ""
    try:  # every descriptor is closed and the child reaped, whatever happens
        before = termios.tcgetattr(slave)
        proc = subprocess.Popen(
            command(*args), stdin=slave, stdout=slave, stderr=subprocess.PIPE, cwd=cwd, preexec_fn=controlling_tty
        )
        screen = bytearray()
        deadline = time.monotonic() + timeout
        pending = list(keys)
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.05)
            if ready:
                try:
                    chunk = os.read(master, 65536)
                except OSError:  # the child closed the terminal
                    chunk = b""
                screen += chunk
            elif proc.poll() is not None:
                break
            # keys go only once the first screen is drawn (the terminal is in cbreak mode then)
            if pending and b"q quits" in screen:
                os.write(master, pending.pop(0))
        # The whole deadline again for the exit (a busy machine is slow, never a reason to fail).
        rc = proc.wait(timeout=timeout)
        after = termios.tcgetattr(slave)
    finally:
        if proc is not None:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            assert proc.stderr is not None
            err = proc.stderr.read().decode()
            proc.stderr.close()
        os.close(slave)
        os.close(master)
    assert after == before, "eirl record left the terminal in another mode"
    return rc, screen.decode("utf-8", "replace"), err


def drive_pipe(args: list[str], keys: bytes, cwd: Path) -> subprocess.CompletedProcess[str]:
    """Runs ``eirl record`` with ``keys`` on a pipe as standard input."""
    return subprocess.run(
        command(*args), input=keys.decode("latin-1"), capture_output=True, text=True, cwd=cwd, timeout=60
    )


@needs_demonstrations
def test_pty_session_reaches_the_goal_and_saves_it(tmp_path: Path) -> None:
    out = tmp_path / "demos.mcap"
    keys = [ARROW[c] for c in SAFE] + [b"q"]
    rc, screen, err = drive_pty(["--out", str(out), "--operator", "ana", "--trials", "3"], keys, tmp_path)
    assert rc == 0, err
    assert "saved 1 trial(s)" in err
    assert "reached the goal in 14 steps" in screen
    assert "last wind push: none" in screen and "step 13 " in screen
    demos = eirl.Demonstrations.load(out)
    assert len(demos) == 1
    assert demos.action_string(0) == SAFE
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"))
    demos.validate(world)
    path = demos.states(0)
    assert path[0] == 0 and path[-1] == 63 and len(path) == 15
    assert eirl.path_risk(world.map, path) == 4.0  # the safe path, not A*'s (risk 18)
    meta = demos.metadata(0)
    assert (meta["operator"], meta["trial"], meta["wind"], meta["wind_pushed"]) == ("ana", 0, 0.0, False)
    written = {p.name for p in tmp_path.iterdir()} - {".eirl-outputs"}  # its registry (eirl.outputs)
    assert written == {"demos.mcap"}, "only the MCAP file is written"


@needs_demonstrations
def test_pty_restart_and_vi_keys_and_trial_limit(tmp_path: Path) -> None:
    out = tmp_path / "two.mcap"
    # a false start (restarted), the safe path with vi keys, then WASD into the hole at (2, 3)
    keys = [ARROW["D"], b"r"] + [b"l" if c == "R" else b"j" for c in SAFE] + [b"s", b"s", b"d", b"d", b"d"]
    rc, screen, err = drive_pty(["--out", str(out), "--trials", "2", "--seed", "5"], keys, tmp_path)
    assert rc == 0, err
    assert "restarted" in screen and "fell into a hole in 5 steps" in screen
    demos = eirl.Demonstrations.load(out)
    assert len(demos) == 2
    assert demos.action_string(0) == SAFE
    assert demos.action_string(1) == "DDRRR"
    assert demos.states(1) == [0, 8, 16, 17, 18, 19]
    assert [demos.metadata(i)["seed"] for i in range(2)] == [5, 6]
    assert [demos.metadata(i)["trial"] for i in range(2)] == [0, 1]


def test_ctrl_c_aborts_without_saving_and_restores_the_terminal(tmp_path: Path) -> None:
    out = tmp_path / "aborted.mcap"
    keys = [ARROW[c] for c in SAFE] + [b"\x03"]  # a finished trial, then Ctrl-C
    rc, screen, err = drive_pty(["--out", str(out), "--trials", "2"], keys, tmp_path)
    assert rc == 130 and "interrupted" in err and "Traceback" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


@needs_demonstrations
def test_piped_keys_with_wind_are_valid_demonstrations(tmp_path: Path) -> None:
    out = tmp_path / "windy.mcap"
    # walk right and down until the goal or a hole, several trials, wind 0.3: every recorded step
    # must be a transition the windy model can produce, and pushes must be flagged
    keys = (b"\x1b[C\x1b[B" * 40) + b"q"
    r = drive_pipe(["--out", str(out), "--wind", "0.3", "--seed", "1", "--trials", "3"], keys, tmp_path)
    assert r.returncode == 0, r.stderr
    demos = eirl.Demonstrations.load(out)
    world = eirl.GridWorld(eirl.GridMap.builtin("8x8"), wind=0.3)
    demos.validate(world)
    assert 1 <= len(demos) <= 3
    for i in range(len(demos)):
        meta = demos.metadata(i)
        assert meta["wind"] == 0.3 and meta["operator"] == "human"
        assert world.map.tile(demos.states(i)[-1]) in "GH" or meta["n_steps"] == world.max_steps
        steps = demos.steps(i)
        assert meta["wind_pushed"] == any(st["wind_pushed"] for st in steps)
    assert "last wind push" in r.stdout


@needs_demonstrations
def test_quit_keeps_only_finished_trials(tmp_path: Path) -> None:
    out = tmp_path / "none.mcap"
    r = drive_pipe(["--out", str(out)], b"\x1b[C\x1b[Cq", tmp_path)
    assert r.returncode == 1
    assert "nothing written" in r.stderr and "not kept" in r.stderr
    assert not out.exists()
    # the end of input quits as q does
    r = drive_pipe(["--out", str(out), "--operator", "bo"], SAFE.replace("R", "d").replace("D", "s").encode(), tmp_path)
    assert r.returncode == 0, r.stderr
    assert eirl.Demonstrations.load(out).metadata(0)["operator"] == "bo"


@needs_demonstrations
@pytest.mark.parametrize("from_bonn", [False, True])
def test_decoder_channel_records_windows(tmp_path: Path, from_bonn: bool) -> None:
    """The shipped decoder on its held-out EEG: the pool shipped with eirl, or the same
    recordings read from the Bonn folder."""
    bonn = bonn_dir()
    if from_bonn and bonn is None:
        pytest.skip("the Bonn EEG data is not at EIRL_BONN_DIR or ../shared/data/bonn")
    out = tmp_path / "eeg.mcap"
    keys = ("\x1b[C" * 30).encode() + b"q"
    args = ["--out", str(out), "--decoder", "shipped", "--trials", "1"] + (["--bonn", str(bonn)] if from_bonn else [])
    r = drive_pipe(args, keys, tmp_path)
    assert r.returncode in (0, 1), r.stderr
    assert "decoded class" in r.stdout
    if r.returncode == 0:
        demos = eirl.Demonstrations.load(out)
        demos.validate(eirl.GridWorld(eirl.GridMap.builtin("8x8")))
        for st in demos.steps(0):
            assert st["intended"] == 2 and st["window"] is not None and st["decoded"] is not None


def test_read_keys_decodes_arrows_and_letters() -> None:
    from eirl.record import read_keys

    r, w = os.pipe()
    try:
        os.write(w, b"\x1b[A\x1bOBxH\x1b[Z\x1b")
        os.close(w)
        w = -1
        assert list(read_keys(r, interactive=False)) == ["up", "down", "x", "h"]
    finally:
        for fd in (r, w):
            if fd >= 0:
                os.close(fd)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--wind", "1.5"], "wind"),
        (["--wind", "much"], "invalid float value"),
        (["--map", "nonsense"], "unknown map character"),
        (["--map", "missing.txt"], "missing.txt"),
        (["--trials", "0"], "--trials 0"),
        (["--seed", "-1"], "--seed -1"),
        (["--out", "no/such/folder/x.mcap"], "no/such/folder"),
        (["--decoder", "model.safetensors"], "model.safetensors"),
        (["--decoder", str(FIXTURE_MODEL)], "no held-out recording ids"),
        (["--bonn", "."], "--decoder"),
    ],
)
def test_bad_options_give_one_line_errors(tmp_path: Path, args: list[str], message: str) -> None:
    env = {k: v for k, v in os.environ.items() if k != "EIRL_BONN_DIR"}
    r = subprocess.run(command(*args), input="q", capture_output=True, text=True, cwd=tmp_path, env=env, timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert "Traceback" not in r.stderr
    assert message in lines[-1]
    if not args[0] == "--wind" or args[1] != "much":  # argparse prints its usage line first
        assert len(lines) == 1, r.stderr
    assert list(tmp_path.iterdir()) == []


def test_corrupt_decoder_model_is_a_one_line_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"not a model")
    r = subprocess.run(
        command("--decoder", str(bad), "--bonn", str(tmp_path), "--out", str(tmp_path / "x.mcap")),
        input="q",
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=60,
    )
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.safetensors"]


def test_channel_routes_intended_actions_through_the_decoder() -> None:
    import numpy as np
    from eirl.record import Channel

    decoder = eirl.Decoder.load(FIXTURE_MODEL)
    rng = np.random.default_rng(0)
    windows = np.round(np.cumsum(rng.normal(0, 20, size=(40, decoder.window)), axis=1)).astype(np.float32)
    labels = np.arange(40) % decoder.classes
    channel = Channel(decoder, windows, labels, seed=3)
    for intended in [0, 1, 2, 3] * 5:
        executed, window, decoded = channel.send(intended)
        assert window is not None and decoded is not None
        assert decoder.action(int(labels[window])) == intended  # a window of the intended class
        assert decoded == decoder.predict(windows[window])
        assert executed == decoder.action(decoded)
    assert Channel().send(2) == (2, None, None)


@needs_demonstrations
def test_saved_session_is_a_zstd_mcap_file_that_the_mcap_package_reads(tmp_path: Path) -> None:
    reader = pytest.importorskip("mcap.reader")
    out = tmp_path / "s.mcap"
    r = drive_pipe(["--out", str(out), "--operator", "cy"], b"lllllllsssssss", tmp_path)
    assert r.returncode == 0, r.stderr
    with out.open("rb") as f:
        messages = list(reader.make_reader(f).iter_messages())
    topics = [channel.topic for _, channel, _ in messages]
    assert topics == ["/eirl/episode"] + ["/eirl/step"] * 14
    with out.open("rb") as f:
        summary = reader.make_reader(f).get_summary()
    assert summary is not None and {c.compression for c in summary.chunk_indexes} == {"zstd"}
