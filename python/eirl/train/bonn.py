"""The Bonn epilepsy EEG dataset for training: the reader lives in :mod:`eirl.eeg` (its one home,
shared with the demo and ``eirl record``); this module re-exports it for :mod:`eirl.train`."""

from ..eeg import (
    CLASS_NAMES,
    RECORDINGS_PER_SET,
    SAMPLES,
    SETS,
    TASKS,
    WINDOW,
    WINDOWS_PER_RECORDING,
    BonnError,
    BonnTask,
    load_recording,
    load_task,
)

__all__ = [
    "CLASS_NAMES",
    "RECORDINGS_PER_SET",
    "SAMPLES",
    "SETS",
    "TASKS",
    "WINDOW",
    "WINDOWS_PER_RECORDING",
    "BonnError",
    "BonnTask",
    "load_recording",
    "load_task",
]
