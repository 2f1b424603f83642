//! Helpers shared by the unit tests.

/// A small deterministic generator of numbers in `[0, 1)` (64-bit LCG), so
/// that tests need no random-number crate and repeat exactly.
pub fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

/// Runs `f` in a pool of its own with `threads` threads (tests that
/// compare one thread with two).
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a test's thread pool")
        .install(f)
}
