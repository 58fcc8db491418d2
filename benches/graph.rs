//! Benches of `eirl-graph`: the pruned ABCD decoder on one window (one core) and on a batch of
//! 256 (rayon), dense against sparse kernels, and the WNFG and fused graph convolution per window
//! against the dense θᵀA they replace. The torch and numpy peers are in
//! `benches/python/bench_decoder.py` (same windows, same model file).
//!
//! The model is `models/abcd-p0.6/decoder.safetensors` when committed, else the ABCD-shaped
//! p = 0.6 fixture; `EIRL_DECODER` overrides.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use eirl_benches::quick_group;
use eirl_graph::{Decoder, Domain, LoadOptions, graph_conv, wnfg};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn model_bytes(pruned: bool) -> Vec<u8> {
    let path = match (pruned, std::env::var_os("EIRL_DECODER")) {
        (true, Some(p)) => PathBuf::from(p),
        (true, None) if root().join("models/abcd-p0.6/decoder.safetensors").exists() => {
            root().join("models/abcd-p0.6/decoder.safetensors")
        }
        (true, None) => root().join("tests/fixtures/decoder/pruned.safetensors"),
        (false, _) => root().join("tests/fixtures/decoder/dense.safetensors"),
    };
    std::fs::read(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// Integer-valued random walks of Bonn-like scale (a fixed LCG: no data needed).
fn windows(count: usize) -> Vec<f32> {
    let mut s = 12345u64;
    let mut out = Vec::with_capacity(count * 256);
    for _ in 0..count {
        let mut v = 0.0f32;
        for _ in 0..256 {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            v += ((s >> 40) % 81) as f32 - 40.0;
            out.push(v);
        }
    }
    out
}

fn decoder_single(c: &mut Criterion) {
    let x = windows(1);
    let mut g = quick_group(c, "decoder_single_window");
    g.throughput(Throughput::Elements(1));
    for (label, bytes, opts) in [
        ("pruned_p0.6", model_bytes(true), LoadOptions::default()),
        ("pruned_p0.6_all_sparse", model_bytes(true), LoadOptions { linear_sparse_below: 1.1 }),
        ("dense", model_bytes(false), LoadOptions::default()),
    ] {
        let d = Decoder::from_bytes_with(&bytes, opts).expect("model loads");
        let mut ws = d.workspace();
        g.bench_function(BenchmarkId::new("predict_with_workspace", label), |b| {
            b.iter(|| d.predict_with(black_box(&x), &mut ws).expect("predicts"))
        });
        g.bench_function(BenchmarkId::new("predict", label), |b| {
            b.iter(|| d.predict(black_box(&x)).expect("predicts"))
        });
    }
    g.finish();
}

fn decoder_batch(c: &mut Criterion) {
    let x = windows(256);
    let mut g = quick_group(c, "decoder_batch256");
    g.throughput(Throughput::Elements(256));
    for (label, bytes) in [("pruned_p0.6", model_bytes(true)), ("dense", model_bytes(false))] {
        let d = Decoder::from_bytes(&bytes).expect("model loads");
        g.bench_function(BenchmarkId::new("predict_batch_rayon", label), |b| {
            b.iter(|| d.predict_batch(black_box(&x)).expect("predicts"))
        });
        let mut ws = d.workspace();
        g.bench_function(BenchmarkId::new("sequential_one_core", label), |b| {
            b.iter(|| {
                x.chunks_exact(256).map(|w| d.predict_with(w, &mut ws).expect("predicts")).sum::<usize>()
            })
        });
    }
    g.finish();
}

fn graph(c: &mut Criterion) {
    let x = windows(1);
    let theta: Vec<f32> = (0..256).map(|i| 1.0 + (i % 7) as f32 * 0.1).collect();
    let mut g = quick_group(c, "wnfg_per_window");
    g.throughput(Throughput::Elements(1));
    g.bench_function("csr_build_n10", |b| b.iter(|| wnfg(black_box(&x), 10, Domain::Time).expect("builds")));
    g.bench_function("csr_build_n10_freq", |b| {
        b.iter(|| wnfg(black_box(&x), 10, Domain::Freq).expect("builds"))
    });
    g.bench_function("fused_graph_conv_n10", |b| {
        b.iter(|| graph_conv(black_box(&x), black_box(&theta), 10, Domain::Time).expect("convolves"))
    });
    let csr = wnfg(&x, 10, Domain::Time).expect("builds");
    g.bench_function("csr_theta_a_n10", |b| b.iter(|| csr.left_mul(black_box(&theta))));
    // the peer the fused layer replaces: θᵀA with the dense N×N matrix
    let dense = csr.to_dense();
    g.bench_function("dense_theta_a_n10", |b| {
        b.iter(|| {
            let mut h = vec![0.0f32; 256];
            for (i, &t) in theta.iter().enumerate() {
                for (hj, a) in h.iter_mut().zip(&dense[i * 256..(i + 1) * 256]) {
                    *hj += t * a;
                }
            }
            black_box(h)
        })
    });
    g.finish();
}

criterion_group!(benches, decoder_single, decoder_batch, graph);
criterion_main!(benches);
