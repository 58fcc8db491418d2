"""The committed models under ``models/``: their records are what ``eirl train-decoder`` writes
(no hand-merged section, no machine-specific path), the shipped decoder scores on its own
held-out recordings what its README says, and its Rust forward pass equals the torch model's in
the shipped configuration (frequency domain, raw scaling)."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import eirl
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
BONN = Path(os.environ.get("EIRL_BONN_DIR", ROOT.parent / "shared" / "data" / "bonn"))
needs_bonn = pytest.mark.skipif(not (BONN / "Z").is_dir(), reason="Bonn data absent (set EIRL_BONN_DIR)")
METRICS = sorted(ROOT.glob("models/*/metrics.json"))
SHIPPED = ROOT / "models" / "abcd-p0.6"
#: A path that names a place on one machine: a leading /, a drive letter, or ~.
ABSOLUTE = re.compile(r"(?:^|[\s=:'\"])(?:/[A-Za-z0-9_.-]+/|[A-Za-z]:[\\/]|~/)")


def strings(value: Any, where: str = "") -> list[tuple[str, str]]:
    """Every string in a JSON value, with its key path."""
    if isinstance(value, str):
        return [(where, value)]
    if isinstance(value, dict):
        return [s for k, v in value.items() for s in strings(v, f"{where}.{k}")]
    if isinstance(value, list):
        return [s for i, v in enumerate(value) for s in strings(v, f"{where}[{i}]")]
    return []


def schema(metrics: dict[str, Any]) -> dict[str, Any]:
    """The key names of a metrics.json, at every level whose keys are names (not pruning rates)."""
    cv = metrics.get("cv", {})
    rows = {k for p in cv.values() for row in p["table"].values() for k in row}
    export = metrics.get("export") or {}
    return {
        "top": set(metrics),
        "cv": {k for p in cv.values() for k in p},
        "row": rows,
        "settings": set(metrics.get("settings", {})),
        "export": set(export),
        "holdout": set(export.get("holdout") or {}),
    }


def test_there_are_committed_records() -> None:
    assert len(METRICS) >= 2 and (SHIPPED / "metrics.json") in METRICS


@pytest.mark.parametrize("path", METRICS, ids=lambda p: p.parent.name)
def test_metrics_hold_no_machine_specific_path(path: Path) -> None:
    metrics = json.loads(path.read_text(encoding="utf-8"))
    found = [(k, v) for k, v in strings(metrics) if ABSOLUTE.search(v)]
    assert found == [], f"{path.relative_to(ROOT)}: absolute paths in {found}"
    assert metrics["command"].startswith("eirl train-decoder ")
    if "--data" in metrics["command"]:
        assert "--data $EIRL_BONN_DIR" in metrics["command"]
    for name in ("earlier_schedule_sweep", "earlier_runs", "variant_runs"):
        assert name not in metrics, f"{path}: the hand-merged section {name} (its prose is the README's)"


def test_the_shipped_model_metadata_holds_no_machine_specific_path() -> None:
    metrics = eirl.Decoder.load(SHIPPED / "decoder.safetensors").metrics
    assert [(k, v) for k, v in strings(metrics) if ABSOLUTE.search(v)] == []


def test_recorded_command_is_machine_independent() -> None:
    from eirl.train.cli import recorded_command

    got = recorded_command(["--task", "ABCD", "--data", "/srv/eeg/bonn", "--out", "/tmp/runs/abcd6", "--seed", "0"])
    assert got == "eirl train-decoder --task ABCD --data $EIRL_BONN_DIR --out abcd6 --seed 0"
    assert (
        recorded_command(["--data=C:/bonn", "--out=runs/a b"])
        == "eirl train-decoder --data $EIRL_BONN_DIR --out 'runs/a b'"
    )
    assert recorded_command(["--task", "A-E"]) == "eirl train-decoder --task A-E"


@needs_bonn
def test_committed_metrics_have_exactly_the_keys_a_fresh_run_writes(tmp_path: Path) -> None:
    """A smoke run of ``eirl train-decoder`` (through ``eirl.cli.main``, as a user runs it) writes
    the schema every committed metrics.json must have: a section merged in by hand fails here."""
    pytest.importorskip("torch")
    from eirl.cli import main

    out = tmp_path / "run"
    args = [
        "train-decoder",
        "--data",
        str(BONN),
        "--task",
        "A-E",
        "--recordings-per-set",
        "5",
        "--fold-limit",
        "1",
        "--rates",
        "0.9",
        "--epochs-dense",
        "1",
        "--epochs-admm",
        "1",
        "--epochs-retrain",
        "1",
        "--export-rate",
        "0.9",
        "--export-holdout-fold",
        "0",
        "--no-progress",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    fresh = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert str(BONN) not in json.dumps(fresh) and str(tmp_path) not in json.dumps(fresh)
    assert fresh["command"].startswith("eirl train-decoder --data $EIRL_BONN_DIR --task A-E")
    assert fresh["command"].endswith(f"--out {out.name}")
    want = schema(fresh)
    for path in METRICS:
        got = schema(json.loads(path.read_text(encoding="utf-8")))
        for level, keys in got.items():
            extra = keys - want[level]
            assert not extra, f"{path.relative_to(ROOT)}: {level} keys {sorted(extra)} are not written by the code"
        # Every section the code writes is there, but for the export of a run without one.
        assert want["top"] - got["top"] <= {"export"}, f"{path.relative_to(ROOT)} lacks {want['top'] - got['top']}"


def held_out_windows() -> tuple[eirl.Decoder, np.ndarray, np.ndarray, dict[str, Any]]:
    """The shipped decoder, and the windows of the recordings its metrics store as held out."""
    from eirl.train.bonn import load_task
    from eirl.train.folds import folds

    decoder = eirl.Decoder.load(SHIPPED / "decoder.safetensors")
    held = decoder.metrics["holdout"]
    data = load_task(BONN, decoder.task)
    keep = np.isin(data.recordings, held["recordings"])
    # The stored ids are the fold the metrics name (the same rule as at training time).
    fold = folds(data.labels, data.recordings, held["protocol"], held["folds"], held["seed"])
    assert sorted(set(data.recordings[fold == held["fold"]].tolist())) == held["recordings"]
    assert int(keep.sum()) == held["windows"]
    return decoder, data.windows[keep], data.labels[keep], held


@needs_bonn
def test_shipped_decoder_scores_its_readme_figure_on_its_held_out_recordings() -> None:
    decoder, windows, labels, held = held_out_windows()
    predicted = decoder.predict_batch(windows)
    confusion = np.zeros((decoder.classes, decoder.classes), dtype=np.int64)
    np.add.at(confusion, (labels, predicted), 1)
    accuracy = float(np.mean(predicted == labels))
    assert confusion.tolist() == held["confusion"]  # the Rust decoder, the torch evaluation's counts
    assert accuracy == pytest.approx(held["accuracy"], abs=1e-6)
    readme = (SHIPPED / "README.md").read_text(encoding="utf-8")
    quoted = re.search(r"On that held-out fold the\s+exported model scores \*\*([0-9.]+) %\*\*", readme)
    assert quoted, "models/abcd-p0.6/README.md no longer quotes the held-out accuracy"
    assert f"{100 * accuracy:.1f}" == quoted.group(1), (accuracy, quoted.group(0))
    rows = " ".join(f"[{' '.join(map(str, r))}]" for r in confusion.tolist())
    assert rows in re.sub(r"\s+", " ", readme), rows


@needs_bonn
def test_shipped_decoder_equals_torch_in_its_own_configuration() -> None:
    """Frequency domain, raw scaling, pruned at 0.6: the Rust forward pass against the torch
    model (``eirl.train.model.SSGCNet``) holding the same weights, read by the safetensors
    package, on the 1,280 held-out windows."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("safetensors")
    from eirl.train.export import load_torch

    decoder, windows, _, _ = held_out_windows()
    model = load_torch(SHIPPED / "decoder.safetensors")
    assert (model.domain, model.scaling) == ("freq", "raw") and decoder.pruning_rate == pytest.approx(0.6)
    with torch.no_grad():
        want = model(torch.from_numpy(windows)).numpy()
    got = decoder.logits(windows)
    scale = np.maximum(1.0, np.abs(want).max(axis=1, keepdims=True))
    assert float((np.abs(got - want) / scale).max()) <= 1e-4
    # Same class wherever torch's top two logits are not within rounding of each other.
    top2 = np.sort(want, axis=1)[:, -2:]
    clear = (top2[:, 1] - top2[:, 0]) > 1e-3 * scale[:, 0]
    assert clear.mean() > 0.99
    assert np.array_equal(got[clear].argmax(1), want[clear].argmax(1))


def test_shipped_decoder_equals_torch_on_synthetic_windows() -> None:
    """The same parity without the data (random-walk integer windows of Bonn-like scale), so a
    machine without the Bonn folder checks the shipped configuration too."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("safetensors")
    from eirl.train.export import load_torch

    decoder = eirl.Decoder.load(SHIPPED / "decoder.safetensors")
    model = load_torch(SHIPPED / "decoder.safetensors")
    rng = np.random.default_rng(11)
    windows = np.round(np.cumsum(rng.normal(0, 40, (256, decoder.window)), axis=1)).astype(np.float32)
    with torch.no_grad():
        want = model(torch.from_numpy(windows)).numpy()
    got = decoder.logits(windows)
    scale = np.maximum(1.0, np.abs(want).max(axis=1, keepdims=True))
    assert float((np.abs(got - want) / scale).max()) <= 1e-4
