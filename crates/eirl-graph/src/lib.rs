//! # eirl-graph — WNFG graphs and the sparse SSGCNet decoder
//!
//! The EEG side of EIRL (docs/method.md §1–§5), with no RL and no Python.
//!
//! **The graph.** For a window x ∈ ℝᴺ (N = 256 samples of Bonn EEG, or its magnitude spectrum
//! |FFT(x)| in the frequency domain) and a neighbourhood field n (default 10), the weighted
//! neighbourhood-field graph (WNFG) has one node per sample and the edges
//!
//! ```text
//! A_ij = (x_i − x_j) / |i − j|      for 1 ≤ |i − j| ≤ n       (antisymmetric, no self-loops)
//! ```
//!
//! — at most 2n nonzeros per row, O(N·n) in all. [`wnfg`] returns it as a [`Csr`] matrix.
//!
//! **The graph convolution** of SSGCNet is h = θᵀA for a learned θ ∈ ℝᴺ. [`graph_conv`] computes
//! it fused, in O(N·n), without any matrix:
//! `h_j = Σ_{1≤k≤n} [θ_{j−k}(x_{j−k} − x_j) + θ_{j+k}(x_{j+k} − x_j)] / k` (terms outside 0…N−1
//! omitted).
//!
//! **The decoder.** [`Decoder`] loads a model file exported from torch (safetensors plus JSON
//! metadata, see [`model_file`]), folds each eval-mode BatchNorm into the conv or linear layer
//! before it (W ← s·W, b ← s·(b − μ) + β with s = γ/√(σ² + ε)), and runs
//! h → 4 × [Conv1d → ReLU → MaxPool(2)] → Linear → ReLU → Linear, the convolutions as lists of
//! nonzero taps (so ADMM-pruned weights cost nothing) and the linear layers dense or CSR by their
//! density. [`Decoder::predict`] classifies one window; [`Decoder::predict_batch`] a batch in
//! parallel with rayon.
//!
//! **Online.** [`OnlineDecoder`] decodes a sample stream: pushed in chunks of any size, it decides
//! every `hop` samples on the last N, and turns runs of `votes` decisions into a command by
//! [`plurality`] — with no allocation per decision (see [`online`]).
//!
//! ```no_run
//! let decoder = eirl_graph::Decoder::load("models/abcd-p0.6/decoder.safetensors")?;
//! let class = decoder.predict(&vec![0.0; decoder.window()])?;
//! # Ok::<(), eirl_graph::Error>(())
//! ```
#![forbid(unsafe_code)]
#![deny(missing_docs)]

mod batchnorm;
mod conv;
mod decoder;
mod domain;
mod error;
mod graph_conv;
mod linear;
pub mod model_file;
pub mod online;
mod wnfg;

pub use decoder::{CONV_BLOCKS, Decoder, HIDDEN, LoadOptions, Workspace, read_model_file};
pub use domain::{Domain, Spectrum, spectrum};
pub use error::{Error, Result};
pub use graph_conv::graph_conv;
pub use model_file::{DecoderInfo, Scaling};
pub use online::{Decision, DecisionRef, OnlineDecoder, plurality};
pub use wnfg::{Csr, wnfg};

/// The largest model file [`Decoder::load`] reads: 256 MiB (the shipped model is 92 KB; a
/// dense model of the paper's network is under 1 MB).
pub const MAX_MODEL_BYTES: usize = 1 << 28;
/// The most entries a [`wnfg`] graph may hold (`2n` per sample at most): 134,217,728, 1 GiB of
/// indices and weights (a 256-sample window with n = 10 has 4,910).
pub const MAX_GRAPH_ENTRIES: usize = 1 << 27;
