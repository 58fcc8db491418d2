//! Dynamics parameters (slip and wind) and the reward schedule.

use crate::error::{Error, Result};
use crate::map::{GridMap, Tile};

/// How a move turns into a next cell (docs/method.md §6).
///
/// Slip (Gymnasium semantics): the intended move with probability `success_rate`, each
/// perpendicular move with `(1 - success_rate) / 2`, never backwards. Wind: after the move, unless
/// the agent is on a hole or goal, with probability `wind` it is pushed one cell in one of the
/// four directions chosen uniformly (a push into the border stays put). Both combine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dynamics {
    /// Whether moves slip. Default `false` (deterministic).
    pub slippery: bool,
    /// Probability of the intended move when slippery. Default 1/3 (Gymnasium).
    pub success_rate: f64,
    /// Probability of a wind push after each move. Default 0 (the paper's range is 0.1–0.3).
    pub wind: f64,
}

impl Default for Dynamics {
    fn default() -> Self {
        Self { slippery: false, success_rate: 1.0 / 3.0, wind: 0.0 }
    }
}

impl Dynamics {
    /// Deterministic moves with wind probability `wind`.
    pub fn windy(wind: f64) -> Self {
        Self { wind, ..Self::default() }
    }

    /// Slippery moves (success rate `success_rate`) with wind probability `wind`.
    pub fn slippery(success_rate: f64, wind: f64) -> Self {
        Self { slippery: true, success_rate, wind }
    }

    /// Checks both probabilities lie in `[0, 1]`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the parameter.
    pub fn check(&self) -> Result<()> {
        for (name, v) in [("success_rate", self.success_rate), ("wind", self.wind)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::InvalidParameter {
                    name,
                    value: v.to_string(),
                    why: "a probability must lie in [0, 1]",
                });
            }
        }
        Ok(())
    }
}

/// Reward for the tile entered: `(goal, hole, frozen)`; the start cell counts as frozen.
/// Self-loops of terminal states pay 0, as in Gymnasium.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardSchedule {
    /// Reward for entering a goal.
    pub goal: f64,
    /// Reward for entering a hole.
    pub hole: f64,
    /// Reward for entering a frozen (or start) cell.
    pub frozen: f64,
}

impl Default for RewardSchedule {
    /// Gymnasium's default `(1, 0, 0)`.
    fn default() -> Self {
        Self { goal: 1.0, hole: 0.0, frozen: 0.0 }
    }
}

impl RewardSchedule {
    /// The paper's shaped schedule `(100, -10, -1)` (Gymnasium `reward_schedule=(100, -10, -1)`).
    pub const SHAPED: RewardSchedule = RewardSchedule { goal: 100.0, hole: -10.0, frozen: -1.0 };

    /// The reward for entering a tile.
    #[inline]
    pub fn for_tile(&self, t: Tile) -> f64 {
        match t {
            Tile::Goal => self.goal,
            Tile::Hole => self.hole,
            Tile::Frozen | Tile::Start => self.frozen,
        }
    }

    /// The per-state reward vector `r[s']` for entering each state of `map`.
    pub fn state_rewards(&self, map: &GridMap) -> Vec<f64> {
        map.tiles().iter().map(|&t| self.for_tile(t)).collect()
    }

    /// Checks all three values are finite and at most [`crate::limits::MAX_REWARD`] in magnitude.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the non-finite entry.
    pub fn check(&self) -> Result<()> {
        for (name, v) in
            [("reward.goal", self.goal), ("reward.hole", self.hole), ("reward.frozen", self.frozen)]
        {
            if !v.is_finite() || v.abs() > crate::limits::MAX_REWARD {
                return Err(Error::InvalidParameter {
                    name,
                    value: v.to_string(),
                    why: "rewards must be finite, at most 1e100 in magnitude",
                });
            }
        }
        Ok(())
    }
}
