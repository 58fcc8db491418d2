//! The mixture of learned policies nearest the expert (Abbeel & Ng 2004, §3): a QP over the
//! simplex,
//!
//! ```text
//! min_λ ‖μ_E − Σ_j λ_j μ_j‖²₂   s.t.   λ ≥ 0,  Σ_j λ_j = 1,
//! ```
//!
//! in Clarabel's form with `P = 2 MᵀM`, `q = −2 Mᵀμ_E` (`M = [μ_0 … μ_{m−1}]`), the equality as a
//! zero cone and `λ ≥ 0` as a nonnegative cone.

use crate::error::{Error, Result};
use crate::features::dot;
use crate::max_margin::{check_mus, check_status, settings};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSolver, IPSolver, NonnegativeConeT, SupportedConeT, ZeroConeT};

/// The nearest mixture.
#[derive(Debug, Clone, PartialEq)]
pub struct Mixture {
    /// The weights `λ_j` (non-negative, summing to 1; tiny negatives from the solver clipped).
    pub lambda: Vec<f64>,
    /// `‖μ_E − Σ λ_j μ_j‖₂`.
    pub distance: f64,
    /// Clarabel's status.
    pub status: String,
    /// Clarabel's solve time in seconds.
    pub solver_time: f64,
}

/// Solves the simplex QP for `μ_E` and the learners' `mus`.
///
/// # Errors
/// [`Error::InvalidParameter`] for no `mus`, [`Error::BadFeatures`] for mismatched or non-finite
/// vectors, [`Error::Solver`] when Clarabel does not solve it.
///
/// # Examples
/// ```
/// use eirl_irl::nearest_mixture;
/// let mix = nearest_mixture(&[0.5, 0.5], &[vec![1.0, 0.0], vec![0.0, 1.0]]).unwrap();
/// assert!((mix.lambda[0] - 0.5).abs() < 1e-6 && mix.distance < 1e-6);
/// ```
pub fn nearest_mixture(mu_e: &[f64], mus: &[Vec<f64>]) -> Result<Mixture> {
    if mus.is_empty() {
        return Err(Error::InvalidParameter {
            name: "mus",
            value: "[]".into(),
            why: "a mixture needs at least one learner μ_j",
        });
    }
    check_mus(mu_e, mus)?;
    let m = mus.len();
    // Upper triangle of P = 2 MᵀM, column by column.
    let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..m {
        for i in 0..=j {
            let v = 2.0 * dot(&mus[i], &mus[j]);
            if v != 0.0 {
                rows.push(i);
                cols.push(j);
                vals.push(v);
            }
        }
    }
    let p = CscMatrix::new_from_triplets(m, m, rows, cols, vals);
    let q: Vec<f64> = mus.iter().map(|mu| -2.0 * dot(mu, mu_e)).collect();
    let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..m {
        rows.push(0);
        cols.push(j);
        vals.push(1.0);
        rows.push(1 + j);
        cols.push(j);
        vals.push(-1.0);
    }
    let a = CscMatrix::new_from_triplets(m + 1, m, rows, cols, vals);
    let mut b = vec![0.0; m + 1];
    b[0] = 1.0;
    let cones: [SupportedConeT<f64>; 2] = [ZeroConeT(1), NonnegativeConeT(m)];
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings())
        .map_err(|e| Error::SolverSetup { problem: "simplex QP", why: e.to_string() })?;
    solver.solve();
    let sol = &solver.solution;
    let status = check_status("simplex QP", sol.status)?;
    let mut lambda: Vec<f64> = sol.x.iter().map(|&x| x.max(0.0)).collect();
    let total: f64 = lambda.iter().sum();
    if total > 0.0 {
        lambda.iter_mut().for_each(|x| *x /= total);
    }
    let k = mu_e.len();
    let mix: Vec<f64> = (0..k).map(|i| lambda.iter().zip(mus).map(|(l, mu)| l * mu[i]).sum()).collect();
    let distance = crate::features::distance(mu_e, &mix);
    Ok(Mixture { lambda, distance, status, solver_time: sol.solve_time })
}
