"""``eirl stream``: drive the grid agent from EEG decoded as it arrives, and save the session.

The source is ``replay:PATH`` (a recording: a Bonn text file of one sample per line, or a 1-D
``.npy``; as fast as possible, or at its sampling rate with ``--realtime``) or ``lsl:NAME`` (a Lab
Streaming Layer stream of that name; needs the ``stream`` extra, ``pip install 'eirl[stream]'``).
The samples go through :class:`eirl.OnlineDecoder`: a decision every ``--hop`` samples on the last
window, a command every ``--votes`` decisions (their plurality class), and the command's class is
mapped to a grid action by the decoder's class map (``Decoder.action``; a class mapped to no
action moves nothing). The terminal shows the view of ``eirl record``.

The session ends when the source does (replay), after ``--trials`` finished trials, after
``--max-samples`` samples, or on Ctrl-C (exit 130, nothing written; so end an LSL session you
want to keep with ``--trials`` or ``--max-samples``). It is then saved, written
whole by the Rust MCAP writer (temporary file + rename): the raw EEG on ``/eirl/eeg`` (one message
per sample, log time = stream time), the decisions on ``/eirl/decision``, and the finished trials
on ``/eirl/episode`` and ``/eirl/step`` (each step's ``window`` is the decision that drove it), so
``eirl irl --demos`` reads the trials and Foxglove shows the trace beside the moves. For an LSL
source each decision also records the latency from its window's last sample (LSL timestamp) to
the decision; the command prints its distribution.

With ``--live`` the session is also served to Foxglove over WebSocket as it runs (the ``live``
extra, foxglove-sdk; see :mod:`eirl.live`).

Bad input is a one-line error, never a hang: a stream whose sampling rate is not ``--rate`` or
with more than one channel and no ``--channel``, a NaN or infinite sample, a stream that sends
nothing for ``--timeout`` seconds, an LSL name that resolves to no stream within ``--timeout``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import tempfile
import time
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

import eirl

from . import outputs, record

#: The sampling rate of the Bonn recordings, Hz (Andrzejak et al. 2001), which the shipped
#: decoder was trained on.
BONN_RATE = 173.61


class StreamError(ValueError):
    """Bad input to ``eirl stream``: a source, an option, the samples."""


@dataclass
class Chunk:
    """Samples of one channel as they arrived, with their source timestamps when the source has
    them (LSL's clock, corrected to this machine's)."""

    samples: np.ndarray
    stamps: np.ndarray | None = None


# ---- sources ---------------------------------------------------------------------------------


def read_recording(path: Path) -> np.ndarray:
    """One channel of samples from a Bonn text file (one number per line) or a 1-D ``.npy``."""
    if not path.is_file():
        raise StreamError(f"recording {path} does not exist")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty file: reported below, in one line
            x = np.load(path, allow_pickle=False) if path.suffix == ".npy" else np.loadtxt(path, dtype=np.float64)
    except (ValueError, OSError) as e:
        raise StreamError(f"malformed recording {path}: {e}") from None
    if x.ndim != 1 or x.size == 0 or x.dtype.kind not in "iuf":
        raise StreamError(f"recording {path} is not one channel of numbers (shape {x.shape}, dtype {x.dtype})")
    return x.astype(np.float32)


class ReplaySource:
    """Replays an array (or a recording file) in chunks of ``chunk`` samples, as fast as possible
    or paced at ``rate`` (``realtime``)."""

    def __init__(self, samples: np.ndarray | Path | str, rate: float, realtime: bool = False, chunk: int = 16):
        if chunk < 1:
            raise StreamError(f"chunk {chunk} must be at least 1")
        x = read_recording(Path(samples)) if isinstance(samples, (str, Path)) else np.asarray(samples)
        if x.ndim != 1:
            raise StreamError(f"replay samples must be one channel (a 1-D array), not shape {x.shape}")
        self.samples, self.rate, self.realtime, self.chunk = x, float(rate), realtime, chunk
        self.name = f"replay:{samples}" if isinstance(samples, (str, Path)) else "replay:<array>"

    def chunks(self) -> Iterator[Chunk]:
        """The chunks in order (sleeping between them at real time)."""
        start = time.monotonic()
        for at in range(0, self.samples.size, self.chunk):
            if self.realtime:
                due = start + (at + self.chunk) / self.rate
                time.sleep(max(0.0, due - time.monotonic()))
            yield Chunk(self.samples[at : at + self.chunk])

    def close(self) -> None:
        """Nothing to release."""


def _pylsl() -> Any:
    try:
        import pylsl
    except ImportError:
        raise StreamError("an lsl: source needs the stream extra: pip install 'eirl[stream]' (pylsl)") from None
    return pylsl


@contextlib.contextmanager
def _liblsl_info_dropped() -> Iterator[None]:
    """Standard error (the descriptor: liblsl writes there from C) captured in an unnamed
    temporary file for the block; every line but liblsl's ``INFO|`` ones is written back after it,
    so that a one-line error stays one line."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with tempfile.TemporaryFile() as cap:
            os.dup2(cap.fileno(), 2)
            try:
                yield
            finally:
                os.dup2(saved, 2)
                cap.seek(0)
                for line in cap.read().decode("utf-8", "replace").splitlines():
                    if " INFO| " not in line:
                        print(line, file=sys.stderr)
    finally:
        os.close(saved)


