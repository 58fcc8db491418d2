//! A sparse linear system `A x = b` with `A = D − W` (an M-matrix: `D > 0` on the diagonal,
//! `W ≥ 0` off it, the shape of `I − γ P` for a (sub)stochastic `P`), solved by BiCGSTAB
//! preconditioned with one forward Gauss–Seidel sweep.
//!
//! Rows are stored in the order the caller chose, and the Gauss–Seidel preconditioner
//! `M = D − L` (`L` the part of `W` left of the diagonal in that order) is exact for a chain whose
//! transitions all point to earlier rows. Callers order the rows along the flow of the chain
//! (outwards from the goals for values, outwards from the start for occupancies), so an
//! advective chain is solved in a few iterations and a diffusive one gets the Krylov method's
//! speed-up over plain sweeps.

/// `A = D − W` in CSR, rows and columns in one order.
#[derive(Debug, Default, Clone)]
pub(crate) struct System {
    pub(crate) diag: Vec<f64>,
    pub(crate) offsets: Vec<usize>,
    pub(crate) cols: Vec<u32>,
    pub(crate) w: Vec<f64>,
    /// Per row, the end of its entries left of the diagonal (set by [`System::finish`], which
    /// puts them first).
    lower: Vec<usize>,
    /// Whether the preconditioner sweeps back as well (symmetric Gauss–Seidel).
    pub(crate) symmetric: bool,
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Solve {
    /// BiCGSTAB iterations (each two products with `A` and two preconditioner sweeps).
    pub(crate) iterations: usize,
    /// `‖b − A x‖∞` of the returned `x`, recomputed.
    pub(crate) residual: f64,
}

impl System {
    pub(crate) fn clear(&mut self) {
        self.diag.clear();
        self.offsets.clear();
        self.cols.clear();
        self.w.clear();
        self.lower.clear();
        self.offsets.push(0);
    }

