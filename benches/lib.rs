//! Shared helpers of the EIRL criterion benches (not published).
#![forbid(unsafe_code)]