class LslSource:
    """The samples of an LSL stream named ``name`` (one channel: the only one, or ``channel``).

    Resolving waits at most ``timeout`` seconds; so does each wait for data once connected.
    """

    def __init__(self, name: str, rate: float, timeout: float = 5.0, channel: int | None = None):
        if not name:
            raise StreamError("lsl: needs a stream name, e.g. lsl:EEG")
        if not timeout > 0:
            raise StreamError(f"--timeout {timeout} must be positive")
        pylsl = _pylsl()
        from pylsl.util import LostError
        from pylsl.util import TimeoutError as LslTimeoutError

        self.pylsl, self.name, self.timeout, self.lost = pylsl, f"lsl:{name}", timeout, LostError
        # liblsl gives up at once on an infinite (or huge) timeout: its own "forever" is 3.2e7 s.
        wait = min(timeout, float(getattr(pylsl, "FOREVER", 32_000_000.0)))
        with _liblsl_info_dropped():  # liblsl's first call logs "INFO| Loaded default config"
            found = pylsl.resolve_byprop("name", name, minimum=1, timeout=wait)
        if not found:
            raise StreamError(f"no LSL stream named {name!r} found within {timeout:g} s (is its outlet running?)")
        info = found[0]
        srate, count = info.nominal_srate(), info.channel_count()
        if srate <= 0 or not math.isclose(srate, rate, rel_tol=1e-6):
            raise StreamError(
                f"LSL stream {name!r} has sampling rate {srate:g} Hz; the decoder reads {rate:g} Hz "
                "(resample the stream, or pass --rate if the model was trained at that rate)"
            )
        if info.channel_format() == pylsl.cf_string:
            raise StreamError(f"LSL stream {name!r} carries strings, not samples")
        if channel is None and count != 1:
            raise StreamError(f"LSL stream {name!r} has {count} channels; pick one with --channel 0..{count - 1}")
        if channel is not None and not 0 <= channel < count:
            raise StreamError(f"--channel {channel} is outside 0..{count - 1} of LSL stream {name!r}")
        self.rate, self.channel = srate, channel or 0
        self.inlet = pylsl.StreamInlet(info, max_buflen=60, recover=False)
        try:
            self.inlet.open_stream(timeout=wait)
            self.offset = self.inlet.time_correction(timeout=wait)
        except LslTimeoutError:
            self.close()
            raise StreamError(f"LSL stream {name!r} did not open within {timeout:g} s") from None

    def chunks(self) -> Iterator[Chunk]:
        """The chunks as they arrive; a gap of ``timeout`` seconds without a sample is an error."""
        last = time.monotonic()
        while True:
            # pull_chunk with a timeout waits for a full chunk; so block on the first sample only
            # (up to 0.2 s, to check for a stall), then take what has arrived besides.
            try:
                first, stamp = self.inlet.pull_sample(timeout=min(0.2, self.timeout))
                if stamp is None:
                    if time.monotonic() - last > self.timeout:
                        raise StreamError(f"LSL stream {self.name[4:]!r} stopped: no sample for {self.timeout:g} s")
                    continue
                data, stamps = self.inlet.pull_chunk(timeout=0.0, max_samples=1023)
            except self.lost:
                raise StreamError(f"LSL stream {self.name[4:]!r} was lost (its outlet closed)") from None
            last = time.monotonic()
            x = np.asarray([first, *data], dtype=np.float64)[:, self.channel]
            yield Chunk(x.astype(np.float32), np.asarray([stamp, *stamps]) + self.offset)

    def close(self) -> None:
        """Closes the inlet."""
        inlet = getattr(self, "inlet", None)
        if inlet is not None:
            inlet.close_stream()
            self.inlet = None


