"""``eirl stream --source lsl:NAME`` on loopback: a pylsl outlet (in a thread of this process)
replays a recording and the decisions equal those of ``--source replay:``; a wrong sampling rate
or channel count, a NaN sample, a stream that stops, an outlet that closes and a name that
resolves to nothing are one-line errors within the timeout. Needs the ``stream`` extra (pylsl), which ``make test``
installs."""

from __future__ import annotations

import subprocess
import threading
import time
import uuid
from pathlib import Path

import eirl
import numpy as np
import pytest
from test_stream import RATE, TIMEOUT, recording, samples_of, stream  # noqa: F401 (fixture)

pylsl = pytest.importorskip("pylsl", reason="the stream extra (pylsl) is not installed: pip install 'eirl[stream]'")


class Outlet:
    """A pylsl outlet in a thread: waits for a consumer, pushes ``x`` in chunks, then keeps the
    stream open (silent) until closed, so the inlet sees exactly ``x`` (``linger=False``: the
    outlet is destroyed once ``x`` is pushed, as when the sender quits)."""

    def __init__(
        self,
        x: np.ndarray,
        rate: float = RATE,
        channels: int = 1,
        chunk: int = 32,
        pace: float = 0.0,
        linger: bool = True,
        name: str | None = None,
    ):
        self.name = name or f"eirl-test-{uuid.uuid4().hex[:12]}"
        info = pylsl.StreamInfo(self.name, "EEG", channels, rate, "float32", self.name)
        self.outlet = pylsl.StreamOutlet(info, chunk_size=chunk)
        self.x, self.channels, self.chunk, self.pace, self.linger = x, channels, chunk, pace, linger
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        if not self.outlet.wait_for_consumers(TIMEOUT):
            return
        time.sleep(0.2)  # let the inlet finish opening
        data = np.repeat(self.x[:, None], self.channels, axis=1).astype(np.float32)
        for at in range(0, len(data), self.chunk):
            if self.stop.is_set():
                return
            self.outlet.push_chunk(data[at : at + self.chunk].tolist())
            if self.pace:
                time.sleep(self.pace)
        if not self.linger:
            time.sleep(0.5)  # let the inlet take the samples, then quit
            self.outlet = None
            return
        self.stop.wait(TIMEOUT)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=10)
        self.outlet = None


