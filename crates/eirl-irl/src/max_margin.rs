//! The max-margin step of Abbeel & Ng (2004, eq. 10–12) as a second-order cone program.
//!
//! Given the expert's `μ_E` and the learners' `μ_0 … μ_{m−1}`, solve over `x = (w, t) ∈ R^{k+1}`
//!
//! ```text
//! max t   s.t.   wᵀ(μ_E − μ_j) ≥ t  (j < m),   ‖w‖₂ ≤ 1,
//! ```
//!
//! in Clarabel's form `min qᵀx  s.t.  A x + s = b,  s ∈ K`: `q = −e_t`; `m` rows
//! `[−(μ_E − μ_j)ᵀ, 1] x + s_j = 0` with `s ∈ R^m_+`; then the cone `(1, w) ∈ SOC_{k+1}` as the
//! rows `0·x + s_0 = 1` and `−w_i + s_i = 0`. With `w = 0` feasible, `t* ≥ 0`; `t* = 0` exactly when
//! `μ_E` lies in the convex hull of the `μ_j` (then `w` is arbitrary in the unit ball).

use crate::error::{Error, Result};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT, SolverStatus,
    SupportedConeT,
};
use std::time::Instant;

/// The solution of one max-margin SOCP.
#[derive(Debug, Clone, PartialEq)]
pub struct MarginSolution {
    /// The weights `w`, `‖w‖₂ ≤ 1`.
    pub w: Vec<f64>,
    /// The margin `t`.
    pub t: f64,
    /// Clarabel's status (`Solved` or `AlmostSolved`; others are errors).
    pub status: String,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Clarabel's own solve time in seconds (from its solution info).
    pub solver_time: f64,
    /// Wall time of the whole call (setup + solve) in seconds.
    pub wall_time: f64,
}

/// Quiet solver settings (our choice: Clarabel's defaults, without printing).
pub(crate) fn settings() -> DefaultSettings<f64> {
    DefaultSettings { verbose: false, ..DefaultSettings::default() }
}

/// Maps a final Clarabel status to `Ok(name)` (solved, or almost solved at reduced accuracy) or
/// [`Error::Solver`] naming it.
pub(crate) fn check_status(problem: &'static str, status: SolverStatus) -> Result<String> {
    match status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(format!("{status:?}")),
        other => Err(Error::Solver { problem, status: format!("{other:?}") }),
    }
}

/// Checks that every vector has `k ≥ 1` finite entries.
pub(crate) fn check_mus(mu_e: &[f64], mus: &[Vec<f64>]) -> Result<()> {
    let k = mu_e.len();
    if k == 0 {
        return Err(Error::BadFeatures { what: "expert feature expectations", why: "no entries".into() });
    }
    if let Some(i) = mu_e.iter().position(|x| !x.is_finite()) {
        return Err(Error::BadFeatures {
            what: "expert feature expectations",
            why: format!("non-finite entry {i}"),
        });
    }
    for (j, mu) in mus.iter().enumerate() {
        if mu.len() != k {
            return Err(Error::BadFeatures {
                what: "learner feature expectations",
                why: format!("μ_{j} has {} entries but μ_E has {k}", mu.len()),
            });
        }
        if mu.iter().any(|x| !x.is_finite()) {
            return Err(Error::BadFeatures {
                what: "learner feature expectations",
                why: format!("μ_{j} has a non-finite entry"),
            });
        }
    }
    Ok(())
}

/// Solves the max-margin SOCP for `μ_E` against the learners' `mus`.
///
/// # Errors
/// [`Error::InvalidParameter`] when `mus` is empty (the margin
/// is then unbounded), [`Error::BadFeatures`] for mismatched or non-finite vectors,
/// [`Error::Solver`] when Clarabel does not solve it.
///
/// # Examples
/// ```
/// use eirl_irl::max_margin;
/// let sol = max_margin(&[1.0, 0.0], &[vec![0.0, 0.0]]).unwrap();
/// assert!((sol.t - 1.0).abs() < 1e-6 && (sol.w[0] - 1.0).abs() < 1e-6);
/// ```
pub fn max_margin(mu_e: &[f64], mus: &[Vec<f64>]) -> Result<MarginSolution> {
    let start = Instant::now();
    if mus.is_empty() {
        return Err(Error::InvalidParameter {
            name: "mus",
            value: "[]".into(),
            why: "the max-margin program needs at least one learner μ_j (else t is unbounded)",
        });
    }
    check_mus(mu_e, mus)?;
    let k = mu_e.len();
    let m = mus.len();
    let n = k + 1;
    // A in triplets: rows 0..m the margin constraints, rows m..m+k+1 the cone.
    let (mut rows, mut cols, mut vals) = (Vec::new(), Vec::new(), Vec::new());
    for (j, mu) in mus.iter().enumerate() {
        for i in 0..k {
            let v = -(mu_e[i] - mu[i]);
            if v != 0.0 {
                rows.push(j);
                cols.push(i);
                vals.push(v);
            }
        }
        rows.push(j);
        cols.push(k);
        vals.push(1.0);
    }
    for i in 0..k {
        rows.push(m + 1 + i);
        cols.push(i);
        vals.push(-1.0);
    }
    let a = CscMatrix::new_from_triplets(m + k + 1, n, rows, cols, vals);
    let p = CscMatrix::<f64>::zeros((n, n));
    let mut q = vec![0.0; n];
    q[k] = -1.0;
    let mut b = vec![0.0; m + k + 1];
    b[m] = 1.0;
    let cones: [SupportedConeT<f64>; 2] = [NonnegativeConeT(m), SecondOrderConeT(k + 1)];
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings())
        .map_err(|e| Error::SolverSetup { problem: "max-margin SOCP", why: e.to_string() })?;
    solver.solve();
    let sol = &solver.solution;
    let status = check_status("max-margin SOCP", sol.status)?;
    Ok(MarginSolution {
        w: sol.x[..k].to_vec(),
        t: sol.x[k],
        status,
        iterations: sol.iterations,
        solver_time: sol.solve_time,
        wall_time: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_solved_statuses_become_errors_naming_them() {
        assert_eq!(check_status("max-margin SOCP", SolverStatus::Solved).unwrap(), "Solved");
        assert_eq!(check_status("max-margin SOCP", SolverStatus::AlmostSolved).unwrap(), "AlmostSolved");
        for status in [
            SolverStatus::PrimalInfeasible,
            SolverStatus::DualInfeasible,
            SolverStatus::MaxIterations,
            SolverStatus::NumericalError,
            SolverStatus::InsufficientProgress,
        ] {
            let e = check_status("simplex QP", status).unwrap_err();
            let name = format!("{status:?}");
            assert_eq!(e, Error::Solver { problem: "simplex QP", status: name.clone() });
            assert!(e.to_string().contains(&name), "{e}");
        }
    }
}
