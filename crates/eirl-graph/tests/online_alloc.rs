//! No allocation per decision: with a counting global allocator, pushing a recording through
//! `OnlineDecoder::push_with` after construction allocates nothing, in the time and the frequency
//! domain (the FFT's scratch lives in the workspace). One test per binary, so no other test
//! allocates while the region counts.

use std::alloc::System;
use std::path::PathBuf;
use std::sync::Arc;

use eirl_graph::{Decoder, OnlineDecoder};
use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

#[test]
fn push_with_allocates_nothing_per_decision() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut models = vec![
        root.join("tests/fixtures/decoder/pruned.safetensors"),
        root.join("tests/fixtures/decoder/freq.safetensors"),
    ];
    let shipped = root.join("models/abcd-p0.6/decoder.safetensors");
    if shipped.exists() {
        models.push(shipped);
    }
    let mut s = 7u64;
    let x: Vec<f32> = (0..3000)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 40) % 200) as f32 - 100.0
        })
        .collect();
    for path in models {
        let d = Arc::new(Decoder::load(&path).unwrap());
        let mut online = OnlineDecoder::new(d, 64, 3).unwrap();
        let (mut decisions, mut commands, mut checksum) = (0usize, 0usize, 0.0f64);
        let region = Region::new(GLOBAL);
        for chunk in x.chunks(37) {
            online
                .push_with(chunk, |d| {
                    decisions += 1;
                    commands += usize::from(d.command.is_some());
                    checksum += f64::from(d.logits[0]);
                })
                .unwrap();
        }
        let stats = region.change();
        assert!(decisions > 40 && commands == decisions / 3, "{decisions} decisions, {commands} commands");
        assert!(checksum.is_finite());
        assert_eq!(
            (stats.allocations, stats.reallocations),
            (0, 0),
            "{}: {decisions} decisions allocated {stats:?}",
            path.display()
        );
    }
}