    /// Puts each row's entries left of the diagonal first, so the preconditioner sweeps them
    /// without a test per entry. Call once the rows are pushed.
    pub(crate) fn finish(&mut self) {
        self.lower.clear();
        for i in 0..self.len() {
            let (lo, hi) = (self.offsets[i], self.offsets[i + 1]);
            let mut k = lo;
            for e in lo..hi {
                if (self.cols[e] as usize) < i {
                    self.cols.swap(k, e);
                    self.w.swap(k, e);
                    k += 1;
                }
            }
            self.lower.push(k);
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.diag.len()
    }

    /// `y = A x`.
    pub(crate) fn apply(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y.iter_mut().enumerate() {
            let (lo, hi) = (self.offsets[i], self.offsets[i + 1]);
            let mut acc = 0.0;
            for (&j, &w) in self.cols[lo..hi].iter().zip(&self.w[lo..hi]) {
                acc += w * x[j as usize];
            }
            *yi = self.diag[i] * x[i] - acc;
        }
    }

    /// `y = M⁻¹ b` with the symmetric Gauss–Seidel preconditioner `M = (D − L) D⁻¹ (D − U)`:
    /// a forward sweep from `y = 0`, then a backward one.
    fn precondition(&self, b: &[f64], y: &mut [f64]) {
        for i in 0..self.len() {
            let (lo, hi) = (self.offsets[i], self.lower[i]);
            let mut acc = b[i];
            for (&j, &w) in self.cols[lo..hi].iter().zip(&self.w[lo..hi]) {
                acc += w * y[j as usize];
            }
            y[i] = acc / self.diag[i];
        }
        if self.symmetric {
            for i in (0..self.len()).rev() {
                let (lo, hi) = (self.lower[i], self.offsets[i + 1]);
                let mut acc = 0.0;
                for (&j, &w) in self.cols[lo..hi].iter().zip(&self.w[lo..hi]) {
                    acc += w * y[j as usize];
                }
                y[i] += acc / self.diag[i];
            }
        }
    }

    /// Solves `A x = b` from the initial guess in `x` ([`bicgstab`]).
    ///
    /// # Errors
    /// As [`bicgstab`].
    pub(crate) fn solve(
        &self,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iter: usize,
    ) -> Result<Option<Solve>, eirl_gridworld::Error> {
        debug_assert_eq!(self.lower.len(), self.len(), "call finish() first");
        bicgstab(self, b, x, tol, max_iter)
    }
}

/// A square linear operator `A` with a preconditioner `M ≈ A`, as [`bicgstab`] needs it.
pub(crate) trait Operator {
    /// The dimension.
    fn len(&self) -> usize;
    /// `y = A x`.
    fn apply(&self, x: &[f64], y: &mut [f64]);
    /// `y = M⁻¹ b`.
    fn precondition(&self, b: &[f64], y: &mut [f64]);
}

impl Operator for System {
    fn len(&self) -> usize {
        System::len(self)
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        System::apply(self, x, y);
    }
    fn precondition(&self, b: &[f64], y: &mut [f64]) {
        System::precondition(self, b, y);
    }
}

fn residual<O: Operator + ?Sized>(op: &O, b: &[f64], x: &[f64], r: &mut [f64]) -> f64 {
    op.apply(x, r);
    let mut worst = 0.0f64;
    for (ri, &bi) in r.iter_mut().zip(b) {
        *ri = bi - *ri;
        worst = worst.max(ri.abs());
    }
    worst
}

/// Solves `A x = b` from the initial guess in `x` until `‖b − A x‖∞ ≤ tol · max(1, ‖x‖∞)`
/// (relative to the solution's scale once it exceeds 1: the residual cannot fall much below
/// the rounding of `A x`), by
/// right-preconditioned BiCGSTAB (restarted on a breakdown). `None` when `max_iter`
/// iterations end above `tol` or the iteration breaks down for good (`x` then holds the
/// best iterate seen, which the caller may discard).
///
/// # Errors
/// `Interrupted` when the caller's stop flag is set (checked every iteration).
pub(crate) fn bicgstab<O: Operator + ?Sized>(
    op: &O,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    max_iter: usize,
) -> Result<Option<Solve>, eirl_gridworld::Error> {
    let n = op.len();
    let mut r = vec![0.0; n];
    let norm = |a: &[f64]| a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let scaled = |x: &[f64]| tol * norm(x).max(1.0);
    let mut res = residual(op, b, x, &mut r);
    if res <= scaled(x) {
        return Ok(Some(Solve { iterations: 0, residual: res }));
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let (mut p, mut v, mut y, mut z, mut t) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut r_hat = r.clone();
    let (mut rho, mut alpha, mut omega) = (1.0f64, 1.0f64, 1.0f64);
    let mut restarts = 0;
    let mut it = 0;
    while it < max_iter {
        eirl_gridworld::limits::check_interrupt()?;
        it += 1;
        let rho_new = dot(&r_hat, &r);
        let near = rho_new.abs() < 1e-10 * dot(&r_hat, &r_hat).sqrt() * dot(&r, &r).sqrt();
        if !rho_new.is_finite() || near || omega == 0.0 {
            // Breakdown (or its onset, where the iteration stagnates): restart from the
            // current iterate with a fresh shadow residual.
            restarts += 1;
            if restarts > 10_000 {
                break;
            }
            res = residual(op, b, x, &mut r);
            if res <= scaled(x) {
                return Ok(Some(Solve { iterations: it, residual: res }));
            }
            r_hat.copy_from_slice(&r);
            p.fill(0.0);
            v.fill(0.0);
            (rho, alpha, omega) = (1.0, 1.0, 1.0);
            continue;
        }
        let beta = (rho_new / rho) * (alpha / omega);
        for i in 0..n {
            p[i] = r[i] + beta * (p[i] - omega * v[i]);
        }
        op.precondition(&p, &mut y);
        op.apply(&y, &mut v);
        let den = dot(&r_hat, &v);
        if den == 0.0 || !den.is_finite() {
            omega = 0.0;
            continue;
        }
        alpha = rho_new / den;
        // s = r − α v, stored in r.
        for i in 0..n {
            x[i] += alpha * y[i];
            r[i] -= alpha * v[i];
        }
        if norm(&r) <= scaled(x) {
            res = residual(op, b, x, &mut r);
            if res <= scaled(x) {
                return Ok(Some(Solve { iterations: it, residual: res }));
            }
        }
        op.precondition(&r, &mut z);
        op.apply(&z, &mut t);
        let tt = dot(&t, &t);
        omega = if tt > 0.0 { dot(&t, &r) / tt } else { 0.0 };
        for i in 0..n {
            x[i] += omega * z[i];
            r[i] -= omega * t[i];
        }
        rho = rho_new;
        if norm(&r) <= scaled(x) {
            res = residual(op, b, x, &mut r);
            if res <= scaled(x) {
                return Ok(Some(Solve { iterations: it, residual: res }));
            }
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;

    /// `x_i − 0.5 x_{i+1} = 1` on a chain: solved, and stopped by a set stop flag.
    #[test]
    fn solves_and_stops_on_the_flag() {
        let n = 50;
        let mut sys = System::default();
        sys.clear();
        for i in 0..n {
            if i + 1 < n {
                sys.cols.push(i as u32 + 1);
                sys.w.push(0.5);
            }
            sys.diag.push(1.0);
            sys.offsets.push(sys.cols.len());
        }
        sys.finish();
        let b = vec![1.0; n];
        let mut x = vec![0.0; n];
        let solve = sys.solve(&b, &mut x, 1e-12, 100).unwrap().unwrap();
        assert!(solve.residual <= 1e-12 * 2.0);
        // Exact: x_{n-1} = 1, x_i = 1 + 0.5 x_{i+1}, so x_0 = 2 − 2^{1−n}.
        assert!((x[0] - (2.0 - 0.5f64.powi(n as i32 - 1))).abs() < 1e-10);
        let flag = Arc::new(AtomicBool::new(true));
        let mut y = vec![0.0; n];
        let r = eirl_gridworld::limits::with_stop_flag(flag, || sys.solve(&b, &mut y, 1e-12, 100));
        assert_eq!(r, Err(eirl_gridworld::Error::Interrupted));
    }
}
