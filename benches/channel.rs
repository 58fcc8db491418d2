//! Benches of the decoder command channel (`eirl_irl::channel::decoder`, issue 12): commands per
//! second through the real decoder over a pool of recordings shaped as the shipped EEG pool (80
//! recordings of 4097 samples, hop 64), voting over 5 consecutive or 5 independent windows, beside
//! its peers in the same run: the confusion channel voting over 5 sampled classes (no EEG), and
//! the decoder itself on one window (the cost of a command whose window is not cached yet). Also
//! the exact accuracy of the channel (every (recording, offset) decoded and voted).
//!
//! The model is `models/abcd-p0.6/decoder.safetensors` when committed, else the ABCD-shaped
//! p = 0.6 fixture; `EIRL_DECODER` overrides.

use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Arc;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use eirl_benches::quick_group;
use eirl_graph::Decoder;
use eirl_irl::channel::decoder::{DecoderChannel, DecoderPool};
use eirl_irl::{CommandChannel, ConfusionChannel, VoteMode, Voting};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Commands per iteration.
const COMMANDS: u64 = 1000;

fn decoder() -> Arc<Decoder> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let path = std::env::var_os("EIRL_DECODER").map(PathBuf::from).unwrap_or_else(|| {
        let shipped = root.join("models/abcd-p0.6/decoder.safetensors");
        if shipped.exists() { shipped } else { root.join("tests/fixtures/decoder/pruned.safetensors") }
    });
    Arc::new(Decoder::load(&path).unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display())))
}

/// 80 recordings of 4097 samples (integer AR(1) walks of a fixed LCG: no data needed), 20 per
/// class of a 4-class decoder.
fn pool(decoder: Arc<Decoder>) -> Arc<DecoderPool> {
    let mut s = 12345u64;
    let mut recs = Vec::new();
    for _ in 0..80 {
        let mut v = 0.0f32;
        recs.push(
            (0..4097)
                .map(|_| {
                    s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    v = 0.97 * v + ((s >> 40) % 81) as f32 - 40.0;
                    v
                })
                .collect(),
        );
    }
    let classes = decoder.classes();
    let labels: Vec<usize> = (0..80).map(|i| i % classes).collect();
    let ids = (0..80).collect();
    Arc::new(DecoderPool::from_recordings(decoder, recs, &labels, ids, 0, 64).expect("pool builds"))
}

fn commands(c: &mut Criterion) {
    let d = decoder();
    let pool = pool(Arc::clone(&d));
    let mut g = quick_group(c, "channel_commands");
    g.throughput(Throughput::Elements(COMMANDS));
    for (name, mode) in [("consecutive", VoteMode::Consecutive), ("independent", VoteMode::Independent)] {
        let mut ch = DecoderChannel::new(Arc::clone(&pool), 5, mode).expect("channel");
        // Warm: every window decoded once (as in a long run), then commands from the cache.
        ch.accuracy(None).expect("accuracy");
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        g.bench_function(BenchmarkId::new("decoder_votes5_cached", name), |b| {
            b.iter(|| {
                (0..COMMANDS)
                    .map(|i| u64::from(ch.send((i % 4) as u8, &mut rng).expect("send").executed))
                    .sum::<u64>()
            })
        });
    }
    // Peer: the confusion channel (the shipped decoder's pattern of a 0.76 diagonal) voting too.
    let m: Vec<f64> = (0..16).map(|i| if i % 5 == 0 { 0.76 } else { 0.08 }).collect();
    let mut conf = Voting::new(ConfusionChannel::new(m, 4, None).expect("matrix"), 5).expect("voting");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    g.bench_function(BenchmarkId::new("confusion_votes5", "peer"), |b| {
        b.iter(|| {
            (0..COMMANDS)
                .map(|i| u64::from(conf.send((i % 4) as u8, &mut rng).expect("send").executed))
                .sum::<u64>()
        })
    });
    g.finish();

    // Uncached: one decoded window per command (votes = 1, a fresh channel each time: each send
    // decodes), beside the decoder alone on one window.
    let mut g = quick_group(c, "channel_uncached_command");
    g.throughput(Throughput::Elements(1));
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    g.bench_function(BenchmarkId::new("decoder_votes1_fresh_channel", "send"), |b| {
        b.iter_batched(
            || DecoderChannel::new(Arc::clone(&pool), 1, VoteMode::Consecutive).expect("channel"),
            |mut ch| ch.send(black_box(0), &mut rng).expect("send").executed,
            criterion::BatchSize::SmallInput,
        )
    });
    let window: Vec<f32> = (0..d.window()).map(|i| ((i * 7) % 81) as f32 - 40.0).collect();
    let mut ws = d.workspace();
    g.bench_function(BenchmarkId::new("decoder_predict_with", "peer"), |b| {
        b.iter(|| d.predict_with(black_box(&window), &mut ws).expect("predicts"))
    });
    g.finish();

    let mut g = quick_group(c, "channel_accuracy");
    g.throughput(Throughput::Elements(pool.windows() as u64));
    for (name, mode) in [("consecutive", VoteMode::Consecutive), ("independent", VoteMode::Independent)] {
        g.bench_function(BenchmarkId::new("exact_votes5_fresh", name), |b| {
            b.iter_batched(
                || DecoderChannel::new(Arc::clone(&pool), 5, mode).expect("channel"),
                |mut ch| ch.accuracy(None).expect("accuracy").overall,
                criterion::BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, commands);
criterion_main!(benches);
