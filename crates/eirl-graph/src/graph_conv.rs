//! The fused graph convolution h = θᵀA of the WNFG, in O(N·n) without building A.

use crate::domain::{Domain, Spectrum};
use crate::error::{Error, Result};
use crate::wnfg::{check_field, check_finite};

/// Writes `h_j = Σ_{1≤k≤n} [θ_{j−k}(x_{j−k} − x_j) + θ_{j+k}(x_{j+k} − x_j)] / k` into `h`.
///
/// Terms outside 0..N−1 are omitted. `x`, `theta` and `h` have the same length; `n` ≥ 1. Two
/// contiguous (vectorised) passes per k; results agree with the torch layer to rounding.
#[inline(always)]
pub(crate) fn graph_conv_into(x: &[f32], theta: &[f32], n: usize, h: &mut [f32]) {
    let len = x.len();
    h.fill(0.0);
    for k in 1..=n.min(len.saturating_sub(1)) {
        let inv = 1.0 / k as f32;
        // lower neighbours: h_j += θ_{j−k}(x_{j−k} − x_j) / k for j in k..len
        for (((hj, &xj), &xl), &tl) in
            h[k..].iter_mut().zip(&x[k..]).zip(&x[..len - k]).zip(&theta[..len - k])
        {
            *hj += tl * (xl - xj) * inv;
        }
        // upper neighbours: h_j += θ_{j+k}(x_{j+k} − x_j) / k for j in 0..len−k
        for (((hj, &xj), &xu), &tu) in
            h[..len - k].iter_mut().zip(&x[..len - k]).zip(&x[k..]).zip(&theta[k..])
        {
            *hj += tu * (xu - xj) * inv;
        }
    }
}

/// The graph convolution h = θᵀA of the WNFG of `window` (see [`crate::wnfg`]), computed from the
/// window in O(N·n) without materialising A.
///
/// # Errors
///
/// [`Error::ThetaLength`] when θ and the window differ in length, [`Error::Field`] for n outside
/// 1..N−1, [`Error::NonFinite`] for NaN or infinite samples or θ entries.
///
/// # Examples
///
/// ```
/// use eirl_graph::{graph_conv, wnfg, Domain};
/// let x = [3.0, -1.0, 4.0, 1.0, -5.0];
/// let theta = [1.0, 0.5, -2.0, 1.0, 0.25];
/// let fused = graph_conv(&x, &theta, 2, Domain::Time)?;
/// let reference = wnfg(&x, 2, Domain::Time)?.left_mul(&theta);
/// for (a, b) in fused.iter().zip(&reference) {
///     assert!((a - b).abs() < 1e-5);
/// }
/// # Ok::<(), eirl_graph::Error>(())
/// ```
pub fn graph_conv(window: &[f32], theta: &[f32], n: usize, domain: Domain) -> Result<Vec<f32>> {
    let len = window.len();
    if theta.len() != len {
        return Err(Error::ThetaLength { got: theta.len(), expected: len });
    }
    check_field(n, len)?;
    check_finite(window, 0)?;
    check_finite(theta, 0)?;
    let mut h = vec![0.0; len];
    match domain {
        Domain::Time => graph_conv_into(window, theta, n, &mut h),
        Domain::Freq => {
            let x = Spectrum::new(len).apply(window);
            graph_conv_into(&x, theta, n, &mut h);
        }
    }
    Ok(h)
}
