"""The torch side of the decoder: SSGCNet's graph layer, ADMM, cross-validation folds, the Bonn
loader, export, and a smoke training run whose model loads and predicts in Rust."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("safetensors")
pytest.importorskip("tqdm")

import eirl  # noqa: E402
from eirl.train.admm import Admm, hard_prune, kept_count, masked_step, project, prunable, top_mask  # noqa: E402
from eirl.train.bonn import BonnError, load_task  # noqa: E402
from eirl.train.export import export, load_torch  # noqa: E402
from eirl.train.folds import folds  # noqa: E402
from eirl.train.model import PRUNABLE, SSGCNet, dense_wnfg, graph_conv  # noqa: E402
from eirl.train.sweep import TrainParams, evaluate, prune, recalibrate_bn, train_dense  # noqa: E402

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[1]
BONN = Path(os.environ.get("EIRL_BONN_DIR", ROOT.parent / "shared" / "data" / "bonn"))


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    scale = np.maximum(1.0, np.abs(b).max(axis=-1, keepdims=True))
    return float((np.abs(a - b) / scale).max())


def test_torch_graph_layer_equals_dense_theta_a() -> None:
    g = torch.Generator().manual_seed(0)
    for n in (1, 4, 10, 30):
        x = torch.randn(3, 256, generator=g, dtype=torch.float64) * 300
        theta = torch.randn(256, generator=g, dtype=torch.float64)
        h = graph_conv(x, theta, n)
        for b in range(3):
            ref = theta @ dense_wnfg(x[b], n)
            torch.testing.assert_close(h[b], ref, rtol=1e-10, atol=1e-8)


def test_parameter_count_is_the_papers() -> None:
    assert sum(p.numel() for p in SSGCNet(2).parameters()) == 47_842


@pytest.mark.parametrize("rate", [0.1, 0.5, 0.6, 0.9, 0.95, 0.99])
def test_admm_projection_keeps_exactly_the_top_share(rate: float) -> None:
    w = torch.randn(32, 16, 9, generator=torch.Generator().manual_seed(1))
    z = project(w, rate)
    k = kept_count(w.numel(), rate)
    assert k == round((1 - rate) * w.numel())
    assert int((z != 0).sum()) == k
    kept, dropped = w[z != 0].abs(), w[z == 0].abs()
    assert kept.min() >= dropped.max()
    torch.testing.assert_close(z[z != 0], w[z != 0])
    assert int(top_mask(w, rate).sum()) == k


def test_admm_steps() -> None:
    model = SSGCNet(4)
    admm = Admm(model, 0.6, rho=0.5, rho_growth=2.0)
    w = admm.params["conv3.weight"]
    with torch.no_grad():
        w.add_(0.1)
    admm.update()
    z, u = admm.z["conv3.weight"], admm.u["conv3.weight"]
    assert int((z != 0).sum()) == kept_count(w.numel(), 0.6)
    torch.testing.assert_close(u, w.detach() - z)
    assert admm.rho == 1.0
    assert admm.penalty().item() >= 0.0


def test_masked_retraining_keeps_weights_and_adam_moments_exactly_zero() -> None:
    torch.manual_seed(0)
    model = SSGCNet(4)
    masks = hard_prune(model, 0.7)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    step = masked_step(model, masks, opt)
    x, y = torch.randn(16, 256) * 100, torch.randint(0, 4, (16,))
    for _ in range(3):
        opt.zero_grad()
        torch.nn.functional.cross_entropy(model(x), y).backward()
        step()
    for name, p in prunable(model).items():
        off = ~masks[name]
        assert torch.count_nonzero(p.detach()[off]) == 0, name
        state = opt.state[p]
        assert torch.count_nonzero(state["exp_avg"][off]) == 0 and torch.count_nonzero(state["exp_avg_sq"][off]) == 0
        assert torch.count_nonzero(p.detach()[masks[name]]) == int(masks[name].sum())


def test_batchnorm_recalibration_restores_corrupted_statistics() -> None:
    x_np, y_np, _ = _data(2)
    x, y = torch.from_numpy(x_np), torch.from_numpy(y_np)
    model, _ = train_dense(x, y, 4, TrainParams(epochs_dense=2, progress=False), seed=0)
    good, _ = evaluate(model, x, y, 4)
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm1d):
                m.running_mean.add_(1e3)
    assert evaluate(model, x, y, 4)[0] < good or good < 0.3
    weights = {k: v.clone() for k, v in model.state_dict().items() if "running" not in k and "num_batches" not in k}
    recalibrate_bn(model, x, torch.Generator().manual_seed(0), batches=50)
    assert all(torch.equal(model.state_dict()[k], v) for k, v in weights.items())
    assert evaluate(model, x, y, 4)[0] >= good - 0.1
    assert model.bn1.momentum == 0.1


def _data(recordings: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if BONN.is_dir():
        d = load_task(BONN, "ABCD", recordings)
        return d.windows, d.labels, d.recordings
    # separable synthetic stand-in: class c has amplitude 50 (c + 1)
    rng = np.random.default_rng(0)
    labels = np.repeat(np.arange(4), 16 * recordings)
    x = rng.normal(0, 1, (len(labels), 256)) * 50 * (labels[:, None] + 1)
    return np.round(x).astype(np.float32), labels, labels * 100 + np.arange(len(labels)) // 16


def test_smoke_training_loss_falls_prunes_exports_and_predicts_in_rust(tmp_path: Path) -> None:
    x_np, y_np, _ = _data()
    x, y = torch.from_numpy(x_np), torch.from_numpy(y_np)
    p = TrainParams(epochs_dense=5, epochs_admm=1, epochs_retrain=2, progress=False, seed=3)
    dense, losses = train_dense(x, y, 4, p, seed=3)
    assert losses[-1] < losses[0]
    rate = 0.6
    pruned, history = prune(dense, x, y, rate, p, seed=4)
    assert len(history["retrain"]) == 2
    state = pruned.state_dict()
    for name in PRUNABLE:
        t = state[name]
        assert int((t != 0).sum()) == kept_count(t.numel(), rate), name
    # pruned weights are exactly zero after retraining: a fresh hard prune changes nothing
    again = load_torch(
        export(pruned, tmp_path / "p.safetensors", task="ABCD", class_names=list("ABCD"), pruning_rate=rate)
    )
    hard_prune(again, rate)
    for name in PRUNABLE:
        assert torch.equal(again.state_dict()[name], state[name])
    export(dense, tmp_path / "d.safetensors", task="ABCD", class_names=list("ABCD"), pruning_rate=0.0)
    assert (tmp_path / "p.safetensors").stat().st_size < 0.6 * (tmp_path / "d.safetensors").stat().st_size
    for path, model in (("d.safetensors", dense), ("p.safetensors", pruned)):
        dec = eirl.Decoder.load(tmp_path / path)
        nz, total = dec.nonzero_weights
        want = sum(kept_count(state[n].numel(), rate) for n in PRUNABLE) if path == "p.safetensors" else total
        assert nz == want
        with torch.no_grad():
            ref = model.eval()(x).numpy()
        got = dec.logits(x_np)
        assert rel_err(got, ref) <= 1e-4, path
        assert list(dec.predict_batch(x_np)) == list(ref.argmax(1))
        acc, conf = evaluate(model, x, y, 4)
        assert conf.sum() == len(y) and 0.0 <= acc <= 1.0


@pytest.mark.skipif(not BONN.is_dir(), reason="Bonn data absent (set EIRL_BONN_DIR)")
@pytest.mark.parametrize("domain,scaling", [("time", "raw"), ("freq", "standardize")])
def test_rust_equals_torch_on_real_bonn_windows(tmp_path: Path, domain: str, scaling: str) -> None:
    d = load_task(BONN, "ABCDE", 2)
    torch.manual_seed(5)
    model = SSGCNet(5, 256, 10, domain, scaling)
    model.train()
    with torch.no_grad():
        model(torch.from_numpy(d.windows))  # BatchNorm statistics from real windows
    for rate in (0.0, 0.6, 0.9):
        m = SSGCNet(5, 256, 10, domain, scaling)
        m.load_state_dict(model.state_dict())
        if rate:
            hard_prune(m, rate)
        m.eval()
        path = export(m, tmp_path / f"m{rate}.safetensors", task="ABCDE", class_names=list("ABCDE"), pruning_rate=rate)
        with torch.no_grad():
            ref = m(torch.from_numpy(d.windows)).numpy()
        assert rel_err(eirl.Decoder.load(path).logits(d.windows), ref) <= 1e-4


def test_folds_protocols() -> None:
    labels = np.repeat(np.arange(4), 160)
    recs = np.repeat(np.arange(40), 16)
    for protocol in ("window", "segment"):
        f = folds(labels, recs, protocol, 5, seed=1)
        for k in range(5):
            counts = np.bincount(labels[f == k], minlength=4)
            assert counts.min() == counts.max() == 32  # stratified
    f = folds(labels, recs, "segment", 5, seed=1)
    for r in range(40):
        assert len(set(f[recs == r])) == 1  # a recording stays in one fold
    assert not all(len(set(folds(labels, recs, "window", 5, 1)[recs == r])) == 1 for r in range(40))
    with pytest.raises(ValueError, match="protocol"):
        folds(labels, recs, "random")


def test_bonn_loader_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(BonnError, match="unknown bonn task"):
        load_task(tmp_path, "XY")
    with pytest.raises(BonnError, match="Z001"):
        load_task(tmp_path, "A-E", 1)
    (tmp_path / "Z").mkdir()
    (tmp_path / "Z" / "Z001.txt").write_text("1\n2\nthree\n")
    with pytest.raises(BonnError, match="malformed.*Z001"):
        load_task(tmp_path, "A-E", 1)
    (tmp_path / "Z" / "Z001.txt").write_text("1\n" * 100)
    with pytest.raises(BonnError, match="100 samples"):
        load_task(tmp_path, "A-E", 1)


@pytest.mark.skipif(not BONN.is_dir(), reason="Bonn data absent (set EIRL_BONN_DIR)")
def test_bonn_loader_shapes() -> None:
    d = load_task(BONN, "C-E", 2)
    assert d.windows.shape == (64, 256) and d.windows.dtype == np.float32
    assert list(np.bincount(d.labels)) == [32, 32]
    assert len(np.unique(d.recordings)) == 4


@pytest.mark.skipif(not BONN.is_dir(), reason="Bonn data absent (set EIRL_BONN_DIR)")
def test_train_decoder_command_smoke(tmp_path: Path) -> None:
    from eirl.train.cli import main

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
        "0.5,0.9",
        "--epochs-dense",
        "1",
        "--epochs-admm",
        "1",
        "--epochs-retrain",
        "1",
        "--export-rate",
        "0.9",
        "--no-progress",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["cv"]) == {"window", "segment"}
    assert set(metrics["cv"]["segment"]["table"]) == {"dense", "0.5", "0.9"}
    assert (out / "accuracy_vs_pruning.png").stat().st_size > 0
    dec = eirl.Decoder.load(out / "decoder.safetensors")
    assert dec.pruning_rate == pytest.approx(0.9) and dec.confusion is not None
    assert metrics["export"]["bytes_pruned"] < metrics["export"]["bytes_dense"]


def test_cosine_retrain_schedule_decays_to_zero_and_bad_schedule_is_rejected() -> None:
    from eirl.train import sweep

    x = torch.randn(40, 256) * 50
    y = torch.arange(40) % 2
    p = TrainParams(epochs_dense=0, epochs_admm=0, epochs_retrain=2, batch=8, progress=False)
    seen: list[float] = []
    real_adam = torch.optim.Adam

    class Spy(real_adam):  # type: ignore[misc, valid-type]
        def step(self, closure=None):  # type: ignore[no-untyped-def]
            seen.append(self.param_groups[0]["lr"])
            return super().step(closure)

    torch.optim.Adam = Spy  # type: ignore[misc]
    try:
        model, _ = train_dense(x, y, 2, p, 0)
        sweep.prune(model, x, y, 0.5, p, 1)
    finally:
        torch.optim.Adam = real_adam  # type: ignore[misc]
    assert len(seen) == 10 and seen[0] == pytest.approx(p.lr)
    assert all(a > b for a, b in zip(seen, seen[1:])) and seen[-1] < 0.03 * p.lr
    with pytest.raises(ValueError, match="retrain_lr_schedule 'linear'"):
        TrainParams(retrain_lr_schedule="linear").check()


@pytest.mark.skipif(not BONN.is_dir(), reason="Bonn data absent (set EIRL_BONN_DIR)")
def test_train_decoder_holdout_export_excludes_the_segment_fold(tmp_path: Path) -> None:
    from eirl.train.cli import main

    out = tmp_path / "run"
    args = [
        "train-decoder",
        "--data",
        str(BONN),
        "--task",
        "A-E",
        "--recordings-per-set",
        "5",
        "--protocols",
        "segment",
        "--fold-limit",
        "1",
        "--rates",
        "0.5",
        "--epochs-dense",
        "1",
        "--epochs-admm",
        "1",
        "--epochs-retrain",
        "1",
        "--export-rate",
        "0.5",
        "--export-holdout-fold",
        "0",
        "--no-progress",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    held = eirl.Decoder.load(out / "decoder.safetensors").metrics["holdout"]
    data = load_task(BONN, "A-E", 5)
    fold = folds(data.labels, data.recordings, "segment", 5, 0)
    assert held["recordings"] == sorted(set(data.recordings[fold == 0].tolist()))
    assert (held["fold"], held["folds"], held["seed"], held["protocol"]) == (0, 5, 0, "segment")
    assert held["windows"] == int((fold == 0).sum()) == sum(map(sum, held["confusion"]))
    with pytest.raises(ValueError, match="holdout fold 5"):
        main([*args[:-2], "--export-holdout-fold", "5", "--out", str(out)])


def test_parallel_cross_validation_gives_the_same_numbers() -> None:
    from eirl.train.sweep import cross_validate, cross_validate_all

    gen = np.random.default_rng(3)
    windows = (gen.standard_normal((64, 256)) * 100).astype(np.float32)
    labels = np.repeat(np.arange(2), 32).astype(np.int64)
    recordings = np.repeat(np.arange(8), 8).astype(np.int64)
    windows[labels == 1] *= 3
    p = TrainParams(epochs_dense=1, epochs_admm=1, epochs_retrain=1, batch=16, progress=False)
    serial = cross_validate_all(windows, labels, recordings, ["window", "segment"], [0.5], p, k=2)
    parallel = cross_validate_all(windows, labels, recordings, ["window", "segment"], [0.5], p, k=2, jobs=2)
    assert serial.keys() == parallel.keys() == {"window", "segment"}
    for protocol in serial:
        assert serial[protocol]["table"] == parallel[protocol]["table"]
        assert serial[protocol]["folds_run"] == 2
    assert cross_validate(windows, labels, recordings, "segment", [0.5], p, k=2)["table"] == serial["segment"]["table"]
    with pytest.raises(ValueError, match="jobs 0"):
        cross_validate_all(windows, labels, recordings, ["window"], [0.5], p, k=2, jobs=0)
