//! The expert set of a demonstration run: qualification (docs/method.md §8) and the ladder that relaxes
//! it when a noisy command channel leaves too few qualified trajectories.

use crate::demonstrations::Demonstrations;
use crate::error::{Error, Result};
use eirl_gridworld::{Dynamics, GridWorld};

/// Which rule chose an expert set ([`expert_set`]).
/// Ordered from the strictest to the most relaxed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExpertRule {
    /// Reached the goal, no wind push, shortest length (docs/method.md §8).
    Strict,
    /// Reached the goal with no wind push; the shortest observed.
    RelaxedCalm,
    /// Reached the goal, wind pushes included; the shortest observed, learned with the wind.
    RelaxedWindy,
}

impl ExpertRule {
    /// A one-line description.
    pub fn describe(self) -> &'static str {
        match self {
            ExpertRule::Strict => "strict: goal, no wind push, shortest length",
            ExpertRule::RelaxedCalm => "relaxed: goal, no wind push, shortest observed",
            ExpertRule::RelaxedWindy => "relaxed: goal, shortest observed",
        }
    }
}

/// An expert set, the rule that chose it and the world to learn on.
#[derive(Debug, Clone)]
pub struct ExpertSet {
    /// The chosen trajectories.
    pub demos: Demonstrations,
    /// The rule.
    pub rule: ExpertRule,
    /// How many met the strict rule.
    pub strict: usize,
    /// How many reached the goal (wind pushes included).
    pub at_goal: usize,
    /// How many reached the goal with no wind push.
    pub calm: usize,
    /// The world to learn on: the given one, or with the trials' wind for
    /// [`ExpertRule::RelaxedWindy`] (the only world that explains the pushes).
    pub world: GridWorld,
}

/// The expert set of `demos` on `world`.
///
/// The qualified trajectories (goal, no wind push, shortest length) when at least `min_qualified`
/// qualify. Otherwise the length rule is relaxed to the shortest observed — the `min_qualified`
/// shortest trajectories, and any as short as the last of them — among, in turn, the
/// trajectories that reached the goal with no wind push, then those that reached the goal
/// (learned on `world` with the largest wind of the trials). Long wandering demonstrations are
/// left out because they teach max-margin a reward that pays for staying on the ice.
///
/// # Errors
/// [`Error::NoDemonstrations`] when no trajectory reached the goal (the channel is too noisy to
/// demonstrate anything) or the goal cannot be reached at all.
pub fn expert_set(world: &GridWorld, demos: &Demonstrations, min_qualified: usize) -> Result<ExpertSet> {
    let need = min_qualified.max(1);
    let map = world.map();
    let at_goal: Vec<usize> = (0..demos.len()).filter(|&i| demos.trajectories[i].reached_goal(map)).collect();
    let calm: Vec<usize> =
        at_goal.iter().copied().filter(|&i| !demos.trajectories[i].wind_pushed()).collect();
    let strict = demos.qualified(world)?;
    let n_strict = strict.len();
    let (n_goal, n_calm) = (at_goal.len(), calm.len());
    if n_strict >= need {
        return Ok(ExpertSet {
            demos: strict,
            rule: ExpertRule::Strict,
            strict: n_strict,
            at_goal: n_goal,
            calm: n_calm,
            world: world.clone(),
        });
    }
    if at_goal.is_empty() {
        return Err(Error::NoDemonstrations {
            why: "no trajectory reached the goal: the command channel is too noisy to demonstrate anything \
                  (see the decoder's confusion matrix)",
        });
    }
    let shortest = |pool: &[usize]| -> Demonstrations {
        let mut lens: Vec<usize> = pool.iter().map(|&i| demos.trajectories[i].steps.len()).collect();
        lens.sort_unstable();
        let cut = lens[need.min(lens.len()) - 1];
        Demonstrations::new(
            pool.iter()
                .filter(|&&i| demos.trajectories[i].steps.len() <= cut)
                .map(|&i| demos.trajectories[i].clone())
                .collect(),
        )
    };
    if calm.len() >= need || calm.len() == at_goal.len() {
        return Ok(ExpertSet {
            demos: shortest(&calm),
            rule: ExpertRule::RelaxedCalm,
            strict: n_strict,
            at_goal: n_goal,
            calm: n_calm,
            world: world.clone(),
        });
    }
    let wind = at_goal.iter().map(|&i| demos.trajectories[i].meta.wind).fold(0.0, f64::max);
    let learn =
        if wind > 0.0 { world.with_dynamics(Dynamics { wind, ..*world.dynamics() })? } else { world.clone() };
    Ok(ExpertSet {
        demos: shortest(&at_goal),
        rule: ExpertRule::RelaxedWindy,
        strict: n_strict,
        at_goal: n_goal,
        calm: n_calm,
        world: learn,
    })
}
