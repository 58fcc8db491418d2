//! Exact evaluation against brute-force enumeration and Monte-Carlo; thread-count invariance.

use eirl_gridworld::{Dynamics, GridMap, GridWorld, RewardSchedule, Tile, WorldParams};
use eirl_rl::{
    Error, Evaluation, Horizon, Outcome, Reward, ViParams, astar, astar_policy, evaluate_exact,
    evaluate_exact_with, evaluate_monte_carlo, rollout, value_iteration,
};

fn world(map: GridMap, dynamics: Dynamics, max_steps: Option<usize>) -> GridWorld {
    GridWorld::new(map, WorldParams { dynamics, reward: RewardSchedule::SHAPED, max_steps })
        .expect("valid world")
}

/// Every trajectory enumerated recursively: (success, hole, truncation, E[steps], E[risk]).
fn brute_force(w: &GridWorld, policy: &[u8]) -> [f64; 5] {
    /// `at` = (state, steps so far, probability, risk so far).
    fn go(w: &GridWorld, pi: &[u8], risk: &[f64], at: (usize, usize, f64, f64), acc: &mut [f64; 5]) {
        let (s, t, p, r) = at;
        match w.map().tile(s) {
            Tile::Goal | Tile::Hole => {
                acc[if w.map().tile(s) == Tile::Goal { 0 } else { 1 }] += p;
                acc[3] += p * t as f64;
                acc[4] += p * r;
                return;
            }
            _ if t == w.max_steps() => {
                acc[2] += p;
                acc[3] += p * t as f64;
                acc[4] += p * r;
                return;
            }
            _ => {}
        }
        let (next, prob) = w.model().row(s, usize::from(pi[s]));
        for (&s2, &q) in next.iter().zip(prob) {
            let s2 = s2 as usize;
            go(w, pi, risk, (s2, t + 1, p * q, r + risk[s2]), acc);
        }
    }
    let risk = w.map().risk_values();
    let mut acc = [0.0; 5];
    let s0 = w.map().start();
    go(w, policy, &risk, (s0, 0, 1.0, risk[s0]), &mut acc);
    acc
}

fn fields(e: &Evaluation) -> [f64; 5] {
    [e.success_rate, e.hole_rate, e.truncation_rate, e.mean_steps, e.mean_risk]
}

#[test]
fn exact_equals_brute_force_with_a_short_step_limit() {
    let map = GridMap::builtin("4x4").unwrap();
    for dynamics in [Dynamics::slippery(1.0 / 3.0, 0.0), Dynamics::slippery(0.8, 0.3), Dynamics::windy(0.2)] {
        for limit in [1, 3, 6] {
            let w = world(map.clone(), dynamics, Some(limit));
            let pi = value_iteration(&w, Reward::Schedule, &ViParams::default()).unwrap().policy;
            let exact = evaluate_exact(&w, &pi).unwrap();
            let bf = brute_force(&w, &pi);
            for (a, b) in fields(&exact).iter().zip(bf) {
                assert!((a - b).abs() < 1e-12, "{dynamics:?} limit {limit}: {exact:?} vs {bf:?}");
            }
            let total = exact.success_rate + exact.hole_rate + exact.truncation_rate;
            assert!((total - 1.0).abs() < 1e-12);
        }
    }
}

fn within_4_se(exact: &Evaluation, mc: &Evaluation) {
    let pairs = [
        (exact.success_rate, mc.success_rate, mc.success_se),
        (exact.hole_rate, mc.hole_rate, mc.hole_se),
        (exact.mean_steps, mc.mean_steps, mc.steps_se),
        (exact.mean_risk, mc.mean_risk, mc.risk_se),
    ];
    for (e, m, se) in pairs {
        let se = se.expect("monte-carlo reports standard errors");
        assert!((e - m).abs() <= 4.0 * se + 1e-12, "exact {exact:?}\nmc {mc:?}");
    }
}

#[test]
fn exact_agrees_with_monte_carlo_on_slippery_and_windy_maps() {
    for name in ["4x4", "8x8"] {
        let map = GridMap::builtin(name).unwrap();
        for dynamics in
            [Dynamics::slippery(1.0 / 3.0, 0.1), Dynamics::windy(0.3), Dynamics::slippery(0.8, 0.2)]
        {
            let w = world(map.clone(), dynamics, None);
            let vi = value_iteration(&w, Reward::Schedule, &ViParams::default()).unwrap().policy;
            for pi in [vi, astar_policy(&map)] {
                let exact = evaluate_exact(&w, &pi).unwrap();
                assert!(exact.rollouts.is_none() && exact.success_se.is_none());
                let mc = evaluate_monte_carlo(&w, &pi, 20_000, 7).unwrap();
                assert_eq!(mc.rollouts, Some(20_000));
                within_4_se(&exact, &mc);
            }
        }
    }
}

