"""The executors of ``eirl train-decoder --executor``: serial, process and Ray give the same tables,
a failing unit is retried once and then named by its key, a missing `ray` extra is one line."""

from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path
from typing import Any

import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("safetensors")
pytest.importorskip("tqdm")

from eirl.train import sweep  # noqa: E402
from eirl.train.bonn import load_task  # noqa: E402
from eirl.train.executors import UnitsFailed, run_units  # noqa: E402
from eirl.train.folds import folds  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BONN = Path(os.environ.get("EIRL_BONN_DIR", ROOT.parent / "shared" / "data" / "bonn"))
HAS_RAY = importlib.util.find_spec("ray") is not None
NO_RAY = "the `ray` extra is not installed (pip install 'eirl[ray]')"
needs_bonn = pytest.mark.skipif(not BONN.is_dir(), reason="Bonn data absent (set EIRL_BONN_DIR)")

# A-E, 5 recordings per set, the first fold of both protocols (2 units), 1 epoch per phase, 2 rates.
SWEEP = [
    "train-decoder",
    "--task",
    "A-E",
    "--recordings-per-set",
    "5",
    "--fold-limit",
    "1",
    "--rates",
    "0.5,0.9",
    "--epochs-dense",
    "1",
    "--epochs-admm",
    "1",
    "--epochs-retrain",
    "1",
    "--no-recalibrate-bn",
    "--export-rate",
    "none",
    "--jobs",
    "2",
    "--no-progress",
]


def _sweep(tmp_path: Path, executor: str) -> dict[str, Any]:
    from eirl.train.cli import main

    out = tmp_path / executor
    assert main([*SWEEP, "--data", str(BONN), "--executor", executor, "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    return {"cv": metrics["cv"], "table_md": (out / "cv_table.md").read_text()}


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return _sweep(tmp_path_factory.mktemp("serial"), "serial")


@needs_bonn
@pytest.mark.parametrize(
    "executor", ["process", pytest.param("ray", marks=pytest.mark.skipif(not HAS_RAY, reason=NO_RAY))]
)
def test_executors_give_the_serial_tables(tmp_path: Path, serial: dict[str, Any], executor: str) -> None:
    assert set(serial["cv"]) == {"window", "segment"}
    assert set(serial["cv"]["segment"]["table"]) == {"dense", "0.5", "0.9"}
    assert _sweep(tmp_path, executor) == serial


def _tiny() -> tuple[Any, ...]:
    d = load_task(BONN, "A-E", 5)
    fold_of = {"segment": folds(d.labels, d.recordings, "segment", 5, 0)}
    return d.windows, d.labels, fold_of


@needs_bonn
@pytest.mark.parametrize(
    "executor", ["serial", "process", pytest.param("ray", marks=pytest.mark.skipif(not HAS_RAY, reason=NO_RAY))]
)
def test_a_failing_unit_is_named_by_key_after_the_others_ran(executor: str) -> None:
    p = sweep.TrainParams(epochs_dense=0, epochs_admm=0, epochs_retrain=0, recalibrate_bn=False, progress=False)
    units = {"segment/fold0": ("segment", 0, [0.5], p), "segment/fold7": ("segment", 7, [0.5], p)}
    with pytest.raises(UnitsFailed) as err:
        run_units(sweep._fold_unit, _tiny(), units, executor=executor, jobs=2, progress=False)
    assert list(err.value.failures) == ["segment/fold7"]
    assert "\n" not in str(err.value)
    assert "1 of 2 sweep units failed" in str(err.value)
    assert "segment/fold7: ValueError: fold 7 leaves" in str(err.value)


_CALLS: list[int] = []


def _flaky(base: int, x: int) -> int:
    _CALLS.append(x)
    if x == 1 and _CALLS.count(1) == 1:
        raise RuntimeError("first try fails")
    return base + x


def test_a_unit_failing_once_is_retried() -> None:
    _CALLS.clear()
    assert run_units(_flaky, (10,), {"a": (0,), "b": (1,)}, progress=False) == {"a": 10, "b": 11}
    assert _CALLS == [0, 1, 1]


def test_missing_ray_and_stray_address_are_one_line_errors(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from eirl.cli import main

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    out = tmp_path / "run"
    assert main([*SWEEP, "--data", str(tmp_path), "--executor", "ray", "--out", str(out)]) != 0
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "pip install 'eirl[ray]'" in err, err
    assert main([*SWEEP, "--data", str(tmp_path), "--ray-address", "auto", "--out", str(out)]) != 0
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--ray-address needs --executor ray" in err, err
    assert not out.exists()
