//! # eirl-irl — apprenticeship learning and expert demonstrations
//!
//! Filled by the apprenticeship-learning work (method.md §8–§9): state features, feature
//! expectations, max-margin and projection apprenticeship learning solved with Clarabel, and
//! demonstrations stored as MCAP.
#![forbid(unsafe_code)]
#![deny(missing_docs)]
