//! Expert demonstrations (docs/method.md §8): trajectories of `(s, a, s')` with their metadata,
//! validated against a map and its dynamics.

use crate::error::{Error, Result};
use eirl_gridworld::{Action, Dynamics, GridWorld};
use serde::{Deserialize, Serialize};

/// One step `(s, a, s')` of a trajectory, with what the command channel reported.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DemoStep {
    /// The state before the step.
    pub s: usize,
    /// The executed action (`0 LEFT, 1 DOWN, 2 RIGHT, 3 UP`).
    pub a: u8,
    /// The state after the step.
    pub s_next: usize,
    /// For EEG-driven steps: the action the operator intended.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intended: Option<u8>,
    /// For EEG-driven steps: the id of the EEG window sent through the decoder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window: Option<u64>,
    /// For EEG-driven steps: the class the decoder returned.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub decoded: Option<u8>,
    /// For voted commands: how many windows were decoded (`window` is the first of them, and
    /// `decoded` the winning class). Absent for one window per command.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub votes: Option<u32>,
    /// Whether wind pushed the agent off the executed move on this step.
    #[serde(default)]
    pub wind_pushed: bool,
}

impl DemoStep {
    /// A plain step with no channel information and no wind push.
    pub fn new(s: usize, a: u8, s_next: usize) -> Self {
        Self { s, a, s_next, intended: None, window: None, decoded: None, votes: None, wind_pushed: false }
    }
}

/// Who produced a trajectory and under which conditions.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrajectoryMeta {
    /// The operator (a person's id or `sim-N` for simulated ones).
    pub operator: String,
    /// The trial number of this operator (from 0).
    pub trial: u32,
    /// The wind probability in force (0 when wind was off).
    pub wind: f64,
    /// The seed of the episode, where one was used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

/// A trajectory: its steps and metadata.
///
/// # Examples
/// ```
/// use eirl_gridworld::{GridMap, GridWorld};
/// use eirl_irl::Trajectory;
/// let world = GridWorld::deterministic(GridMap::builtin("4x4").unwrap()).unwrap();
/// let t = Trajectory::from_actions(&world, "RRDDDR").unwrap();
/// assert_eq!(t.states(), vec![0, 1, 2, 6, 10, 14, 15]);
/// assert!(t.reached_goal(world.map()));
/// ```
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Trajectory {
    /// Operator, trial, wind, seed.
    pub meta: TrajectoryMeta,
    /// The steps in order.
    pub steps: Vec<DemoStep>,
}

impl Trajectory {
    /// The trajectory of an action string (letters `L D R U`, either case) from the start state of
    /// a world, following the most likely next state of each move — on a deterministic, wind-free
    /// world, the move itself. Stops early at a terminal state only if letters remain (error).
    ///
    /// # Errors
    /// [`Error::BadActionLetter`], [`Error::NoDemonstrations`] for an empty string,
    /// [`Error::InvalidTrajectory`] for moves past a terminal state.
    pub fn from_actions(world: &GridWorld, actions: &str) -> Result<Self> {
        Self::from_actions_indexed(world, actions, 0)
    }

    pub(crate) fn from_actions_indexed(world: &GridWorld, actions: &str, index: usize) -> Result<Self> {
        if actions.is_empty() {
            return Err(Error::NoDemonstrations { why: "an action string must have at least one letter" });
        }
        let map = world.map();
        let model = world.model();
        let mut s = map.start();
        let mut steps = Vec::with_capacity(actions.len());
        for (position, letter) in actions.chars().enumerate() {
            let a = Action::from_letter(letter).ok_or(Error::BadActionLetter { index, position, letter })?;
            if map.is_terminal(s) {
                return Err(Error::InvalidTrajectory {
                    trajectory: index,
                    step: position,
                    why: format!("move {letter:?} after the episode ended in terminal state {s}"),
                });
            }
            let (next, prob) = model.row(s, a as usize);
            let mut best = 0;
            for i in 1..prob.len() {
                if prob[i] > prob[best] {
                    best = i;
                }
            }
            let s_next = next[best] as usize;
            steps.push(DemoStep::new(s, a as u8, s_next));
            s = s_next;
        }
        Ok(Self { meta: TrajectoryMeta::default(), steps })
    }

