//! The error type of `eirl-rl`.

/// Everything that can go wrong when planning, learning or evaluating.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// An error of the grid world (bad state vector, bad map...).
    #[error(transparent)]
    GridWorld(#[from] eirl_gridworld::Error),
    /// A hyperparameter outside its domain.
    #[error("invalid parameter `{name}` = {value}: {why}")]
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// Its value, printed.
        value: String,
        /// What is allowed.
        why: &'static str,
    },
    /// A policy vector of the wrong length.
    #[error("the policy has {got} entries but the map has {expected} states: give one action per state")]
    PolicyLength {
        /// Number of states.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A policy entry outside `0..4`.
    #[error("policy action {action} at state {state} is invalid: actions are 0 LEFT, 1 DOWN, 2 RIGHT, 3 UP")]
    PolicyAction {
        /// The state.
        state: usize,
        /// The action found.
        action: i64,
    },
    /// A Q table of the wrong length.
    #[error("the q table has {got} entries: expected 4 per state, a multiple of 4")]
    QLength {
        /// Length given.
        got: usize,
    },
    /// A state index outside the map.
    #[error("invalid state {state}: the map has {n_states} states")]
    InvalidState {
        /// The state given.
        state: usize,
        /// Number of states.
        n_states: usize,
    },
    /// No goal can be reached from a state (holes are walls).
    #[error("no path from state {from} to a goal: every route is blocked by holes")]
    Unreachable {
        /// The state searched from.
        from: usize,
    },
    /// An iterative method (value iteration, or the linear solve of an infinite-horizon
    /// evaluation) stopped at its iteration cap above its tolerance.
    #[error(
        "the iteration did not converge: residual {residual:e} after {iterations} iterations is above tol {tol:e} (value iteration: raise max_iter or lower gamma)"
    )]
    NotConverged {
        /// Iterations run.
        iterations: usize,
        /// The last residual.
        residual: f64,
        /// The tolerance asked for.
        tol: f64,
    },
    /// An exact solve whose system is too close to singular for float64 (e.g. a policy that
    /// leaves a cycle only through a wind below 1e-9): its answer would not be a distribution.
    #[error("{what}: {why}")]
    IllConditioned {
        /// What was being solved.
        what: &'static str,
        /// Why, and what to do instead.
        why: String,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// `Err(InvalidParameter)` unless `ok`.
pub(crate) fn ensure(
    ok: bool,
    name: &'static str,
    value: impl std::fmt::Display,
    why: &'static str,
) -> Result<()> {
    if ok { Ok(()) } else { Err(Error::InvalidParameter { name, value: value.to_string(), why }) }
}
