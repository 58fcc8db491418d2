//! Feature expectations: exact against Monte-Carlo, and the terminal convention.

use eirl_gridworld::{Dynamics, GridMap, GridWorld, WorldParams};
use eirl_irl::{
    Demonstrations, Features, Policy, discounted_occupancy, empirical_expectations, feature_expectations,
    feature_expectations_mc,
};

#[test]
fn exact_matches_monte_carlo_on_a_windy_slippery_world() {
    let world = GridWorld::new(
        GridMap::builtin("8x8").unwrap(),
        WorldParams { dynamics: Dynamics::slippery(0.8, 0.2), ..Default::default() },
    )
    .unwrap();
    let phi = Features::default_for(world.map());
    let policy: Vec<u8> = (0..64).map(|s| if s % 8 == 7 { 1 } else { 2 }).collect();
    let exact = feature_expectations(&world, &phi, Policy::Deterministic(&policy), 0.9).unwrap();
    let mc =
        feature_expectations_mc(&world, &phi, Policy::Deterministic(&policy), 0.9, 40_000, None, 3).unwrap();
    for (e, m) in exact.iter().zip(&mc) {
        assert!((e - m).abs() < 0.03, "exact {exact:?}\nmc {mc:?}");
    }
    // A stochastic policy too: uniform.
    let uniform = vec![0.25; 64 * 4];
    let exact = feature_expectations(&world, &phi, Policy::Stochastic(&uniform), 0.9).unwrap();
    let mc =
        feature_expectations_mc(&world, &phi, Policy::Stochastic(&uniform), 0.9, 40_000, None, 4).unwrap();
    for (e, m) in exact.iter().zip(&mc) {
        assert!((e - m).abs() < 0.03, "exact {exact:?}\nmc {mc:?}");
    }
}

#[test]
fn terminal_states_count_once_and_match_the_empirical_mean() {
    let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
    let phi = Features::one_hot(world.map()).unwrap();
    let demos = Demonstrations::from_actions(&world, &["RRRRRRRDDDDDDD"]).unwrap();
    let mut policy = vec![0u8; 64];
    for st in &demos.trajectories[0].steps {
        policy[st.s] = st.a;
    }
    let exact = feature_expectations(&world, &phi, Policy::Deterministic(&policy), 0.9).unwrap();
    let emp = empirical_expectations(&phi, &demos.trajectories, 0.9).unwrap();
    for (e, m) in exact.iter().zip(&emp) {
        assert!((e - m).abs() < 1e-12);
    }
    assert!((exact[63] - 0.9f64.powi(14)).abs() < 1e-12);
    // The occupancy of a policy that never ends sums to 1/(1 − γ).
    let stay = vec![0u8; 64];
    let d = discounted_occupancy(&world, Policy::Deterministic(&stay), 0.9).unwrap();
    assert!((d.iter().sum::<f64>() - 10.0).abs() < 1e-10);
    assert!(discounted_occupancy(&world, Policy::Deterministic(&stay), 1.0).is_err());
    assert!(discounted_occupancy(&world, Policy::Deterministic(&[0, 1]), 0.9).is_err());
    assert!(discounted_occupancy(&world, Policy::Deterministic(&[7; 64]), 0.9).is_err());
}

#[test]
fn exact_scales_to_64x64() {
    let world = GridWorld::new(
        GridMap::random(64, 0.8, 5).unwrap(),
        WorldParams { dynamics: Dynamics::windy(0.1), ..Default::default() },
    )
    .unwrap();
    let phi = Features::default_for(world.map());
    let uniform = vec![0.25; 64 * 64 * 4];
    let mu = feature_expectations(&world, &phi, Policy::Stochastic(&uniform), 0.99).unwrap();
    assert!(mu.iter().all(|x| x.is_finite()));
}
