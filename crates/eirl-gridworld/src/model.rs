//! The exact transition model: for each `(s, a)` its few `(s', p)` pairs, stored flat (CSR).

use crate::dynamics::Dynamics;
use crate::error::{Error, Result};
use crate::limits;
use crate::map::{Action, GridMap};

/// The sparse exact transition model `T[s, a, s']`, the single source of truth of the dynamics.
///
/// Row `(s, a)` holds the distinct next states in ascending order with their probabilities,
/// which sum to 1. Terminal states (holes and goals) loop to themselves with probability 1.
///
/// # Examples
/// ```
/// use eirl_gridworld::{Dynamics, GridMap, TransitionModel};
/// let map = GridMap::builtin("4x4").unwrap();
/// let m = TransitionModel::new(&map, &Dynamics::slippery(1.0 / 3.0, 0.2)).unwrap();
/// for s in 0..m.n_states() {
///     for a in 0..4 {
///         let total: f64 = m.row(s, a).1.iter().sum();
///         assert!((total - 1.0).abs() < 1e-12);
///     }
/// }
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct TransitionModel {
    n_states: usize,
    /// Row `sa` is `offsets[sa]..offsets[sa + 1]`; `u32` halves them (the entry count is checked
    /// to fit before anything is allocated).
    offsets: Vec<u32>,
    next: Vec<u32>,
    prob: Vec<f64>,
}

/// The most entries a row can hold under `dynamics`: the intended move (or three under slip),
/// each followed by the cell itself and its four neighbours under wind (a slippery windy row
/// covers at most 11 distinct cells: the three move targets, the start cell and seven cells two
/// steps away).
fn row_bound(dynamics: &Dynamics) -> usize {
    match (dynamics.slippery, dynamics.wind > 0.0) {
        (false, false) => 1,
        (false, true) => 5,
        (true, false) => 3,
        (true, true) => 11,
    }
}

/// The index of the first cumulative probability above `u`: the number of partial sums
/// `p_0 + … + p_k ≤ u` for `k` below the last entry, counted without an early exit so that the
/// draw costs no branch misprediction (rows hold at most a few entries), so the count stays
/// inside the row whatever `u`. The partial sums are accumulated in row order, the same sums a
/// stored cumulative table would hold, so every draw lands where it always did.
#[inline]
fn cdf_index(prob: &[f64], u: f64) -> usize {
    let mut acc = 0.0;
    let mut i = 0;
    for &p in &prob[..prob.len().saturating_sub(1)] {
        acc += p;
        i += usize::from(u >= acc);
    }
    i
}

impl TransitionModel {
    /// Builds the model of `map` under `dynamics`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when the dynamics' probabilities are out of range;
    /// [`Error::ModelTooLarge`] before anything is allocated when the model's entries could not
    /// be indexed by `u32` (over 4·2³² entries: a map of about 10⁸ cells with slip and wind);
    /// [`Error::OutOfMemory`] when the model does not fit in memory.
    pub fn new(map: &GridMap, dynamics: &Dynamics) -> Result<Self> {
        dynamics.check()?;
        let n = map.n_states();
        limits::check_size("a map", n as u128, limits::MAX_CELLS)?;
        let bound = (n as u128) * 4 * row_bound(dynamics) as u128;
        if bound > u128::from(u32::MAX) {
            return Err(Error::ModelTooLarge {
                n_states: n,
                entries: bound,
                bytes: bound * 12 + (n as u128) * 16,
            });
        }
        let mut offsets = limits::try_vec("the transition model", n * 4 + 1)?;
        // The bound, trimmed at the end: a large allocation shrinks in place, while growing by
        // doubling would hold two copies at its peak.
        let mut next = limits::try_vec("the transition model", bound as usize)?;
        let mut prob = limits::try_vec("the transition model", bound as usize)?;
        offsets.push(0u32);
        let mut row: Vec<(u32, f64)> = Vec::with_capacity(16);
        let fail = (1.0 - dynamics.success_rate) / 2.0;
        for s in 0..n {
            for a in Action::ALL {
                row.clear();
                if map.is_terminal(s) {
                    row.push((s as u32, 1.0));
                } else {
                    let moves: [(Action, f64); 3] = if dynamics.slippery {
                        let ai = a as i64;
                        [
                            (Action::ALL[((ai + 3) % 4) as usize], fail),
                            (a, dynamics.success_rate),
                            (Action::ALL[((ai + 1) % 4) as usize], fail),
                        ]
                    } else {
                        [(a, 1.0), (a, 0.0), (a, 0.0)]
                    };
                    for (b, pb) in moves {
                        if pb == 0.0 {
                            continue;
                        }
                        let s1 = map.neighbor(s, b);
                        if map.is_terminal(s1) || dynamics.wind == 0.0 {
                            row.push((s1 as u32, pb));
                        } else {
                            if dynamics.wind < 1.0 {
                                row.push((s1 as u32, pb * (1.0 - dynamics.wind)));
                            }
                            for e in Action::ALL {
                                row.push((map.neighbor(s1, e) as u32, pb * dynamics.wind / 4.0));
                            }
                        }
                    }
                    row.sort_unstable_by_key(|&(t, _)| t);
                    let mut w = 0;
                    for i in 0..row.len() {
                        if w > 0 && row[w - 1].0 == row[i].0 {
                            row[w - 1].1 += row[i].1;
                        } else {
                            row[w] = row[i];
                            w += 1;
                        }
                    }
                    row.truncate(w);
                }
                for &(t, p) in &row {
                    next.push(t);
                    prob.push(p);
                }
                offsets.push(next.len() as u32);
            }
        }
        next.shrink_to_fit();
        prob.shrink_to_fit();
        Ok(Self { n_states: n, offsets, next, prob })
    }

