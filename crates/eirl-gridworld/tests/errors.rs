//! Every error a user can trigger, one test per `Error` variant, with its message.

use eirl_gridworld::{Dynamics, Error, GridMap, GridWorld, RewardSchedule, TransitionModel, WorldParams};

fn map8() -> GridMap {
    GridMap::builtin("8x8").expect("the built-in 8x8 map parses")
}

#[test]
fn empty_map() {
    assert_eq!(GridMap::from_rows::<&str>(&[]), Err(Error::EmptyMap));
    assert_eq!(GridMap::from_rows(&["", ""]), Err(Error::EmptyMap));
    assert_eq!(GridMap::parse("# only a comment\n\n"), Err(Error::EmptyMap));
    assert_eq!(GridMap::from_tiles(2, 2, vec![]), Err(Error::EmptyMap));
    assert!(Error::EmptyMap.to_string().starts_with("the map is empty"));
}

#[test]
fn ragged_row() {
    let e = GridMap::from_rows(&["SFF", "FFFF", "FFG"]).unwrap_err();
    assert_eq!(e, Error::RaggedRow { row: 1, len: 4, expected: 3 });
    assert!(e.to_string().contains("row 1 has 4 cells"), "{e}");
}

#[test]
fn unknown_tile() {
    let e = GridMap::from_rows(&["SFF", "FFx", "FFG"]).unwrap_err();
    assert_eq!(e, Error::UnknownTile { row: 1, col: 2, ch: 'x' });
    assert!(e.to_string().contains("'x' at row 1, column 2"), "{e}");
    // Lower-case tiles are not accepted either.
    assert!(matches!(GridMap::from_rows(&["sG"]), Err(Error::UnknownTile { row: 0, col: 0, ch: 's' })));
}

#[test]
fn start_count() {
    assert_eq!(GridMap::from_rows(&["FFF", "FFG"]), Err(Error::StartCount { count: 0 }));
    let e = GridMap::from_rows(&["SFS", "SFG"]).unwrap_err();
    assert_eq!(e, Error::StartCount { count: 3 });
    assert!(e.to_string().contains("3 start cells"), "{e}");
}

#[test]
fn no_goal() {
    assert_eq!(GridMap::from_rows(&["SFF", "FHF"]), Err(Error::NoGoal));
}

#[test]
fn unknown_map() {
    let e = GridMap::builtin("16x16").unwrap_err();
    assert_eq!(e, Error::UnknownMap("16x16".into()));
    assert!(e.to_string().contains("\"16x16\""), "{e}");
}

#[test]
fn bad_map_spec() {
    for spec in ["random:8", "random:x:0.8:0", "random:8:y:0", "random:8:0.8:-1", "random:8:0.8:0:1"] {
        let e = spec.parse::<GridMap>().unwrap_err();
        assert!(matches!(&e, Error::BadMapSpec { spec: s, .. } if s == spec), "{spec}: {e:?}");
        assert!(e.to_string().contains(spec), "{e}");
    }
}

