"""EEG for the decoder: the Bonn dataset's reader, and the decoder and EEG pool shipped with EIRL.

The one home of EEG loading: the demo, ``eirl record --decoder``, the transfer benchmark and
training (:mod:`eirl.train`, which re-exports the reader) all read recordings through here.

The Bonn epilepsy EEG dataset (Andrzejak et al., Phys. Rev. E 64, 061907, 2001; CC BY 4.0):
folders ``Z O N F S`` hold sets A B C D E, 100 single-channel recordings each, one integer per
line, 4097 samples at 173.61 Hz. A recording's global id is ``set index · 100 + file number − 1``
(``A001`` is 0, ``E100`` is 499). Training cuts each recording into 16 non-overlapping windows of
256 samples (the 4097th sample is dropped).

The wheel ships the navigation decoder (task ``ABCD``, pruning 0.6; see the model card in the
repository's ``models/abcd-p0.6/``) and, as its default EEG, the 80 recordings that decoder never
trained on (fold 0 of its segment split, whose ids the model stores under
``metrics["holdout"]["recordings"]``), as int16 in ``eirl/data/`` with the dataset's attribution
beside them (``eirl/data/ATTRIBUTION.md``). :func:`load_pool` reads that pool, checked against the
ids the model stores, or reads the same recordings from a Bonn folder. The rest of the dataset is
fetched with :func:`eirl.datasets.bonn`.

>>> import eirl
>>> from eirl import eeg
>>> decoder = eirl.Decoder.load(eeg.shipped_decoder_path())
>>> pool = eeg.load_pool(decoder)
>>> pool.signals.shape, pool.source
((80, 4097), 'packaged')
>>> windows, labels, recordings = pool.windows()
>>> windows.shape
(1280, 256)
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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
#: Sampling rate of every Bonn recording, Hz.
SAMPLING_RATE = 173.61
#: The packaged files, inside the ``eirl`` package.
DATA_DIR = Path(__file__).resolve().parent / "data"
SHIPPED_DECODER = "abcd-p0.6.safetensors"
SHIPPED_POOL = "bonn-holdout-abcd-p0.6.npz"


class BonnError(ValueError):
    """A missing or malformed Bonn file, or an unknown task."""


class PoolError(ValueError):
    """An EEG pool that does not fit its decoder: no stored held-out ids, a packaged pool whose
    ids differ from the model's, or a class with no recording."""


@dataclass(frozen=True)
class BonnTask:
    """The windows of one task.

    ``windows`` float32 (n, 256) raw integers, ``labels`` int64 (n,), ``recordings`` int64 (n,)
    (the global recording id), ``class_names`` per class.
    """

    task: str
    windows: np.ndarray
    labels: np.ndarray
    recordings: np.ndarray
    class_names: list[str]


def recording_id(letter: str, number: int) -> int:
    """The global id of recording ``number`` (1–100) of set ``letter`` (A–E)."""
    return "ABCDE".index(letter) * 100 + number - 1


