//! The max-margin SOCP against brute force over the unit sphere; degenerate and infeasible
//! cases; the margin never increases across apprenticeship iterations (property).

use eirl_irl::{Error, max_margin, nearest_mixture};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `max_{‖w‖=1} min_j wᵀ(μ_E − μ_j)` by a dense grid on the circle or sphere, clipped at 0
/// (`w = 0` is feasible).
fn brute_force(mu_e: &[f64], mus: &[Vec<f64>]) -> f64 {
    let k = mu_e.len();
    let margin = |w: &[f64]| {
        mus.iter()
            .map(|mu| (0..k).map(|i| w[i] * (mu_e[i] - mu[i])).sum::<f64>())
            .fold(f64::INFINITY, f64::min)
    };
    let mut best = 0.0f64;
    if k == 2 {
        for i in 0..200_000 {
            let a = i as f64 / 200_000.0 * std::f64::consts::TAU;
            best = best.max(margin(&[a.cos(), a.sin()]));
        }
    } else {
        let n = 600;
        for i in 0..=n {
            let th = i as f64 / n as f64 * std::f64::consts::PI;
            for j in 0..2 * n {
                let ph = j as f64 / n as f64 * std::f64::consts::PI;
                best = best.max(margin(&[th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]));
            }
        }
    }
    best
}

#[test]
fn socp_matches_brute_force_on_random_instances() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for k in [2usize, 3] {
        for trial in 0..10 {
            let m = rng.random_range(1..5);
            let mu_e: Vec<f64> = (0..k).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect();
            let mus: Vec<Vec<f64>> =
                (0..m).map(|_| (0..k).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect()).collect();
            let sol = max_margin(&mu_e, &mus).unwrap();
            let bf = brute_force(&mu_e, &mus);
            let tol = if k == 2 { 1e-5 } else { 5e-3 };
            assert!((sol.t - bf).abs() < tol, "k={k} trial={trial}: socp {} vs brute force {bf}", sol.t);
            assert!(sol.w.iter().map(|x| x * x).sum::<f64>() <= 1.0 + 1e-6);
            assert!(sol.solver_time >= 0.0 && sol.wall_time >= sol.solver_time * 0.5);
            // The SOCP's w achieves its t.
            for mu in &mus {
                let got: f64 = (0..k).map(|i| sol.w[i] * (mu_e[i] - mu[i])).sum();
                assert!(got >= sol.t - 1e-6);
            }
        }
    }
}

#[test]
fn degenerate_and_infeasible_cases() {
    // μ_E equal to a learner's μ: margin 0.
    let sol = max_margin(&[0.3, -0.2, 1.0], &[vec![0.3, -0.2, 1.0], vec![1.0, 1.0, 1.0]]).unwrap();
    assert!(sol.t.abs() < 1e-6, "t = {}", sol.t);
    // μ_E inside the hull: margin 0, and the mixture reaches it.
    let mus = vec![vec![0.0, 0.0], vec![2.0, 0.0], vec![0.0, 2.0]];
    let sol = max_margin(&[0.5, 0.5], &mus).unwrap();
    assert!(sol.t.abs() < 1e-6);
    let mix = nearest_mixture(&[0.5, 0.5], &mus).unwrap();
    assert!(mix.distance < 1e-6 && (mix.lambda.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    // Outside the hull: the margin is the distance to the hull, and so is the mixture's.
    let sol = max_margin(&[3.0, 3.0], &mus).unwrap();
    let mix = nearest_mixture(&[3.0, 3.0], &mus).unwrap();
    assert!((sol.t - 2.0f64.sqrt() * 2.0).abs() < 1e-6, "t = {}", sol.t);
    assert!((sol.t - mix.distance).abs() < 1e-6);
    // No learner yet: t unbounded, a typed error rather than a solver call.
    assert!(matches!(max_margin(&[1.0], &[]), Err(Error::InvalidParameter { name: "mus", .. })));
    // Mismatched and non-finite input.
    assert!(matches!(max_margin(&[1.0, 2.0], &[vec![1.0]]), Err(Error::BadFeatures { .. })));
    assert!(matches!(max_margin(&[f64::NAN], &[vec![1.0]]), Err(Error::BadFeatures { .. })));
    assert!(matches!(nearest_mixture(&[1.0], &[vec![f64::INFINITY]]), Err(Error::BadFeatures { .. })));
    // Numbers so large Clarabel cannot make sense of them: a typed error naming the status, or a
    // solution — never a panic.
    match max_margin(&[1e300, -1e300], &[vec![-1e300, 1e300]]) {
        Ok(sol) => assert!(sol.t.is_finite()),
        Err(Error::Solver { status, .. }) => assert!(!status.is_empty()),
        Err(other) => panic!("unexpected {other:?}"),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// Adding a learner's μ_j only adds a constraint, so the margin never increases.
    #[test]
    fn margin_never_increases(seed in 0u64..10_000, k in 2usize..5, m in 1usize..6) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mu_e: Vec<f64> = (0..k).map(|_| rng.random::<f64>()).collect();
        let mut mus = Vec::new();
        let mut last = f64::INFINITY;
        for _ in 0..m {
            mus.push((0..k).map(|_| rng.random::<f64>()).collect::<Vec<f64>>());
            let t = max_margin(&mu_e, &mus).unwrap().t;
            prop_assert!(t <= last + 1e-7, "{t} after {last}");
            last = t;
        }
    }
}
