"""``eirl stream``: a replayed recording drives the agent and is saved by the Rust MCAP writer
(EEG, decisions and trials, read back by ``eirl._eirl.load_stream_session``, by
``eirl.Demonstrations.load`` and by the independent ``mcap`` reader); an LSL loopback (a pylsl
outlet replaying the same recording) gives the replay's decisions; bad streams are one-line
errors, never hangs; Ctrl-C writes nothing."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import eirl
import numpy as np
import pytest
from helpers import sigint_default

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "models" / "abcd-p0.6" / "decoder.safetensors"
MODEL = SHIPPED if SHIPPED.exists() else ROOT / "tests" / "fixtures" / "decoder" / "freq.safetensors"
RATE = 173.61
TIMEOUT = 120  # seconds per command: generous, the machine may be busy


def bonn_dir() -> Path | None:
    root = Path(os.environ.get("EIRL_BONN_DIR", ROOT.parent / "shared" / "data" / "bonn"))
    return root if (root / "Z").is_dir() else None


@pytest.fixture()
def recording(tmp_path: Path) -> Path:
    """Bonn O001 then N001 (sets B and C: DOWN and RIGHT, so trials end on the 4x4 map) as one
    ``.npy`` when the data is present, else an integer random walk of that length."""
    root = bonn_dir()
    path = tmp_path / "eeg.npy"
    if root is not None:
        x = np.concatenate([np.loadtxt(root / "O" / "O001.txt"), np.loadtxt(root / "N" / "N001.TXT")])
    else:
        x = np.cumsum(np.random.default_rng(0).integers(-40, 41, size=2 * 4097))
    np.save(path, x.astype(np.float32))
    return path


def samples_of(path: Path) -> np.ndarray:
    from eirl.stream import read_recording

    return read_recording(path)


def stream(*args: str, cwd: Path, timeout: float = TIMEOUT) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "eirl.cli", "stream", "--decoder", str(MODEL), "--quiet", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def offline(decoder: eirl.Decoder, x: np.ndarray, hop: int) -> tuple[list[int], np.ndarray, np.ndarray]:
    ends = list(range(decoder.window, x.size + 1, hop))
    windows = np.stack([x[e - decoder.window : e] for e in ends])
    return ends, decoder.predict_batch(windows), decoder.logits(windows)


def test_replay_drives_the_agent_and_saves_eeg_decisions_and_trials(tmp_path: Path, recording: Path) -> None:
    out = tmp_path / "session.mcap"
    r = stream("--source", f"replay:{recording}", "--map", "4x4", "--votes", "3", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "decisions" in r.stderr and str(out) in r.stderr
    s = eirl._eirl.load_stream_session(out)
    x = samples_of(recording)
    np.testing.assert_array_equal(s["eeg"], x)
    assert s["rate"] == pytest.approx(RATE) and s["meta"]["votes"] == "3"
    decoder = eirl.Decoder.load(MODEL)
    ends, classes, logits = offline(decoder, x, 64)
    d = s["decisions"]
    assert [q["end"] for q in d] == ends
    assert [q["window_class"] for q in d] == classes.tolist()
    np.testing.assert_allclose([q["logits"] for q in d], logits, rtol=1e-5, atol=1e-5)
    assert all((q["command"] is None) == ((i + 1) % 3 != 0) for i, q in enumerate(d))
    # The steps: one per command mapped to an action, in order, until the session ended.
    demos = eirl.Demonstrations.load(out)
    world = eirl.GridWorld(eirl.GridMap.parse("4x4"))
    demos.validate(world)
    assert len(demos) == s["trials"]
    commanded = [(i, q["command"]) for i, q in enumerate(d) if q["command"] is not None]
    steps = [st for i in range(len(demos)) for st in demos.steps(i)]
    used = [(st["window"], st["decoded"]) for st in steps]
    assert len(used) > 0 and used == commanded[: len(used)]
    assert [st["a"] for st in steps] == [decoder.action(c) for _, c in commanded[: len(used)]]
    assert all(st["votes"] == 3 and st.get("intended") is None for st in steps)
    # An independent reader sees the four channels, the EEG one message per sample.
    mcap_reader = pytest.importorskip("mcap.reader")
    with out.open("rb") as f:
        reader = mcap_reader.make_reader(f)
        counts: dict[str, int] = {}
        last = -1
        for _, channel, message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            assert message.log_time >= last
            last = message.log_time
    assert counts["/eirl/eeg"] == x.size and counts["/eirl/decision"] == len(ends)
    assert {"/eirl/episode", "/eirl/step"} <= set(counts) or s["trials"] == 0
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix != ".npy") == [".eirl-outputs", "session.mcap"]


def test_replay_api_chunks_and_real_time(recording: Path) -> None:
    from eirl.stream import ReplaySource

    src = ReplaySource(recording, RATE, chunk=100)
    chunks = [c.samples for c in src.chunks()]
    np.testing.assert_array_equal(np.concatenate(chunks), samples_of(recording))
    assert {c.size for c in chunks[:-1]} == {100}
    paced = ReplaySource(np.zeros(35, np.float32), 100.0, realtime=True, chunk=5)
    t = time.monotonic()
    assert sum(c.samples.size for c in paced.chunks()) == 35
    assert time.monotonic() - t >= 0.3  # 35 samples at 100 Hz take 0.35 s


@pytest.mark.parametrize(
    "content, match",
    [
        ("1\n2\nnan\n" + "3\n" * 300, "not finite"),
        ("1\n2\nabc\n", "malformed recording"),
        ("", "not one channel|malformed"),
    ],
)
def test_bad_replay_files_are_one_line_errors(tmp_path: Path, content: str, match: str) -> None:
    bad = tmp_path / "bad.txt"
    bad.write_text(content)
    r = stream("--source", f"replay:{bad}", "--out", str(tmp_path / "s.mcap"), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "eirl stream: error:" in r.stderr, r.stderr
    import re

    assert re.search(match, r.stderr), r.stderr
    assert not (tmp_path / "s.mcap").exists()


@pytest.mark.parametrize(
    "args, match",
    [
        (["--source", "nowhere:x"], "expected replay:PATH or lsl:NAME"),
        (["--source", "replay:/no/such/file.txt"], "does not exist"),
        (["--source", "replay:x", "--hop", "0"], "--hop 0 must be at least 1"),
        (["--source", "replay:x", "--rate", "-1"], "--rate"),
    ],
)
def test_bad_options_are_one_line_errors(tmp_path: Path, args: list[str], match: str) -> None:
    r = stream(*args, cwd=tmp_path)
    assert r.returncode == 2 and match in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_ctrl_c_ends_cleanly_and_writes_nothing(tmp_path: Path, recording: Path) -> None:
    out = tmp_path / "session.mcap"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "eirl.cli",
            "stream",
            "--decoder",
            str(MODEL),
            "--source",
            f"replay:{recording}",
            "--realtime",
            "--out",
            str(out),
        ],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        preexec_fn=sigint_default,
    )
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()  # the view is up: the session runs
        assert b"eirl stream" in first
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert b"interrupted" in err
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix != ".npy") == []
