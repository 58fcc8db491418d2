"""``eirl record``: drive the agent with the keyboard and save the session as demonstrations.

Keys: the arrow keys, ``h j k l`` (vi) or ``a s d w`` move left, down, right, up; ``r`` restarts
the trial in progress; ``q`` (or the end of input) quits. The map, the agent, the step count and
the last wind push are shown after every key. With ``--decoder MODEL`` every key goes through
the decoder channel: the intended action picks an EEG window of the class mapped to it, the
decoder classifies the window, and the decoded class's action is the one executed (the intended
action, window id and decoded class are kept on each step).

A trial ends at a goal, in a hole or at the step limit; the next one starts by itself until
``--trials`` are done. Finished trials are saved, atomically, as an MCAP demonstration set — the
format of :meth:`eirl.Demonstrations.save`, which ``eirl irl`` and ``eirl demo --demos`` read; a
trial interrupted by ``q`` or ``r`` is not kept, and Ctrl-C aborts the session without writing
anything. The terminal's mode is restored on every exit. When standard input is not a terminal,
keys are read from it byte by byte (escape sequences included), so sessions can be scripted.
"""

from __future__ import annotations

import argparse
import json
import os
import select
import struct
import sys
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

import eirl

#: Action numbers (as in Gymnasium's FrozenLake).
LEFT, DOWN, RIGHT, UP = 0, 1, 2, 3
#: Key bytes (after decoding escape sequences) → action.
KEYS: dict[str, int] = {
    "left": LEFT, "down": DOWN, "right": RIGHT, "up": UP,
    "h": LEFT, "j": DOWN, "k": UP, "l": RIGHT,
    "a": LEFT, "s": DOWN, "d": RIGHT, "w": UP,
}  # fmt: skip
#: Arrow escape sequences (normal and application cursor mode) → key name.
ARROWS = {b"A": "up", b"B": "down", b"C": "right", b"D": "left"}
ARROW_GLYPH = {LEFT: "←", DOWN: "↓", RIGHT: "→", UP: "↑"}
ACTION_LETTER = "LDRU"


class RecordError(ValueError):
    """Bad input to ``eirl record`` (an option value, a path, the EEG data)."""


# ---- keys ------------------------------------------------------------------------------------


def read_keys(fd: int, interactive: bool) -> Iterator[str]:
    """The keys read from file descriptor ``fd``: ``"up" "down" "left" "right"`` for the arrow
    escape sequences, otherwise the character itself (lower-cased). Ends at the end of input.

    ``interactive`` (a terminal) waits briefly after a lone escape byte so that the Esc key is
    not mistaken for the start of an arrow sequence.
    """

    def byte(wait: float | None) -> bytes:
        if wait is not None and interactive and not select.select([fd], [], [], wait)[0]:
            return b""
        return os.read(fd, 1)

    while True:
        b = byte(None)
        if not b:
            return
        if b != b"\x1b":
            yield b.decode("latin-1").lower()
            continue
        b2 = byte(0.05)
        if b2 not in (b"[", b"O"):
            if not b2:
                continue  # a lone Esc, or escape at the end of input: ignored
            yield b2.decode("latin-1").lower()
            continue
        b3 = byte(0.05)
        if b3 in ARROWS:
            yield ARROWS[b3]
        # any other escape sequence is ignored


# ---- the decoder channel -----------------------------------------------------------------------


