//! State features `φ(s) ∈ R^k` (docs/method.md §9): the default six, one-hot, or a user matrix.

use crate::error::{Error, Result};
use eirl_gridworld::{GridMap, Tile, limits};

/// A row-major `S × k` matrix of state features, `φ(s) = row s`, checked for shape and
/// finiteness at construction.
///
/// # Examples
/// ```
/// use eirl_gridworld::GridMap;
/// use eirl_irl::Features;
/// let map = GridMap::builtin("4x4").unwrap();
/// let phi = Features::default_for(&map);
/// assert_eq!((phi.n_states(), phi.k()), (16, 6));
/// // The start cell: level 0, not a hole, not the goal, at distance 1 (normalised).
/// assert_eq!(phi.row(0), &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
/// assert!(Features::from_matrix(16, 2, vec![0.0; 31]).is_err());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    n_states: usize,
    k: usize,
    data: Vec<f64>,
    names: Vec<String>,
}

impl Features {
    /// The names of the default six features, in column order.
    pub const DEFAULT_NAMES: [&'static str; 6] =
        ["level0", "level1", "level2plus", "hole", "goal", "goal_distance"];

    /// The default six features: `[1{level=0}, 1{level=1}, 1{level≥2}, is_hole, is_goal,
    /// manhattan(s, G)/(rows + cols − 2)]`, the distance to the nearest goal (0 on a 1×1 map).
    pub fn default_for(map: &GridMap) -> Self {
        let levels = map.risk_levels();
        let n = map.n_states();
        let norm = (map.rows() + map.cols()).saturating_sub(2).max(1) as f64;
        let goals: Vec<(usize, usize)> = map.goals().iter().map(|&g| map.coords(g)).collect();
        let mut data = Vec::with_capacity(n * 6);
        for (s, &l) in levels.iter().enumerate() {
            let (r, c) = map.coords(s);
            let d = goals.iter().map(|&(gr, gc)| r.abs_diff(gr) + c.abs_diff(gc)).min().unwrap_or(0);
            data.extend_from_slice(&[
                f64::from(u8::from(l == 0)),
                f64::from(u8::from(l == 1)),
                f64::from(u8::from(l >= 2)),
                f64::from(u8::from(map.tile(s) == Tile::Hole)),
                f64::from(u8::from(map.tile(s) == Tile::Goal)),
                d as f64 / norm,
            ]);
        }
        let names = Self::DEFAULT_NAMES.iter().map(|s| (*s).to_owned()).collect();
        Self { n_states: n, k: 6, data, names }
    }

    /// One-hot state features: `φ(s) = e_s` (`k = S`), under which μ is the discounted
    /// occupancy itself.
    ///
    /// # Errors
    /// A size error (wrapped) when the `S × S` matrix is over [`limits::MAX_BUFFER_BYTES`] or does
    /// not fit in memory (a 256 × 256 map would need 34 GB).
    pub fn one_hot(map: &GridMap) -> Result<Self> {
        let n = map.n_states();
        let mut data = limits::try_filled(
            "one-hot features",
            limits::checked_product("one-hot features", n, n, usize::MAX)?,
            0.0,
        )?;
        for s in 0..n {
            data[s * n + s] = 1.0;
        }
        Ok(Self { n_states: n, k: n, data, names: (0..n).map(|s| format!("state{s}")).collect() })
    }

    /// A user matrix, row-major `n_states × k`.
    ///
    /// # Errors
    /// [`Error::BadFeatures`] when `k == 0`, the length is not `n_states · k`, or an entry is not
    /// finite (naming its state and column).
    pub fn from_matrix(n_states: usize, k: usize, data: Vec<f64>) -> Result<Self> {
        if k == 0 || n_states == 0 {
            return Err(Error::BadFeatures {
                what: "feature matrix",
                why: format!("shape {n_states}x{k}: it needs at least one state and one feature"),
            });
        }
        if data.len() != n_states * k {
            return Err(Error::BadFeatures {
                what: "feature matrix",
                why: format!("{} values for a {n_states}x{k} matrix (expected {})", data.len(), n_states * k),
            });
        }
        if let Some(i) = data.iter().position(|x| !x.is_finite()) {
            return Err(Error::BadFeatures {
                what: "feature matrix",
                why: format!("non-finite value {} at state {}, feature {}", data[i], i / k, i % k),
            });
        }
        Ok(Self { n_states, k, data, names: (0..k).map(|j| format!("f{j}")).collect() })
    }

    /// Checks that these features describe `map` (one row per state).
    ///
    /// # Errors
    /// [`Error::BadFeatures`] naming both sizes.
    pub fn check_map(&self, map: &GridMap) -> Result<()> {
        if self.n_states != map.n_states() {
            return Err(Error::BadFeatures {
                what: "feature matrix",
                why: format!("{} rows but the map has {} states", self.n_states, map.n_states()),
            });
        }
        Ok(())
    }

    /// Checks a weight (or μ) vector has `k` finite entries.
    ///
    /// # Errors
    /// [`Error::BadFeatures`] naming `what`.
    pub fn check_vector(&self, what: &'static str, v: &[f64]) -> Result<()> {
        if v.len() != self.k {
            return Err(Error::BadFeatures {
                what,
                why: format!("{} entries, expected {}", v.len(), self.k),
            });
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::BadFeatures { what, why: format!("non-finite value at index {i}") });
        }
        Ok(())
    }

