//! A small helper that collects the first violated rule, naming the key.

/// `value` for a message: plain, or in exponent form when very large or very small (so
/// `1e300` does not print as 301 digits).
pub fn num(value: f64) -> String {
    let a = value.abs();
    if a.is_finite() && a != 0.0 && !(1e-6..1e9).contains(&a) {
        format!("{value:e}")
    } else {
        format!("{value}")
    }
}

/// Checks rules in order and remembers the first one that fails.
#[derive(Debug, Default)]
pub struct Validator {
    first_error: Option<(String, String)>,
}

impl Validator {
    /// Records `reason` against `key` unless `ok` holds (only the first failure is kept).
    pub fn check(&mut self, ok: bool, key: &str, reason: impl FnOnce() -> String) {
        if !ok && self.first_error.is_none() {
            self.first_error = Some((key.to_owned(), reason()));
        }
    }

    /// Requires a finite value strictly greater than zero.
    pub fn positive(&mut self, key: &str, value: f64) {
        self.check(value.is_finite() && value > 0.0, key, || {
            format!("must be a finite number > 0, got {}", num(value))
        });
    }

    /// Requires a finite value that is zero or greater.
    pub fn non_negative(&mut self, key: &str, value: f64) {
        self.check(value.is_finite() && value >= 0.0, key, || {
            format!("must be a finite number >= 0, got {}", num(value))
        });
    }

    /// Requires a finite value within `[lo, hi]`.
    pub fn in_range(&mut self, key: &str, value: f64, lo: f64, hi: f64) {
        self.check(value.is_finite() && value >= lo && value <= hi, key, || {
            format!("must be within [{lo}, {hi}], got {}", num(value))
        });
    }

    /// Requires a finite value within `(0, hi]` (`unit` names the unit in the message), e.g. a
    /// timeout that must not be zero and must fit the machine's clocks.
    pub fn positive_at_most(&mut self, key: &str, value: f64, hi: f64, unit: &str) {
        self.check(value.is_finite() && value > 0.0 && value <= hi, key, || {
            format!("must be within (0, {hi}] {unit}, got {}", num(value))
        });
    }

    /// Requires a finite value within `[0, hi]` (`unit` names the unit in the message).
    pub fn non_negative_at_most(&mut self, key: &str, value: f64, hi: f64, unit: &str) {
        self.check(
            value.is_finite() && value >= 0.0 && value <= hi,
            key,
            || format!("must be within [0, {hi}] {unit}, got {}", num(value)),
        );
    }

    /// Requires a count within `[lo, hi]`.
    pub fn count_in(&mut self, key: &str, value: u64, lo: u64, hi: u64) {
        self.check((lo..=hi).contains(&value), key, || {
            format!("must be within [{lo}, {hi}], got {value}")
        });
    }

    /// Requires a finite value.
    pub fn finite(&mut self, key: &str, value: f64) {
        self.check(value.is_finite(), key, || {
            format!("must be finite, got {}", num(value))
        });
    }

    /// The first failure as (key, reason), if any.
    pub fn finish(self) -> Result<(), (String, String)> {
        match self.first_error {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}
