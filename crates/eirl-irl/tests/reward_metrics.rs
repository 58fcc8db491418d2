//! EVD and EPIC: their defining properties (the dense reference of both is in
//! `tests/test_mce.py`).

use eirl_gridworld::{Dynamics, GridMap, GridWorld, WorldParams};
use eirl_irl::{Error, Policy, epic, evd, policy_value};
use eirl_rl::{Reward, ViParams, value_iteration};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn windy_slippery() -> GridWorld {
    GridWorld::new(
        GridMap::builtin("8x8").expect("a built-in map"),
        WorldParams { dynamics: Dynamics::slippery(0.8, 0.2), ..Default::default() },
    )
    .expect("a built-in map")
}

fn random_reward(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect()
}

#[test]
fn evd_is_zero_for_the_optimal_policy_and_positive_otherwise() {
    let world = windy_slippery();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..5 {
        let r = random_reward(&mut rng, 64);
        let vi =
            value_iteration(&world, Reward::PerState(&r), &ViParams { tol: 1e-13, ..Default::default() })
                .unwrap();
        assert!(evd(&world, &r, Policy::Deterministic(&vi.policy), 0.9).unwrap().abs() < 1e-9);
        assert!(
            (policy_value(&world, &r, Policy::Deterministic(&vi.policy), 0.9).unwrap() - vi.values[0]).abs()
                < 1e-9
        );
        let other: Vec<u8> = (0..64).map(|_| rng.random_range(0..4)).collect();
        assert!(evd(&world, &r, Policy::Deterministic(&other), 0.9).unwrap() > -1e-9);
        let uniform = vec![0.25; 256];
        assert!(evd(&world, &r, Policy::Stochastic(&uniform), 0.9).unwrap() > 0.0);
    }
    assert!(matches!(
        evd(&world, &[0.0; 64], Policy::Deterministic(&[0; 64]), 1.0),
        Err(Error::InvalidParameter { .. })
    ));
    let mut nan = vec![0.0; 64];
    nan[9] = f64::NAN;
    assert!(matches!(evd(&world, &nan, Policy::Deterministic(&[0; 64]), 0.9), Err(Error::GridWorld(_))));
    assert!(matches!(
        evd(&world, &[0.0; 64], Policy::Deterministic(&[0; 63]), 0.9),
        Err(Error::BadPolicy { .. })
    ));
}

#[test]
fn epic_is_a_pseudometric_invariant_to_positive_scale() {
    let world = windy_slippery();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..20 {
        let (a, b, c) =
            (random_reward(&mut rng, 64), random_reward(&mut rng, 64), random_reward(&mut rng, 64));
        let d = |x: &[f64], y: &[f64]| epic(&world, x, y, 0.9).unwrap();
        assert!(d(&a, &a) < 1e-7);
        let scaled: Vec<f64> = a.iter().map(|x| 5.0 * x).collect();
        assert!(d(&a, &scaled) < 1e-7);
        let neg: Vec<f64> = a.iter().map(|x| -x).collect();
        assert!((d(&a, &neg) - 1.0).abs() < 1e-12);
        assert!((d(&a, &b) - d(&b, &a)).abs() < 1e-15);
        assert!(d(&a, &c) <= d(&a, &b) + d(&b, &c) + 1e-12);
        assert!((0.0..=1.0).contains(&d(&a, &b)));
    }
    let r = random_reward(&mut rng, 64);
    assert!(matches!(epic(&world, &r, &[0.0; 64], 0.9), Err(Error::InvalidParameter { name: "r2", .. })));
    assert!(matches!(epic(&world, &r, &r[..10], 0.9), Err(Error::GridWorld(_))));
    assert!(matches!(epic(&world, &r, &r, -0.1), Err(Error::InvalidParameter { .. })));
}