#[test]
fn monte_carlo_is_the_same_for_any_thread_count() {
    let w = world(GridMap::builtin("8x8").unwrap(), Dynamics::slippery(0.8, 0.2), None);
    let pi = astar_policy(w.map());
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| evaluate_monte_carlo(&w, &pi, 5_000, 42).unwrap())
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
    assert_ne!(one, evaluate_monte_carlo(&w, &pi, 5_000, 43).unwrap());
}

#[test]
fn deterministic_path_risk_and_truncation() {
    let map = GridMap::builtin("8x8").unwrap();
    let w = world(map.clone(), Dynamics::default(), None);
    let ev = evaluate_exact(&w, &astar_policy(&map)).unwrap();
    let path_risk = map.path_risk(&astar(&map).unwrap()).unwrap().total;
    assert_eq!(fields(&ev), [1.0, 0.0, 0.0, 14.0, path_risk]);
    // Standing still next to a hole until the limit: every one of the 101 occupied cells counts.
    let tiny = GridMap::from_rows(&["SH", "FG"]).unwrap();
    let w = world(tiny, Dynamics::default(), None);
    let stay = [3u8, 0, 0, 0];
    let ev = evaluate_exact(&w, &stay).unwrap();
    assert_eq!(fields(&ev), [0.0, 0.0, 1.0, 100.0, 202.0]);
    let mc = evaluate_monte_carlo(&w, &stay, 10, 0).unwrap();
    assert_eq!(fields(&mc), [0.0, 0.0, 1.0, 100.0, 202.0]);
    // Stepping right falls at once: risk of the start and of the hole (level 0: no hole next to it).
    let ev = evaluate_exact(&w, &[2, 0, 0, 0]).unwrap();
    assert_eq!(fields(&ev), [0.0, 1.0, 0.0, 1.0, 2.0]);
}

#[test]
fn rollout_matches_the_env_step_for_step() {
    let w = world(GridMap::builtin("8x8").unwrap(), Dynamics::slippery(1.0 / 3.0, 0.2), None);
    let pi = astar_policy(w.map());
    for seed in 0..20 {
        let t = rollout(&w, &pi, seed).unwrap();
        let mut env = w.env();
        let mut s = env.reset(Some(seed));
        let mut states = vec![s];
        loop {
            let step = env.step(usize::from(pi[s])).unwrap();
            s = step.obs;
            states.push(s);
            if step.terminated || step.truncated {
                break;
            }
        }
        assert_eq!(t.states, states);
        assert_eq!(t.actions.len(), t.states.len() - 1);
        let last = *t.states.last().unwrap();
        let expect = match w.map().tile(last) {
            Tile::Goal => Outcome::Goal,
            Tile::Hole => Outcome::Hole,
            _ => Outcome::Truncated,
        };
        assert_eq!(t.outcome, expect);
    }
}

/// The step-limited evaluation by the plainest possible propagation: a dense distribution over
/// every state of the map, pushed through the model row by row for `limit` steps (or until no
/// mass is left on the ice), independent of the evaluator's live-state chain, its sparse/dense
/// switch and its early stop. Returns the five fields and the largest number of live states that
/// held mass at once (to show that the evaluator's dense branch was needed).
fn dense_reference(w: &GridWorld, policy: &[u8], limit: usize) -> ([f64; 5], usize) {
    let map = w.map();
    let risk = map.risk_values();
    let n = w.n_states();
    let mut cur = vec![0.0f64; n];
    cur[map.start()] = 1.0;
    let (mut success, mut hole, mut steps, mut mean_risk) = (0.0, 0.0, 0.0, risk[map.start()]);
    let mut widest = 1;
    let mut t = 0;
    while t < limit {
        let alive: f64 = cur.iter().sum();
        if alive == 0.0 {
            break;
        }
        steps += alive;
        let mut next = vec![0.0f64; n];
        for s in 0..n {
            if cur[s] == 0.0 {
                continue;
            }
            let (to, prob) = w.model().row(s, usize::from(policy[s]));
            for (&s2, &p) in to.iter().zip(prob) {
                let (s2, m) = (s2 as usize, cur[s] * p);
                mean_risk += m * risk[s2];
                match map.tile(s2) {
                    Tile::Goal => success += m,
                    Tile::Hole => hole += m,
                    _ => next[s2] += m,
                }
            }
        }
        cur = next;
        widest = widest.max(cur.iter().filter(|&&m| m > 0.0).count());
        t += 1;
    }
    let left: f64 = cur.iter().sum();
    ([success, hole, if t == limit { left } else { 0.0 }, steps, mean_risk], widest)
}