def open_source(spec: str, rate: float, realtime: bool, timeout: float, channel: int | None) -> Any:
    """The source of ``--source``: ``replay:PATH`` or ``lsl:NAME``."""
    kind, _, rest = spec.partition(":")
    if kind == "replay" and rest:
        if channel not in (None, 0):
            raise StreamError("--channel is for lsl: sources; a replay recording has one channel")
        return ReplaySource(Path(rest), rate, realtime=realtime)
    if kind == "lsl":
        return LslSource(rest, rate, timeout=timeout, channel=channel)
    raise StreamError(f"--source {spec!r}: expected replay:PATH or lsl:NAME")


# ---- the session -----------------------------------------------------------------------------


@dataclass
class StreamResult:
    """What a streamed session produced."""

    session: record.Session
    eeg: np.ndarray
    decisions: list[dict[str, Any]]


def run_session(
    source: Any,
    online: eirl.OnlineDecoder,
    class_to_action: list[int | None],
    session: record.Session,
    out: TextIO | None = None,
    screen: bool = False,
    max_samples: int | None = None,
    live: Any = None,
) -> StreamResult:
    """Feeds the source's chunks to ``online`` and every command, mapped by ``class_to_action``
    (the decoder's), to ``session`` until the source ends, the session is done or ``max_samples``
    were read; draws the view on ``out`` and publishes to ``live`` (a :class:`eirl.live.LiveView`)."""
    eeg: list[np.ndarray] = []
    decisions: list[dict[str, Any]] = []
    seen = 0
    clock = source.pylsl.local_clock if isinstance(source, LslSource) else None

    def draw() -> None:
        if out is not None:
            out.write(("\x1b[H\x1b[2J" if screen else "") + session.frame(screen))
            out.flush()

    draw()
    if live is not None:
        live.grid(session, 0)
    going = True
    for chunk in source.chunks():
        x = chunk.samples
        if max_samples is not None:
            x = x[: max_samples - seen]
        start = seen
        try:
            made = online.push(x)
        except eirl.WindowError as e:
            raise StreamError(f"{source.name}: {e}") from None
        now = clock() if clock is not None else None
        eeg.append(x)
        seen += x.size
        if live is not None:
            live.eeg(x, start)
        for d in made:
            rec: dict[str, Any] = {
                "index": d.index,
                "end": d.end,
                "window_class": d.window_class,
                "logits": [float(v) for v in d.logits],
                "command": d.command,
                "decode_us": d.decode_time * 1e6,
            }
            if now is not None and chunk.stamps is not None:
                rec["latency_us"] = (now - float(chunk.stamps[d.end - 1 - start])) * 1e6
            decisions.append(rec)
            if live is not None:
                live.decision(rec)
            action = None if d.command is None else class_to_action[d.command]
            if going and action is not None:
                going = session.move(action, window=d.index, decoded=d.command)
                draw()
                if live is not None:
                    live.grid(session, d.end)
        if not going or (max_samples is not None and seen >= max_samples):
            break
    samples = np.concatenate(eeg) if eeg else np.zeros(0, np.float32)
    return StreamResult(session, samples, decisions)


def save(
    result: StreamResult,
    world: eirl.GridWorld,
    out: Path,
    rate: float,
    meta: dict[str, str],
    force: bool = False,
) -> None:
    """Writes the session with the Rust MCAP writer (validated), by the output policy
    (:func:`eirl.outputs.atomic_file`)."""
    trials = [{"meta": m, "steps": steps} for m, steps in result.session.finished]
    with outputs.atomic_file(out, force) as tmp:
        eirl._eirl.save_stream_session(
            tmp, world, json.dumps(trials), result.eeg, rate, json.dumps(result.decisions), meta
        )


def latency_summary(decisions: list[dict[str, Any]]) -> str | None:
    """p50 / p99 / max of the sample-to-decision latency, when the source timed its samples."""
    lat = np.array([d["latency_us"] for d in decisions if "latency_us" in d])
    if lat.size == 0:
        return None
    p50, p99 = np.percentile(lat, [50, 99])
    return (
        f"sample-to-decision latency over {lat.size} decisions: "
        f"p50 {p50:.0f} µs, p99 {p99:.0f} µs, max {lat.max():.0f} µs"
    )


# ---- the command -----------------------------------------------------------------------------


