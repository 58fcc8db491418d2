//! # eirl-graph — WNFG graphs and the sparse SSGCNet decoder
//!
//! Filled by the decoder work (method.md §1–§5): the weighted neighbourhood-field graph of a
//! 256-sample EEG window and the ADMM-pruned SSGCNet decoder run with sparse kernels.
//! This crate knows nothing of grids or reinforcement learning.
#![forbid(unsafe_code)]
#![deny(missing_docs)]
