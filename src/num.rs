//! Arithmetic that cannot panic on what a real building feeds it.
//!
//! `f64::clamp(lo, hi)` panics when `lo > hi` or either bound is NaN, and a real shell makes both
//! happen: a downpipe stopped short to 0.066 m gave its brackets the range `0.05..=0.016`
//! (issue 40; about 3% of one city's buildings). Bounds computed from a building's sizes are
//! therefore never given to `clamp`: [`Clamp::clamped`] takes crossed bounds as meeting halfway
//! and a NaN bound as no bound, and never returns NaN for a NaN value while a bound is finite.
//! `clippy.toml` disallows the standard `clamp` on floats and integers, so the pattern cannot
//! come back.

/// A clamp that tolerates crossed bounds and NaN.
pub trait Clamp: Sized {
    /// `self` limited to `lo..=hi`. Crossed bounds (`lo > hi`) meet halfway: the value is their
    /// midpoint (so a bracket asked for `0.05..=len - 0.05` on a pipe shorter than 0.1 m goes to
    /// its middle). For floats a NaN bound is no bound, and a NaN value gives the low bound (else
    /// the high one; NaN only when both are NaN or missing).
    fn clamped(self, lo: Self, hi: Self) -> Self;
}

macro_rules! float_clamp {
    ($t:ty) => {
        impl Clamp for $t {
            #[inline]
            fn clamped(self, lo: $t, hi: $t) -> $t {
                let lo = if lo.is_nan() { <$t>::NEG_INFINITY } else { lo };
                let hi = if hi.is_nan() { <$t>::INFINITY } else { hi };
                if lo > hi {
                    let mid = lo / 2.0 + hi / 2.0;
                    return if mid.is_finite() { mid } else { hi };
                }
                if self.is_nan() {
                    return if lo.is_finite() {
                        lo
                    } else if hi.is_finite() {
                        hi
                    } else {
                        self
                    };
                }
                self.max(lo).min(hi)
            }
        }
    };
}

float_clamp!(f32);
float_clamp!(f64);

macro_rules! int_clamp {
    ($($t:ty),*) => {$(
        impl Clamp for $t {
            #[inline]
            fn clamped(self, lo: $t, hi: $t) -> $t {
                if lo > hi {
                    // The midpoint without overflow: lo > hi, so hi + (lo - hi) / 2 stays in range.
                    return hi + (lo - hi) / 2;
                }
                self.max(lo).min(hi)
            }
        }
    )*};
}

int_clamp!(i32, i64, u8, u32, u64, usize);

/// `a / b`, or `fallback` where `b` is zero or the quotient is not finite (a zero-length edge, a
/// wall without area).
#[inline]
pub fn ratio(a: f64, b: f64, fallback: f64) -> f64 {
    let q = a / b;
    if b != 0.0 && q.is_finite() { q } else { fallback }
}

/// `x` as a count of at most `max`: NaN and negatives give 0, and `max` caps what a huge or
/// infinite value would make (a 300 m wall cut every 1 mm), so no loop or allocation sized by
/// a building's arithmetic can run away.
#[inline]
pub fn count(x: f64, max: usize) -> usize {
    if x.is_nan() || x <= 0.0 {
        return 0;
    }
    if x >= max as f64 { max } else { x as usize }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossed_bounds_meet_halfway_instead_of_panicking() {
        // The downpipe brackets of issue 40: a 0.066 m pipe, brackets kept 0.05 m from its ends.
        let len = 0.066f32;
        let x = (0.5 * len / 1.0).clamped(0.05, len - 0.05);
        assert!((x - len / 2.0).abs() < 1e-6, "{x}");
        assert_eq!(5.0f64.clamped(1.0, 3.0), 3.0);
        assert_eq!((-1.0f64).clamped(1.0, 3.0), 1.0);
        assert_eq!(7i64.clamped(9, 3), 6);
        assert_eq!(0usize.clamped(8, 2), 5);
        assert_eq!(4usize.clamped(1, 8), 4);
    }

    #[test]
    fn nan_never_panics_and_never_escapes_a_finite_bound() {
        assert_eq!(f64::NAN.clamped(0.2, 3.0), 0.2);
        assert_eq!(f64::NAN.clamped(f64::NAN, 3.0), 3.0);
        assert_eq!(2.0f64.clamped(f64::NAN, 1.0), 1.0);
        assert_eq!(2.0f64.clamped(3.0, f64::NAN), 3.0);
        assert!(f64::NAN.clamped(f64::NAN, f64::NAN).is_nan());
        assert_eq!(1.0f32.clamped(f32::INFINITY, 0.0), 0.0, "a crossed infinite bound gives the finite one");
        assert_eq!(f64::MAX.clamped(f64::MAX, -f64::MAX), 0.0);
    }

    #[test]
    fn ratios_and_counts_survive_zero_nan_and_huge_values() {
        assert_eq!(ratio(1.0, 0.0, 7.0), 7.0);
        assert_eq!(ratio(0.0, 0.0, 7.0), 7.0);
        assert_eq!(ratio(3.0, 2.0, 7.0), 1.5);
        assert_eq!(count(f64::NAN, 10), 0);
        assert_eq!(count(-3.0, 10), 0);
        assert_eq!(count(1e300, 10), 10);
        assert_eq!(count(f64::INFINITY, 10), 10);
        assert_eq!(count(4.7, 10), 4);
    }
}
