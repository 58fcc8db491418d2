//! The 8×8 scenario: five safe expert paths of risk 4 on the deterministic map.
#![expect(clippy::unwrap_used, reason = "test helpers outside #[test] functions unwrap known-good values")]

use eirl_gridworld::{Action, GridMap, GridWorld};
use eirl_irl::{
    ApprenticeshipParams, Demonstrations, Features, Method, Status, apprenticeship, empirical_expectations,
};
use eirl_rl::{Epsilon, QParams, Reward, q_learning};

/// The states visited by following `policy` from the start (at most `limit` steps).
fn greedy_path(world: &GridWorld, policy: &[u8], limit: usize) -> Vec<usize> {
    let map = world.map();
    let mut s = map.start();
    let mut path = vec![s];
    for _ in 0..limit {
        if map.is_terminal(s) {
            break;
        }
        s = map.neighbor(s, Action::ALL[policy[s] as usize]);
        path.push(s);
    }
    path
}

fn letters(map: &GridMap, path: &[usize]) -> String {
    path.windows(2)
        .map(|p| Action::ALL.iter().find(|&&a| map.neighbor(p[0], a) == p[1]).unwrap().letter())
        .collect()
}

/// Five distinct shortest paths of risk 4, by enumeration.
fn expert_paths(world: &GridWorld) -> Vec<String> {
    let map = world.map();
    let all = eirl_rl::enumerate_shortest_paths(map, 100_000).unwrap();
    let safe: Vec<String> =
        all.iter().filter(|p| map.path_risk(p).unwrap().total == 4.0).map(|p| letters(map, p)).collect();
    assert!(safe.len() >= 5, "only {} shortest paths of risk 4", safe.len());
    assert!(safe.contains(&"RRRRRRRDDDDDDD".to_string()));
    safe.into_iter().take(5).collect()
}

fn setup() -> (GridWorld, Features, Vec<f64>, Vec<String>) {
    let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
    let paths = expert_paths(&world);
    let demos = Demonstrations::from_actions(&world, &paths).unwrap();
    demos.validate(&world).unwrap();
    let phi = Features::default_for(world.map());
    let mu_e = empirical_expectations(&phi, &demos.trajectories, 0.9).unwrap();
    (world, phi, mu_e, paths)
}

#[test]
fn max_margin_converges_to_the_experts_risk() {
    let (world, phi, mu_e, paths) = setup();
    let report = apprenticeship(&world, &phi, &mu_e, &ApprenticeshipParams::default()).unwrap();
    eprintln!("experts {paths:?}\nmargins {:?}", report.margins);
    assert_eq!(report.status, Status::Converged, "margins {:?}", report.margins);
    assert!(*report.margins.last().unwrap() <= 1e-3);
    for pair in report.margins.windows(2) {
        assert!(pair[1] <= pair[0] + 1e-7, "margins increased: {:?}", report.margins);
    }
    let path = greedy_path(&world, report.policy(), 200);
    let risk = world.map().path_risk(&path).unwrap();
    eprintln!("learned {} risk {}", letters(world.map(), &path), risk.total);
    assert!(world.map().goals().contains(path.last().unwrap()));
    assert_eq!(risk.total, 4.0);
    assert_eq!(path.len(), 15);
    assert!(report.mixture.distance <= 1e-3 + 1e-6, "mixture distance {}", report.mixture.distance);

    // Q-learning on the learned reward reaches the goal on a path of the experts' risk.
    let reward = phi.state_reward(report.w()).unwrap();
    let params = QParams { episodes: 60_000, epsilon: Epsilon::Fixed(0.1), seed: 1, ..Default::default() };
    let ql = q_learning(&world, Reward::PerState(&reward), &params, None).unwrap();
    let path = greedy_path(&world, &ql.policy(), 200);
    let risk = world.map().path_risk(&path).unwrap();
    eprintln!("q-learning {} risk {}", letters(world.map(), &path), risk.total);
    assert!(world.map().goals().contains(path.last().unwrap()));
    assert_eq!(risk.total, 4.0);
}

#[test]
fn projection_keeps_the_best_iterate() {
    let (world, phi, mu_e, _) = setup();
    let params = ApprenticeshipParams { method: Method::Projection, ..Default::default() };
    let report = apprenticeship(&world, &phi, &mu_e, &params).unwrap();
    eprintln!("projection {:?} margins {:?}", report.status, report.margins);
    let path = greedy_path(&world, report.policy(), 200);
    assert!(world.map().goals().contains(path.last().unwrap()));
    assert_eq!(world.map().path_risk(&path).unwrap().total, 4.0);
    let min_dist = report.mus.iter().map(|m| eirl_distance(m, &mu_e)).fold(f64::INFINITY, f64::min);
    assert_eq!(report.best_distance, min_dist);
}

fn eirl_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}

#[test]
fn q_learning_as_the_inner_solver() {
    let (world, phi, mu_e, _) = setup();
    let inner = eirl_irl::InnerSolver::QLearning(QParams { episodes: 20_000, seed: 4, ..Default::default() });
    let params = ApprenticeshipParams { inner, max_iter: 10, ..Default::default() };
    let report = apprenticeship(&world, &phi, &mu_e, &params).unwrap();
    eprintln!("q-learning inner: {:?} margins {:?}", report.status, report.margins);
    assert!(report.iterations >= 1 && report.inner_times.len() == report.policies.len());
    let path = greedy_path(&world, report.policy(), 200);
    assert!(world.map().goals().contains(path.last().unwrap()), "{path:?}");
}
