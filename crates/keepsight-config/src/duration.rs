//! Checked conversions from the config's floating-point times to [`Duration`].
//!
//! `Duration::from_secs_f64` panics on a negative, NaN or huge value; these saturate
//! instead. Validation already bounds every time key, so saturation only guards code paths
//! that compute a time from several keys.

use std::time::Duration;

/// `s` seconds; negative or NaN gives zero, more than [`Duration::MAX`] gives the maximum.
pub fn duration_from_s(s: f64) -> Duration {
    if s.is_nan() || s <= 0.0 {
        return Duration::ZERO;
    }
    Duration::try_from_secs_f64(s).unwrap_or(Duration::MAX)
}

/// `ms` milliseconds, saturating like [`duration_from_s`].
pub fn duration_from_ms(ms: f64) -> Duration {
    duration_from_s(ms * 1e-3)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn saturates_instead_of_panicking() {
        assert_eq!(duration_from_ms(1e300), Duration::MAX);
        assert_eq!(duration_from_ms(f64::INFINITY), Duration::MAX);
        assert_eq!(duration_from_ms(f64::NAN), Duration::ZERO);
        assert_eq!(duration_from_ms(-5.0), Duration::ZERO);
        assert_eq!(duration_from_ms(1500.0), Duration::from_millis(1500));
        assert_eq!(duration_from_s(0.25), Duration::from_millis(250));
    }
}
