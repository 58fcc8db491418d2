//! Bench of `eirl_graph::OnlineDecoder` (issue 12): decode-and-decide latency per decision on one
//! core (window 256, hop 64), with the plain single-window `predict_with` as the peer measured in
//! the same run. Besides criterion's mean it prints the p50 / p99 of the per-decision time the
//! decoder measures itself (window copy, forward pass, vote) and of the whole `push` of one hop,
//! over a Bonn recording replayed in hop-sized chunks (targets: p50 < 25 µs, p99 < 100 µs).
//!
//! The model is `models/abcd-p0.6/decoder.safetensors` (else the p = 0.6 fixture; `EIRL_DECODER`
//! overrides); the samples are Bonn set Z when `EIRL_BONN_DIR` is set, else a random walk.

use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use eirl_benches::quick_group;
use eirl_graph::{Decoder, OnlineDecoder};

const HOP: usize = 64;

fn decoder() -> Arc<Decoder> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let path = std::env::var_os("EIRL_DECODER").map(PathBuf::from).unwrap_or_else(|| {
        let shipped = root.join("models/abcd-p0.6/decoder.safetensors");
        if shipped.exists() { shipped } else { root.join("tests/fixtures/decoder/pruned.safetensors") }
    });
    Arc::new(Decoder::load(&path).unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display())))
}

/// Bonn recordings Z001..Z010 concatenated when `EIRL_BONN_DIR` is set, else 40,000 samples of
/// an integer random walk of Bonn-like scale.
fn samples() -> (Vec<f32>, &'static str) {
    if let Some(dir) = std::env::var_os("EIRL_BONN_DIR").map(PathBuf::from) {
        let mut out = Vec::new();
        for i in 1..=10 {
            if let Ok(text) = std::fs::read_to_string(dir.join(format!("Z/Z{i:03}.txt"))) {
                out.extend(text.split_whitespace().filter_map(|s| s.parse::<f32>().ok()));
            }
        }
        if out.len() > 1000 {
            return (out, "bonn Z001-Z010");
        }
    }
    let mut s = 12345u64;
    let mut v = 0.0f32;
    let walk = (0..40_000)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            v += ((s >> 40) % 81) as f32 - 40.0;
            v
        })
        .collect();
    (walk, "random walk")
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Replays the samples in hop-sized chunks `rounds` times and prints the latency percentiles.
fn latency_report(d: &Arc<Decoder>, x: &[f32], what: &str) {
    let mut decode = Vec::new();
    let mut push = Vec::new();
    let bench = std::env::args().any(|a| a == "--bench");
    let rounds = if bench { 5 } else { 1 };
    for _ in 0..rounds {
        let mut online = OnlineDecoder::new(Arc::clone(d), HOP, 1).expect("valid settings");
        online.push(&x[..d.window() - HOP]).expect("finite samples");
        for chunk in x[d.window() - HOP..].chunks_exact(HOP) {
            let t = Instant::now();
            online.push_with(chunk, |dec| decode.push(dec.decode)).expect("finite samples");
            push.push(t.elapsed());
        }
    }
    decode.sort();
    push.sort();
    let us = |v: Duration| v.as_secs_f64() * 1e6;
    if !bench {
        println!("online decoder: test mode (unoptimised, one round): run `cargo bench` for timings");
        return;
    }
    println!(
        "online decoder ({what}, window {}, hop {HOP}, one core, {} decisions): decode-and-decide p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs; push of one hop p50 {:.1} µs, p99 {:.1} µs (targets p50 < 25 µs, p99 < 100 µs)",
        d.window(),
        decode.len(),
        us(percentile(&decode, 0.5)),
        us(percentile(&decode, 0.99)),
        us(*decode.last().expect("decisions")),
        us(percentile(&push, 0.5)),
        us(percentile(&push, 0.99)),
    );
}

fn online(c: &mut Criterion) {
    let d = decoder();
    let (x, what) = samples();
    latency_report(&d, &x, what);
    let mut g = quick_group(c, "online_decoder");
    g.throughput(Throughput::Elements(1));
    let mut online = OnlineDecoder::new(Arc::clone(&d), HOP, 1).expect("valid settings");
    online.push(&x[..d.window()]).expect("finite samples");
    let mut at = d.window();
    g.bench_function("push_one_hop_one_decision", |b| {
        b.iter(|| {
            if at + HOP > x.len() {
                at = d.window();
            }
            let mut class = 0;
            online.push_with(black_box(&x[at..at + HOP]), |dec| class = dec.window_class).expect("finite");
            at += HOP;
            class
        })
    });
    // The peer: the same model on one window with a reused workspace (no ring, no vote).
    let mut ws = d.workspace();
    let window = &x[..d.window()];
    g.bench_function("peer_predict_with_workspace", |b| {
        b.iter(|| d.predict_with(black_box(window), &mut ws).expect("predicts"))
    });
    g.finish();
}

criterion_group!(benches, online);
criterion_main!(benches);