    /// Number of states `S`.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// Number of features `k`.
    pub fn k(&self) -> usize {
        self.k
    }

    /// The column names.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// `φ(s)`. Panics if `s >= n_states()`.
    #[inline]
    pub fn row(&self, s: usize) -> &[f64] {
        &self.data[s * self.k..(s + 1) * self.k]
    }

    /// The row-major `S × k` data.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// The state reward `r(s) = wᵀφ(s)` for every state.
    ///
    /// # Errors
    /// [`Error::BadFeatures`] when `w` does not have `k` finite entries.
    pub fn state_reward(&self, w: &[f64]) -> Result<Vec<f64>> {
        self.check_vector("weight vector w", w)?;
        Ok(self.data.chunks_exact(self.k).map(|row| dot(row, w)).collect())
    }

    /// `μ = Φᵀ d` for a per-state weight (occupancy) vector `d`.
    pub(crate) fn weighted_sum(&self, d: &[f64]) -> Vec<f64> {
        let mut mu = vec![0.0; self.k];
        for (row, &ds) in self.data.chunks_exact(self.k).zip(d) {
            if ds != 0.0 {
                for (m, &f) in mu.iter_mut().zip(row) {
                    *m += ds * f;
                }
            }
        }
        mu
    }
}

/// `aᵀb`.
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `‖a − b‖₂`.
pub(crate) fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}

/// Checks the maps of a pooled learner: at least one, each map's features fit its map, and the
/// same `k` on every map; returns `k`.
///
/// # Errors
/// [`Error::InvalidParameter`] for no map; [`Error::BadFeatures`] for features that do not fit
/// their map or a `k` that differs.
pub(crate) fn pooled_k<'a>(maps: impl IntoIterator<Item = (&'a Features, &'a GridMap)>) -> Result<usize> {
    let mut k = None;
    for (features, map) in maps {
        features.check_map(map)?;
        match k {
            None => k = Some(features.k()),
            Some(k0) if k0 != features.k() => {
                return Err(Error::BadFeatures {
                    what: "pooled features",
                    why: format!("{} features on one map, {k0} on another", features.k()),
                });
            }
            Some(_) => {}
        }
    }
    k.ok_or(Error::InvalidParameter { name: "maps", value: "[]".into(), why: "at least one map is needed" })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_features_on_8x8() {
        let map = GridMap::builtin("8x8").unwrap();
        let phi = Features::default_for(&map);
        let goal = map.goals()[0];
        assert_eq!(phi.row(goal)[4], 1.0);
        assert_eq!(phi.row(goal)[5], 0.0);
        assert_eq!(phi.row(0)[5], 1.0);
        // Every row has exactly one level indicator.
        for s in 0..map.n_states() {
            assert_eq!(phi.row(s)[..3].iter().sum::<f64>(), 1.0);
        }
        let holes = map.tiles().iter().filter(|t| **t == Tile::Hole).count();
        assert_eq!(phi.as_slice().chunks(6).map(|r| r[3]).sum::<f64>(), holes as f64);
    }

    #[test]
    fn bad_matrices_are_named() {
        let e = Features::from_matrix(2, 2, vec![0.0, 1.0, f64::NAN, 0.0]).unwrap_err();
        assert!(e.to_string().contains("state 1, feature 0"), "{e}");
        assert!(Features::from_matrix(2, 0, vec![]).is_err());
        let phi = Features::one_hot(&GridMap::builtin("4x4").unwrap()).unwrap();
        assert!(phi.state_reward(&[1.0; 3]).is_err());
        assert_eq!(phi.state_reward(&[1.0; 16]).unwrap(), vec![1.0; 16]);
    }
}