def add_parser(sub: Any) -> None:
    """Registers ``eirl stream``."""
    p = sub.add_parser(
        "stream",
        help="drive the agent from EEG decoded online (replay or LSL) and save the session as MCAP",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--source", required=True, help="replay:PATH (a recording) or lsl:NAME (an LSL stream)")
    p.add_argument("--decoder", type=Path, help="decoder model (default: $EIRL_DECODER or the shipped one)")
    p.add_argument("--hop", type=int, default=64, help="samples between decisions (default 64)")
    p.add_argument("--votes", type=int, default=1, help="decisions per command, plurality class (default 1)")
    p.add_argument(
        "--rate", type=float, default=BONN_RATE, help=f"sampling rate the decoder reads, Hz (default {BONN_RATE}, Bonn)"
    )
    p.add_argument(
        "--realtime", action="store_true", help="replay: pace the samples at --rate (default: as fast as possible)"
    )
    p.add_argument(
        "--timeout", type=float, default=5.0, help="lsl: seconds to resolve the stream and to wait for data (default 5)"
    )
    p.add_argument("--channel", type=int, help="lsl: the channel to decode of a multi-channel stream")
    p.add_argument("--max-samples", type=int, help="stop after this many samples")
    p.add_argument("--map", default="8x8", help="8x8, 4x4, a file of S F H G rows, or random:SIZE:P:SEED")
    p.add_argument("--wind", type=float, default=0.0, help="wind probability per step (default 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of trial 0; trial i uses seed + i (default 0)")
    p.add_argument("--trials", type=int, help="stop after this many finished trials")
    p.add_argument("--operator", default="stream", help="operator name stored with each trial (default stream)")
    outputs.add_output(
        p, "--out", "file", default=Path("session.mcap"), help="MCAP file to write (default session.mcap)"
    )
    p.add_argument("--quiet", action="store_true", help="draw no view (only the closing summary)")
    p.add_argument(
        "--live",
        action="store_true",
        help="also serve the session to Foxglove over WebSocket (the live extra, foxglove-sdk)",
    )
    p.add_argument("--live-host", default="127.0.0.1", help="--live: address to listen on (default 127.0.0.1)")
    p.add_argument("--live-port", type=int, default=8765, help="--live: port (default 8765; 0 picks a free one)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace, stdout: TextIO | None = None) -> int:
    """Runs ``eirl stream``; returns the exit status."""
    stdout = stdout or sys.stdout
    for name, value, low in (
        ("--hop", args.hop, 1),
        ("--votes", args.votes, 1),
        ("--trials", args.trials, 1),
        ("--max-samples", args.max_samples, 1),
    ):
        if value is not None and value < low:
            raise StreamError(f"{name} {value} must be at least {low}")
    if not (math.isfinite(args.rate) and args.rate > 0):
        raise StreamError(f"--rate {args.rate} must be a positive number of Hz")
    if not 0 <= args.seed < 2**63:
        raise StreamError(f"--seed {args.seed} must be in 0..2**63-1")
    out: Path = args.out
    if out.is_dir() or not out.parent.is_dir():
        raise StreamError(f"cannot write {out}: not a file in an existing folder")
    from .demo import find_decoder

    model = find_decoder(args.decoder)
    if model is None:
        raise StreamError("no decoder model found: pass --decoder MODEL (or set EIRL_DECODER)")
    decoder = eirl.Decoder.load(model)
    world = eirl.GridWorld(eirl.GridMap.load(args.map), wind=args.wind)
    online = eirl.OnlineDecoder(decoder, hop=args.hop, votes=args.votes)
    session = record.Session(
        world,
        record.Channel(votes=args.votes),
        args.operator,
        args.seed,
        args.trials,
        title="eirl stream",
        help_line=f"source {args.source}, Ctrl-C stops (nothing is saved then)",
    )
    live = None
    if args.live:
        from .live import LiveError, LiveView

        try:
            live = LiveView(args.rate, args.live_host, args.live_port)
        except LiveError as e:
            raise StreamError(str(e)) from None
        print(
            f"eirl stream: live view at {live.url} (Foxglove: Open connection, Foxglove WebSocket)",
            file=sys.stderr,
            flush=True,
        )
    try:
        source = open_source(args.source, args.rate, args.realtime, args.timeout, args.channel)
        try:
            view = None if args.quiet else stdout
            result = run_session(
                source, online, decoder.class_to_action, session, view, stdout.isatty(), args.max_samples, live
            )
        finally:
            source.close()
    finally:
        if live is not None:
            live.close()
    meta = {"source": args.source, "decoder": str(model), "hop": str(args.hop), "votes": str(args.votes)}
    save(result, world, out, args.rate, meta, getattr(args, "force", False))
    dropped = " (the trial in progress was not kept)" if session.steps else ""
    print(
        f"eirl stream: {result.eeg.size} samples, {len(result.decisions)} decisions, "
        f"{len(session.finished)} finished trial(s) saved to {out}{dropped}",
        file=sys.stderr,
    )
    summary = latency_summary(result.decisions)
    if summary:
        print(f"eirl stream: {summary}", file=sys.stderr)
    return 0
