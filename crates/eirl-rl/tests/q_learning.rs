//! Q-learning: reaches the optimal value on the deterministic 8×8 map; hook; errors.

use eirl_gridworld::{Dynamics, GridMap, GridWorld, RewardSchedule, WorldParams};
use eirl_rl::{
    Behaviour, Epsilon, Error, QParams, Reward, ViParams, evaluate_exact, q_learning, value_iteration,
};
use rand_chacha::ChaCha8Rng;

fn det8(reward: RewardSchedule) -> GridWorld {
    GridWorld::new(GridMap::builtin("8x8").expect("built-in"), WorldParams { reward, ..Default::default() })
        .expect("valid world")
}

/// Tolerance of the start-state value: with deterministic moves each update on the optimal
/// path contracts the error by (1 − α) per visit, and 60,000 episodes visit it tens of
/// thousands of times, so the error is far below 1e-6 of the value's scale.
const VALUE_TOL: f64 = 1e-6;

#[test]
fn reaches_the_optimal_start_value() {
    for (reward, epsilon) in [
        (RewardSchedule::SHAPED, Epsilon::Fixed(0.1)),
        (RewardSchedule::SHAPED, Epsilon::Exponential { start: 1.0, end: 0.01 }),
        (RewardSchedule::SHAPED, Epsilon::Linear { start: 1.0, end: 0.01 }),
        (RewardSchedule::default(), Epsilon::Exponential { start: 1.0, end: 0.01 }),
    ] {
        let world = det8(reward);
        let vi = value_iteration(&world, Reward::Schedule, &ViParams::default()).unwrap();
        let params = QParams { epsilon, seed: 3, ..Default::default() };
        let ql = q_learning(&world, Reward::Schedule, &params, None).unwrap();
        let q0 = ql.q[..4].iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x));
        let scale = vi.values[0].abs().max(1.0);
        assert!(
            (q0 - vi.values[0]).abs() < VALUE_TOL * scale,
            "{reward:?} {epsilon:?}: q {q0} vs v* {}",
            vi.values[0]
        );
        let ev = evaluate_exact(&world, &ql.policy()).unwrap();
        assert_eq!((ev.success_rate, ev.mean_steps), (1.0, 14.0), "{reward:?} {epsilon:?}");
        assert_eq!(ql.episodes, 60_000);
        assert!(ql.successes > 10_000 && ql.steps > ql.successes, "{} successes", ql.successes);
    }
}

#[test]
fn per_state_reward_equals_the_schedule_it_copies() {
    let world = det8(RewardSchedule::SHAPED);
    let r = world.state_rewards().to_vec();
    let params = QParams { episodes: 5_000, ..Default::default() };
    let a = q_learning(&world, Reward::Schedule, &params, None).unwrap();
    let b = q_learning(&world, Reward::PerState(&r), &params, None).unwrap();
    assert_eq!(a, b);
}

#[test]
fn same_seed_same_table_other_seed_other_table() {
    let world = GridWorld::new(
        GridMap::builtin("8x8").unwrap(),
        WorldParams {
            dynamics: Dynamics::slippery(0.8, 0.1),
            reward: RewardSchedule::SHAPED,
            max_steps: None,
        },
    )
    .unwrap();
    let p = QParams { episodes: 2_000, seed: 11, ..Default::default() };
    let a = q_learning(&world, Reward::Schedule, &p, None).unwrap();
    assert_eq!(a, q_learning(&world, Reward::Schedule, &p, None).unwrap());
    let b = q_learning(&world, Reward::Schedule, &QParams { seed: 12, ..p }, None).unwrap();
    assert_ne!(a.q, b.q);
}

/// Always goes RIGHT on the top row and counts its calls.
struct TopRowRight {
    calls: usize,
}

impl Behaviour for TopRowRight {
    fn choose(&mut self, state: usize, q_row: &[f64], _rng: &mut ChaCha8Rng) -> Option<usize> {
        assert_eq!(q_row.len(), 4);
        self.calls += 1;
        if state < 7 { Some(2) } else { None }
    }
}

#[test]
fn behaviour_hook_overrides_the_choice() {
    let world = det8(RewardSchedule::SHAPED);
    let mut hook = TopRowRight { calls: 0 };
    let p = QParams { episodes: 50, max_steps: Some(7), epsilon: Epsilon::Fixed(1.0), ..Default::default() };
    let ql = q_learning(&world, Reward::Schedule, &p, Some(&mut hook)).unwrap();
    // Seven forced moves right per episode, never a fall: every step is a hook call.
    assert_eq!(hook.calls, ql.steps);
    assert_eq!(ql.steps, 50 * 7);
    assert!(ql.q[2] < 0.0 && ql.q[0] == 0.0, "only RIGHT was taken at the start");
}

