//! Maximum-causal-entropy IRL: the occupancy convention against `feature_expectations`, the
//! occupancy-matching condition at convergence, recovery of a known soft-optimal policy's
//! occupancy from demonstrations sampled from it, and bad input.

use eirl_gridworld::{Dynamics, GridMap, GridWorld, WorldParams};
use eirl_irl::{
    DemoStep, Demonstrations, Error, Features, MceParams, MceStatus, Policy, Trajectory,
    feature_expectations, mce_irl,
};
use eirl_rl::{SoftViParams, soft_value_iteration, state_occupancy};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn world(map: &str, dynamics: Dynamics) -> GridWorld {
    GridWorld::new(
        GridMap::builtin(map).expect("a built-in map"),
        WorldParams { dynamics, ..Default::default() },
    )
    .expect("a built-in map")
}

/// `n` trajectories of the time-invariant stochastic `policy`, seeded, each until a terminal
/// state or the world's step limit.
fn sample(world: &GridWorld, policy: &[f64], n: usize, seed: u64) -> Demonstrations {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (map, model) = (world.map(), world.model());
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let mut s = map.start();
        let mut steps = Vec::new();
        while !map.is_terminal(s) && steps.len() < world.max_steps() {
            let u: f64 = rng.random();
            let mut a = 3;
            let mut acc = 0.0;
            for b in 0..4 {
                acc += policy[4 * s + b];
                if u < acc {
                    a = b;
                    break;
                }
            }
            let s1 = model.sample(s, a, rng.random());
            steps.push(DemoStep::new(s, a as u8, s1));
            s = s1;
        }
        out.push(Trajectory { steps, ..Default::default() });
    }
    Demonstrations::new(out)
}

#[test]
fn occupancy_times_features_is_the_feature_expectation() {
    for w in [world("8x8", Dynamics::slippery(0.8, 0.2)), world("4x4", Dynamics::windy(0.3))] {
        let phi = Features::default_for(w.map());
        let r = phi.state_reward(&[0.3, -0.2, -1.0, -2.0, 3.0, -0.5]).unwrap();
        let soft = soft_value_iteration(&w, &r, &SoftViParams { tol: 1e-13, ..Default::default() }).unwrap();
        let d = state_occupancy(&w, &soft.policy, 0.9, None).unwrap();
        let mu = feature_expectations(&w, &phi, Policy::Stochastic(&soft.policy), 0.9).unwrap();
        for (j, m) in mu.iter().enumerate() {
            let dphi: f64 = (0..w.n_states()).map(|s| d[s] * phi.row(s)[j]).sum();
            assert!((dphi - m).abs() < 1e-10, "feature {j}: {dphi} vs {m}");
        }
    }
}

#[test]
fn convergence_matches_the_expert_occupancy() {
    let w = world("8x8", Dynamics::windy(0.1));
    let phi = Features::default_for(w.map());
    let demos =
        Demonstrations::from_actions(&w, &["RRRRRRRDDDDDDD", "RRRRRRDRDDDDDD", "RRRRRRDDRDDDDD"]).unwrap();
    for horizon in [None, Some(40)] {
        let params = MceParams { horizon, l2: 1e-3, grad_tol: 1e-8, ..MceParams::default() };
        let rep = mce_irl(&w, &phi, &demos, &params).unwrap();
        assert_eq!(rep.status, MceStatus::Converged, "{horizon:?}: {:?}", rep.history.last());
        assert!(rep.grad_norm <= 1e-8);
        // The occupancy-matching condition: μ_E − Φᵀ D = λ w.
        for j in 0..phi.k() {
            let gap = rep.mu_expert[j] - rep.mu_learner[j] - 1e-3 * rep.w[j];
            assert!(gap.abs() <= 1e-8, "feature {j}: {gap}");
        }
        assert_eq!(rep.history.len(), rep.iterations + 1);
        // The log-likelihood of the demonstrations rose from the uniform policy's.
        let (first, last) = (rep.history[0], *rep.history.last().unwrap());
        assert!(last.log_likelihood > first.log_likelihood);
        assert!(last.objective >= first.objective);
        // The reported occupancy is the final policy's.
        let d = state_occupancy(&w, rep.policy(), 0.9, horizon).unwrap();
        assert_eq!(d, rep.occupancy);
        assert_eq!(rep.greedy_policy().len(), 64);
    }
}

