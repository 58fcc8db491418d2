//! Shared helpers of the EIRL criterion benches (not published).
#![forbid(unsafe_code)]

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion};
use std::time::Duration;

/// A benchmark group sized for a 2-core machine and for `make test`, which runs every bench once:
/// 10 samples over 2 s after a 0.4 s warm-up.
pub fn quick_group<'c>(c: &'c mut Criterion, name: &str) -> BenchmarkGroup<'c, WallTime> {
    let mut g = c.benchmark_group(name);
    g.sample_size(10).measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(400));
    g
}
