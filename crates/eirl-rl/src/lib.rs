//! # eirl-rl — placeholder
#![forbid(unsafe_code)]
#![deny(missing_docs)]
