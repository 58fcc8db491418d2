//! A small L-BFGS minimiser for smooth convex objectives of a few dozen variables (the MCE IRL
//! dual): the two-loop recursion over the last `m` curvature pairs, a backtracking Armijo line
//! search, and a stop on the gradient norm.
//!
//! Schedule: the first direction is `−g` scaled to length `min(1, 1/‖g‖)`; later directions
//! `−H g` with `H₀ = (sᵀy / yᵀy) I`; each line search starts at step 1 and halves up to 50 times,
//! accepting `f(x + αd) ≤ f(x) + 10⁻⁴ α gᵀd + 10·ε·|f(x)|` (the last term absorbs round-off in
//! `f` near the optimum). A pair `(s, y)` enters the memory only when `sᵀy > 10⁻¹² ‖s‖‖y‖`. A
//! failed search first drops the memory and retries along `−g`; a second failure ends the run
//! with [`LbfgsStatus::LineSearchFailed`].

/// How a minimisation ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LbfgsStatus {
    /// `‖g‖₂ ≤ grad_tol`.
    Converged,
    /// The iteration cap was reached above `grad_tol`.
    MaxIterations,
    /// No step along `−g` decreased `f` (the gradient is at the level of round-off).
    LineSearchFailed,
}

/// One evaluation: the objective, its gradient, and whatever the caller keeps from it.
pub(crate) struct Eval<X> {
    pub f: f64,
    pub g: Vec<f64>,
    pub extra: X,
}

