//! The error type of `eirl-graph`.

/// Everything that can go wrong building a graph or loading and running a decoder.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A window whose length is not the one the graph or model expects.
    #[error("window has {got} samples, expected {expected}")]
    WindowLength {
        /// The length given.
        got: usize,
        /// The length expected.
        expected: usize,
    },
    /// A batch whose flat length is not a multiple of the window length.
    #[error("batch has {got} samples, not a multiple of the window length {window}")]
    BatchLength {
        /// The flat length given.
        got: usize,
        /// The window length.
        window: usize,
    },
    /// A NaN or infinite sample.
    #[error("window {window} sample {index} is not finite ({value})")]
    NonFinite {
        /// The window's index in the batch (0 for a single window).
        window: usize,
        /// The sample's index in the window.
        index: usize,
        /// The sample.
        value: f32,
    },
    /// A NaN or infinite sample pushed into an [`crate::OnlineDecoder`].
    #[error("stream sample {index} is not finite ({value}): drop or repair it before pushing")]
    NonFiniteSample {
        /// The sample's index in the stream (0 for the first sample ever pushed).
        index: u64,
        /// The sample.
        value: f32,
    },
    /// An invalid setting of an [`crate::OnlineDecoder`] (`hop`, `votes`).
    #[error("{what} {why}")]
    Setting {
        /// The setting.
        what: &'static str,
        /// What is wrong and what is allowed.
        why: String,
    },
    /// A neighbourhood field outside 1..N−1, or a window too short to have one.
    #[error("neighbourhood field {n} is outside 1..{max} for a window of {len} samples")]
    Field {
        /// The field given.
        n: usize,
        /// The largest valid field (N − 1).
        max: usize,
        /// The window length N.
        len: usize,
    },
    /// A θ vector whose length is not the window's.
    #[error("theta has {got} entries, expected {expected}")]
    ThetaLength {
        /// The length given.
        got: usize,
        /// The window length.
        expected: usize,
    },
    /// An unknown domain name (expected `time` or `freq`).
    #[error("unknown domain {0:?}; expected \"time\" or \"freq\"")]
    Domain(String),
    /// The model file could not be read.
    #[error("cannot read model file {path}: {source}")]
    Io {
        /// The path.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The bytes are not a safetensors file.
    #[error("model file is not valid safetensors: {0}")]
    Safetensors(String),
    /// The file's `format_version` is not one this build reads.
    #[error("model file has format version {0:?}; this build reads version \"1\"")]
    UnknownVersion(String),
    /// Missing or invalid metadata (`format`, `config`, `metrics`).
    #[error("model metadata is invalid: {0}")]
    Metadata(String),
    /// A tensor the architecture needs is absent.
    #[error("model file lacks tensor {0:?}")]
    MissingTensor(String),
    /// A tensor whose shape (or packed length) is not the architecture's.
    #[error("model tensor {name:?} has shape {got:?}, expected {expected:?}")]
    TensorShape {
        /// The tensor's name.
        name: String,
        /// Its shape in the file.
        got: Vec<usize>,
        /// The shape the architecture needs.
        expected: Vec<usize>,
    },
    /// A tensor of the wrong element type.
    #[error("model tensor {name:?} has dtype {got}, expected {expected}")]
    TensorDtype {
        /// The tensor's name.
        name: String,
        /// Its dtype in the file.
        got: String,
        /// The dtype expected.
        expected: &'static str,
    },
    /// A NaN or infinite weight (or a non-positive BatchNorm variance).
    #[error("model tensor {name:?} entry {index} is invalid ({value})")]
    BadWeight {
        /// The tensor's name.
        name: String,
        /// The flat index of the entry.
        index: usize,
        /// The entry.
        value: f32,
    },
    /// A size over the crate's limits ([`crate::MAX_MODEL_BYTES`], [`crate::MAX_GRAPH_ENTRIES`]),
    /// or an allocation the memory available could not satisfy.
    #[error("{what} of {size} is over the limit of {limit}: ask for less")]
    TooLarge {
        /// What was too large.
        what: &'static str,
        /// The size asked for.
        size: String,
        /// The largest accepted (or "the memory available").
        limit: String,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