def recording_name(rid: int) -> tuple[str, int]:
    """The set letter and file number of global recording id ``rid`` (0–499)."""
    if not 0 <= rid < 5 * RECORDINGS_PER_SET:
        raise BonnError(f"recording id {rid} is outside 0..499")
    return "ABCDE"[rid // 100], rid % 100 + 1


def recording_path(root: Path, letter: str, number: int) -> Path:
    """The file of recording ``number`` of set ``letter`` under the Bonn folder ``root``."""
    folder = SETS[letter]
    for ext in (".txt", ".TXT"):
        p = root / folder / f"{folder}{number:03d}{ext}"
        if p.is_file():
            return p
    raise BonnError(
        f"missing bonn recording {root / folder / f'{folder}{number:03d}.txt'}: "
        "fetch the dataset with eirl.datasets.bonn() or give the folder that holds Z/ O/ N/ F/ S/"
    )


def read_recording(path: Path) -> np.ndarray:
    """One recording's 4097 samples as int16 (the values are 12-bit)."""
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
    x = np.asarray(values, dtype=np.int64)
    if np.abs(x).max(initial=0) > np.iinfo(np.int16).max:
        raise BonnError(f"bonn file {path} has a sample outside the int16 range")
    return x.astype(np.int16)


def load_recording(path: Path) -> np.ndarray:
    """One recording as float32 (16, 256): its first 4096 samples in windows."""
    x = read_recording(path)[: WINDOW * WINDOWS_PER_RECORDING].astype(np.float32)
    return x.reshape(WINDOWS_PER_RECORDING, WINDOW)


def _root(root: str | Path) -> Path:
    root = Path(root)
    if not root.is_dir():
        raise BonnError(f"bonn root {root} is not a directory")
    return root


def load_task(root: str | Path, task: str, recordings_per_set: int = RECORDINGS_PER_SET) -> BonnTask:
    """Loads a task (``A-E``, ``B-E``, ``C-E``, ``D-E``, ``ABCD``, ``ABCDE``) from ``root``.

    ``recordings_per_set`` < 100 loads a subset (the first files of each set), for smoke runs.
    """
    if task not in TASKS:
        raise BonnError(f"unknown bonn task {task!r}; expected one of {sorted(TASKS)}")
    if not 1 <= recordings_per_set <= RECORDINGS_PER_SET:
        raise BonnError(f"recordings_per_set {recordings_per_set} is outside 1..100")
    root = _root(root)
    windows, labels, recs = [], [], []
    for label, letter in enumerate(TASKS[task]):
        for number in range(1, recordings_per_set + 1):
            windows.append(load_recording(recording_path(root, letter, number)))
            labels.append(np.full(WINDOWS_PER_RECORDING, label, dtype=np.int64))
            recs.append(np.full(WINDOWS_PER_RECORDING, recording_id(letter, number), dtype=np.int64))
    return BonnTask(
        task=task,
        windows=np.concatenate(windows),
        labels=np.concatenate(labels),
        recordings=np.concatenate(recs),
        class_names=[CLASS_NAMES[c] for c in TASKS[task]],
    )


# ---- the shipped decoder and its EEG pool ------------------------------------------------------


def shipped_decoder_path() -> Path:
    """The decoder shipped in the wheel (task ``ABCD``, pruning 0.6)."""
    return DATA_DIR / SHIPPED_DECODER


def shipped_pool_path() -> Path:
    """The EEG pool shipped in the wheel: the shipped decoder's 80 held-out recordings."""
    return DATA_DIR / SHIPPED_POOL


@dataclass(frozen=True)
class Pool:
    """Whole recordings for the decoder channel.

    ``signals`` float32 (R, 4097) raw samples, ``ids`` int64 (R,) global recording ids,
    ``labels`` int64 (R,) the decoder class of each recording, ``source`` ``"packaged"`` or the
    Bonn folder read.
    """

    signals: np.ndarray
    ids: np.ndarray
    labels: np.ndarray
    task: str
    source: str

    def windows(self, window: int = WINDOW) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The non-overlapping windows of every recording, in order: float32 ``(R·k, window)``,
        their labels and their recording ids (``k`` = 4096 // ``window`` = 16 for 256)."""
        k = self.signals.shape[1] // window
        w = np.ascontiguousarray(self.signals[:, : k * window]).reshape(-1, window)
        return w, np.repeat(self.labels, k), np.repeat(self.ids, k)

    def describe(self) -> dict[str, Any]:
        """JSON-ready: the source, the task, the ids and the recordings per class."""
        return {
            "source": self.source,
            "task": self.task,
            "recordings": [int(r) for r in self.ids],
            "per_class": np.bincount(self.labels).tolist(),
            "samples": int(self.signals.shape[1]),
            "sampling_rate": SAMPLING_RATE,
        }


def holdout_recordings(decoder: Any) -> list[int]:
    """The global ids of the recordings ``decoder`` never trained on, as its metrics store them."""
    holdout = decoder.metrics.get("holdout") if isinstance(decoder.metrics, dict) else None
    ids = holdout.get("recordings") if isinstance(holdout, dict) else None
    if not ids:
        raise PoolError(
            "the decoder stores no held-out recording ids (metrics['holdout']['recordings']): "
            "train it with `eirl train-decoder --export-holdout-fold K` to get a pool it never saw"
        )
    return sorted(int(r) for r in ids)


def _labels(decoder: Any, ids: np.ndarray) -> np.ndarray:
    letters = TASKS.get(decoder.task)
    if letters is None or len(letters) != decoder.classes:
        raise PoolError(f"the decoder's task {decoder.task!r} is not a Bonn task with {decoder.classes} classes")
    labels = []
    for rid in ids:
        letter, _ = recording_name(int(rid))
        if letter not in letters:
            raise PoolError(f"recording {int(rid)} (set {letter}) is not in the decoder's task {decoder.task}")
        labels.append(letters.index(letter))
    out = np.asarray(labels, dtype=np.int64)
    missing = [c for c in range(decoder.classes) if not np.any(out == c)]
    if missing:
        raise PoolError(f"the pool has no recording of class(es) {missing} of the decoder")
    return out


def load_pool(decoder: Any, bonn: str | Path | None = None) -> Pool:
    """The decoder's held-out recordings: from the Bonn folder ``bonn`` when given, else from
    the pool packaged with EIRL, whose ids must equal the ones the model stores."""
    ids = np.asarray(holdout_recordings(decoder), dtype=np.int64)
    labels = _labels(decoder, ids)
    if bonn is not None:
        root = _root(bonn)
        signals = np.stack([read_recording(recording_path(root, *recording_name(int(r)))) for r in ids])
        source = str(bonn)
    else:
        path = shipped_pool_path()
        try:
            with np.load(path, allow_pickle=False) as f:
                packaged, signals = np.asarray(f["ids"], dtype=np.int64), np.asarray(f["signals"])
        except (OSError, KeyError, ValueError) as e:
            raise PoolError(f"cannot read the packaged EEG pool {path}: {e}") from e
        if packaged.shape != ids.shape or not np.array_equal(packaged, ids):
            raise PoolError(
                f"the packaged EEG pool holds recordings {packaged.tolist()[:5]}…, not the decoder's held-out "
                f"{ids.tolist()[:5]}…: give the Bonn folder (--bonn DIR or EIRL_BONN_DIR) to read its own"
            )
        if signals.shape != (len(ids), SAMPLES) or signals.dtype != np.int16:
            raise PoolError(f"the packaged EEG pool {path} has signals {signals.dtype} {signals.shape}")
        source = "packaged"
    return Pool(signals=signals.astype(np.float32), ids=ids, labels=labels, task=decoder.task, source=source)


def write_pool(decoder: Any, bonn: str | Path, out: str | Path) -> Path:
    """Writes the decoder's held-out recordings from the Bonn folder ``bonn`` as the packaged
    pool format (``ids`` int64, ``signals`` int16 (R, 4097), compressed), atomically. This is how
    ``eirl/data/`` was made: ``python -m eirl.eeg --bonn DIR --out FILE``."""
    pool = load_pool(decoder, bonn)
    out = Path(out)
    tmp = out.with_name(out.name + ".tmp.npz")
    try:
        np.savez_compressed(tmp, ids=pool.ids, signals=pool.signals.astype(np.int16))
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m eirl.eeg --bonn DIR --out FILE [--decoder MODEL]``: rebuilds the packaged pool."""
    import argparse

    import eirl

    p = argparse.ArgumentParser(prog="python -m eirl.eeg", description=main.__doc__)
    p.add_argument("--bonn", type=Path, required=True, help="the Bonn folder (Z/ O/ N/ F/ S/)")
    p.add_argument("--decoder", type=Path, default=shipped_decoder_path(), help="the model whose held-out ids to pack")
    p.add_argument("--out", type=Path, default=shipped_pool_path())
    args = p.parse_args(argv)
    path = write_pool(eirl.Decoder.load(args.decoder), args.bonn, args.out)
    print(f"wrote {path} ({path.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