    /// The visited states `s_0, s'_0, s'_1, …` (one more than the steps).
    pub fn states(&self) -> Vec<usize> {
        let mut out = Vec::with_capacity(self.steps.len() + 1);
        if let Some(first) = self.steps.first() {
            out.push(first.s);
        }
        out.extend(self.steps.iter().map(|st| st.s_next));
        out
    }

    /// The executed actions.
    pub fn actions(&self) -> Vec<u8> {
        self.steps.iter().map(|st| st.a).collect()
    }

    /// The actions as a string of `L D R U`.
    pub fn action_string(&self) -> String {
        self.steps.iter().map(|st| ['L', 'D', 'R', 'U'][usize::from(st.a.min(3))]).collect()
    }

    /// Whether the last state is a goal.
    pub fn reached_goal(&self, map: &eirl_gridworld::GridMap) -> bool {
        self.steps.last().is_some_and(|st| st.s_next < map.n_states() && map.goals().contains(&st.s_next))
    }

    /// Whether wind pushed the agent on any step.
    pub fn wind_pushed(&self) -> bool {
        self.steps.iter().any(|st| st.wind_pushed)
    }

    /// Checks the trajectory against `world`: it starts at the start state, every state and action
    /// is in range, consecutive steps join up, every transition has positive model probability,
    /// and nothing follows a terminal state. `index` names the trajectory in errors.
    ///
    /// # Errors
    /// [`Error::InvalidTrajectory`] naming the trajectory and the step.
    pub fn validate(&self, world: &GridWorld, index: usize) -> Result<()> {
        let map = world.map();
        let n = map.n_states();
        let bad = |step: usize, why: String| Error::InvalidTrajectory { trajectory: index, step, why };
        if self.steps.is_empty() {
            return Err(bad(0, "the trajectory has no steps".into()));
        }
        for (i, st) in self.steps.iter().enumerate() {
            if st.s >= n || st.s_next >= n {
                return Err(bad(
                    i,
                    format!("state {} or {} is outside the map's {n} states", st.s, st.s_next),
                ));
            }
            if st.a >= 4 {
                return Err(bad(i, format!("action {} is not in 0..4", st.a)));
            }
            if let Some(x) = st.intended.filter(|&x| x >= 4) {
                return Err(bad(i, format!("intended action {x} is not in 0..4")));
            }
            if i == 0 && st.s != map.start() {
                return Err(bad(
                    i,
                    format!("it starts in state {} but the start state is {}", st.s, map.start()),
                ));
            }
            if i > 0 && st.s != self.steps[i - 1].s_next {
                return Err(bad(
                    i,
                    format!(
                        "it begins in state {} but the previous step ended in {}",
                        st.s,
                        self.steps[i - 1].s_next
                    ),
                ));
            }
            if map.is_terminal(st.s) {
                return Err(bad(i, format!("a step after the episode ended in terminal state {}", st.s)));
            }
            let p = world.model().prob(st.s, usize::from(st.a), st.s_next);
            if p <= 0.0 {
                return Err(bad(
                    i,
                    format!(
                        "the transition {} --{}--> {} has probability 0 under the model",
                        st.s,
                        ['L', 'D', 'R', 'U'][usize::from(st.a)],
                        st.s_next
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// A set of trajectories.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Demonstrations {
    /// The trajectories, in order.
    pub trajectories: Vec<Trajectory>,
}

impl Demonstrations {
    /// Wraps trajectories (not validated; see [`Demonstrations::validate`]).
    pub fn new(trajectories: Vec<Trajectory>) -> Self {
        Self { trajectories }
    }

    /// A set from recorded trajectories (metadata and steps, e.g. the trials of an `eirl record`
    /// session), validated against `world` ([`Demonstrations::validate`]): what
    /// [`crate::write_mcap`] then saves.
    ///
    /// # Errors
    /// As [`Demonstrations::validate`]: the first step `world` cannot produce, or an empty set.
    ///
    /// # Examples
    /// ```
    /// use eirl_gridworld::{GridMap, GridWorld};
    /// use eirl_irl::{DemoStep, Demonstrations, Trajectory, TrajectoryMeta};
    /// let world = GridWorld::deterministic(GridMap::builtin("4x4").unwrap()).unwrap();
    /// let meta = TrajectoryMeta { operator: "ana".into(), trial: 0, wind: 0.0, seed: Some(0) };
    /// let steps = vec![DemoStep::new(0, 2, 1), DemoStep::new(1, 1, 5)];
    /// let demos = Demonstrations::from_steps(&world, vec![Trajectory { meta, steps }]).unwrap();
    /// assert_eq!(demos.trajectories[0].states(), vec![0, 1, 5]);
    /// let bad = Trajectory { meta: demos.trajectories[0].meta.clone(), steps: vec![DemoStep::new(0, 2, 4)] };
    /// assert!(Demonstrations::from_steps(&world, vec![bad]).is_err());
    /// ```
    pub fn from_steps(world: &GridWorld, trajectories: Vec<Trajectory>) -> Result<Self> {
        let demos = Self { trajectories };
        demos.validate(world)?;
        Ok(demos)
    }

    /// Seeded rollouts of a deterministic `policy` on `world` as a demonstration set (for MCAP
    /// export): trajectory `i` is [`eirl_rl::rollout`]`(world, policy, seeds[i])`, named
    /// `operator`, with trial `i`, the world's wind and its seed; each step's `wind_pushed` is the
    /// sampler's own push (slip or no slip).
    ///
    /// # Errors
    /// [`eirl_rl::rollout`]'s errors (a policy that does not fit the world, an interrupt).
    ///
    /// # Examples
    /// ```
    /// use eirl_gridworld::{Dynamics, GridMap, GridWorld, WorldParams};
    /// use eirl_irl::Demonstrations;
    /// let map = GridMap::builtin("8x8").unwrap();
    /// let world = GridWorld::new(map.clone(), WorldParams { dynamics: Dynamics::windy(0.3), ..Default::default() }).unwrap();
    /// let policy = eirl_rl::astar_policy(&map);
    /// let demos = Demonstrations::from_rollouts(&world, &policy, &[1, 2, 3], "astar").unwrap();
    /// assert_eq!(demos.len(), 3);
    /// demos.validate(&world).unwrap();
    /// ```
    pub fn from_rollouts(world: &GridWorld, policy: &[u8], seeds: &[u64], operator: &str) -> Result<Self> {
        let mut trajectories = eirl_gridworld::limits::try_vec("the rollouts", seeds.len())?;
        for (i, &seed) in seeds.iter().enumerate() {
            let t = eirl_rl::rollout(world, policy, seed)?;
            let steps = t
                .actions
                .iter()
                .zip(&t.pushed)
                .enumerate()
                .map(|(k, (&a, &pushed))| DemoStep {
                    wind_pushed: pushed,
                    ..DemoStep::new(t.states[k], a, t.states[k + 1])
                })
                .collect();
            let meta = TrajectoryMeta {
                operator: operator.to_owned(),
                trial: u32::try_from(i).unwrap_or(u32::MAX),
                wind: world.dynamics().wind,
                seed: Some(seed),
            };
            trajectories.push(Trajectory { meta, steps });
        }
        Ok(Self { trajectories })
    }

    /// One trajectory per action string, numbered as trials of operator `"actions"`.
    ///
    /// # Errors
    /// As [`Trajectory::from_actions`], naming the string's index.
    ///
    /// # Examples
    /// ```
    /// use eirl_gridworld::{GridMap, GridWorld};
    /// use eirl_irl::Demonstrations;
    /// let world = GridWorld::deterministic(GridMap::builtin("8x8").unwrap()).unwrap();
    /// let demos = Demonstrations::from_actions(&world, &["RRRRRRRDDDDDDD", "RRRRRRDRDDDDDD"]).unwrap();
    /// assert_eq!(demos.len(), 2);
    /// demos.validate(&world).unwrap();
    /// ```
    pub fn from_actions<S: AsRef<str>>(world: &GridWorld, actions: &[S]) -> Result<Self> {
        let mut trajectories = Vec::with_capacity(actions.len());
        for (i, a) in actions.iter().enumerate() {
            let mut t = Trajectory::from_actions_indexed(world, a.as_ref(), i)?;
            t.meta = TrajectoryMeta {
                operator: "actions".into(),
                trial: u32::try_from(i).unwrap_or(u32::MAX),
                wind: world.dynamics().wind,
                seed: None,
            };
            trajectories.push(t);
        }
        Ok(Self { trajectories })
    }

    /// Number of trajectories.
    pub fn len(&self) -> usize {
        self.trajectories.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.trajectories.is_empty()
    }

    /// Validates every trajectory ([`Trajectory::validate`]).
    ///
    /// # Errors
    /// The first [`Error::InvalidTrajectory`] found, or [`Error::NoDemonstrations`] when empty.
    pub fn validate(&self, world: &GridWorld) -> Result<()> {
        if self.trajectories.is_empty() {
            return Err(Error::NoDemonstrations { why: "the set holds no trajectory" });
        }
        for (i, t) in self.trajectories.iter().enumerate() {
            t.validate(world, i)?;
        }
        Ok(())
    }

    /// Validates every trajectory against `world`'s map and slip under the wind it was recorded
    /// with (its `meta.wind`; `world`'s own wind when that is larger), so a set of windy trials
    /// is checked as recorded. What a λ guide needs before it reads the experts' actions.
    ///
    /// # Errors
    /// As [`Trajectory::validate`] (an empty set is valid); an invalid recorded wind as
    /// [`Error::InvalidTrajectory`].
    pub fn validate_as_recorded(&self, world: &GridWorld) -> Result<()> {
        let mut windy: Vec<(f64, GridWorld)> = Vec::new();
        for (i, t) in self.trajectories.iter().enumerate() {
            let wind = t.meta.wind;
            if wind <= world.dynamics().wind {
                t.validate(world, i)?;
                continue;
            }
            if wind.is_nan() || wind > 1.0 {
                return Err(Error::InvalidTrajectory {
                    trajectory: i,
                    step: 0,
                    why: format!("recorded wind {wind} is not in [0, 1]"),
                });
            }
            let k = match windy.iter().position(|(w, _)| *w == wind) {
                Some(k) => k,
                None => {
                    windy.push((wind, world.with_dynamics(Dynamics { wind, ..*world.dynamics() })?));
                    windy.len() - 1
                }
            };
            t.validate(&windy[k].1, i)?;
        }
        Ok(())
    }

    /// For every state, the experts' most frequent executed action there, `None` where no
    /// trajectory visited it. Each trajectory votes once per state it visited, with the action of
    /// its last visit (the one with which it left the state for good): a demonstration that
    /// bumped a wall or circled back before moving on counts for where it finally went, so the
    /// detours of a noisy channel do not outvote the way on. For trajectories that visit each
    /// state once this is the plain per-step count. Ties go to the lowest action index
    /// (`LEFT < DOWN < RIGHT < UP`).
    pub fn most_frequent_actions(&self, n_states: usize) -> Vec<Option<u8>> {
        let mut counts = vec![[0u32; 4]; n_states];
        let mut last: Vec<Option<u8>> = vec![None; n_states];
        let mut seen = Vec::new();
        for t in &self.trajectories {
            for st in &t.steps {
                if st.s < n_states && st.a < 4 {
                    if last[st.s].is_none() {
                        seen.push(st.s);
                    }
                    last[st.s] = Some(st.a);
                }
            }
            for s in seen.drain(..) {
                if let Some(a) = last[s].take() {
                    counts[s][usize::from(a)] += 1;
                }
            }
        }
        counts
            .iter()
            .map(|c| {
                let mut best = 0;
                for a in 1..4 {
                    if c[a] > c[best] {
                        best = a;
                    }
                }
                (c[best] > 0).then_some(best as u8)
            })
            .collect()
    }
}
