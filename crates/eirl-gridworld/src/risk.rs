//! Path risk (docs/method.md §7, the paper's §5.5).
//!
//! The risk level of a cell is the number of its 4-neighbours that are holes; its risk value is
//! twice that. A path's risk `R` is the sum of risk values over every cell it occupies, start and
//! goal included, a revisited cell counting again.

use crate::error::{Error, Result};
use crate::map::{Action, GridMap, Tile};

impl GridMap {
    /// The risk level of every cell: how many of its (in-map) 4-neighbours are holes.
    ///
    /// # Examples
    /// ```
    /// use eirl_gridworld::GridMap;
    /// let map = GridMap::builtin("4x4").unwrap();
    /// assert_eq!(&map.risk_levels()[..4], &[0, 1, 0, 1]);
    /// ```
    pub fn risk_levels(&self) -> Vec<u8> {
        let (rows, cols) = (self.rows(), self.cols());
        let tiles = self.tiles();
        let hole = |r: usize, c: usize| u8::from(tiles[r * cols + c] == Tile::Hole);
        let mut levels = vec![0u8; tiles.len()];
        for r in 0..rows {
            for c in 0..cols {
                let mut l = 0;
                if r > 0 {
                    l += hole(r - 1, c);
                }
                if r + 1 < rows {
                    l += hole(r + 1, c);
                }
                if c > 0 {
                    l += hole(r, c - 1);
                }
                if c + 1 < cols {
                    l += hole(r, c + 1);
                }
                levels[r * cols + c] = l;
            }
        }
        levels
    }

    /// The risk value of every cell: `2 × level` (0, 2, 4 for the paper's levels; 6 and 8 beyond).
    pub fn risk_values(&self) -> Vec<f64> {
        self.risk_levels().into_iter().map(|l| 2.0 * f64::from(l)).collect()
    }

    /// Checks that `path` is a walk of this map: states in range, each step a 4-move (or a stay).
    ///
    /// # Errors
    /// [`Error::InvalidState`] or [`Error::BrokenPath`] naming the step.
    pub fn check_path(&self, path: &[usize]) -> Result<()> {
        for (i, &s) in path.iter().enumerate() {
            if s >= self.n_states() {
                return Err(Error::InvalidState { state: s as i64, n_states: self.n_states() });
            }
            if i > 0 {
                let p = path[i - 1];
                if p != s && !Action::ALL.iter().any(|&a| self.neighbor(p, a) == s) {
                    return Err(Error::BrokenPath { index: i, from: p, to: s });
                }
            }
        }
        Ok(())
    }

    /// The risk `R` of a path of states (every occupied cell counted, repeats included).
    ///
    /// # Errors
    /// As [`GridMap::check_path`].
    ///
    /// # Examples
    /// ```
    /// use eirl_gridworld::GridMap;
    /// let map = GridMap::builtin("4x4").unwrap();
    /// // S(0) → 1 → 2 → 6 → 10 → 14 → G(15)
    /// let r = map.path_risk(&[0, 1, 2, 6, 10, 14, 15]).unwrap();
    /// assert_eq!(r.total, 10.0);
    /// assert_eq!(r.cells, 7);
    /// ```
    pub fn path_risk(&self, path: &[usize]) -> Result<PathRisk> {
        self.check_path(path)?;
        let levels = self.risk_levels();
        let total: f64 = path.iter().map(|&s| 2.0 * f64::from(levels[s])).sum();
        let cells = path.len();
        Ok(PathRisk { total, cells, per_cell: if cells == 0 { 0.0 } else { total / cells as f64 } })
    }

    /// The risk `R` of the cells a trajectory occupied, in order, repeats included: as
    /// [`GridMap::path_risk`]'s total, without asking that each step be a 4-move (a wind push
    /// after a move can take the agent diagonally, two cells from where it was).
    ///
    /// # Errors
    /// [`Error::InvalidState`] for a state outside the map.
    ///
    /// # Examples
    /// ```
    /// use eirl_gridworld::GridMap;
    /// let map = GridMap::builtin("4x4").unwrap();
    /// assert_eq!(map.occupancy_risk(&[0, 1, 6]).unwrap(), 0.0 + 2.0 + 4.0); // 1 → 6 is diagonal
    /// assert!(map.path_risk(&[0, 1, 6]).is_err());
    /// ```
    pub fn occupancy_risk(&self, states: &[usize]) -> Result<f64> {
        let levels = self.risk_levels();
        states.iter().try_fold(0.0, |acc, &s| {
            let l =
                levels.get(s).ok_or(Error::InvalidState { state: s as i64, n_states: self.n_states() })?;
            Ok(acc + 2.0 * f64::from(*l))
        })
    }
}

/// The risk of one path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathRisk {
    /// `R`: the sum of risk values over the occupied cells.
    pub total: f64,
    /// How many cells the path occupies (steps + 1).
    pub cells: usize,
    /// `R / cells`.
    pub per_cell: f64,
}
