//! Fuzzing the MCAP reader (proptest): arbitrary bytes, and valid demonstration files with bytes
//! flipped, cut, spliced or a length field overwritten, give a demonstration set or a typed error —
//! never a panic, never an allocation sized from a claim in the file. A set that reads back
//! writes and reads again unchanged. Cases: `EIRL_FUZZ_CASES` (default 256).
#![expect(clippy::unwrap_used, reason = "test helpers unwrap the known-good fixture")]

use eirl_gridworld::{GridMap, GridWorld};
use eirl_irl::{Demonstrations, from_mcap_bytes, to_mcap_bytes};
use proptest::prelude::*;
use std::sync::OnceLock;

fn config() -> ProptestConfig {
    let cases = std::env::var("EIRL_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(256);
    ProptestConfig { cases, failure_persistence: None, ..ProptestConfig::default() }
}

fn valid() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
        let demos =
            Demonstrations::from_actions(&world, &["RRRRRRRDDDDDDD", "RRRRRRDRDDDDDD", "RRRD"]).unwrap();
        to_mcap_bytes(&demos).unwrap()
    })
}

fn check(bytes: &[u8]) {
    if let Ok(demos) = from_mcap_bytes(bytes, "fuzz.mcap") {
        let again = from_mcap_bytes(&to_mcap_bytes(&demos).unwrap(), "again.mcap").unwrap();
        assert_eq!(again, demos);
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..2048)) {
        check(&bytes);
        let mut with_magic = b"\x89MCAP0\r\n".to_vec();
        with_magic.extend_from_slice(&bytes);
        check(&with_magic);
    }

    #[test]
    fn mutated_valid_files(
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..8),
        cut in any::<prop::sample::Index>(),
        do_cut in any::<bool>(),
        field in any::<prop::sample::Index>(),
        value in prop_oneof![Just(u64::MAX), Just(1u64 << 40), any::<u64>()],
    ) {
        let mut bytes = valid().to_vec();
        for (i, b) in flips {
            let i = i.index(bytes.len());
            bytes[i] ^= b;
        }
        // A u64 field overwritten with a huge claim (record lengths, sizes, counts).
        let at = field.index(bytes.len().saturating_sub(8));
        bytes[at..at + 8].copy_from_slice(&value.to_le_bytes());
        if do_cut {
            bytes.truncate(cut.index(bytes.len() + 1));
        }
        check(&bytes);
    }

    #[test]
    fn spliced_valid_files(a in any::<prop::sample::Index>(), b in any::<prop::sample::Index>()) {
        let v = valid();
        let (i, j) = (a.index(v.len()), b.index(v.len()));
        let mut bytes = v[..i].to_vec();
        bytes.extend_from_slice(&v[j..]);
        check(&bytes);
    }
}
