"""The Bonn epilepsy EEG dataset (Andrzejak et al., Phys. Rev. E 64, 061907, 2001; CC BY 4.0).

Folders ``Z O N F S`` hold sets A B C D E, 100 recordings each, one integer per line, 4097 lines.
Each recording gives 16 non-overlapping windows of 256 samples (the 4097th sample is dropped).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Set letter -> folder name.
SETS = {"A": "Z", "B": "O", "C": "N", "D": "F", "E": "S"}
#: Task -> the sets of its classes, class i being the i-th letter.
TASKS = {
    "A-E": "AE",
    "B-E": "BE",
    "C-E": "CE",
    "D-E": "DE",
    "ABCD": "ABCD",
    "ABCDE": "ABCDE",
}
#: Human-readable name of each set.
CLASS_NAMES = {
    "A": "A (healthy, eyes open)",
    "B": "B (healthy, eyes closed)",
    "C": "C (interictal, opposite hemisphere)",
    "D": "D (interictal, epileptogenic zone)",
    "E": "E (ictal)",
}
SAMPLES = 4097
WINDOW = 256
WINDOWS_PER_RECORDING = 16
RECORDINGS_PER_SET = 100


class BonnError(ValueError):
    """A missing or malformed Bonn file, or an unknown task."""


@dataclass(frozen=True)
class BonnTask:
    """The windows of one task.

    ``windows`` float32 (n, 256) raw integers, ``labels`` int64 (n,), ``recordings`` int64 (n,)
    (a global recording id: set index * 100 + file number - 1), ``class_names`` per class.
    """

    task: str
    windows: np.ndarray
    labels: np.ndarray
    recordings: np.ndarray
    class_names: list[str]


def _recording_path(root: Path, letter: str, number: int) -> Path:
    folder = SETS[letter]
    for ext in (".txt", ".TXT"):
        p = root / folder / f"{folder}{number:03d}{ext}"
        if p.is_file():
            return p
    raise BonnError(f"missing bonn recording {root / folder / f'{folder}{number:03d}.txt'}")


def load_recording(path: Path) -> np.ndarray:
    """One recording as float32 (16, 256): its first 4096 samples in windows."""
    try:
        text = path.read_text(encoding="ascii")
    except (OSError, UnicodeDecodeError) as e:
        raise BonnError(f"cannot read bonn file {path}: {e}") from e
    try:
        values = [int(line) for line in text.split()]
    except ValueError as e:
        raise BonnError(f"malformed bonn file {path}: {e}") from e
    if len(values) != SAMPLES:
        raise BonnError(f"bonn file {path} has {len(values)} samples, expected {SAMPLES}")
    x = np.asarray(values[: WINDOW * WINDOWS_PER_RECORDING], dtype=np.float32)
    return x.reshape(WINDOWS_PER_RECORDING, WINDOW)


def load_task(root: str | Path, task: str, recordings_per_set: int = RECORDINGS_PER_SET) -> BonnTask:
    """Loads a task (``A-E``, ``B-E``, ``C-E``, ``D-E``, ``ABCD``, ``ABCDE``) from ``root``.

    ``recordings_per_set`` < 100 loads a subset (the first files of each set), for smoke runs.
    """
    if task not in TASKS:
        raise BonnError(f"unknown bonn task {task!r}; expected one of {sorted(TASKS)}")
    if not 1 <= recordings_per_set <= RECORDINGS_PER_SET:
        raise BonnError(f"recordings_per_set {recordings_per_set} is outside 1..100")
    root = Path(root)
    if not root.is_dir():
        raise BonnError(f"bonn root {root} is not a directory")
    windows, labels, recs = [], [], []
    for label, letter in enumerate(TASKS[task]):
        set_index = "ABCDE".index(letter)
        for number in range(1, recordings_per_set + 1):
            w = load_recording(_recording_path(root, letter, number))
            windows.append(w)
            labels.append(np.full(WINDOWS_PER_RECORDING, label, dtype=np.int64))
            recs.append(np.full(WINDOWS_PER_RECORDING, set_index * 100 + number - 1, dtype=np.int64))
    return BonnTask(
        task=task,
        windows=np.concatenate(windows),
        labels=np.concatenate(labels),
        recordings=np.concatenate(recs),
        class_names=[CLASS_NAMES[c] for c in TASKS[task]],
    )
