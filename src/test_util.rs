//! Helpers of the unit tests of several layers.

/// Uniform pseudo-random numbers in [-0.5, 0.5) from `seed` (a 64-bit linear congruential
/// generator, Knuth's MMIX constants; the top 53 bits of the state).
pub fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut x = seed;
    move || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((x >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }
}

/// Central differences (step `h`) of `f` at (a, b) in a and in b.
pub fn partials(f: impl Fn(f64, f64) -> f64, a: f64, b: f64, h: f64) -> (f64, f64) {
    (
        (f(a + h, b) - f(a - h, b)) / (2.0 * h),
        (f(a, b + h) - f(a, b - h)) / (2.0 * h),
    )
}
