//! The WNFG (weighted neighbourhood-field graph) of one window, as a CSR matrix (docs/method.md §2).

use crate::domain::{Domain, Spectrum};
use crate::error::{Error, Result};

/// A sparse matrix in compressed sparse row form.
///
/// Row `i` holds the columns `indices[indptr[i]..indptr[i + 1]]` (ascending) with the values
/// `data[indptr[i]..indptr[i + 1]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Csr {
    /// Number of rows (and columns: the matrix is square).
    pub size: usize,
    /// Row pointers, `size + 1` entries.
    pub indptr: Vec<usize>,
    /// Column of each stored entry.
    pub indices: Vec<u32>,
    /// Value of each stored entry.
    pub data: Vec<f32>,
}

impl Csr {
    /// The number of stored entries (edges).
    pub fn nnz(&self) -> usize {
        self.data.len()
    }

    /// The entries of row `i` as `(column, value)` pairs.
    pub fn row(&self, i: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        let (lo, hi) = (self.indptr[i], self.indptr[i + 1]);
        self.indices[lo..hi].iter().map(|&j| j as usize).zip(self.data[lo..hi].iter().copied())
    }

    /// θᵀA: `h_j = Σ_i θ_i A_ij` (the reference for the fused graph convolution).
    pub fn left_mul(&self, theta: &[f32]) -> Vec<f32> {
        let mut h = vec![0.0f32; self.size];
        for (i, &t) in theta.iter().enumerate().take(self.size) {
            for (j, a) in self.row(i) {
                h[j] += t * a;
            }
        }
        h
    }

    /// The dense row-major matrix (for tests and small inspections; O(N²)).
    pub fn to_dense(&self) -> Vec<f32> {
        let mut d = vec![0.0f32; self.size * self.size];
        for i in 0..self.size {
            for (j, a) in self.row(i) {
                d[i * self.size + j] = a;
            }
        }
        d
    }
}

/// Checks a neighbourhood field against a window length.
pub(crate) fn check_field(n: usize, len: usize) -> Result<()> {
    if n == 0 || n >= len {
        return Err(Error::Field { n, max: len.saturating_sub(1), len });
    }
    Ok(())
}

/// Checks that every sample is finite.
pub(crate) fn check_finite(x: &[f32], window: usize) -> Result<()> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite { window, index, value: x[index] }),
        None => Ok(()),
    }
}

/// The WNFG of `window` with neighbourhood field `n` in `domain`, as a CSR matrix.
///
/// One node per sample (per frequency bin in [`Domain::Freq`]); nodes i ≠ j are linked when
/// |i − j| ≤ n, with weight `A_ij = (x_i − x_j) / |i − j|` (antisymmetric, no self-loops, no
/// normalisation). Row i has min(i, n) + min(N − 1 − i, n) entries: O(N·n) in all.
///
/// # Errors
///
/// [`Error::Field`] for n outside 1..N−1, [`Error::NonFinite`] for a NaN or infinite sample.
///
/// # Examples
///
/// ```
/// use eirl_graph::{wnfg, Domain};
/// let a = wnfg(&[0.0, 1.0, 3.0], 1, Domain::Time)?;
/// assert_eq!(a.indptr, vec![0, 1, 3, 4]);
/// assert_eq!(a.indices, vec![1, 0, 2, 1]);
/// assert_eq!(a.data, vec![-1.0, 1.0, -2.0, 2.0]);
/// # Ok::<(), eirl_graph::Error>(())
/// ```
pub fn wnfg(window: &[f32], n: usize, domain: Domain) -> Result<Csr> {
    let len = window.len();
    check_field(n, len)?;
    check_finite(window, 0)?;
    let spec;
    let x = match domain {
        Domain::Time => window,
        Domain::Freq => {
            spec = Spectrum::new(len).apply(window);
            &spec[..]
        }
    };
    // At most 2n entries per row, checked against the limit before anything is reserved.
    let entries = (2 * n as u128) * len as u128;
    if entries > crate::MAX_GRAPH_ENTRIES as u128 {
        return Err(Error::TooLarge {
            what: "a WNFG graph",
            size: format!("up to {entries} entries (n = {n}, {len} samples)"),
            limit: format!("{} entries", crate::MAX_GRAPH_ENTRIES),
        });
    }
    let oom = |_| Error::TooLarge {
        what: "a WNFG graph",
        size: format!("{entries} entries"),
        limit: "the memory available".into(),
    };
    let (mut indptr, mut indices, mut data) = (Vec::new(), Vec::new(), Vec::new());
    indptr.try_reserve_exact(len + 1).map_err(oom)?;
    indices.try_reserve_exact(2 * n * len).map_err(oom)?;
    data.try_reserve_exact(2 * n * len).map_err(oom)?;
    indptr.push(0);
    for i in 0..len {
        let lo = i.saturating_sub(n);
        let hi = (i + n).min(len - 1);
        let xi = x[i];
        for j in (lo..i).chain(i + 1..=hi) {
            indices.push(j as u32);
            data.push((xi - x[j]) / i.abs_diff(j) as f32);
        }
        indptr.push(indices.len());
    }
    Ok(Csr { size: len, indptr, indices, data })
}
