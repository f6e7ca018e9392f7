//! Odometry from wheel encoder counts: each interval's wheel travel is a circular arc of the
//! unicycle ([`keepsight_geometry::unicycle::exact_arc`] with the travel as v over 1 s).
//!
//! A reading is hostile input (a controller's reply, an ASCII one without checksum): the
//! change from the last reading is computed with checked arithmetic, and a reading whose
//! change overflows or exceeds the plausible bound the caller gives is rejected, counted
//! and not integrated ([`Odometry::update`]).

use crate::DiffDrive;
use keepsight_geometry::unicycle::exact_arc;
use keepsight_msgs::Pose2;

/// Why an encoder reading was not integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Implausible {
    /// The change from the last reading does not fit in 64 bits (e.g. a reading of
    /// `i64::MIN` after a positive one).
    #[error(
        "encoder reading {left} {right} is beyond any change from the last {last_left} {last_right} (overflow)"
    )]
    Overflow {
        /// Left count read.
        left: i64,
        /// Right count read.
        right: i64,
        /// Last accepted left count.
        last_left: i64,
        /// Last accepted right count.
        last_right: i64,
    },
    /// A wheel moved more counts than it can in the interval.
    #[error("implausible encoder jump of {counts} counts (at most {max_counts} plausible)")]
    Jump {
        /// The larger wheel's change, counts.
        counts: u64,
        /// The plausible bound, counts.
        max_counts: u64,
    },
}

/// Extends a wrapping 32-bit encoder counter to 64 bits (the counter may wrap between two
/// reads as long as it moved less than 2^31 counts).
#[derive(Debug, Clone, Copy, Default)]
pub struct EncoderUnwrap {
    last: Option<(u32, i64)>,
}

impl EncoderUnwrap {
    /// The unwrapped count of raw reading `raw` (saturating at the ends of `i64`, which
    /// 2^32 reads of the largest step would take to reach).
    pub fn update(&mut self, raw: u32) -> i64 {
        let value = match self.last {
            None => i64::from(raw as i32),
            Some((prev, acc)) => acc.saturating_add(i64::from(raw.wrapping_sub(prev) as i32)),
        };
        self.last = Some((raw, value));
        value
    }
}

/// The integrated pose of the robot from encoder counts.
#[derive(Debug, Clone)]
pub struct Odometry {
    geometry: DiffDrive,
    pose: Pose2,
    baseline: Option<(i64, i64)>,
    path_length_m: f64,
    rejected: u64,
}

impl Odometry {
    /// Odometry starting at `start`; the first reading sets the counts' baseline.
    pub fn new(geometry: DiffDrive, start: Pose2) -> Self {
        Odometry {
            geometry,
            pose: start,
            baseline: None,
            path_length_m: 0.0,
            rejected: 0,
        }
    }

    /// Integrates the encoder reading (left, right counts) when neither wheel's change from
    /// the last accepted reading exceeds `max_counts`; returns the wheel travel of this
    /// interval (left m, right m). The first reading (or the first after
    /// [`Self::rebaseline`]) only sets the baseline. A reading whose change overflows or
    /// exceeds the bound is rejected and counted ([`Self::rejected`]): the pose and the
    /// baseline stay as they were.
    pub fn update(
        &mut self,
        left: i64,
        right: i64,
        max_counts: u64,
    ) -> Result<(f64, f64), Implausible> {
        let Some((l0, r0)) = self.baseline else {
            self.baseline = Some((left, right));
            return Ok((0.0, 0.0));
        };
        let (dl_counts, dr_counts) = match step_counts((l0, r0), (left, right), max_counts) {
            Ok(step) => step,
            Err(e) => {
                self.rejected += 1;
                return Err(e);
            }
        };
        self.baseline = Some((left, right));
        let dl = self.geometry.counts_to_m(dl_counts as f64);
        let dr = self.geometry.counts_to_m(dr_counts as f64);
        let ds = 0.5 * (dl + dr);
        let dpsi = (dr - dl) / self.geometry.wheel_base_m;
        self.pose = exact_arc(&self.pose, ds, dpsi, 1.0);
        self.path_length_m += ds.abs();
        Ok((dl, dr))
    }

    /// Readings rejected so far ([`Implausible`]).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Forgets the counts' baseline, keeping the pose: the next reading becomes the new
    /// baseline (after a link loss or a controller reset the counts may have jumped).
    pub fn rebaseline(&mut self) {
        self.baseline = None;
    }

    /// The current pose.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// Distance travelled (|ds| summed), metres.
    pub fn path_length_m(&self) -> f64 {
        self.path_length_m
    }
}

