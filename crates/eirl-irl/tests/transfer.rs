//! The transfer benchmark's planning rule and per-map invariants.
#![expect(clippy::unwrap_used, reason = "test helpers outside #[test] functions unwrap known-good values")]

use eirl_gridworld::{GridMap, GridWorld};
use eirl_irl::transfer::{
    ChannelSpec, FeatureKind, Horizon, MapSetup, SourceConfig, evaluate_map, learn_from_operators,
    learn_source, scaled_reward, summarize,
};
use eirl_rl::{Reward, ViParams, bfs_distance, value_iteration};

/// Whether the greedy wind-free path of the value-iteration plan of the learned reward on `map`
/// under `horizon` reaches the goal.
fn reaches(map: &GridMap, w: &eirl_irl::transfer::LearnedReward, horizon: Horizon) -> bool {
    let world = GridWorld::deterministic(map.clone()).unwrap();
    let p = horizon.planning(w.gamma, w.source_length, bfs_distance(map).unwrap());
    let r = scaled_reward(map, &w.state_reward(map).unwrap(), p.scale);
    let vi = value_iteration(
        &world,
        Reward::PerState(&r),
        &ViParams { gamma: p.gamma, max_iter: 1_000_000, ..Default::default() },
    )
    .unwrap();
    let mut s = map.start();
    for _ in 0..world.max_steps() {
        if map.is_terminal(s) {
            break;
        }
        s = map.neighbor(s, eirl_gridworld::Action::ALL[usize::from(vi.policy[s])]);
    }
    map.goals().contains(&s)
}

#[test]
fn the_time_scaled_rule_keeps_plans_goal_reaching_from_8_to_256_cells_wide() {
    let w = learn_from_operators(
        "eirl",
        &SourceConfig::default(),
        0.5,
        &ChannelSpec::perfect(),
        FeatureKind::Default,
    )
    .unwrap();
    let mut fixed_failures = 0;
    for (size, seeds) in [(8usize, 0..6u64), (16, 0..4), (32, 0..4), (64, 0..2), (128, 0..1), (256, 0..1)] {
        for seed in seeds {
            let map = GridMap::random(size, 0.8, 1000 + seed).unwrap();
            assert!(
                reaches(&map, &w, Horizon::TimeScaled),
                "time-scaled plan fails on random:{size}:0.8:{}",
                1000 + seed
            );
            if (16..=64).contains(&size) && !reaches(&map, &w, Horizon::Fixed) {
                fixed_failures += 1;
            }
        }
    }
    // The control that could have come out otherwise: the paper's fixed γ = 0.9 does fail there.
    assert!(fixed_failures > 0, "the fixed γ = 0.9 reached the goal everywhere: the rule would be untested");
}

#[test]
fn per_map_invariants_hold() {
    let cfg = SourceConfig::default();
    let channels = [ChannelSpec { name: "0.6".into(), accuracy: Some(0.6), ..Default::default() }];
    let src = learn_source(&cfg, &ChannelSpec::perfect(), None, &channels).unwrap();
    let setup = MapSetup {
        rewards: src.rewards.clone(),
        channels: src.channels.iter().filter_map(|c| c.reward.clone()).collect(),
        operator: eirl_irl::OperatorReward::default().into(),
        horizon: Horizon::TimeScaled,
        winds: vec![0.0, 0.2],
        shaped_seeds: 2,
        episodes: 2_000,
        paths: true,
    };
    let maps: Vec<_> =
        ["random:8:0.8:7", "random:12:0.8:3"].iter().map(|s| evaluate_map(s, &setup).unwrap()).collect();
    for m in &maps {
        let map: GridMap = m.map.parse().unwrap();
        let oracle = &m.methods["oracle"];
        assert!(oracle.evd.unwrap().abs() < 1e-6, "oracle EVD {:?}", oracle.evd);
        assert!(m.v_star >= m.v_uniform);
        let o = m.methods["astar"].orders.as_ref().unwrap();
        assert_eq!(o.n, 24);
        assert!(o.min.unwrap() <= o.mean.unwrap() && o.mean.unwrap() <= o.max.unwrap());
        for (name, r) in &m.methods {
            assert!(!r.path.is_empty(), "{name} has no path");
            let risk = map.path_risk(&r.path).unwrap().total;
            assert_eq!(risk, r.risk, "{name}: risk {} but path_risk {risk}", r.risk);
            for w in r.winds.values() {
                assert!((w.success + w.hole + w.truncation - 1.0).abs() < 1e-9, "{name}");
            }
            // No policy beats the oracle on the operators' reward.
            assert!(r.evd.unwrap() > -1e-6, "{name}: EVD {:?}", r.evd);
        }
        // Wind 0 is the deterministic world: success is 1 exactly when the greedy path reaches.
        for (name, r) in &m.methods {
            assert_eq!(r.winds["0"].success == 1.0, r.reached_goal, "{name}");
        }
    }
    let s = summarize(&maps);
    assert_eq!(s.all.maps, 2);
    assert_eq!(s.targets.len(), 7);
    assert!(s.channels.contains_key("0.6"));
}

#[test]
fn pooling_a_map_with_itself_learns_what_the_map_alone_does() {
    use eirl_irl::{
        ApprenticeshipParams, Demonstrations, Features, PooledMap, apprenticeship, apprenticeship_pooled,
    };
    let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
    let demos = Demonstrations::from_actions(&world, &["RRRRRRRDDDDDDD", "RRRRRRDRDDDDDD"]).unwrap();
    let phi = Features::default_for(world.map());
    let mu = eirl_irl::empirical_expectations(&phi, &demos.trajectories, 0.9).unwrap();
    let params = ApprenticeshipParams::default();
    let alone = apprenticeship(&world, &phi, &mu, &params).unwrap();
    let half = PooledMap { world: &world, features: &phi, weight: 0.5 };
    let pooled = apprenticeship_pooled(&[half, half], &mu, &params).unwrap();
    assert_eq!(pooled.iterations, alone.iterations);
    for (a, b) in pooled.w().iter().zip(alone.w()) {
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }
    assert_eq!(pooled.policy().len(), 2 * world.n_states());
    assert!(apprenticeship_pooled(&[], &mu, &params).is_err());
    let zero = PooledMap { weight: 0.0, ..half };
    assert!(apprenticeship_pooled(&[zero], &mu, &params).is_err());
}
