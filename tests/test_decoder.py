"""The EEG decoder from Python: the bindings against references, parity with the committed
fixture, typed errors; no torch needed (the torch-side tests are in ``test_decoder_train.py``)."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import eirl
import numpy as np
import pytest

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "decoder"


def dense_wnfg(x: np.ndarray, n: int) -> np.ndarray:
    """A_ij = (x_i - x_j) / |i - j| for 1 <= |i - j| <= n, built densely (the reference)."""
    i, j = np.indices((len(x), len(x)))
    d = np.abs(i - j)
    a = (x[:, None] - x[None, :]) / np.maximum(d, 1)
    return np.where((d >= 1) & (d <= n), a, 0.0)


def window(seed: int, n: int = 256) -> np.ndarray:
    return np.round(np.cumsum(np.random.default_rng(seed).normal(0, 20, n))).astype(np.float32)


@pytest.mark.parametrize("n", [1, 3, 10, 25])
def test_wnfg_csr_has_exactly_the_edges_of_the_definition(n: int) -> None:
    x = window(n)
    indptr, indices, data = eirl.wnfg(x, n=n)
    assert indptr.dtype == np.int64 and indices.dtype == np.int32 and data.dtype == np.float32
    dense = np.zeros((256, 256))
    for i in range(256):
        cols = indices[indptr[i] : indptr[i + 1]]
        assert list(cols) == [j for j in range(256) if 1 <= abs(i - j) <= n]
        dense[i, cols] = data[indptr[i] : indptr[i + 1]]
    np.testing.assert_allclose(dense, dense_wnfg(x.astype(np.float64), n), rtol=1e-6, atol=1e-4)


def test_fused_graph_conv_equals_theta_a() -> None:
    rng = np.random.default_rng(1)
    for seed in range(5):
        x = window(seed)
        theta = rng.normal(1.0, 0.5, 256).astype(np.float32)
        h = eirl.graph_conv(x, theta, n=10)
        ref = theta.astype(np.float64) @ dense_wnfg(x.astype(np.float64), 10)
        np.testing.assert_allclose(h, ref, rtol=1e-5, atol=1e-5 * np.abs(ref).max())
    spec = np.abs(np.fft.fft(x.astype(np.float64)))
    np.testing.assert_allclose(
        eirl.graph_conv(x, theta, 10, domain="freq"), theta @ dense_wnfg(spec, 10), rtol=1e-4, atol=1e-2
    )


@pytest.mark.parametrize("name", ["dense", "pruned", "freq"])
def test_fixture_parity_without_torch(name: str) -> None:
    st = pytest.importorskip("safetensors.numpy")
    expected = st.load_file(str(FIXTURE / "expected.safetensors"))
    d = eirl.Decoder.load(FIXTURE / f"{name}.safetensors")
    x, want = expected[f"{name}.inputs"], expected[f"{name}.logits"]
    got = d.logits(x)
    assert got.shape == want.shape and got.dtype == np.float32
    scale = np.maximum(1.0, np.abs(want).max(axis=1, keepdims=True))
    assert (np.abs(got - want) / scale).max() <= 1e-4
    assert list(d.predict_batch(x)) == list(want.argmax(1))
    assert d.predict(x[3]) == int(want[3].argmax())
    np.testing.assert_array_equal(d.logits(x[3]), got[3])


def test_metadata_properties_and_pickle() -> None:
    d = eirl.Decoder.load(str(FIXTURE / "pruned.safetensors"))
    assert (d.classes, d.window, d.n, d.domain, d.scaling) == (4, 256, 10, "time", "raw")
    assert d.class_names == ["A", "B", "C", "D"] and d.task == "fixture-pruned"
    assert d.pruning_rate == pytest.approx(0.6)
    assert d.class_to_action == [0, 1, 2, 3] and d.action(2) == 2
    nz, total = d.nonzero_weights
    assert nz == round(0.4 * 47256) or abs(nz / total - 0.4) < 1e-3
    conf = d.confusion
    assert conf is not None and conf.shape == (4, 4) and conf.dtype == np.int64
    assert isinstance(d.metrics, dict) and "confusion" in d.metrics
    clone = pickle.loads(pickle.dumps(d))
    x = np.stack([window(s) for s in range(4)])
    np.testing.assert_array_equal(clone.logits(x), d.logits(x))
    f = eirl.Decoder.load(FIXTURE / "freq.safetensors")
    assert (f.domain, f.scaling, f.window, f.classes) == ("freq", "standardize", 64, 2)


def test_bad_windows_are_window_errors() -> None:
    d = eirl.Decoder.load(FIXTURE / "pruned.safetensors")
    with pytest.raises(eirl.WindowError, match="255 samples"):
        d.predict(np.zeros(255))
    bad = window(0)
    bad[17] = np.nan
    with pytest.raises(eirl.WindowError, match="sample 17"):
        d.predict(bad)
    batch = np.stack([window(s) for s in range(3)])
    batch[2, 5] = np.inf
    with pytest.raises(eirl.WindowError, match="window 2 sample 5"):
        d.predict_batch(batch)
    with pytest.raises(eirl.WindowError, match="dimensions"):
        d.predict_batch(np.zeros(256))
    with pytest.raises(eirl.WindowError):
        d.predict_batch(np.zeros((2, 100)))
    with pytest.raises(eirl.WindowError):
        d.logits(np.zeros((1, 2, 256)))
    with pytest.raises(ValueError):  # WindowError is a ValueError
        d.predict(["a"] * 256)
    with pytest.raises(eirl.InvalidInputError):
        d.action(4)


def test_bad_graph_arguments() -> None:
    x = window(0, 32)
    with pytest.raises(eirl.InvalidInputError, match="neighbourhood field 0"):
        eirl.wnfg(x, n=0)
    with pytest.raises(eirl.InvalidInputError, match="32"):
        eirl.graph_conv(x, x, n=32)
    with pytest.raises(eirl.InvalidInputError, match="theta"):
        eirl.graph_conv(x, x[:5])
    with pytest.raises(eirl.InvalidInputError, match="wavelet"):
        eirl.wnfg(x, domain="wavelet")
    x[3] = np.nan
    with pytest.raises(eirl.WindowError):
        eirl.wnfg(x, n=3)


def _rewrite(tmp: Path, edit_meta=None, drop: str | None = None) -> Path:  # type: ignore[no-untyped-def]
    """The pruned fixture with its safetensors header edited (numpy only)."""
    raw = (FIXTURE / "pruned.safetensors").read_bytes()
    n = int.from_bytes(raw[:8], "little")
    header = json.loads(raw[8 : 8 + n])
    if edit_meta:
        edit_meta(header["__metadata__"])
    if drop:  # renamed, so the data offsets stay contiguous
        header[drop + ".renamed"] = header.pop(drop)
    h = json.dumps(header).encode()
    h += b" " * (-len(h) % 8)
    path = tmp / "edited.safetensors"
    path.write_bytes(len(h).to_bytes(8, "little") + h + raw[8 + n :])
    return path


def test_bad_model_files_are_model_file_errors(tmp_path: Path) -> None:
    eirl.Decoder.load(_rewrite(tmp_path))  # the unedited rewrite loads
    with pytest.raises(eirl.ModelFileError, match="format version"):
        eirl.Decoder.load(_rewrite(tmp_path, lambda m: m.update(format_version="9")))
    with pytest.raises(eirl.ModelFileError, match='lacks tensor "bn2.running_mean"'):
        eirl.Decoder.load(_rewrite(tmp_path, drop="bn2.running_mean"))

    def reshape(m: dict[str, str]) -> None:
        cfg = json.loads(m["config"])
        cfg["masked_shapes"]["conv2.weight"] = [16, 8, 5]
        m["config"] = json.dumps(cfg)

    with pytest.raises(eirl.ModelFileError, match="conv2.weight"):
        eirl.Decoder.load(_rewrite(tmp_path, reshape))
    with pytest.raises(eirl.ModelFileError, match="not valid safetensors"):
        eirl.Decoder.from_bytes(b"garbage")
    with pytest.raises(eirl.ModelFileError, match="cannot read"):
        eirl.Decoder.load(tmp_path / "absent.safetensors")
    assert issubclass(eirl.ModelFileError, eirl.DecoderError) and issubclass(eirl.ModelFileError, ValueError)


def test_committed_navigation_decoder_loads() -> None:
    path = Path(__file__).resolve().parents[1] / "models" / "abcd-p0.6" / "decoder.safetensors"
    if not path.exists():
        pytest.skip("models/abcd-p0.6/decoder.safetensors not committed yet")
    d = eirl.Decoder.load(path)
    assert d.task == "ABCD" and d.classes == 4 and d.pruning_rate == pytest.approx(0.6)
    nz, total = d.nonzero_weights
    assert abs(nz / total - 0.4) < 1e-3
    assert 0 <= d.predict(window(0)) < 4


def test_the_numpy_peers_of_the_decoder_bench_are_right() -> None:
    """``benches/python/bench_decoder.py`` times eirl against numpy WNFG builds (O(N·n) and
    all-pairs O(N²)) and graph convolutions: each gives eirl's result, or the ratio means nothing."""
    import importlib.util

    path = Path(__file__).resolve().parent.parent / "benches" / "python" / "bench_decoder.py"
    spec = importlib.util.spec_from_file_location("bench_decoder", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    rng = np.random.default_rng(3)
    for big_n, n in ((256, 10), (40, 1), (12, 11), (5, 4)):
        x = np.round(np.cumsum(rng.normal(0, 20, big_n))).astype(np.float32)
        theta = rng.normal(1.0, 0.3, big_n)
        ours = eirl.wnfg(x, n)
        for build in (bench.numpy_wnfg, bench.numpy_wnfg_vectorised):
            got = build(x.astype(np.float64), n)
            np.testing.assert_array_equal(got[0], ours[0])
            np.testing.assert_array_equal(got[1], ours[1])
            np.testing.assert_allclose(got[2], ours[2], rtol=1e-6)
        conv = eirl.graph_conv(x, theta.astype(np.float32), n)
        for peer in (bench.numpy_graph_conv_dense, bench.numpy_graph_conv_shifts):
            np.testing.assert_allclose(peer(x.astype(np.float64), theta, n), conv, rtol=1e-4, atol=1e-3)