/// Full expert reliance: the safe path of risk 4 (right along the top row, then down the last
/// column) is forced at every state on it.
struct SafePath;

impl Behaviour for SafePath {
    fn choose(&mut self, state: usize, _q_row: &[f64], _rng: &mut ChaCha8Rng) -> Option<usize> {
        match state {
            0..=6 => Some(2),
            s if s % 8 == 7 => Some(1),
            _ => None,
        }
    }
}

#[test]
fn greedy_policy_ranks_only_tried_actions() {
    // With the shaped reward every forced action's value is below the untried zeros beside it;
    // the policy must still follow the forced (tried) actions, not an untried LEFT.
    let world = det8(RewardSchedule::SHAPED);
    let p = QParams { episodes: 200, ..Default::default() };
    let ql = q_learning(&world, Reward::Schedule, &p, Some(&mut SafePath)).unwrap();
    assert_eq!(ql.tried[0], 0b0100, "only RIGHT is ever taken at the start");
    let policy = ql.policy();
    let mut s = 0;
    let mut path = vec![s];
    while s != 63 && path.len() < 20 {
        s = world.map().neighbor(s, eirl_gridworld::Action::from_index(i64::from(policy[s])).unwrap());
        path.push(s);
    }
    assert_eq!(path.len(), 15, "the greedy path is the forced 14-step path: {path:?}");
    assert_eq!(world.map().path_risk(&path).unwrap().total, 4.0);
    // States never visited fall back to the plain greedy choice over all four actions.
    assert_eq!(ql.tried[9], 0);
    assert_eq!(policy[9], eirl_rl::greedy_policy(&ql.q)[9]);
}

#[test]
fn step_limit_caps_every_episode() {
    let world = det8(RewardSchedule::SHAPED);
    let p = QParams { episodes: 100, max_steps: Some(3), ..Default::default() };
    let ql = q_learning(&world, Reward::Schedule, &p, None).unwrap();
    assert!(ql.steps <= 300);
    assert_eq!(ql.successes, 0);
}

#[test]
fn bad_input_is_a_typed_error() {
    let world = det8(RewardSchedule::SHAPED);
    let bad = |p: QParams| q_learning(&world, Reward::Schedule, &p, None).unwrap_err();
    let name = |e: Error| match e {
        Error::InvalidParameter { name, .. } => name,
        other => panic!("{other:?}"),
    };
    let d = QParams::default();
    assert_eq!(name(bad(QParams { episodes: 0, ..d })), "episodes");
    assert_eq!(name(bad(QParams { alpha: 0.0, ..d })), "alpha");
    assert_eq!(name(bad(QParams { alpha: f64::NAN, ..d })), "alpha");
    assert_eq!(name(bad(QParams { gamma: 1.01, ..d })), "gamma");
    assert_eq!(name(bad(QParams { max_steps: Some(0), ..d })), "max_steps");
    assert_eq!(name(bad(QParams { epsilon: Epsilon::Fixed(-0.1), ..d })), "epsilon");
    assert_eq!(name(bad(QParams { epsilon: Epsilon::Linear { start: 1.0, end: 2.0 }, ..d })), "epsilon_end");
    assert_eq!(
        name(bad(QParams { epsilon: Epsilon::Exponential { start: 1.0, end: 0.0 }, ..d })),
        "epsilon_end"
    );
    let short = [0.0; 5];
    assert!(matches!(q_learning(&world, Reward::PerState(&short), &d, None), Err(Error::GridWorld(_))));
}

#[test]
fn epsilon_schedules() {
    let e = Epsilon::Exponential { start: 1.0, end: 0.01 };
    assert_eq!(e.at(0, 101), 1.0);
    assert!((e.at(50, 101) - 0.1).abs() < 1e-12);
    assert!((e.at(100, 101) - 0.01).abs() < 1e-12);
    let l = Epsilon::Linear { start: 1.0, end: 0.0 };
    assert!((l.at(25, 101) - 0.75).abs() < 1e-12);
    assert_eq!(Epsilon::Fixed(0.3).at(7, 10), 0.3);
}
