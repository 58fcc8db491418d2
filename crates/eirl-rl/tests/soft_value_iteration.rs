//! Soft value iteration and the state occupancy against a dense implementation written here
//! from the conventions (Jacobi sweeps on the dense `S × 4 × S` matrix, a dense linear solve of
//! the occupancy), on slippery and windy maps, discounted and finite horizon; and bad input.

use eirl_gridworld::{Dynamics, GridMap, GridWorld, WorldParams};
use eirl_rl::{Error, SoftViParams, soft_value_iteration, state_occupancy};
use nalgebra::{DMatrix, DVector};

fn worlds() -> Vec<GridWorld> {
    let mk = |map: &str, d: Dynamics| {
        GridWorld::new(
            GridMap::builtin(map).expect("a built-in map and valid dynamics"),
            WorldParams { dynamics: d, ..Default::default() },
        )
        .expect("a built-in map and valid dynamics")
    };
    vec![
        mk("4x4", Dynamics::slippery(1.0 / 3.0, 0.0)),
        mk("8x8", Dynamics::windy(0.2)),
        mk("8x8", Dynamics::slippery(0.8, 0.1)),
    ]
}

fn reward(n: usize) -> Vec<f64> {
    (0..n).map(|s| ((s * 37 % 11) as f64 - 5.0) / 4.0).collect()
}

/// The dense soft backup of `v` (values on the next step): `(V, Q, π)`.
fn dense_backup(
    world: &GridWorld,
    p: &[f64],
    r: &[f64],
    gamma: f64,
    v: &[f64],
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = world.n_states();
    let mut nv = vec![0.0; n];
    let mut q = vec![0.0; 4 * n];
    let mut pi = vec![0.25; 4 * n];
    for s in 0..n {
        if world.map().is_terminal(s) {
            continue;
        }
        for a in 0..4 {
            q[4 * s + a] = (0..n).map(|t| p[(s * 4 + a) * n + t] * (r[t] + gamma * v[t])).sum();
        }
        nv[s] = q[4 * s..4 * s + 4].iter().map(|x| x.exp()).sum::<f64>().ln();
        for a in 0..4 {
            pi[4 * s + a] = (q[4 * s + a] - nv[s]).exp();
        }
    }
    (nv, q, pi)
}

/// `D = (I − γ P̃_πᵀ)⁻¹ e_start`, `P̃_π` with terminal rows zeroed.
fn dense_occupancy(world: &GridWorld, p: &[f64], pi: &[f64], gamma: f64) -> Vec<f64> {
    let n = world.n_states();
    let mut m = DMatrix::<f64>::identity(n, n);
    for s in (0..n).filter(|&s| !world.map().is_terminal(s)) {
        for a in 0..4 {
            for t in 0..n {
                m[(t, s)] -= gamma * pi[4 * s + a] * p[(s * 4 + a) * n + t];
            }
        }
    }
    let mut e = DVector::<f64>::zeros(n);
    e[world.map().start()] = 1.0;
    m.lu().solve(&e).expect("a regular system").iter().copied().collect()
}

fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol * (1.0 + y.abs()), "{what}[{i}]: {x} vs {y}");
    }
}

#[test]
fn discounted_soft_backup_and_occupancy_match_the_dense_reference() {
    for world in worlds() {
        let n = world.n_states();
        let p = world.model().to_dense(1 << 30).unwrap();
        let r = reward(n);
        let params = SoftViParams { gamma: 0.9, tol: 1e-13, ..SoftViParams::default() };
        let soft = soft_value_iteration(&world, &r, &params).unwrap();
        let mut v = vec![0.0; n];
        for _ in 0..2000 {
            v = dense_backup(&world, &p, &r, 0.9, &v).0;
        }
        let (v_ref, q_ref, pi_ref) = dense_backup(&world, &p, &r, 0.9, &v);
        close(&soft.values, &v_ref, 1e-10, "V");
        close(&soft.q, &q_ref, 1e-10, "Q");
        close(&soft.policy, &pi_ref, 1e-10, "pi");
        let d = state_occupancy(&world, &soft.policy, 0.9, None).unwrap();
        close(&d, &dense_occupancy(&world, &p, &pi_ref, 0.9), 1e-10, "D");
    }
}

#[test]
fn finite_horizon_soft_backup_and_occupancy_match_the_dense_reference() {
    for world in worlds() {
        let n = world.n_states();
        let p = world.model().to_dense(1 << 30).unwrap();
        let r = reward(n);
        for (gamma, h) in [(0.9, 7), (1.0, 12)] {
            let params = SoftViParams { gamma, horizon: Some(h), ..SoftViParams::default() };
            let soft = soft_value_iteration(&world, &r, &params).unwrap();
            assert_eq!((soft.values.len(), soft.policy.len()), (h * n, h * n * 4));
            let mut v = vec![0.0; n];
            let mut pis = vec![Vec::new(); h];
            for t in (0..h).rev() {
                let (nv, q, pi) = dense_backup(&world, &p, &r, gamma, &v);
                close(soft.values_at(t), &nv, 1e-12, "V_t");
                close(soft.q_at(t), &q, 1e-12, "Q_t");
                close(soft.policy_at(t), &pi, 1e-12, "pi_t");
                pis[t] = pi;
                v = nv;
            }
            // D = Σ_{t=0}^{H} γ^t P(s_t = s), forward with π_t; terminal mass leaves after entry.
            let mut x = vec![0.0; n];
            x[world.map().start()] = 1.0;
            let mut d_ref = x.clone();
            for pi in &pis {
                let mut next = vec![0.0; n];
                for s in (0..n).filter(|&s| !world.map().is_terminal(s)) {
                    for a in 0..4 {
                        for t in 0..n {
                            next[t] += gamma * x[s] * pi[4 * s + a] * p[(s * 4 + a) * n + t];
                        }
                    }
                }
                d_ref.iter_mut().zip(&next).for_each(|(d, x)| *d += x);
                x = next;
            }
            let d = state_occupancy(&world, &soft.policy, gamma, Some(h)).unwrap();
            close(&d, &d_ref, 1e-12, "D_H");
        }
    }
}