/// Each wheel's change from `last` to `now`, counts, when it fits in 64 bits and neither
/// exceeds `max_counts` in magnitude.
fn step_counts(
    last: (i64, i64),
    now: (i64, i64),
    max_counts: u64,
) -> Result<(i64, i64), Implausible> {
    let overflow = Implausible::Overflow {
        left: now.0,
        right: now.1,
        last_left: last.0,
        last_right: last.1,
    };
    let dl = now.0.checked_sub(last.0).ok_or(overflow)?;
    let dr = now.1.checked_sub(last.1).ok_or(overflow)?;
    let counts = dl.unsigned_abs().max(dr.unsigned_abs());
    if counts > max_counts {
        return Err(Implausible::Jump { counts, max_counts });
    }
    Ok((dl, dr))
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;

    /// A bound no test step comes near.
    const ANY: u64 = 1 << 40;

    const ROBOT: DiffDrive = DiffDrive {
        wheel_radius_m: 0.05,
        wheel_base_m: 0.3,
        counts_per_rev: 4096.0,
    };

    fn m_to_counts(m: f64) -> f64 {
        m / ROBOT.wheel_radius_m * ROBOT.counts_per_rad()
    }

    #[test]
    fn square_path_closes() {
        let mut o = Odometry::new(ROBOT, Pose2::default());
        let (mut l, mut r) = (0.0, 0.0);
        o.update(0, 0, ANY).unwrap();
        for _ in 0..4 {
            for _ in 0..100 {
                l += m_to_counts(0.01);
                r += m_to_counts(0.01);
                o.update(l.round() as i64, r.round() as i64, ANY).unwrap();
            }
            // Turn 90 deg in place: each wheel travels base/2 * pi/2.
            for _ in 0..50 {
                let d = m_to_counts(0.15 * PI / 2.0 / 50.0);
                l -= d;
                r += d;
                o.update(l.round() as i64, r.round() as i64, ANY).unwrap();
            }
        }
        let p = o.pose();
        assert!(p.x_m.abs() < 2e-3 && p.y_m.abs() < 2e-3, "{p:?}");
        assert!(keepsight_geometry::wrap_angle(p.psi_rad).abs() < 0.5f64.to_radians());
        assert!((o.path_length_m() - 4.0).abs() < 0.01);
    }

    #[test]
    fn rebaseline_keeps_the_pose_across_a_jump() {
        let mut o = Odometry::new(ROBOT, Pose2::default());
        o.update(100, 100, ANY).unwrap();
        o.update(1100, 1100, ANY).unwrap();
        let before = o.pose();
        o.rebaseline();
        o.update(-5, 7, ANY).unwrap(); // the controller was reset meanwhile
        assert_eq!(o.pose(), before);
        o.update(995, 1007, ANY).unwrap();
        assert!(o.pose().x_m > before.x_m);
    }

    #[test]
    fn readings_at_the_ends_of_i64_are_rejected_without_overflow_and_counted() {
        let mut o = Odometry::new(ROBOT, Pose2::default());
        o.update(1_000, 0, 500).unwrap();
        o.update(1_200, 100, 500).unwrap();
        let (pose, path) = (o.pose(), o.path_length_m());
        // `-9223372036854775808 0` to `e`: the change does not fit in 64 bits.
        for (l, r) in [(i64::MIN, 0), (0, i64::MIN), (i64::MIN, i64::MIN)] {
            let e = o.update(l, r, 500).unwrap_err();
            assert!(matches!(e, Implausible::Overflow { .. }), "{e}");
        }
        // i64::MAX fits as a change from 1 200 but is far beyond the bound.
        let e = o.update(i64::MAX, 100, 500).unwrap_err();
        assert_eq!(
            e,
            Implausible::Jump {
                counts: (i64::MAX - 1_200) as u64,
                max_counts: 500
            }
        );
        assert_eq!(o.rejected(), 4);
        assert_eq!(
            (o.pose(), o.path_length_m()),
            (pose, path),
            "nothing integrated"
        );
        // The baseline stayed: the next good reading integrates from 1 200 / 100.
        let (dl, dr) = o.update(1_300, 200, 500).unwrap();
        assert!((dl - ROBOT.counts_to_m(100.0)).abs() < 1e-12 && (dr - dl).abs() < 1e-12);
        assert_eq!(o.rejected(), 4);
        assert!(o.pose().x_m.is_finite() && o.path_length_m() < 1.0);
    }

    #[test]
    fn a_baseline_at_the_end_of_i64_rejects_what_would_overflow() {
        let mut o = Odometry::new(ROBOT, Pose2::default());
        o.update(i64::MIN, i64::MAX, 500).unwrap(); // a first reading only sets the baseline
        assert!(matches!(
            o.update(1, -1, 500),
            Err(Implausible::Overflow { .. })
        ));
        assert!(matches!(
            o.update(0, 0, 500),
            Err(Implausible::Overflow { .. })
        ));
        assert!(matches!(
            o.update(i64::MIN + 1_000, i64::MAX, 500),
            Err(Implausible::Jump { counts: 1_000, .. })
        ));
        assert_eq!(o.rejected(), 3);
        assert_eq!(o.pose(), Pose2::default());
        // A rebaseline (the driver's reconnect) recovers.
        o.rebaseline();
        o.update(0, 0, 500).unwrap();
        o.update(100, 100, 500).unwrap();
        assert!(o.pose().x_m > 0.0);
    }

    #[test]
    fn a_jump_at_the_bound_is_accepted_one_past_it_is_not() {
        let mut o = Odometry::new(ROBOT, Pose2::default());
        o.update(0, 0, 500).unwrap();
        o.update(500, -500, 500).unwrap();
        assert!(o.update(1_001, 0, 500).is_err());
        assert_eq!(o.rejected(), 1);
    }

    #[test]
    fn unwrap_saturates_instead_of_overflowing() {
        let mut u = EncoderUnwrap {
            last: Some((0, i64::MAX - 1)),
        };
        assert_eq!(u.update(i32::MAX as u32), i64::MAX);
    }

    #[test]
    fn unwrap_crosses_the_32_bit_boundary() {
        let mut u = EncoderUnwrap::default();
        assert_eq!(u.update(u32::MAX - 1), -2);
        assert_eq!(u.update(3), 3);
        let mut u = EncoderUnwrap::default();
        u.update(i32::MAX as u32);
        assert_eq!(
            u.update((i32::MAX as u32).wrapping_add(10)),
            i64::from(i32::MAX) + 10
        );
    }
}