    /// Bytes held by the model: `16` per state for the row offsets and `12` per entry (a `u32`
    /// next state and an `f64` probability).
    pub fn bytes(&self) -> usize {
        self.offsets.capacity() * 4 + self.next.capacity() * 4 + self.prob.capacity() * 8
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// Number of stored `(s, a, s')` entries.
    pub fn nnz(&self) -> usize {
        self.next.len()
    }

    /// The next states (ascending) and their probabilities for `(s, a)`.
    /// Panics if `s >= n_states()` or `a >= 4`.
    #[inline]
    pub fn row(&self, s: usize, a: usize) -> (&[u32], &[f64]) {
        let sa = s * 4 + a;
        let (lo, hi) = (self.offsets[sa] as usize, self.offsets[sa + 1] as usize);
        (&self.next[lo..hi], &self.prob[lo..hi])
    }

    /// The next state for `(s, a)` given a uniform draw `u ∈ [0, 1)` (inverse CDF over the row).
    #[inline]
    pub fn sample(&self, s: usize, a: usize, u: f64) -> usize {
        let (next, prob) = self.row(s, a);
        next[cdf_index(prob, u)] as usize
    }

    /// As [`TransitionModel::sample`], also returning the probability of the state drawn.
    #[inline]
    pub fn sample_with_prob(&self, s: usize, a: usize, u: f64) -> (usize, f64) {
        let (next, prob) = self.row(s, a);
        let i = cdf_index(prob, u);
        (next[i] as usize, prob[i])
    }

    /// The probability `T[s, a, s']`.
    pub fn prob(&self, s: usize, a: usize, s_next: usize) -> f64 {
        let (next, prob) = self.row(s, a);
        next.iter().position(|&t| t as usize == s_next).map_or(0.0, |i| prob[i])
    }

    /// The dense `S × 4 × S` matrix, row-major, for maps small enough to hold one.
    ///
    /// # Errors
    /// [`Error::TooLarge`] when it would exceed `limit_bytes`.
    pub fn to_dense(&self, limit_bytes: u128) -> Result<Vec<f64>> {
        let n = self.n_states;
        let bytes = (n as u128) * 4 * (n as u128) * 8;
        if bytes > limit_bytes {
            return Err(Error::TooLarge { n_states: n, bytes, limit: limit_bytes });
        }
        let mut dense = vec![0.0; n * 4 * n];
        for s in 0..n {
            for a in 0..4 {
                let (next, prob) = self.row(s, a);
                for (&t, &p) in next.iter().zip(prob) {
                    dense[(s * 4 + a) * n + t as usize] = p;
                }
            }
        }
        Ok(dense)
    }
}
