"""Helpers shared by the test modules (imported as ``helpers``: pytest puts tests/ on the path)."""

from __future__ import annotations

import os
import signal
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def bonn_dir() -> Path | None:
    """The Bonn EEG folder: ``$EIRL_BONN_DIR``, else ``../shared/data/bonn`` beside the checkout."""
    root = Path(os.environ.get("EIRL_BONN_DIR", ROOT.parent / "shared" / "data" / "bonn"))
    return root if (root / "Z").is_dir() else None


def sigint_default() -> None:
    """A ``preexec_fn`` for a child that a test sends Ctrl-C (SIGINT): SIGINT at its default
    disposition, so the child sees KeyboardInterrupt even when the test runner was started with
    SIGINT ignored (``nohup``, a CI shell's background job), which a child would inherit."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