#[test]
fn a_known_soft_optimal_policy_is_recovered() {
    // Demonstrations sampled from the soft-optimal policy of a reward in the features' span: the
    // recovered reward's soft-optimal policy has that policy's occupancy (up to sampling error).
    let w = world("8x8", Dynamics::slippery(0.8, 0.1));
    let phi = Features::default_for(w.map());
    let w_true = [0.0, -0.3, -1.0, -2.0, 4.0, -1.5];
    let r = phi.state_reward(&w_true).unwrap();
    let soft = soft_value_iteration(&w, &r, &SoftViParams::default()).unwrap();
    let d_true = state_occupancy(&w, &soft.policy, 0.9, None).unwrap();
    let demos = sample(&w, &soft.policy, 20_000, 7);
    let rep = mce_irl(&w, &phi, &demos, &MceParams::default()).unwrap();
    assert_eq!(rep.status, MceStatus::Converged);
    let total: f64 = d_true.iter().sum();
    let l1: f64 = rep.occupancy.iter().zip(&d_true).map(|(a, b)| (a - b).abs()).sum();
    assert!(l1 / total < 0.02, "relative L1 occupancy error {}", l1 / total);
}

#[test]
fn bad_input_is_a_typed_error() {
    let w = world("8x8", Dynamics::default());
    let phi = Features::default_for(w.map());
    let demos = Demonstrations::from_actions(&w, &["RRRRRRRDDDDDDD"]).unwrap();
    let run = |p: MceParams| mce_irl(&w, &phi, &demos, &p);
    for p in [
        MceParams { horizon: Some(0), ..MceParams::default() },
        MceParams { gamma: 1.0, ..MceParams::default() },
        MceParams { l2: -1.0, ..MceParams::default() },
        MceParams { grad_tol: f64::NAN, ..MceParams::default() },
        MceParams { max_iter: 0, ..MceParams::default() },
    ] {
        assert!(
            matches!(
                run(p),
                Err(Error::InvalidParameter { .. } | Error::Rl(eirl_rl::Error::InvalidParameter { .. }))
            ),
            "{p:?}"
        );
    }
    // Demonstrations longer than the horizon, or of another world.
    assert!(matches!(
        run(MceParams { horizon: Some(10), ..MceParams::default() }),
        Err(Error::InvalidTrajectory { trajectory: 0, step: 10, .. })
    ));
    let small = world("4x4", Dynamics::default());
    let e = mce_irl(&small, &Features::default_for(small.map()), &demos, &MceParams::default());
    assert!(matches!(e, Err(Error::InvalidTrajectory { .. })), "{e:?}");
    assert!(matches!(
        mce_irl(&w, &phi, &Demonstrations::default(), &MceParams::default()),
        Err(Error::NoDemonstrations { .. })
    ));
    // Features of another map.
    let e = mce_irl(&w, &Features::default_for(small.map()), &demos, &MceParams::default());
    assert!(matches!(e, Err(Error::BadFeatures { .. })), "{e:?}");
    // Non-convergence is reported in the status, never silently.
    let rep = run(MceParams { max_iter: 2, grad_tol: 1e-12, ..MceParams::default() }).unwrap();
    assert_eq!((rep.status, rep.iterations), (MceStatus::MaxIterations, 2));
    assert!(rep.grad_norm > 1e-12);
}

#[test]
fn an_unreachable_expert_diverges_with_a_typed_error() {
    // One constant feature and a demonstration cut after one step: every policy's discounted
    // mass exceeds the expert's 1 + γ, so the weight runs off to −∞.
    let w = world("8x8", Dynamics::default());
    let phi = Features::from_matrix(64, 1, vec![1.0; 64]).unwrap();
    let demos = Demonstrations::from_actions(&w, &["R"]).unwrap();
    let e = mce_irl(&w, &phi, &demos, &MceParams { max_iter: 10_000, ..MceParams::default() });
    assert!(matches!(e, Err(Error::Diverged { .. })), "{e:?}");
    // With L2 the same problem has a finite optimum.
    let rep = mce_irl(&w, &phi, &demos, &MceParams { l2: 0.1, ..MceParams::default() }).unwrap();
    assert_eq!(rep.status, MceStatus::Converged);
    assert!(rep.w[0] < 0.0);
}
