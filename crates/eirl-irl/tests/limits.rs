//! Hostile sizes and inputs in eirl-irl: typed errors, never a panic or an abort.
#![expect(clippy::unwrap_used, reason = "test helpers unwrap known-good values")]

use eirl_gridworld::{Error as GwError, GridMap, GridWorld, limits};
use eirl_irl::{
    DemoStep, Demonstrations, Error, Features, OperatorModel, PerfectChannel, ProtocolParams, Trajectory,
    TrajectoryMeta, Voting, simulate_operators, write_mcap,
};

fn world8() -> GridWorld {
    GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap()
}

#[test]
fn protocol_sizes_are_checked_before_allocation() {
    for (operators, trials) in [(1usize << 60, 2usize), (1 << 40, 1 << 40), (1_000_000_000, 10)] {
        let params = ProtocolParams { operators, trials, ..Default::default() };
        let e = simulate_operators(&world8(), &OperatorModel::default(), &mut PerfectChannel, &params)
            .unwrap_err();
        assert!(matches!(e, Error::GridWorld(GwError::SizeLimit { .. })), "{e:?}");
    }
    let e = Voting::new(PerfectChannel, 4_000_000_000).unwrap_err();
    assert!(matches!(e, Error::GridWorld(GwError::SizeLimit { what: "votes per command", .. })), "{e:?}");
    assert!(Voting::new(PerfectChannel, limits::MAX_VOTES).is_ok());
}

#[test]
fn one_hot_features_of_a_large_map_are_a_size_error() {
    let e = Features::one_hot(&GridMap::random(256, 0.8, 0).unwrap()).unwrap_err();
    assert!(e.to_string().contains("34359738368 bytes"), "{e}");
    assert_eq!(Features::one_hot(&GridMap::builtin("4x4").unwrap()).unwrap().k(), 16);
}

#[test]
fn a_guide_is_validated_as_recorded() {
    let world = world8();
    let bad = Demonstrations::new(vec![Trajectory {
        meta: TrajectoryMeta { operator: "x".into(), trial: 0, wind: 0.0, seed: None },
        steps: vec![DemoStep::new(0, 2, 63)],
    }]);
    assert!(matches!(bad.validate_as_recorded(&world), Err(Error::InvalidTrajectory { .. })));
    // A wind push is valid under the wind the trajectory was recorded with.
    let mut pushed = DemoStep::new(0, 2, 9);
    pushed.wind_pushed = true;
    let windy = Demonstrations::new(vec![Trajectory {
        meta: TrajectoryMeta { operator: "x".into(), trial: 0, wind: 0.3, seed: None },
        steps: vec![pushed],
    }]);
    assert!(windy.validate(&world).is_err());
    assert!(windy.validate_as_recorded(&world).is_ok());
    assert!(Demonstrations::default().validate_as_recorded(&world).is_ok());
}

#[test]
fn concurrent_saves_to_one_path_do_not_collide() {
    let dir = std::env::temp_dir().join(format!("eirl-irl-concurrent-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("same.mcap");
    let world = world8();
    let sets: Vec<Demonstrations> = ["RRRRRRRDDDDDDD", "RRRRRRDRDDDDDD", "RRRRRDRRDDDDDD", "RRRRDRRRDDDDDD"]
        .iter()
        .map(|a| Demonstrations::from_actions(&world, &[a]).unwrap())
        .collect();
    std::thread::scope(|s| {
        for d in &sets {
            let path = &path;
            s.spawn(move || {
                for _ in 0..20 {
                    write_mcap(d, path).unwrap();
                }
            });
        }
    });
    let back = eirl_irl::read_mcap(&path).unwrap();
    assert!(sets.contains(&back));
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 1, "{left:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}
