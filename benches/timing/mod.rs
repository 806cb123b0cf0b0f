//! How the benchmarks that compare loops time them alike: every variant timed in turn within each
//! round, over many rounds, and the median taken, so that the machine's drift over the run reaches
//! every variant alike.

use std::time::{Duration, Instant};

/// The time of one call of `f`, from `reps` calls in a row.
pub fn per_call(reps: u32, mut f: impl FnMut()) -> Duration {
    let s = Instant::now();
    for _ in 0..reps {
        f();
    }
    s.elapsed() / reps
}

/// The median over `rounds` rounds of `time(k)` for each variant `k < variants`, the variants timed
/// in turn within each round.
pub fn interleaved_medians(
    rounds: usize,
    variants: usize,
    mut time: impl FnMut(usize) -> Duration,
) -> Vec<Duration> {
    let mut times = vec![Vec::with_capacity(rounds); variants];
    for _ in 0..rounds {
        for (k, t) in times.iter_mut().enumerate() {
            t.push(time(k));
        }
    }
    times
        .into_iter()
        .map(|mut t| {
            t.sort();
            t[t.len() / 2]
        })
        .collect()
}
