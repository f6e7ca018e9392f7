//! The robot's position averaged over the last few measurements, each carried forward to
//! now by dead reckoning on the commanded v and the measured heading (docs/control.md §9.5).

use std::collections::VecDeque;
use std::f64::consts::PI;

use crate::tracking::params::TrackerMeasurement;
use crate::types::Point;

/// A sliding-window average of dead-reckoned positions.
#[derive(Debug, Clone)]
pub(crate) struct PositionAverage {
    window: usize,
    /// Dead-reckoned displacement since the first sample, metres.
    dead_m: (f64, f64),
    /// Measured position minus the dead-reckoned displacement at that time, per sample.
    samples: VecDeque<(f64, f64)>,
}

impl PositionAverage {
    /// An empty average over at most `window` samples (at least 1).
    pub(crate) fn new(window: usize) -> Self {
        Self {
            window: window.max(1),
            dead_m: (0.0, 0.0),
            samples: VecDeque::new(),
        }
    }

    /// Adds measurement `m`, the robot having driven `step_m` (signed, along its heading
    /// psi = pi + theta - phi) since the previous one; returns the average.
    pub(crate) fn push(&mut self, m: &TrackerMeasurement, step_m: f64) -> Point {
        let psi_rad = PI + m.theta_rad - m.phi_rad;
        if !self.samples.is_empty() {
            self.dead_m.0 += step_m * psi_rad.cos();
            self.dead_m.1 += step_m * psi_rad.sin();
        }
        let here = Point::from_polar(m.r_m, m.theta_rad);
        if self.samples.len() == self.window {
            self.samples.pop_front();
        }
        self.samples
            .push_back((here.x_m - self.dead_m.0, here.y_m - self.dead_m.1));
        let n = self.samples.len() as f64;
        let (sx, sy) = self
            .samples
            .iter()
            .fold((0.0, 0.0), |(ax, ay), (x, y)| (ax + x, ay + y));
        Point::new(sx / n + self.dead_m.0, sy / n + self.dead_m.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_driving_straight_is_averaged_to_where_it_is_now() {
        // Driving along +x (psi = 0) at 1 cm per sample, theta = 0 so phi = pi: the average
        // of exact measurements is the last position, not the mean of the path.
        let mut avg = PositionAverage::new(5);
        let mut last = Point::new(0.0, 0.0);
        for i in 0..8 {
            let x = 1.0 + 0.01 * f64::from(i);
            let m = TrackerMeasurement {
                r_m: x,
                theta_rad: 0.0,
                phi_rad: PI,
            };
            last = avg.push(&m, 0.01);
            assert!(
                (last.x_m - x).abs() < 1e-12 && last.y_m.abs() < 1e-12,
                "{last:?}"
            );
        }
        assert!((last.x_m - 1.07).abs() < 1e-12);
    }

    #[test]
    fn noise_averages_down_over_the_window() {
        // At rest, alternating +-1 mm on r: the mean over an even window is exact.
        let mut avg = PositionAverage::new(4);
        let mut p = Point::new(0.0, 0.0);
        for i in 0..8 {
            let m = TrackerMeasurement {
                r_m: 1.0 + if i % 2 == 0 { 1e-3 } else { -1e-3 },
                theta_rad: 0.0,
                phi_rad: PI,
            };
            p = avg.push(&m, 0.0);
        }
        assert!((p.x_m - 1.0).abs() < 1e-12, "{p:?}");
    }
}
