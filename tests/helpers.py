"""Helpers shared by the test modules (imported as ``helpers``: pytest puts tests/ on the path)."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def bonn_dir() -> Path | None:
    """The Bonn EEG folder: ``$EIRL_BONN_DIR``, else ``../shared/data/bonn`` beside the checkout."""
    root = Path(os.environ.get("EIRL_BONN_DIR", ROOT.parent / "shared" / "data" / "bonn"))
    return root if (root / "Z").is_dir() else None
