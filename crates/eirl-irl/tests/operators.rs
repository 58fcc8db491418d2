//! Simulated operators, the protocol, channels, qualification and reward recovery.
#![expect(clippy::unwrap_used, reason = "test helpers outside #[test] functions unwrap known-good values")]

use eirl_gridworld::{Action, Dynamics, GridMap, GridWorld};
use eirl_irl::{
    ApprenticeshipParams, CommandChannel, ConfusionChannel, Demonstrations, ExpertGuide, Features,
    OperatorModel, PerfectChannel, Policy, ProtocolParams, Status, apprenticeship, eirl_plan,
    empirical_expectations, feature_expectations, simulate_operators,
};
use eirl_rl::{Behaviour, QParams};
use rand::SeedableRng;

fn world() -> GridWorld {
    GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap()
}

fn greedy_path(world: &GridWorld, policy: &[u8]) -> Vec<usize> {
    let map = world.map();
    let mut s = map.start();
    let mut path = vec![s];
    while !map.is_terminal(s) && path.len() < 200 {
        s = map.neighbor(s, Action::ALL[policy[s] as usize]);
        path.push(s);
    }
    path
}

#[test]
fn protocol_shape_seeds_and_validity() {
    let world = world();
    let params = ProtocolParams::default();
    let demos = simulate_operators(&world, &OperatorModel::default(), &mut PerfectChannel, &params).unwrap();
    assert_eq!(demos.len(), 50);
    let again = simulate_operators(&world, &OperatorModel::default(), &mut PerfectChannel, &params).unwrap();
    assert_eq!(demos, again, "same seed, same demonstrations");
    let windy = world.with_dynamics(eirl_gridworld::Dynamics::windy(params.wind)).unwrap();
    for (i, t) in demos.trajectories.iter().enumerate() {
        t.validate(&windy, i).unwrap();
        if t.meta.trial < 6 {
            assert_eq!(t.meta.wind, params.wind);
        }
        if t.meta.wind == 0.0 {
            assert!(!t.wind_pushed());
        }
    }
    let off = demos.trajectories.iter().filter(|t| t.meta.trial >= 6 && t.meta.wind == 0.0).count();
    assert!(off > 0 && off < 20, "{off} of 20 random-wind trials without wind");
    let q = demos.qualified(&world).unwrap();
    assert!(!q.is_empty());
    for t in &q.trajectories {
        assert_eq!(t.steps.len(), 14);
        assert!(t.reached_goal(world.map()) && !t.wind_pushed());
    }
    let bad = ProtocolParams { wind: 1.5, ..Default::default() };
    assert!(simulate_operators(&world, &OperatorModel::default(), &mut PerfectChannel, &bad).is_err());
}

