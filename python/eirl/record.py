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
import os
import select
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

import eirl

from . import eeg, outputs

#: Action numbers (as in Gymnasium's FrozenLake).
LEFT, DOWN, RIGHT, UP = 0, 1, 2, 3
#: Key bytes (after decoding escape sequences) → action.
KEYS: dict[str, int] = {
    "left": LEFT,
    "down": DOWN,
    "right": RIGHT,
    "up": UP,
    "h": LEFT,
    "j": DOWN,
    "k": UP,
    "l": RIGHT,
    "a": LEFT,
    "s": DOWN,
    "d": RIGHT,
    "w": UP,
}
#: Arrow escape sequences (normal and application cursor mode) → key name.
ARROWS = {b"A": "up", b"B": "down", b"C": "right", b"D": "left"}
ARROW_GLYPH = {LEFT: "←", DOWN: "↓", RIGHT: "→", UP: "↑"}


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
        # The pipeline's Rust channel: the same draws as ``eirl demo``'s decoder channel.
        self._send = eirl.DecoderChannel(self.decoder, self.windows, self.labels, seed=self.seed, votes=self.votes).send

    def send(self, intended: int) -> tuple[int, int | None, int | None]:
        """The executed action, the EEG window id and the decoded class of one key press."""
        if self._send is None:
            return intended, None, None
        executed, window, decoded = self._send(intended)
        return int(executed), int(window), int(decoded)


# ---- the session -------------------------------------------------------------------------------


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
        s_next, _, terminated, truncated, info = self.world.step(executed)
        push = info["pushed"]  # the wind's push, as the world's move-then-push sampler drew it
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
            meta = {
                "operator": self.operator,
                "trial": self.trial,
                "wind": self.world.wind,
                "seed": self.seed + self.trial,
            }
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


def save(
    trials: list[tuple[dict[str, Any], list[dict[str, Any]]]], world: eirl.GridWorld, out: Path, force: bool = False
) -> eirl.Demonstrations:
    """Checks the trials against ``world`` (:meth:`eirl.Demonstrations.from_steps`) and writes them
    to ``out`` with :meth:`eirl.Demonstrations.save`, by the output policy
    (:func:`eirl.outputs.atomic_file`); returns the demonstration set."""
    demos = eirl.Demonstrations.from_steps(world, trials)
    with outputs.atomic_file(out, force) as tmp:
        demos.save(tmp)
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
    outputs.add_output(p, "--out", "file", default=Path("demos.mcap"), help="MCAP file to write (default demos.mcap)")
    p.add_argument(
        "--decoder",
        type=Path,
        help="route every key through this decoder model, on its held-out EEG ('shipped': the one shipped with eirl)",
    )
    p.add_argument(
        "--bonn",
        type=Path,
        help="read --decoder's held-out recordings from this Bonn folder (default: $EIRL_BONN_DIR, else the pool shipped with eirl)",
    )
    p.add_argument(
        "--votes",
        type=int,
        default=1,
        help="with --decoder: EEG windows decoded per key, the plurality class executed (default 1)",
    )
    p.add_argument("--operator", default="human", help="operator name stored with each trial (default human)")
    p.add_argument("--trials", type=int, help="stop after this many finished trials (default: until q)")
    p.set_defaults(func=run)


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
    path = eeg.shipped_decoder_path() if str(args.decoder) == "shipped" else args.decoder
    decoder = eirl.Decoder.load(path)
    try:
        # The decoder's held-out recordings: packaged with eirl for the shipped decoder, else
        # read from the Bonn folder.
        windows, labels, _ = eeg.load_pool(decoder, bonn).windows(decoder.window)
    except (eeg.PoolError, eeg.BonnError) as e:
        raise RecordError(f"--decoder {args.decoder}: {e}") from None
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
    world = eirl.GridWorld(eirl.GridMap.load(args.map), wind=args.wind)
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
    demos = save(session.finished, world, out, getattr(args, "force", False))
    print(f"eirl record: saved {len(demos)} trial(s) to {out}{dropped}", file=sys.stderr)
    return 0