#[test]
fn map_file() {
    let dir = std::env::temp_dir().join(format!("eirl-map-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("ok");
    let missing = dir.join("none.txt");
    let e = GridMap::load(missing.to_str().expect("ok")).expect_err("an error");
    assert!(matches!(&e, Error::MapFile { why, .. } if why == "does not exist"), "{e:?}");
    assert!(e.to_string().contains("none.txt") && e.to_string().contains("does not exist"), "{e}");
    let binary = dir.join("binary.map");
    std::fs::write(&binary, [0xff, 0xfe, b'S', b'G']).expect("ok");
    let e = GridMap::load(binary.to_str().expect("ok")).expect_err("an error");
    assert!(matches!(&e, Error::MapFile { why, .. } if why.starts_with("is not text")), "{e:?}");
    let good = dir.join("good.txt");
    std::fs::write(&good, "# a comment\nSF\n\nHG\n").expect("ok");
    assert_eq!(GridMap::load(good.to_str().expect("ok")).expect("ok").to_rows(), ["SF", "HG"]);
    assert_eq!(GridMap::load(" 8x8 ").expect("ok"), map8());
    std::fs::remove_dir_all(&dir).expect("ok");
}

#[test]
fn invalid_parameter() {
    let bad = |r: eirl_gridworld::Result<GridWorld>, name: &str| match r {
        Err(Error::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
        other => panic!("expected InvalidParameter({name}), got {other:?}"),
    };
    let params = |dynamics, reward, max_steps| WorldParams { dynamics, reward, max_steps };
    let d = |slippery, success_rate, wind| Dynamics { slippery, success_rate, wind };
    let r = RewardSchedule::default();
    bad(GridWorld::new(map8(), params(d(false, 1.0 / 3.0, 1.5), r, None)), "wind");
    bad(GridWorld::new(map8(), params(d(false, 1.0 / 3.0, -0.1), r, None)), "wind");
    bad(GridWorld::new(map8(), params(d(false, 1.0 / 3.0, f64::NAN), r, None)), "wind");
    bad(GridWorld::new(map8(), params(d(true, 1.1, 0.0), r, None)), "success_rate");
    bad(GridWorld::new(map8(), params(d(true, f64::NAN, 0.0), r, None)), "success_rate");
    let nan_goal = RewardSchedule { goal: f64::NAN, ..r };
    bad(GridWorld::new(map8(), params(Dynamics::default(), nan_goal, None)), "reward.goal");
    let inf_hole = RewardSchedule { hole: f64::NEG_INFINITY, ..r };
    bad(GridWorld::new(map8(), params(Dynamics::default(), inf_hole, None)), "reward.hole");
    let inf_frozen = RewardSchedule { frozen: f64::INFINITY, ..r };
    bad(GridWorld::new(map8(), params(Dynamics::default(), inf_frozen, None)), "reward.frozen");
    bad(GridWorld::new(map8(), params(Dynamics::default(), r, Some(0))), "max_steps");
    let w = GridWorld::deterministic(map8()).unwrap();
    bad(w.with_dynamics(Dynamics::windy(2.0)), "wind");
    bad(w.with_reward(RewardSchedule { goal: f64::NAN, ..r }), "reward.goal");
    assert!(matches!(
        TransitionModel::new(&map8(), &Dynamics::windy(-1.0)),
        Err(Error::InvalidParameter { name: "wind", .. })
    ));
    for (size, p, name) in
        [(0, 0.8, "size"), (1, 0.8, "size"), (8, 0.0, "p"), (8, 1.5, "p"), (8, f64::NAN, "p")]
    {
        match GridMap::random(size, p, 0) {
            Err(Error::InvalidParameter { name: n, value, .. }) => {
                assert_eq!(n, name);
                assert!(!value.is_empty());
            }
            other => panic!("random({size}, {p}): {other:?}"),
        }
    }
    let e = GridWorld::new(map8(), params(d(false, 1.0 / 3.0, 1.5), r, None)).unwrap_err();
    assert!(e.to_string().contains("`wind` = 1.5"), "{e}");
}

#[test]
fn unsolvable() {
    let e = GridMap::random(32, 0.1, 0).unwrap_err();
    assert!(matches!(e, Error::Unsolvable { size: 32, tries: 1000, .. }), "{e:?}");
    assert!(e.to_string().contains("raise `p`"), "{e}");
}

#[test]
fn invalid_action() {
    let w = GridWorld::deterministic(map8()).unwrap();
    let mut env = w.env();
    env.reset(Some(0));
    assert_eq!(env.step(4), Err(Error::InvalidAction(4)));
    assert!(env.step(usize::MAX).unwrap_err().to_string().contains("invalid action"));
    assert_eq!(eirl_gridworld::Action::from_index(-1), Err(Error::InvalidAction(-1)));
    // A bad action does not advance the episode.
    assert_eq!((env.state(), env.steps()), (0, 0));
}

#[test]
fn invalid_state() {
    let map = map8();
    assert_eq!(map.path_risk(&[0, 64]), Err(Error::InvalidState { state: 64, n_states: 64 }));
    assert!(map.check_path(&[100]).unwrap_err().to_string().contains("invalid state 100"));
}

#[test]
fn broken_path() {
    let map = map8();
    assert_eq!(map.path_risk(&[0, 1, 3]), Err(Error::BrokenPath { index: 2, from: 1, to: 3 }));
    // Row wrap-around is not a move: 7 (end of row 0) to 8 (start of row 1).
    assert_eq!(map.check_path(&[7, 8]), Err(Error::BrokenPath { index: 1, from: 7, to: 8 }));
    // Diagonals are not moves.
    assert!(matches!(map.check_path(&[0, 9]), Err(Error::BrokenPath { .. })));
}

#[test]
fn too_large() {
    let w = GridWorld::deterministic(GridMap::random(64, 0.9, 0).unwrap()).unwrap();
    let e = w.model().to_dense(1 << 20).unwrap_err();
    assert_eq!(e, Error::TooLarge { n_states: 4096, bytes: 4096 * 4 * 4096 * 8, limit: 1 << 20 });
    assert!(e.to_string().contains("sparse model"), "{e}");
    assert!(w.model().to_dense(4096 * 4 * 4096 * 8).is_ok());
}

#[test]
fn not_reset() {
    let w = GridWorld::deterministic(map8()).unwrap();
    let mut env = w.env();
    assert_eq!(env.step(0), Err(Error::NotReset));
    env.reset(None);
    assert!(env.step(0).is_ok());
}

#[test]
fn bad_vector() {
    let w = GridWorld::deterministic(map8()).unwrap();
    assert_eq!(
        w.check_state_vector("state reward", &[0.0; 3]),
        Err(Error::BadVector { what: "state reward", expected: 64, got: "3".into() })
    );
    let mut v = vec![0.0; 64];
    v[10] = f64::NAN;
    let e = w.check_state_vector("state reward", &v).unwrap_err();
    assert!(e.to_string().contains("non-finite value at index 10"), "{e}");
    v[10] = 1.0;
    assert!(w.check_state_vector("state reward", &v).is_ok());
}

#[test]
fn size_limit() {
    // size × size wrapped to 0 for 2^32 (then a panic); every map size is checked first.
    for size in [1usize << 32, 1 << 31, 2049, usize::MAX] {
        let e = GridMap::random(size, 0.8, 0).unwrap_err();
        assert!(matches!(e, Error::SizeLimit { what: "a random map", .. }), "{size}: {e:?}");
        assert!(e.to_string().contains("over the limit of 4194304"), "{e}");
    }
    let e = "random:100000:0.8:1".parse::<GridMap>().unwrap_err();
    assert!(matches!(e, Error::SizeLimit { .. }), "{e:?}");
    let wide = "S".to_string() + &"F".repeat(3000);
    let rows: Vec<String> =
        std::iter::once(wide).chain(std::iter::repeat_n("F".repeat(3001), 3000)).collect();
    assert!(matches!(GridMap::from_rows(&rows), Err(Error::SizeLimit { what: "a map", .. })));
    assert!(matches!(GridMap::from_tiles(usize::MAX, 2, vec![]), Err(Error::EmptyMap)));
    let e = eirl_gridworld::limits::try_vec::<f64>("features", 1 << 40).unwrap_err();
    assert!(e.to_string().contains("features of 1099511627776 elements"), "{e}");
}

#[test]
fn rewards_over_the_magnitude_limit() {
    for r in [1e308, -1e101, f64::INFINITY] {
        let reward = RewardSchedule { goal: r, hole: 0.0, frozen: 0.0 };
        let e = GridWorld::new(map8(), WorldParams { reward, ..Default::default() }).unwrap_err();
        assert!(matches!(e, Error::InvalidParameter { name: "reward.goal", .. }), "{e:?}");
    }
    let reward = RewardSchedule { goal: 1e100, hole: -1e100, frozen: 0.0 };
    assert!(GridWorld::new(map8(), WorldParams { reward, ..Default::default() }).is_ok());
}

#[test]
fn interrupted() {
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;
    let flag = Arc::new(AtomicBool::new(true));
    let r = eirl_gridworld::limits::with_stop_flag(flag, eirl_gridworld::limits::check_interrupt);
    assert_eq!(r, Err(Error::Interrupted));
    assert_eq!(Error::Interrupted.to_string(), "interrupted");
}