def _bonn_windows(decoder: eirl.Decoder, root: Path, recordings: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Windows and labels of each decoder class from the Bonn folder ``root`` (the last
    ``recordings`` files of each class's set, 16 windows of 256 samples per file), without torch.
    """
    folders = {"A": "Z", "B": "O", "C": "N", "D": "F", "E": "S"}
    if not root.is_dir():
        raise RecordError(f"bonn folder {root} is not a directory")
    windows, labels = [], []
    for label, name in enumerate(decoder.class_names):
        letter = name[:1].upper()
        if letter not in folders or (len(name) > 1 and name[1] not in " ("):
            raise RecordError(f"decoder class {label} ({name!r}) names no Bonn set A-E")
        folder = folders[letter]
        for number in range(101 - recordings, 101):
            path = next(
                (p for p in (root / folder / f"{folder}{number:03d}{e}" for e in (".txt", ".TXT")) if p.is_file()),
                None,
            )
            if path is None:
                raise RecordError(f"missing bonn recording {root / folder / f'{folder}{number:03d}.txt'}")
            try:
                x = np.loadtxt(path, dtype=np.float32)
            except ValueError as e:
                raise RecordError(f"malformed bonn recording {path}: {e}") from None
            count = x.size // decoder.window
            if x.ndim != 1 or count == 0:
                raise RecordError(f"malformed bonn recording {path}: {x.size} samples")
            windows.append(x[: count * decoder.window].reshape(count, decoder.window))
            labels.extend([label] * count)
    return np.concatenate(windows), np.asarray(labels, dtype=np.int64)


@dataclass
class Channel:
    """Turns an intended action into ``(executed, window id, decoded class)``; the identity
    channel (``decoder`` None) returns ``(intended, None, None)``."""

    decoder: eirl.Decoder | None = None
    windows: np.ndarray | None = None
    labels: np.ndarray | None = None
    seed: int = 0
    #: EEG windows decoded per command (plurality class executed; see ``eirl.DecoderChannel``).
    votes: int = 1
    _send: Callable[[int], tuple[int, int, int]] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.decoder is None or self.windows is None or self.labels is None:
            return
        make = getattr(eirl, "DecoderChannel", None)
        if make is not None:  # the Rust channel of the pipeline
            self._send = make(self.decoder, self.windows, self.labels, seed=self.seed, votes=self.votes).send
            return
        if self.votes != 1:
            raise RecordError(f"--votes {self.votes} needs the Rust DecoderChannel (eirl._eirl)")
        decoder, windows, labels = self.decoder, self.windows, self.labels
        by_action: dict[int, np.ndarray] = {
            a: np.flatnonzero(np.isin(labels, [c for c in range(decoder.classes) if decoder.action(c) == a]))
            for a in range(4)
        }
        for a, pool in by_action.items():
            if pool.size == 0:
                raise RecordError(f"no EEG window of a class mapped to action {ACTION_LETTER[a]}")
        rng = np.random.default_rng(self.seed)

        def send(intended: int) -> tuple[int, int, int]:
            i = int(rng.choice(by_action[intended]))
            decoded = decoder.predict(windows[i])
            return decoder.action(decoded), i, decoded

        self._send = send

    def send(self, intended: int) -> tuple[int, int | None, int | None]:
        """The executed action, the EEG window id and the decoded class of one key press."""
        if self._send is None:
            return intended, None, None
        executed, window, decoded = self._send(intended)
        return int(executed), int(window), int(decoded)


# ---- the session -------------------------------------------------------------------------------


def intended_state(grid: eirl.GridMap, s: int, a: int) -> int:
    """The state a move ``a`` from ``s`` aims at (clipped at the border)."""
    r, c = grid.coords(s)
    dr, dc = {LEFT: (0, -1), DOWN: (1, 0), RIGHT: (0, 1), UP: (-1, 0)}[a]
    r = min(max(r + dr, 0), grid.rows - 1)
    c = min(max(c + dc, 0), grid.cols - 1)
    return r * grid.cols + c


def push_direction(grid: eirl.GridMap, aimed: int, landed: int) -> int | None:
    """The direction wind pushed the agent from ``aimed`` to ``landed`` (None if it did not)."""
    if aimed == landed:
        return None
    (r0, c0), (r1, c1) = grid.coords(aimed), grid.coords(landed)
    if r1 == r0:
        return RIGHT if c1 > c0 else LEFT
    return DOWN if r1 > r0 else UP


@dataclass
class Session:
    """The trials of one recording session and the one in progress."""

    world: eirl.GridWorld
    channel: Channel
    operator: str
    seed: int
    trials: int | None
    finished: list[tuple[dict[str, Any], list[dict[str, Any]]]] = field(default_factory=list)
    steps: list[dict[str, Any]] = field(default_factory=list)
    path: list[int] = field(default_factory=list)
    state: int = 0
    message: str = ""
    last_push: str = "none yet"
    #: The first words of the screen's title and its help line (``eirl stream`` sets its own).
    title: str = "eirl record"
    help_line: str = "arrows / hjkl / wasd move, r restarts the trial, q quits"

    def __post_init__(self) -> None:
        self.restart()

    @property
    def trial(self) -> int:
        """The number of the trial in progress (from 0)."""
        return len(self.finished)

    @property
    def done(self) -> bool:
        """Whether every requested trial is finished."""
        return self.trials is not None and len(self.finished) >= self.trials

    def restart(self) -> None:
        """Starts the current trial afresh (its steps so far are dropped)."""
        self.state, _ = self.world.reset(seed=self.seed + self.trial)
        self.steps, self.path, self.last_push = [], [self.state], "none yet"

    def press(self, key: str) -> bool:
        """Handles one key; returns False when the session should end."""
        if key in ("q", "\x04"):  # q or Ctrl-D
            return False
        if key == "r":
            self.restart()
            self.message = f"trial {self.trial + 1} restarted"
            return True
        if key not in KEYS:
            return True
        intended = KEYS[key]
        executed, window, decoded = self.channel.send(intended)
        return self.move(executed, intended=intended, window=window, decoded=decoded)

    def move(
        self, executed: int, intended: int | None = None, window: int | None = None, decoded: int | None = None
    ) -> bool:
        """Executes one action (the key's, or a streamed command's: ``window`` then names the
        decision); returns False when the session should end."""
        s = self.state
        s_next, _, terminated, truncated, _ = self.world.step(executed)
        push = push_direction(self.world.map, intended_state(self.world.map, s, executed), s_next)
        step: dict[str, Any] = {"s": s, "a": executed, "s_next": s_next, "wind_pushed": push is not None}
        if window is not None:
            if intended is not None:
                step["intended"] = intended
            step.update(window=window, decoded=decoded)
            if self.channel.votes > 1:
                step["votes"] = self.channel.votes
        self.steps.append(step)
        self.path.append(s_next)
        self.state = s_next
        self.last_push = "none" if push is None else f"{ARROW_GLYPH[push]} (step {len(self.steps)})"
        if window is not None and intended is not None:
            self.message = (
                f"intended {ARROW_GLYPH[intended]} -> window {window} -> decoded class {decoded} "
                f"-> executed {ARROW_GLYPH[executed]}"
            )
        elif window is not None:
            self.message = f"decision {window} -> class {decoded} -> executed {ARROW_GLYPH[executed]}"
        else:
            self.message = ""
        if terminated or truncated:
            tile = self.world.map.tile(s_next)
            outcome = "reached the goal" if tile == "G" else "fell into a hole" if tile == "H" else "ran out of steps"
            self.message = f"trial {self.trial + 1} {outcome} in {len(self.steps)} steps"
            meta = {"operator": self.operator, "trial": self.trial, "wind": self.world.wind,
                    "seed": self.seed + self.trial}  # fmt: skip
            self.finished.append((meta, self.steps))
            if self.done:
                self.steps = []
                return False
            self.restart()
        return True

    def frame(self, color: bool) -> str:
        """The screen: map with agent and path, step count, last wind push, help."""
        total = "" if self.trials is None else f"/{self.trials}"
        lines = [
            f"{self.title} - operator {self.operator}, trial {self.trial + 1}{total}, "
            f"wind {self.world.wind:g}, {len(self.finished)} trial(s) saved",
            "",
            self.world.map.render(path=self.path, agent=self.state, color=color).rstrip("\n"),
            "",
            f"step {len(self.steps)}   last wind push: {self.last_push}",
            self.message,
            self.help_line,
        ]
        return "\n".join(lines) + "\n"


# ---- saving ------------------------------------------------------------------------------------

_EPISODE_SCHEMA = (
    '{"title":"eirl.Episode","type":"object","properties":{"episode":{"type":"integer","minimum":0},'
    '"operator":{"type":"string"},"trial":{"type":"integer","minimum":0},"wind":{"type":"number"},'
    '"seed":{"type":"integer","minimum":0},"n_steps":{"type":"integer","minimum":0}},'
    '"required":["episode","operator","trial","wind","n_steps"]}'
)
_STEP_SCHEMA = (
    '{"title":"eirl.Step","type":"object","properties":{"episode":{"type":"integer","minimum":0},'
    '"t":{"type":"integer","minimum":0},"s":{"type":"integer","minimum":0},'
    '"a":{"type":"integer","minimum":0,"maximum":3},"s_next":{"type":"integer","minimum":0},'
    '"intended":{"type":"integer","minimum":0,"maximum":3},"window":{"type":"integer","minimum":0},'
    '"decoded":{"type":"integer","minimum":0},"votes":{"type":"integer","minimum":1},'
    '"wind_pushed":{"type":"boolean"}},'
    '"required":["episode","t","s","a","s_next","wind_pushed"]}'
)


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


def _string(text: str) -> bytes:
    raw = text.encode()
    return struct.pack("<I", len(raw)) + raw


def mcap_bytes(trials: list[tuple[dict[str, Any], list[dict[str, Any]]]]) -> bytes:
    """A plain (unchunked) MCAP file with the channels and JSON messages of
    :meth:`eirl.Demonstrations.save`, which :meth:`eirl.Demonstrations.load` reads."""
    out = [b"\x89MCAP0\r\n", _record(0x01, _string("") + _string("eirl record"))]
    for sid, (name, schema) in enumerate((("eirl.Episode", _EPISODE_SCHEMA), ("eirl.Step", _STEP_SCHEMA)), 1):
        out.append(_record(0x03, struct.pack("<H", sid) + _string(name) + _string("jsonschema") + _string(schema)))
    for cid, topic in enumerate(("/eirl/episode", "/eirl/step"), 1):
        body = struct.pack("<HH", cid, cid) + _string(topic) + _string("json") + struct.pack("<I", 0)
        out.append(_record(0x04, body))
    time, seq = 0, [0, 0]

    def message(channel: int, payload: dict[str, Any]) -> None:
        nonlocal time
        data = json.dumps(payload, separators=(",", ":")).encode()
        out.append(_record(0x05, struct.pack("<HIQQ", channel, seq[channel - 1], time, time) + data))
        seq[channel - 1] += 1
        time += 1

    for episode, (meta, steps) in enumerate(trials):
        message(1, {"episode": episode, **meta, "n_steps": len(steps)})
        for t, step in enumerate(steps):
            message(2, {"episode": episode, "t": t, **step})
    out.append(_record(0x0F, struct.pack("<I", 0)))
    out.append(_record(0x02, struct.pack("<QQI", 0, 0, 0)))
    out.append(b"\x89MCAP0\r\n")
    return b"".join(out)


def save(
    trials: list[tuple[dict[str, Any], list[dict[str, Any]]]], world: eirl.GridWorld, out: Path
) -> eirl.Demonstrations:
    """Validates the trials against ``world`` and writes them to ``out`` atomically with
    :meth:`eirl.Demonstrations.save`; returns the demonstration set."""
    with tempfile.TemporaryDirectory(prefix="eirl-record-") as tmp:
        staged = Path(tmp) / "session.mcap"
        staged.write_bytes(mcap_bytes(trials))
        demos = eirl.Demonstrations.load(staged)
    demos.validate(world)
    demos.save(out)
    return demos


# ---- the command -------------------------------------------------------------------------------


def add_parser(sub: Any) -> None:
    """Registers ``eirl record``."""
    p = sub.add_parser(
        "record",
        help="drive the agent with the keyboard and save the demonstrations as MCAP",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--map", default="8x8", help="8x8, 4x4, a file of S F H G rows, or random:SIZE:P:SEED")
    p.add_argument("--wind", type=float, default=0.0, help="wind probability per step (default 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of trial 0; trial i uses seed + i (default 0)")
    p.add_argument("--out", type=Path, default=Path("demos.mcap"), help="MCAP file to write (default demos.mcap)")
    p.add_argument("--decoder", type=Path, help="route every key through this decoder model (needs --bonn)")
    p.add_argument("--bonn", type=Path, help="Bonn EEG folder for --decoder (default: $EIRL_BONN_DIR)")
    p.add_argument("--votes", type=int, default=1,
                   help="with --decoder: EEG windows decoded per key, the plurality class executed (default 1)")  # fmt: skip
    p.add_argument("--operator", default="human", help="operator name stored with each trial (default human)")
    p.add_argument("--trials", type=int, help="stop after this many finished trials (default: until q)")
    p.set_defaults(func=run)


def _load_map(spec: str) -> eirl.GridMap:
    path = Path(spec)
    if path.is_file():
        return eirl.GridMap.parse(path.read_text())
    if not spec.startswith("random:") and spec not in ("4x4", "8x8") and ("/" in spec or "." in spec):
        raise RecordError(f"map file {spec} does not exist")
    return eirl.GridMap.parse(spec)


def _channel(args: argparse.Namespace) -> Channel:
    if args.votes < 1:
        raise RecordError(f"--votes {args.votes} must be at least 1")
    if args.decoder is None:
        if args.votes != 1:
            raise RecordError("--votes is only used with --decoder")
        if args.bonn is not None:
            raise RecordError("--bonn is only used with --decoder")
        return Channel()
    bonn = args.bonn or (Path(os.environ["EIRL_BONN_DIR"]) if os.environ.get("EIRL_BONN_DIR") else None)
    if bonn is None:
        raise RecordError("--decoder needs the Bonn EEG windows: give --bonn DIR or set EIRL_BONN_DIR")
    decoder = eirl.Decoder.load(args.decoder)
    windows, labels = _bonn_windows(decoder, bonn)
    return Channel(decoder, windows, labels, seed=args.seed, votes=args.votes)


def run(args: argparse.Namespace, stdin: TextIO | None = None, stdout: TextIO | None = None) -> int:
    """Runs ``eirl record``; returns the exit status (0 when a file was written)."""
    stdin = stdin or sys.stdin
    stdout = stdout or sys.stdout
    if args.trials is not None and args.trials < 1:
        raise RecordError(f"--trials {args.trials} must be at least 1")
    if not 0 <= args.seed < 2**63:
        raise RecordError(f"--seed {args.seed} must be in 0..2**63-1")
    if not args.operator.strip():
        raise RecordError("--operator must not be empty")
    out: Path = args.out
    if out.is_dir() or not out.parent.is_dir():
        raise RecordError(f"cannot write {out}: not a file in an existing folder")
    world = eirl.GridWorld(_load_map(args.map), wind=args.wind)
    session = Session(world, _channel(args), args.operator, args.seed, args.trials)

    interactive = stdin.isatty()
    screen = stdout.isatty()
    saved_mode = None
    if interactive:
        import termios
        import tty

        saved_mode = termios.tcgetattr(stdin.fileno())
        tty.setcbreak(stdin.fileno())
    try:
        stdout.write(("\x1b[H\x1b[2J" if screen else "") + session.frame(screen))
        stdout.flush()
        for key in read_keys(stdin.fileno(), interactive):
            going = session.press(key)
            if screen:
                stdout.write("\x1b[H\x1b[2J" + session.frame(True))
            elif key in KEYS or key in "qr":
                stdout.write(session.frame(False))
            stdout.flush()
            if not going:
                break
    finally:
        if saved_mode is not None:
            import termios

            termios.tcsetattr(stdin.fileno(), termios.TCSADRAIN, saved_mode)
    dropped = " (the trial in progress was not kept)" if session.steps else ""
    if not session.finished:
        print(f"eirl record: no trial was finished; nothing written{dropped}", file=sys.stderr)
        return 1
    demos = save(session.finished, world, out)
    print(f"eirl record: saved {len(demos)} trial(s) to {out}{dropped}", file=sys.stderr)
    return 0
