//! The error type of `eirl-irl`.

/// Everything that can go wrong in feature construction, apprenticeship learning, demonstrations
/// and their MCAP storage.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// An error of the grid world (bad map, state, action or parameter).
    #[error(transparent)]
    GridWorld(#[from] eirl_gridworld::Error),
    /// An error of the reinforcement-learning solvers.
    #[error(transparent)]
    Rl(#[from] eirl_rl::Error),
    /// A parameter outside its domain.
    #[error("invalid parameter `{name}` = {value}: {why}")]
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// Its value, printed.
        value: String,
        /// What is allowed.
        why: &'static str,
    },
    /// A feature matrix or vector of the wrong shape or with non-finite entries.
    #[error("bad {what}: {why}")]
    BadFeatures {
        /// Which matrix or vector.
        what: &'static str,
        /// What was wrong (shape, index of a non-finite value).
        why: String,
    },
    /// A policy vector of the wrong length or with an action outside `0..4`.
    #[error("bad policy: {why}")]
    BadPolicy {
        /// What was wrong.
        why: String,
    },
    /// A trajectory the map or the dynamics cannot produce.
    #[error("trajectory {trajectory}, step {step}: {why}")]
    InvalidTrajectory {
        /// Index of the trajectory in its set.
        trajectory: usize,
        /// Index of the step in the trajectory.
        step: usize,
        /// What was wrong.
        why: String,
    },
    /// An empty set of demonstrations (or an empty trajectory) where one is needed.
    #[error("no demonstrations: {why}")]
    NoDemonstrations {
        /// Where they were needed.
        why: &'static str,
    },
    /// An action string with a letter other than `L D R U`.
    #[error("action string {index}: unknown letter {letter:?} at position {position}: use L, D, R or U")]
    BadActionLetter {
        /// Index of the string.
        index: usize,
        /// Position of the letter.
        position: usize,
        /// The letter.
        letter: char,
    },
    /// Clarabel ended with a status other than solved.
    #[error("the {problem} solver ended with status {status} (not solved)")]
    Solver {
        /// Which problem (`max-margin SOCP`, `simplex QP`).
        problem: &'static str,
        /// Clarabel's status, printed.
        status: String,
    },
    /// A problem Clarabel refused to set up.
    #[error("the {problem} could not be set up: {why}")]
    SolverSetup {
        /// Which problem.
        problem: &'static str,
        /// Clarabel's message.
        why: String,
    },
    /// An iterative computation that did not reach its tolerance.
    #[error("{what} did not converge in {iterations} iterations (remaining {remaining:e})")]
    NotConverged {
        /// What was computed.
        what: &'static str,
        /// Iterations made.
        iterations: usize,
        /// What was left (mass, residual).
        remaining: f64,
    },
    /// A file could not be read or written.
    #[error("i/o error on {path}: {why}")]
    Io {
        /// The path.
        path: String,
        /// The system's message.
        why: String,
    },
    /// A truncated, corrupt or foreign MCAP file.
    #[error("bad mcap file {path}: {why}")]
    Mcap {
        /// The path (or `<bytes>`).
        path: String,
        /// What was wrong.
        why: String,
    },
    /// A map specification of the transfer benchmark that cannot be used.
    #[error("map {spec:?}: {why}")]
    BadSpec {
        /// The specification.
        spec: String,
        /// What was wrong.
        why: String,
    },
    /// A confusion matrix or class map that is not usable.
    #[error("bad command channel: {why}")]
    BadChannel {
        /// What was wrong.
        why: String,
    },
    /// An EEG window or recording the decoder cannot read (wrong length, a non-finite sample).
    #[error("bad EEG {what}: {why}")]
    BadWindow {
        /// Which window or recording.
        what: String,
        /// What was wrong.
        why: String,
    },
    /// An optimisation whose objective, gradient or weights stopped being finite or bounded.
    #[error("the optimisation diverged at iteration {iteration}: {why}")]
    Diverged {
        /// The last accepted iteration.
        iteration: usize,
        /// What happened.
        why: String,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Checks `gamma ∈ [0, 1)`.
pub(crate) fn check_gamma(gamma: f64) -> Result<()> {
    if !(0.0..1.0).contains(&gamma) {
        return Err(Error::InvalidParameter {
            name: "gamma",
            value: gamma.to_string(),
            why: "the discount must lie in [0, 1)",
        });
    }
    Ok(())
}