#[test]
fn confusion_channel_samples_its_matrix() {
    let m = vec![0.7, 0.1, 0.1, 0.1, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    let mut ch = ConfusionChannel::new(m, 4, None).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let n = 20_000;
    let hits = (0..n).filter(|_| ch.send(0, &mut rng).unwrap().executed == 0).count();
    assert!((hits as f64 / n as f64 - 0.7).abs() < 0.02);
    assert_eq!(ch.send(1, &mut rng).unwrap().decoded, Some(1));
    // Five classes need a map; the map must cover the four actions.
    let eye5: Vec<f64> = (0..25).map(|i| f64::from(u8::from(i % 6 == 0))).collect();
    assert!(ConfusionChannel::new(eye5.clone(), 5, None).is_err());
    assert!(ConfusionChannel::new(eye5.clone(), 5, Some(vec![0, 1, 2, 2, 2])).is_err());
    let mut ch5 = ConfusionChannel::new(eye5, 5, Some(vec![0, 1, 2, 3, 3])).unwrap();
    assert_eq!(ch5.send(3, &mut rng).unwrap().decoded, Some(3));
    assert!(ConfusionChannel::new(vec![0.5; 16], 4, None).is_err());
    assert!(ConfusionChannel::new(vec![1.0; 3], 4, None).is_err());
    // Operators through a noisy channel: executed actions differ from the intended sometimes.
    let noisy: Vec<f64> = (0..16).map(|i| if i % 5 == 0 { 0.85 } else { 0.05 }).collect();
    let mut ch = ConfusionChannel::new(noisy, 4, None).unwrap();
    let demos =
        simulate_operators(&world(), &OperatorModel::default(), &mut ch, &ProtocolParams::default()).unwrap();
    let steps: Vec<_> = demos.trajectories.iter().flat_map(|t| t.steps.iter()).collect();
    assert!(steps.iter().any(|s| s.intended != Some(s.a)));
    assert!(steps.iter().all(|s| s.decoded.is_some()));
}

#[test]
fn reward_recovery_from_risk_averse_operators() {
    let world = world();
    let model = OperatorModel::risk_averse(0.5, 0.0);
    let greedy: Vec<u8> = model
        .policy(&world)
        .unwrap()
        .chunks(4)
        .map(|p| p.iter().position(|&x| x == 1.0).unwrap() as u8)
        .collect();
    let their_path = greedy_path(&world, &greedy);
    let their_risk = world.map().path_risk(&their_path).unwrap().total;
    let demos = simulate_operators(&world, &model, &mut PerfectChannel, &ProtocolParams::default()).unwrap();
    let qualified = demos.qualified(&world).unwrap();
    assert!(qualified.len() >= 10, "{} qualified", qualified.len());
    let phi = Features::default_for(world.map());
    let mu_e = empirical_expectations(&phi, &qualified.trajectories, 0.9).unwrap();
    let theirs = feature_expectations(&world, &phi, Policy::Deterministic(&greedy), 0.9).unwrap();
    let report = apprenticeship(&world, &phi, &mu_e, &ApprenticeshipParams::default()).unwrap();
    assert_eq!(report.status, Status::Converged, "{:?}", report.margins);
    // Greedy operators on a calm map all take the same path: μ_E is their exact μ.
    let d_theirs: f64 = mu_e.iter().zip(&theirs).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
    assert!(d_theirs < 1e-9);
    assert!(report.best_distance <= 1e-3, "learned μ is {} from theirs", report.best_distance);
    let path = greedy_path(&world, report.policy());
    assert_eq!(world.map().path_risk(&path).unwrap().total, their_risk);
    eprintln!("operators' risk {their_risk}, {} steps", their_path.len() - 1);

    // Boltzmann operators (τ > 0): the mixture of learned policies reaches their μ_E within ε.
    let model = OperatorModel::risk_averse(0.5, 0.1);
    let demos = simulate_operators(&world, &model, &mut PerfectChannel, &ProtocolParams::default()).unwrap();
    let qualified = demos.qualified(&world).unwrap();
    let mu_e = empirical_expectations(&phi, &qualified.trajectories, 0.9).unwrap();
    let report = apprenticeship(&world, &phi, &mu_e, &ApprenticeshipParams::default()).unwrap();
    eprintln!("boltzmann: {} qualified, margins {:?}", qualified.len(), report.margins);
    assert_eq!(report.status, Status::Converged);
    assert!(report.mixture.distance <= 1e-3 + 1e-6, "mixture distance {}", report.mixture.distance);
}

#[test]
fn expert_guide_follows_with_probability_lambda() {
    let world = world();
    let demos = eirl_irl::Demonstrations::from_actions(
        &world,
        &["RRRRRRRDDDDDDD", "RRRRRRRDDDDDDD", "DRRRRRRRDDDDDD"],
    )
    .unwrap();
    let mut guide = ExpertGuide::new(&demos, 64, 1.0).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    assert_eq!(guide.choose(0, &[0.0; 4], &mut rng), Some(2)); // RIGHT twice, DOWN once
    assert_eq!(guide.choose(63, &[0.0; 4], &mut rng), None); // never acted there
    assert!(ExpertGuide::new(&demos, 64, 1.5).is_err());
    let phi = Features::default_for(world.map());
    let w = vec![0.0, -0.5, -1.0, -1.0, 1.0, -0.2];
    let params = QParams { episodes: 2_000, seed: 3, ..Default::default() };
    let ql = eirl_plan(&world, &w, &phi, &demos, 0.5, &params).unwrap();
    assert!(ql.successes > 0);
    assert!(eirl_plan(&world, &[1.0], &phi, &demos, 0.5, &params).is_err());
}

#[test]
fn expert_actions_count_each_trajectory_once_per_state_by_its_last_visit() {
    let world = world();
    // Bumping the west wall at the start three times, then east: the start's action is RIGHT,
    // not the LEFT the per-step count would give; a second expert goes DOWN first.
    let demos =
        eirl_irl::Demonstrations::from_actions(&world, &["LLLRRRRRRRDDDDDDD", "DRRRRRRRDDDDDD"]).unwrap();
    let actions = demos.most_frequent_actions(64);
    assert_eq!(actions[0], Some(1)); // one vote each for DOWN and RIGHT: the tie goes to DOWN
    let one = eirl_irl::Demonstrations::from_actions(&world, &["LLLRRRRRRRDDDDDDD"]).unwrap();
    assert_eq!(one.most_frequent_actions(64)[0], Some(2));
    // a plain shortest path: every visited state keeps its one action
    let straight = eirl_irl::Demonstrations::from_actions(&world, &["RRRRRRRDDDDDDD"]).unwrap();
    let a = straight.most_frequent_actions(64);
    assert_eq!((a[0], a[7], a[15], a[63]), (Some(2), Some(1), Some(1), None));
}

#[test]
fn rollout_demonstrations_flag_exactly_the_samplers_pushes() {
    // Independent replay: the same seeded stream through GridWorld::sample_step gives the same
    // states, and a push is flagged exactly where the sampler pushed (slip included, where a
    // landing cell other than the move's is no evidence of wind).
    let map = GridMap::builtin("8x8").expect("the 8x8 map");
    let world = GridWorld::new(
        map.clone(),
        eirl_gridworld::WorldParams { dynamics: Dynamics::slippery(0.6, 0.3), ..Default::default() },
    )
    .expect("a valid world");
    let policy = eirl_rl::astar_policy(&map);
    let seeds: Vec<u64> = (0..20).collect();
    let demos = Demonstrations::from_rollouts(&world, &policy, &seeds, "astar").expect("rollouts");
    demos.validate(&world).expect("the rollouts are valid demonstrations");
    let (mut pushes, mut slips) = (0, 0);
    for (t, &seed) in demos.trajectories.iter().zip(&seeds) {
        assert_eq!((t.meta.seed, t.meta.wind, t.meta.operator.as_str()), (Some(seed), 0.3, "astar"));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        for st in &t.steps {
            let want = world.sample_step(st.s, usize::from(st.a), &mut rng);
            assert_eq!((st.s_next, st.wind_pushed), (want.next, want.push.is_some()));
            pushes += usize::from(st.wind_pushed);
            slips += usize::from(!st.wind_pushed && st.s_next != world.intended(st.s, usize::from(st.a)));
        }
    }
    assert!(pushes > 0 && slips > 0, "{pushes} pushes, {slips} slips");
}
