"""``eirl stream --live`` on loopback: a WebSocket client speaking Foxglove's protocol (the
``websockets`` package of the test extra) connects to the server the command starts, subscribes
to every advertised channel and receives EEG samples, decisions and grid states whose JSON
matches the session; then Ctrl-C ends the command (exit 130, nothing written). Needs the
``live`` extra (foxglove-sdk), which ``make test`` installs."""

from __future__ import annotations

import asyncio
import json
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import sigint_default
from test_stream import MODEL, RATE, TIMEOUT, recording, samples_of  # noqa: F401 (fixture)

pytest.importorskip("foxglove", reason="the live extra (foxglove-sdk) is not installed: pip install 'eirl[live]'")
websockets = pytest.importorskip("websockets", reason="the test extra's websockets is not installed")


async def receive(url: str, want: set[str], deadline: float) -> dict[str, list[tuple[int, dict]]]:
    got: dict[str, list[tuple[int, dict]]] = {}
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"]) as ws:
        topics: dict[int, str] = {}
        while time.monotonic() < deadline and not all(len(got.get(t, [])) >= 3 for t in want):
            m = await asyncio.wait_for(ws.recv(), max(0.1, deadline - time.monotonic()))
            if isinstance(m, str):
                j = json.loads(m)
                if j.get("op") == "advertise":
                    subs = []
                    for c in j["channels"]:
                        topics[c["id"]] = c["topic"]
                        subs.append({"id": c["id"], "channelId": c["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            elif m[0] == 1:  # message data: opcode, subscription id, log time, payload
                sub, log_time = struct.unpack_from("<IQ", m, 1)
                got.setdefault(topics[sub], []).append((log_time, json.loads(m[13:])))
    return got


def test_live_view_serves_eeg_decisions_and_grid(tmp_path: Path, recording: Path) -> None:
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
            "--live",
            "--live-port",
            "0",
            "--quiet",
            "--out",
            str(out),
        ],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_default,
    )
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()
        assert "live view at ws://127.0.0.1:" in line, line
        url = line.split("live view at ")[1].split()[0]
        want = {"/eirl/eeg", "/eirl/decision", "/eirl/grid"}
        got = asyncio.run(receive(url, want, time.monotonic() + TIMEOUT))
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert want <= set(got), sorted(got)
    x = samples_of(recording)
    for log_time, m in got["/eirl/eeg"]:
        assert m["value"] == pytest.approx(float(x[m["index"]]))
        assert log_time == round(m["index"] / RATE * 1e9)
    for log_time, m in got["/eirl/decision"]:
        assert m["end"] == 256 + 64 * m["index"] and log_time == round(m["end"] / RATE * 1e9)
        assert len(m["logits"]) == 4 and m["command"] == m["window_class"]
    for _, m in got["/eirl/grid"]:
        assert (m["rows"], m["cols"]) == (8, 8) and m["path"][-1] == m["agent"] and "eirl stream" in m["screen"]
    assert proc.returncode == 130, err
    assert not out.exists()


def test_live_port_taken_is_a_one_line_error(tmp_path: Path, recording: Path) -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "eirl.cli",
                "stream",
                "--decoder",
                str(MODEL),
                "--source",
                f"replay:{recording}",
                "--live",
                "--live-port",
                str(port),
                "--quiet",
            ],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=TIMEOUT,
        )
    assert r.returncode == 2 and "cannot serve the live view" in r.stderr, r.stderr
    assert r.stderr.count("\n") == 1, r.stderr
