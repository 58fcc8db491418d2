//! Fuzzing the model loader (proptest): the fixture model with bytes flipped, cut, its header
//! length or metadata JSON rewritten, and arbitrary bytes give a decoder or a typed error — never
//! a panic. A decoder that loads maps every class to an action in 0..4 and decodes a window.
//! Cases: `EIRL_FUZZ_CASES` (default 256).
#![expect(clippy::unwrap_used, reason = "test helpers unwrap the known-good fixture")]

use eirl_graph::Decoder;
use proptest::prelude::*;
use std::sync::OnceLock;

fn config() -> ProptestConfig {
    let cases = std::env::var("EIRL_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(256);
    ProptestConfig { cases, failure_persistence: None, ..ProptestConfig::default() }
}

fn fixture() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/decoder");
        std::fs::read(root.join("pruned.safetensors")).unwrap()
    })
}

fn check(bytes: &[u8]) {
    if let Ok(d) = Decoder::from_bytes(bytes) {
        for c in 0..d.classes() {
            assert!(d.action(c).is_none_or(|a| a < 4), "class {c}");
        }
        let window: Vec<f32> = (0..d.window()).map(|t| (t as f32 * 0.3).sin() * 100.0).collect();
        assert!(d.predict(&window).unwrap() < d.classes());
    }
}

/// The fixture with its JSON header replaced by `header` (length field rewritten to match).
fn with_header(header: &str) -> Vec<u8> {
    let raw = fixture();
    let n = u64::from_le_bytes(raw[..8].try_into().unwrap()) as usize;
    let mut out = (header.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(&raw[8 + n..]);
    out
}

fn header() -> String {
    let raw = fixture();
    let n = u64::from_le_bytes(raw[..8].try_into().unwrap()) as usize;
    String::from_utf8(raw[8..8 + n].to_vec()).unwrap()
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn mutated_model_files(
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..6),
        cut in any::<prop::sample::Index>(),
        do_cut in any::<bool>(),
    ) {
        let mut bytes = fixture().to_vec();
        for (i, b) in flips {
            let i = i.index(bytes.len());
            bytes[i] ^= b;
        }
        if do_cut {
            bytes.truncate(cut.index(bytes.len() + 1));
        }
        check(&bytes);
    }

    #[test]
    fn header_length_claims(len in prop_oneof![any::<u64>(), Just(u64::MAX), 0u64..100_000]) {
        let mut bytes = fixture().to_vec();
        bytes[..8].copy_from_slice(&len.to_le_bytes());
        check(&bytes);
    }

    #[test]
    fn rewritten_metadata_numbers(at in any::<prop::sample::Index>(), digits in "[0-9]{1,20}|-[0-9]{1,5}|1e30[0-9]") {
        // Replace one run of digits in the JSON header (shapes, offsets, config values).
        let h = header();
        let runs: Vec<(usize, usize)> = h
            .char_indices()
            .filter(|&(i, c)| c.is_ascii_digit() && (i == 0 || !h.as_bytes()[i - 1].is_ascii_digit()))
            .map(|(i, _)| (i, h[i..].find(|c: char| !c.is_ascii_digit()).map_or(h.len(), |k| i + k)))
            .collect();
        let (lo, hi) = runs[at.index(runs.len())];
        check(&with_header(&format!("{}{digits}{}", &h[..lo], &h[hi..])));
    }

    #[test]
    fn arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        check(&bytes);
    }
}
