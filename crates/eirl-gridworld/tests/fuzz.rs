//! Fuzzing the map parser (proptest): any text, and text shaped like maps, gives a map or a typed
//! error — never a panic — and every map parsed satisfies the map invariants and round-trips.
//! Cases: `EIRL_FUZZ_CASES` (default 256; `make fuzz` runs many more).

use eirl_gridworld::{Error, GridMap, Tile};
use proptest::prelude::*;

fn config() -> ProptestConfig {
    let cases = std::env::var("EIRL_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(256);
    ProptestConfig { cases, failure_persistence: None, ..ProptestConfig::default() }
}

/// Text made of map characters, separators and specification fragments.
fn maplike() -> impl Strategy<Value = String> {
    let piece = prop_oneof![
        Just("S".to_string()),
        Just("F".to_string()),
        Just("H".to_string()),
        Just("G".to_string()),
        Just("\n".to_string()),
        Just("/".to_string()),
        Just("#".to_string()),
        Just(" ".to_string()),
        Just("random:".to_string()),
        Just(":".to_string()),
        Just("8x8".to_string()),
        "[0-9]{1,22}",
        "[0-9]\\.[0-9]{1,4}",
        "-[0-9]{1,3}",
        "\\PC",
    ];
    prop::collection::vec(piece, 0..60).prop_map(|v| v.concat())
}

fn check(result: Result<GridMap, Error>) {
    match result {
        Ok(map) => {
            assert_eq!(map.n_states(), map.rows() * map.cols());
            assert!(map.n_states() <= eirl_gridworld::limits::MAX_CELLS);
            assert_eq!(map.tiles().iter().filter(|&&t| t == Tile::Start).count(), 1);
            assert!(!map.goals().is_empty());
            assert_eq!(GridMap::from_rows(&map.to_rows()), Ok(map));
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn any_text_parses_or_errs(text in "\\PC{0,200}") {
        check(GridMap::parse(&text));
        check(text.parse::<GridMap>());
    }

    #[test]
    fn maplike_text_parses_or_errs(text in maplike()) {
        check(GridMap::parse(&text));
        check(text.parse::<GridMap>());
        check(GridMap::from_rows(&text.split('/').collect::<Vec<_>>()));
    }

    #[test]
    fn random_specs_with_any_numbers(size in prop_oneof![0usize..40, any::<usize>()], p in any::<f64>(), seed in any::<u64>()) {
        check(format!("random:{size}:{p}:{seed}").parse::<GridMap>());
    }
}