def test_lsl_loopback_gives_the_replay_decisions(tmp_path: Path, recording: Path) -> None:
    x = samples_of(recording)
    replay = tmp_path / "replay.mcap"
    r = stream("--source", f"replay:{recording}", "--out", str(replay), "--votes", "2", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    outlet = Outlet(x, pace=32 / RATE / 4)  # four times real time
    try:
        live = tmp_path / "lsl.mcap"
        r = stream(
            "--source",
            f"lsl:{outlet.name}",
            "--max-samples",
            str(x.size),
            "--votes",
            "2",
            "--timeout",
            "30",
            "--out",
            str(live),
            cwd=tmp_path,
        )
    finally:
        outlet.close()
    assert r.returncode == 0, r.stderr
    assert "sample-to-decision latency" in r.stderr
    print(r.stderr)
    a, b = eirl._eirl.load_stream_session(replay), eirl._eirl.load_stream_session(live)
    np.testing.assert_array_equal(a["eeg"], b["eeg"])
    keys = ("index", "end", "window_class", "command")
    assert [[q[k] for k in keys] for q in a["decisions"]] == [[q[k] for k in keys] for q in b["decisions"]]
    lat = [q["latency_us"] for q in b["decisions"]]
    assert len(lat) == len(b["decisions"]) and all(0 <= v < 60e6 for v in lat)
    da, db = eirl.Demonstrations.load(replay), eirl.Demonstrations.load(live)
    assert [da.steps(i) for i in range(len(da))] == [db.steps(i) for i in range(len(db))]


@pytest.mark.parametrize(
    "rate, channels, extra, match",
    [
        (250.0, 1, [], "has sampling rate 250 Hz; the decoder reads 173.61 Hz"),
        (RATE, 2, [], "has 2 channels; pick one with --channel 0..1"),
        (RATE, 2, ["--channel", "5"], "--channel 5 is outside 0..1"),
    ],
)
def test_lsl_wrong_rate_or_channels_is_one_line_error(
    tmp_path: Path, rate: float, channels: int, extra: list[str], match: str
) -> None:
    outlet = Outlet(np.zeros(10, np.float32), rate=rate, channels=channels)
    try:
        r = stream("--source", f"lsl:{outlet.name}", "--timeout", "30", *extra, cwd=tmp_path)
    finally:
        outlet.close()
    assert r.returncode == 2 and match in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr  # liblsl's INFO log is dropped


def test_lsl_two_channels_with_channel_decodes_that_channel(tmp_path: Path, recording: Path) -> None:
    x = samples_of(recording)[:1000]
    outlet = Outlet(x, channels=2)
    try:
        r = stream(
            "--source",
            f"lsl:{outlet.name}",
            "--channel",
            "1",
            "--max-samples",
            "1000",
            "--timeout",
            "30",
            "--out",
            str(tmp_path / "s.mcap"),
            cwd=tmp_path,
        )
    finally:
        outlet.close()
    assert r.returncode == 0, r.stderr
    np.testing.assert_array_equal(eirl._eirl.load_stream_session(tmp_path / "s.mcap")["eeg"], x)


def stream_from(outlet: Outlet, tmp_path: Path, timeout: str) -> subprocess.CompletedProcess[str]:
    """``eirl stream`` from ``outlet`` into ``tmp_path/s.mcap``; the outlet is closed after."""
    try:
        return stream(
            "--source", f"lsl:{outlet.name}", "--timeout", timeout, "--out", str(tmp_path / "s.mcap"), cwd=tmp_path
        )
    finally:
        outlet.close()


def test_lsl_stream_that_stops_is_a_timeout_error(tmp_path: Path, recording: Path) -> None:
    outlet = Outlet(samples_of(recording)[:300])
    t = time.monotonic()
    r = stream_from(outlet, tmp_path, "2")
    assert r.returncode == 2 and "stopped: no sample for 2 s" in r.stderr, r.stderr
    assert time.monotonic() - t < TIMEOUT
    assert not (tmp_path / "s.mcap").exists()


def test_lsl_outlet_that_closes_is_a_lost_stream_error(tmp_path: Path, recording: Path) -> None:
    r = stream_from(Outlet(samples_of(recording)[:300], linger=False), tmp_path, "30")
    # Reported when the connection breaks (not as 30 s without samples, the other message).
    assert r.returncode == 2 and "was lost (its outlet closed)" in r.stderr, r.stderr
    assert not (tmp_path / "s.mcap").exists()


def test_lsl_nan_sample_is_an_error(tmp_path: Path) -> None:
    x = np.zeros(400, np.float32)
    x[123] = np.nan
    r = stream_from(Outlet(x), tmp_path, "30")
    assert r.returncode == 2 and "stream sample 123 is not finite" in r.stderr, r.stderr
    assert not (tmp_path / "s.mcap").exists()


def test_lsl_name_that_resolves_to_nothing(tmp_path: Path) -> None:
    t = time.monotonic()
    r = stream("--source", f"lsl:eirl-nothing-{uuid.uuid4().hex[:8]}", "--timeout", "1", cwd=tmp_path)
    assert r.returncode == 2 and "no LSL stream named" in r.stderr and "within 1 s" in r.stderr, r.stderr
    assert time.monotonic() - t < TIMEOUT


@pytest.mark.parametrize("timeout", ["inf", "1e300"])
def test_lsl_an_infinite_timeout_waits_for_a_stream_that_appears_later(
    tmp_path: Path, recording: Path, timeout: str
) -> None:
    import sys

    from test_stream import MODEL

    x = samples_of(recording)[:2048]
    name = f"eirl-late-{uuid.uuid4().hex[:8]}"
    args = ["--source", f"lsl:{name}", "--timeout", timeout, "--max-samples", str(x.size), "--out", "late.mcap"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "eirl.cli", "stream", "--decoder", str(MODEL), "--quiet", *args],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    outlet = None
    try:
        time.sleep(3)  # the stream appears only now
        assert proc.poll() is None, proc.communicate()[1]
        outlet = Outlet(x, pace=32 / RATE / 4, name=name)
        _, err = proc.communicate(timeout=TIMEOUT)
    finally:
        if outlet is not None:
            outlet.close()
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    assert (tmp_path / "late.mcap").exists()
