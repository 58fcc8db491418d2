//! The error type of `eirl-gridworld`.

/// Everything that can go wrong when building or using a grid world.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// The map has no rows, or a row has no cells.
    #[error("the map is empty: give at least one row of `S F H G` characters")]
    EmptyMap,
    /// A row's length differs from the first row's.
    #[error("map row {row} has {len} cells but row 0 has {expected}: every row must have the same length")]
    RaggedRow {
        /// Zero-based row index.
        row: usize,
        /// Its length.
        len: usize,
        /// The first row's length.
        expected: usize,
    },
    /// A character other than `S`, `F`, `H` or `G`.
    #[error(
        "unknown map character {ch:?} at row {row}, column {col}: use S (start), F (frozen), H (hole) or G (goal)"
    )]
    UnknownTile {
        /// Zero-based row.
        row: usize,
        /// Zero-based column.
        col: usize,
        /// The offending character.
        ch: char,
    },
    /// The map has no `S` or more than one.
    #[error("the map has {count} start cells (S): it needs exactly one")]
    StartCount {
        /// How many `S` were found.
        count: usize,
    },
    /// The map has no `G`.
    #[error("the map has no goal cell (G): it needs at least one")]
    NoGoal,
    /// No built-in map of that name.
    #[error("unknown built-in map {0:?}: the built-in maps are \"4x4\" and \"8x8\"")]
    UnknownMap(String),
    /// A map specification string that cannot be parsed.
    #[error("bad map specification {spec:?}: {why}")]
    BadMapSpec {
        /// The specification as given.
        spec: String,
        /// What was wrong.
        why: String,
    },
    /// A map file that does not exist or cannot be read as text ([`crate::GridMap::load`]).
    #[error("map file {path} {why}")]
    MapFile {
        /// The path as given.
        path: String,
        /// What was wrong: "does not exist", or why it could not be read.
        why: String,
    },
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
    /// Random map generation found no solvable map.
    #[error("no solvable {size}x{size} map with frozen probability {p} after {tries} tries: raise `p`")]
    Unsolvable {
        /// Side length.
        size: usize,
        /// Frozen probability.
        p: f64,
        /// Attempts made.
        tries: usize,
    },
    /// An action index outside `0..4`.
    #[error("invalid action {0}: actions are 0 LEFT, 1 DOWN, 2 RIGHT, 3 UP")]
    InvalidAction(i64),
    /// A state index outside the map.
    #[error("invalid state {state}: the map has {n_states} states")]
    InvalidState {
        /// The state given.
        state: i64,
        /// The number of states.
        n_states: usize,
    },
    /// Two consecutive cells of a path are not 4-neighbours (or equal).
    #[error("path step {index}: cell {from} to cell {to} is not a move to a 4-neighbour")]
    BrokenPath {
        /// Index of the step in the path.
        index: usize,
        /// The state before.
        from: usize,
        /// The state after.
        to: usize,
    },
    /// A dense matrix would be too large.
    #[error(
        "a dense {n_states}x4x{n_states} transition matrix needs {bytes} bytes, over the {limit}-byte limit: use the sparse model"
    )]
    TooLarge {
        /// The number of states.
        n_states: usize,
        /// Bytes needed.
        bytes: u128,
        /// The limit.
        limit: u128,
    },
    /// The sparse model of a map would have too many entries to index.
    #[error(
        "the transition model of a {n_states}-state map needs up to {entries} entries ({bytes} bytes): over the 2^32 entries it can index; use a smaller map"
    )]
    ModelTooLarge {
        /// The number of states.
        n_states: usize,
        /// The entries it could need.
        entries: u128,
        /// The bytes they could need.
        bytes: u128,
    },
    /// `step` called before `reset`.
    #[error("the environment must be reset before the first step")]
    NotReset,
    /// A per-state vector of the wrong length or with non-finite values.
    #[error("{what}: expected {expected} finite values, got {got}")]
    BadVector {
        /// Which vector.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length (or index of the first non-finite value) found.
        got: String,
    },
    /// A size beyond the size policy ([`crate::limits`]).
    #[error("{what} of {size} is over the limit of {limit}: ask for less")]
    SizeLimit {
        /// What was too large.
        what: &'static str,
        /// The size asked for.
        size: String,
        /// The largest accepted.
        limit: String,
    },
    /// An allocation within the size policy that the memory available could not satisfy.
    #[error("{what} needs {bytes} bytes, more than the memory available: ask for less")]
    OutOfMemory {
        /// What was being allocated.
        what: &'static str,
        /// Bytes asked for.
        bytes: String,
    },
    /// A long call stopped through its stop flag ([`crate::limits::with_stop_flag`]).
    #[error("interrupted")]
    Interrupted,
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