/// The end of a minimisation.
pub(crate) struct LbfgsResult<X> {
    pub x: Vec<f64>,
    pub at: Eval<X>,
    pub status: LbfgsStatus,
    pub iterations: usize,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// Minimises `eval` from `x0`. `on_iterate(k, x, eval)` is called for the start (`k = 0`) and
/// after every accepted step; an error from `eval` or `on_iterate` ends the run.
pub(crate) fn minimize<X, E>(
    x0: Vec<f64>,
    memory: usize,
    grad_tol: f64,
    max_iter: usize,
    mut eval: impl FnMut(&[f64]) -> Result<Eval<X>, E>,
    mut on_iterate: impl FnMut(usize, &[f64], &Eval<X>) -> Result<(), E>,
) -> Result<LbfgsResult<X>, E> {
    let mut x = x0;
    let mut at = eval(&x)?;
    on_iterate(0, &x, &at)?;
    let mut ss: Vec<Vec<f64>> = Vec::new();
    let mut ys: Vec<Vec<f64>> = Vec::new();
    let mut iterations = 0;
    let mut status = LbfgsStatus::MaxIterations;
    let n = x.len();
    while iterations < max_iter {
        let gnorm = norm(&at.g);
        if gnorm <= grad_tol {
            status = LbfgsStatus::Converged;
            break;
        }
        let mut retried = false;
        let accepted = loop {
            // Two-loop recursion: d = −H g.
            let mut q = at.g.clone();
            let mut alphas = vec![0.0; ss.len()];
            for i in (0..ss.len()).rev() {
                let rho = 1.0 / dot(&ys[i], &ss[i]);
                alphas[i] = rho * dot(&ss[i], &q);
                q.iter_mut().zip(&ys[i]).for_each(|(q, y)| *q -= alphas[i] * y);
            }
            let gamma0 = match (ss.last(), ys.last()) {
                (Some(s), Some(y)) => dot(s, y) / dot(y, y),
                _ => (1.0 / gnorm).min(1.0),
            };
            q.iter_mut().for_each(|q| *q *= gamma0);
            for i in 0..ss.len() {
                let rho = 1.0 / dot(&ys[i], &ss[i]);
                let beta = rho * dot(&ys[i], &q);
                q.iter_mut().zip(&ss[i]).for_each(|(q, s)| *q += (alphas[i] - beta) * s);
            }
            let d: Vec<f64> = q.iter().map(|v| -v).collect();
            let slope = dot(&at.g, &d);
            let mut found = None;
            if slope < 0.0 {
                let slack = 10.0 * f64::EPSILON * at.f.abs();
                let mut step = 1.0;
                for _ in 0..50 {
                    let trial: Vec<f64> = x.iter().zip(&d).map(|(x, d)| x + step * d).collect();
                    let e = eval(&trial)?;
                    if e.f.is_finite() && e.f <= at.f + 1e-4 * step * slope + slack {
                        found = Some((trial, e));
                        break;
                    }
                    step *= 0.5;
                }
            }
            match found {
                Some(f) => break Some(f),
                None if !retried && !ss.is_empty() => {
                    ss.clear();
                    ys.clear();
                    retried = true;
                }
                None => break None,
            }
        };
        let Some((x_new, e_new)) = accepted else {
            status = LbfgsStatus::LineSearchFailed;
            break;
        };
        let s: Vec<f64> = (0..n).map(|i| x_new[i] - x[i]).collect();
        let y: Vec<f64> = (0..n).map(|i| e_new.g[i] - at.g[i]).collect();
        if dot(&s, &y) > 1e-12 * norm(&s) * norm(&y) {
            if ss.len() == memory {
                ss.remove(0);
                ys.remove(0);
            }
            ss.push(s);
            ys.push(y);
        }
        x = x_new;
        at = e_new;
        iterations += 1;
        on_iterate(iterations, &x, &at)?;
    }
    if status == LbfgsStatus::MaxIterations && norm(&at.g) <= grad_tol {
        status = LbfgsStatus::Converged;
    }
    Ok(LbfgsResult { x, at, status, iterations })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(
        f: impl Fn(&[f64]) -> (f64, Vec<f64>),
        x0: Vec<f64>,
        tol: f64,
        max_iter: usize,
    ) -> LbfgsResult<()> {
        minimize::<(), ()>(
            x0,
            10,
            tol,
            max_iter,
            |x| {
                let (f, g) = f(x);
                Ok(Eval { f, g, extra: () })
            },
            |_, _, _| Ok(()),
        )
        .unwrap()
    }

    #[test]
    fn quadratic_minimum() {
        // f = ½ xᵀAx − bᵀx with A = diag(1 … 100): the minimum is x_i = b_i / a_i.
        let a: Vec<f64> = (1..=20).map(|i| f64::from(i * i) / 4.0).collect();
        let b: Vec<f64> = (0..20).map(|i| f64::from(i) - 7.0).collect();
        let f = |x: &[f64]| {
            let g: Vec<f64> = (0..20).map(|i| a[i] * x[i] - b[i]).collect();
            let v = (0..20).map(|i| 0.5 * a[i] * x[i] * x[i] - b[i] * x[i]).sum();
            (v, g)
        };
        let r = run(f, vec![0.0; 20], 1e-10, 500);
        assert_eq!(r.status, LbfgsStatus::Converged);
        for i in 0..20 {
            assert!((r.x[i] - b[i] / a[i]).abs() < 1e-9, "{i}: {}", r.x[i]);
        }
    }

    #[test]
    fn rosenbrock_minimum() {
        let f = |x: &[f64]| {
            let (u, v) = (x[0], x[1]);
            let val = (1.0 - u).powi(2) + 100.0 * (v - u * u).powi(2);
            let g = vec![-2.0 * (1.0 - u) - 400.0 * u * (v - u * u), 200.0 * (v - u * u)];
            (val, g)
        };
        let r = run(f, vec![-1.2, 1.0], 1e-9, 1000);
        assert_eq!(r.status, LbfgsStatus::Converged);
        assert!((r.x[0] - 1.0).abs() < 1e-7 && (r.x[1] - 1.0).abs() < 1e-7, "{:?}", r.x);
    }

    #[test]
    fn iteration_cap_is_reported() {
        let f = |x: &[f64]| {
            let (u, v) = (x[0], x[1]);
            (
                (1.0 - u).powi(2) + 100.0 * (v - u * u).powi(2),
                vec![-2.0 * (1.0 - u) - 400.0 * u * (v - u * u), 200.0 * (v - u * u)],
            )
        };
        let r = run(f, vec![-1.2, 1.0], 1e-12, 3);
        assert_eq!((r.status, r.iterations), (LbfgsStatus::MaxIterations, 3));
    }

    #[test]
    fn a_function_without_descent_stops_with_line_search_failed() {
        // A gradient that lies: f increases along −g.
        let r = run(|x: &[f64]| (x[0], vec![-1.0]), vec![0.0], 1e-9, 100);
        assert_eq!(r.status, LbfgsStatus::LineSearchFailed);
    }
}
