"""The EEG module: the decoder and the EEG pool shipped with eirl, and the one Bonn reader."""

from __future__ import annotations

from pathlib import Path

import eirl
import numpy as np
import pytest
from eirl import eeg
from helpers import ROOT, bonn_dir


@pytest.fixture(scope="module")
def shipped() -> eirl.Decoder:
    return eirl.Decoder.load(eeg.shipped_decoder_path())


def test_the_package_ships_the_decoder_and_its_held_out_pool(shipped: eirl.Decoder) -> None:
    assert eeg.shipped_decoder_path().is_file() and eeg.shipped_pool_path().is_file()
    assert (eeg.DATA_DIR / "ATTRIBUTION.md").read_text().count("CC BY 4.0") >= 1
    # The package data stays small (issue: under 2 MB).
    assert sum(p.stat().st_size for p in eeg.DATA_DIR.iterdir()) < 2_000_000
    pool = eeg.load_pool(shipped)
    assert pool.source == "packaged" and pool.signals.shape == (80, eeg.SAMPLES)
    assert pool.ids.tolist() == sorted(shipped.metrics["holdout"]["recordings"])
    assert np.bincount(pool.labels).tolist() == [20, 20, 20, 20]
    # Labels follow the set of each id: class i is the i-th set of the task ABCD.
    assert all(pool.labels[i] == "ABCD".index(eeg.recording_name(int(r))[0]) for i, r in enumerate(pool.ids))
    windows, labels, recordings = pool.windows()
    assert windows.shape == (1280, 256) and labels.shape == recordings.shape == (1280,)


def test_the_shipped_decoder_scores_its_stored_held_out_accuracy_on_the_pool(shipped: eirl.Decoder) -> None:
    windows, labels, _ = eeg.load_pool(shipped).windows()
    accuracy = float(np.mean(shipped.predict_batch(windows) == labels))
    assert accuracy == pytest.approx(shipped.metrics["holdout"]["accuracy"], abs=1e-6)
    assert round(100 * accuracy, 1) == 74.1  # the figure of models/abcd-p0.6/README.md


def test_the_packaged_pool_equals_the_bonn_recordings(shipped: eirl.Decoder, tmp_path: Path) -> None:
    bonn = bonn_dir()
    if bonn is None:
        pytest.skip("the Bonn EEG data is not at EIRL_BONN_DIR or ../shared/data/bonn")
    packaged, read = eeg.load_pool(shipped), eeg.load_pool(shipped, bonn)
    assert read.source == str(bonn)
    np.testing.assert_array_equal(packaged.signals, read.signals)
    np.testing.assert_array_equal(packaged.labels, read.labels)
    # The converter that made eirl/data rebuilds the same arrays.
    out = eeg.write_pool(shipped, bonn, tmp_path / "pool.npz")
    with np.load(out) as a, np.load(eeg.shipped_pool_path()) as b:
        for key in ("ids", "signals"):
            assert a[key].dtype == b[key].dtype
            np.testing.assert_array_equal(a[key], b[key])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pool.npz"]


def test_a_decoder_without_held_out_ids_has_no_pool() -> None:
    fixture = eirl.Decoder.load(ROOT / "tests" / "fixtures" / "decoder" / "pruned.safetensors")
    with pytest.raises(eeg.PoolError, match="no held-out recording ids"):
        eeg.load_pool(fixture)


class _Fake:
    """A decoder stand-in with chosen metrics."""

    def __init__(self, ids: list[int], task: str = "ABCD", classes: int = 4) -> None:
        self.metrics = {"holdout": {"recordings": ids}}
        self.task, self.classes = task, classes


def test_a_packaged_pool_that_does_not_match_the_model_is_refused(shipped: eirl.Decoder) -> None:
    ids = list(shipped.metrics["holdout"]["recordings"])
    ids[0] = 99 if ids[0] != 99 else 98
    with pytest.raises(eeg.PoolError, match="not the decoder's held-out"):
        eeg.load_pool(_Fake(sorted(ids)))


def test_pool_errors_name_the_problem(tmp_path: Path) -> None:
    with pytest.raises(eeg.PoolError, match="not in the decoder's task"):
        eeg.load_pool(_Fake([0, 100, 200, 450]), tmp_path)
    with pytest.raises(eeg.PoolError, match="no recording of class"):
        eeg.load_pool(_Fake([0, 100, 200]), tmp_path)
    with pytest.raises(eeg.BonnError, match="is not a directory"):
        eeg.load_pool(_Fake([0, 100, 200, 300]), tmp_path / "absent")
    with pytest.raises(eeg.BonnError, match="missing bonn recording"):
        eeg.load_pool(_Fake([0, 100, 200, 300]), tmp_path)


def test_malformed_recordings_are_refused(tmp_path: Path) -> None:
    (tmp_path / "Z").mkdir()
    path = tmp_path / "Z" / "Z001.txt"
    path.write_text("1\n2\n")
    with pytest.raises(eeg.BonnError, match="has 2 samples"):
        eeg.read_recording(path)
    path.write_text("x\n" * eeg.SAMPLES)
    with pytest.raises(eeg.BonnError, match="malformed"):
        eeg.read_recording(path)
    path.write_text("40000\n" * eeg.SAMPLES)
    with pytest.raises(eeg.BonnError, match="int16"):
        eeg.read_recording(path)
    with pytest.raises(eeg.BonnError, match="outside 0..499"):
        eeg.recording_name(500)