#[test]
fn a_long_horizon_approaches_the_discounted_solution() {
    let world = &worlds()[2];
    let r = reward(world.n_states());
    let disc =
        soft_value_iteration(world, &r, &SoftViParams { tol: 1e-13, ..SoftViParams::default() }).unwrap();
    let fh = soft_value_iteration(world, &r, &SoftViParams { horizon: Some(400), ..SoftViParams::default() })
        .unwrap();
    close(fh.values_at(0), &disc.values, 1e-11, "V_0");
    close(fh.policy_at(0), &disc.policy, 1e-11, "pi_0");
    // A stationary policy over a long horizon gives the discounted occupancy.
    let d_inf = state_occupancy(world, &disc.policy, 0.9, None).unwrap();
    let d_h = state_occupancy(world, &disc.policy, 0.9, Some(400)).unwrap();
    close(&d_h, &d_inf, 1e-11, "D");
}

#[test]
fn bad_input_is_a_typed_error() {
    let world = &worlds()[0];
    let n = world.n_states();
    let mut r = vec![0.0; n];
    r[3] = f64::NAN;
    assert!(matches!(soft_value_iteration(world, &r, &SoftViParams::default()), Err(Error::GridWorld(_))));
    assert!(matches!(
        soft_value_iteration(world, &[0.0; 3], &SoftViParams::default()),
        Err(Error::GridWorld(_))
    ));
    let zero = vec![0.0; n];
    let bad = |p: SoftViParams| {
        matches!(soft_value_iteration(world, &zero, &p), Err(Error::InvalidParameter { .. }))
    };
    assert!(bad(SoftViParams { horizon: Some(0), ..SoftViParams::default() }));
    assert!(bad(SoftViParams { gamma: 1.0, ..SoftViParams::default() }));
    assert!(bad(SoftViParams { gamma: f64::NAN, ..SoftViParams::default() }));
    assert!(bad(SoftViParams { tol: 0.0, ..SoftViParams::default() }));
    // γ = 1 is allowed with a horizon.
    soft_value_iteration(
        world,
        &zero,
        &SoftViParams { gamma: 1.0, horizon: Some(3), ..SoftViParams::default() },
    )
    .unwrap();
    // Too few sweeps: not converged, never a silent result.
    let e = soft_value_iteration(world, &zero, &SoftViParams { max_iter: 2, ..SoftViParams::default() });
    assert!(matches!(e, Err(Error::NotConverged { iterations: 2, .. })), "{e:?}");
    // Occupancy: wrong shapes, non-distributions, horizon 0.
    let pi = vec![0.25; 4 * n];
    assert!(state_occupancy(world, &pi[1..], 0.9, None).is_err());
    assert!(state_occupancy(world, &pi, 0.9, Some(0)).is_err());
    assert!(state_occupancy(world, &pi, 1.0, None).is_err());
    let mut bad_pi = pi.clone();
    bad_pi[5] = 0.5;
    assert!(matches!(state_occupancy(world, &bad_pi, 0.9, None), Err(Error::InvalidParameter { .. })));
    let mut nan_pi = pi.clone();
    nan_pi[0] = f64::NAN;
    assert!(state_occupancy(world, &nan_pi, 0.9, None).is_err());
    // A time-indexed policy needs a horizon of its length.
    let timed = vec![0.25; 3 * 4 * n];
    assert!(state_occupancy(world, &timed, 0.9, Some(3)).is_ok());
    assert!(state_occupancy(world, &timed, 0.9, Some(4)).is_err());
    assert!(state_occupancy(world, &timed, 0.9, None).is_err());
}

#[test]
fn a_warm_start_reaches_the_same_fixed_point() {
    let world = &worlds()[1];
    let r = reward(world.n_states());
    let params = SoftViParams { tol: 1e-13, ..SoftViParams::default() };
    let cold = soft_value_iteration(world, &r, &params).unwrap();
    let near: Vec<f64> = r.iter().map(|x| 1.01 * x).collect();
    let start = soft_value_iteration(world, &near, &params).unwrap().values;
    let warm = eirl_rl::soft_value_iteration_from(world, &r, &params, Some(&start)).unwrap();
    close(&warm.values, &cold.values, 1e-12, "V");
    close(&warm.policy, &cold.policy, 1e-12, "pi");
    assert!(warm.iterations < cold.iterations, "{} vs {}", warm.iterations, cold.iterations);
    let mut bad = start.clone();
    bad[0] = f64::NAN;
    assert!(matches!(
        eirl_rl::soft_value_iteration_from(world, &r, &params, Some(&bad)),
        Err(Error::GridWorld(_))
    ));
}