#[test]
fn large_map_propagation_equals_a_dense_reference_and_monte_carlo() {
    // A 64x64 slippery map: the mass spreads over hundreds of live states, so the evaluator
    // switches to its dense branch (at max(live / 16, 64) states with mass) and stops early
    // once the mass on the ice is below MASS_CUTOFF.
    let map = GridMap::random(64, 0.9, 1).unwrap();
    let w = world(map.clone(), Dynamics::slippery(0.8, 0.1), None);
    let pi = astar_policy(&map);
    let ev = evaluate_exact(&w, &pi).unwrap();
    let live = (0..w.n_states()).filter(|&s| !map.is_terminal(s)).count();
    let (want, widest) = dense_reference(&w, &pi, w.max_steps());
    assert!(widest >= (live / 16).max(64), "the dense branch is not reached: {widest} of {live} live states");
    assert!(ev.truncation_rate == 0.0 && ev.unresolved < 1e-12, "{ev:?}");
    // The reference ran to the step limit; the evaluator stopped with < 1e-15 mass left, which
    // can change each probability by that much and the means by at most limit x that much.
    for (k, (a, b)) in fields(&ev).iter().zip(want).enumerate() {
        assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "field {k}: {ev:?} vs {want:?}");
    }
    // A sampled reference too (seeded; within 4 standard errors).
    let mc = evaluate_monte_carlo(&w, &pi, 20_000, 11).unwrap();
    within_4_se(&ev, &mc);
    // A step limit that binds while the mass is spread: the dense branch's truncated result.
    for limit in [40, 120] {
        let short = evaluate_exact_with(&w, &pi, Horizon::Steps(limit)).unwrap();
        let (want, widest) = dense_reference(&w, &pi, limit);
        assert!(widest >= (live / 16).max(64), "limit {limit}: {widest} of {live}");
        assert!(want[2] > 1e-3, "limit {limit} should bind: {want:?}");
        for (k, (a, b)) in fields(&short).iter().zip(want).enumerate() {
            assert!(
                (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                "limit {limit} field {k}: {short:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn bad_policies_are_typed_errors() {
    let w = world(GridMap::builtin("4x4").unwrap(), Dynamics::default(), None);
    assert_eq!(evaluate_exact(&w, &[0; 15]), Err(Error::PolicyLength { expected: 16, got: 15 }));
    let mut pi = [0u8; 16];
    pi[3] = 4;
    assert_eq!(evaluate_exact(&w, &pi), Err(Error::PolicyAction { state: 3, action: 4 }));
    assert!(evaluate_monte_carlo(&w, &pi, 10, 0).is_err());
    assert!(rollout(&w, &pi, 0).is_err());
    assert!(matches!(
        evaluate_monte_carlo(&w, &[0; 16], 0, 0),
        Err(Error::InvalidParameter { name: "rollouts", .. })
    ));
}

/// The absorbing chain solved densely with nalgebra: `(I − Q) x = b` over the live states for
/// the absorption into goals, holes, the expected steps and the expected entry risk.
fn dense_infinite(w: &GridWorld, policy: &[u8]) -> [f64; 4] {
    use nalgebra::DMatrix;
    let map = w.map();
    let live: Vec<usize> = (0..w.n_states()).filter(|&s| !map.is_terminal(s)).collect();
    let mut idx = vec![usize::MAX; w.n_states()];
    for (i, &s) in live.iter().enumerate() {
        idx[s] = i;
    }
    let l = live.len();
    let risk = map.risk_values();
    let mut a = DMatrix::<f64>::identity(l, l);
    let mut b = DMatrix::<f64>::zeros(l, 4);
    for (i, &s) in live.iter().enumerate() {
        b[(i, 2)] = 1.0;
        for s2 in 0..w.n_states() {
            let p = w.model().prob(s, usize::from(policy[s]), s2);
            if p == 0.0 {
                continue;
            }
            b[(i, 3)] += p * risk[s2];
            match map.tile(s2) {
                Tile::Goal => b[(i, 0)] += p,
                Tile::Hole => b[(i, 1)] += p,
                _ => a[(i, idx[s2])] -= p,
            }
        }
    }
    let x = a.lu().solve(&b).expect("I - Q is invertible on a chain that ends");
    let i0 = idx[map.start()];
    [x[(i0, 0)], x[(i0, 1)], x[(i0, 2)], x[(i0, 3)] + risk[map.start()]]
}

#[test]
fn infinite_horizon_equals_the_dense_absorbing_chain() {
    let mut compared = 0;
    for (size, seed) in [(4, 0), (8, 1), (12, 2)] {
        let map = GridMap::random(size, 0.8, seed).unwrap();
        for dynamics in
            [Dynamics::windy(0.1), Dynamics::slippery(1.0 / 3.0, 0.1), Dynamics::slippery(0.8, 0.3)]
        {
            let w = world(map.clone(), dynamics, None);
            for pi in [
                astar_policy(&map),
                value_iteration(&w, Reward::Schedule, &ViParams::default()).unwrap().policy,
            ] {
                let ev = evaluate_exact_with(&w, &pi, Horizon::Infinite).unwrap();
                if ev.truncation_rate > 0.0 {
                    continue;
                }
                compared += 1;
                let d = dense_infinite(&w, &pi);
                let got = [ev.success_rate, ev.hole_rate, ev.mean_steps, ev.mean_risk];
                for (k, (a, b)) in got.iter().zip(d).enumerate() {
                    assert!(
                        (a - b).abs() < 1e-9 * b.abs().max(1.0),
                        "{size} {dynamics:?} field {k}: {got:?} vs {d:?}"
                    );
                }
                assert!(ev.unresolved < 1e-10, "{}", ev.unresolved);
            }
        }
    }
    assert!(compared >= 12, "{compared}");
}

#[test]
fn infinite_horizon_equals_the_step_limit_where_it_does_not_bind() {
    let map = GridMap::builtin("8x8").unwrap();
    for dynamics in [Dynamics::slippery(1.0 / 3.0, 0.0), Dynamics::slippery(0.8, 0.2), Dynamics::windy(0.3)] {
        // A limit so long that the mass left on the ice drops below 1e-15 first.
        let w = world(map.clone(), dynamics, Some(1_000_000));
        let pi = value_iteration(&w, Reward::Schedule, &ViParams { gamma: 0.99, ..Default::default() })
            .unwrap()
            .policy;
        let limited = evaluate_exact(&w, &pi).unwrap();
        assert!(limited.unresolved < 1e-14 && limited.truncation_rate == 0.0);
        let inf = evaluate_exact_with(&w, &pi, Horizon::Infinite).unwrap();
        let (a, b) = (fields(&limited), fields(&inf));
        for k in 0..5 {
            assert!(
                (a[k] - b[k]).abs() < 1e-9 * a[k].abs().max(1.0),
                "{dynamics:?} field {k}: {limited:?} vs {inf:?}"
            );
        }
        // Horizon::Steps(n) is the same propagation as a world with limit n.
        let short = world(map.clone(), dynamics, Some(30));
        assert_eq!(
            evaluate_exact(&short, &pi).unwrap(),
            evaluate_exact_with(&w, &pi, Horizon::Steps(30)).unwrap()
        );
    }
}

#[test]
fn infinite_horizon_of_a_trapped_policy() {
    // LEFT everywhere: the start (column 0) walks into the wall forever.
    let map = GridMap::builtin("8x8").unwrap();
    let w = world(map.clone(), Dynamics::default(), None);
    let left = vec![0u8; 64];
    let ev = evaluate_exact_with(&w, &left, Horizon::Infinite).unwrap();
    assert_eq!((ev.success_rate, ev.hole_rate, ev.truncation_rate), (0.0, 0.0, 1.0));
    assert_eq!(ev.mean_steps, f64::INFINITY);
    assert_eq!(ev.mean_risk, 0.0, "the start has no hole neighbour");
    // With wind the walker leaks out: a part is trapped nowhere, all of it ends.
    let windy = world(map.clone(), Dynamics::windy(0.2), None);
    let ev = evaluate_exact_with(&windy, &left, Horizon::Infinite).unwrap();
    assert!((ev.success_rate + ev.hole_rate + ev.truncation_rate - 1.0).abs() < 1e-9, "{ev:?}");
    // DOWN then trapped against the bottom wall at a cell where a hole neighbours: partial trap.
    let mut pi = astar_policy(&map);
    pi[56..].fill(1);
    let ev = evaluate_exact_with(&w, &pi, Horizon::Infinite).unwrap();
    assert!((ev.success_rate + ev.hole_rate + ev.truncation_rate - 1.0).abs() < 1e-12, "{ev:?}");
    assert!(matches!(evaluate_exact_with(&w, &pi, Horizon::Steps(0)), Err(Error::InvalidParameter { .. })));
}
