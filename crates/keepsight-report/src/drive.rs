//! What a run on the serial path reports about the robot side: the driver's link outages
//! (from the `link` and `link_outages` of its `plant/state`), and, when the motor emulator
//! stands in for the robot, how far the driver's odometry drifted from the true pose
//! (`sim/truth`). Pure logic: fed plant states and truth, it answers `summary.json`'s
//! `drive` section.

use keepsight_msgs::{DriveLink, PlantState, PoseSource};
use serde::Serialize;

/// The true poses of an emulated run, in time order, looked up by time.
#[derive(Debug, Default)]
pub struct TruthTrack {
    states: Vec<PlantState>,
}

impl TruthTrack {
    /// Appends a true state (states out of time order are dropped: the emulator's clock is
    /// monotonic, so one would be a stale duplicate).
    pub fn push(&mut self, s: &PlantState) {
        if self.states.last().is_none_or(|l| s.time_ns > l.time_ns) {
            self.states.push(*s);
        }
    }

    /// Whether no true state arrived (a run without the emulator).
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// The newest true state at or before `time_ns` (the first one if all are later).
    pub fn at(&self, time_ns: u64) -> Option<&PlantState> {
        let after = self.states.partition_point(|s| s.time_ns <= time_ns);
        self.states.get(after.saturating_sub(1))
    }

    /// The newest true state.
    pub fn latest(&self) -> Option<&PlantState> {
        self.states.last()
    }
}

/// Follows the driver's link through its plant states.
#[derive(Debug, Default)]
pub struct LinkLog {
    /// Whether the states came from a driver (`pose_source = odometry`).
    driven: bool,
    /// The largest outage count a state reported (the driver's own count).
    outages: u32,
    /// Up-to-down transitions seen in the states (counts on across a driver restart, whose
    /// own count starts again at 0).
    transitions: u32,
    down_since_ns: Option<u64>,
    down_ns: u64,
    longest_down_ns: u64,
    first_time_ns: Option<u64>,
    last_time_ns: u64,
    states: u64,
}

impl LinkLog {
    /// Notes one plant state.
    pub fn on_state(&mut self, s: &PlantState) {
        if s.pose_source != PoseSource::Odometry {
            return;
        }
        self.driven = true;
        self.states += 1;
        self.first_time_ns.get_or_insert(s.time_ns);
        self.outages = self.outages.max(s.link_outages);
        self.last_time_ns = self.last_time_ns.max(s.time_ns);
        match (s.link, self.down_since_ns) {
            (DriveLink::Down, None) => {
                self.down_since_ns = Some(s.time_ns);
                self.transitions += 1;
            }
            (DriveLink::Up, Some(since)) => {
                let d = s.time_ns.saturating_sub(since);
                self.down_ns += d;
                self.longest_down_ns = self.longest_down_ns.max(d);
                self.down_since_ns = None;
            }
            _ => {}
        }
    }

    /// The report, with the odometry's final drift from the truth when there was one.
    /// `None` for a run without a motor driver.
    pub fn report(&self, odometry: Option<&PlantState>, truth: &TruthTrack) -> Option<DriveReport> {
        if !self.driven {
            return None;
        }
        let open_ns = self
            .down_since_ns
            .map_or(0, |since| self.last_time_ns.saturating_sub(since));
        let drift = odometry.and_then(|o| truth.at(o.time_ns).map(|t| (o, t)));
        let span_ns = self
            .first_time_ns
            .map_or(0, |t0| self.last_time_ns.saturating_sub(t0));
        Some(DriveReport {
            pose_source: "odometry",
            odometry_rate_hz: (span_ns > 0)
                .then(|| (self.states - 1) as f64 / (span_ns as f64 * 1e-9)),
            link_outages: self.outages.max(self.transitions),
            link_down_s: (self.down_ns + open_ns) as f64 * 1e-9,
            longest_link_down_s: self.longest_down_ns.max(open_ns) as f64 * 1e-9,
            link_down_at_end: self.down_since_ns.is_some(),
            odometry_drift_m: drift
                .map(|(o, t)| (o.pose.x_m - t.pose.x_m).hypot(o.pose.y_m - t.pose.y_m)),
            odometry_heading_drift_deg: drift.map(|(o, t)| {
                keepsight_geometry::wrap_angle(o.pose.psi_rad - t.pose.psi_rad)
                    .abs()
                    .to_degrees()
            }),
        })
    }
}

/// `summary.json`'s `drive` section (runs with a motor driver).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DriveReport {
    /// What `plant/state` carried: `odometry`.
    pub pose_source: &'static str,
    /// Odometry states per second the driver published (`null` for fewer than two).
    pub odometry_rate_hz: Option<f64>,
    /// Times the driver saw its serial link go down: its own count, or the up-to-down
    /// transitions of its states when more (a restarted driver counts from 0 again). An
    /// outage still open at the end counts.
    pub link_outages: u32,
    /// Time the link was down in all, s (seen from the driver's states).
    pub link_down_s: f64,
    /// Longest outage, s.
    pub longest_link_down_s: f64,
    /// The run ended with the link down.
    pub link_down_at_end: bool,
    /// Distance between the driver's final odometry pose and the true pose, m (emulated
    /// runs; `null` without a truth).
    pub odometry_drift_m: Option<f64>,
    /// Heading difference between the final odometry and the true pose, degrees.
    pub odometry_heading_drift_deg: Option<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use keepsight_msgs::Pose2;

    fn state(t_ms: u64, link: DriveLink, outages: u32, x_m: f64) -> PlantState {
        PlantState {
            time_ns: t_ms * 1_000_000,
            pose: Pose2 {
                x_m,
                y_m: 0.0,
                psi_rad: 0.0,
            },
            pose_source: PoseSource::Odometry,
            link,
            link_outages: outages,
            ..PlantState::default()
        }
    }

    #[test]
    fn outages_and_down_time_follow_the_link() {
        let mut log = LinkLog::default();
        log.on_state(&state(0, DriveLink::Up, 0, 0.0));
        log.on_state(&state(100, DriveLink::Down, 1, 0.0));
        log.on_state(&state(1_300, DriveLink::Up, 1, 0.0));
        log.on_state(&state(2_000, DriveLink::Down, 2, 0.0));
        log.on_state(&state(2_500, DriveLink::Up, 2, 0.0));
        let r = log.report(None, &TruthTrack::default()).unwrap();
        assert_eq!(r.link_outages, 2);
        // Five states over 2.5 s.
        assert!((r.odometry_rate_hz.unwrap() - 1.6).abs() < 1e-9, "{r:?}");
        assert!((r.link_down_s - 1.7).abs() < 1e-9, "{r:?}");
        assert!((r.longest_link_down_s - 1.2).abs() < 1e-9);
        assert!(!r.link_down_at_end);
        assert_eq!(r.odometry_drift_m, None);
    }

    #[test]
    fn an_outage_open_at_the_end_counts_to_the_last_state() {
        let mut log = LinkLog::default();
        log.on_state(&state(0, DriveLink::Down, 1, 0.0));
        log.on_state(&state(400, DriveLink::Down, 1, 0.0));
        let r = log.report(None, &TruthTrack::default()).unwrap();
        assert!(r.link_down_at_end);
        assert_eq!(r.link_outages, 1);
        assert!((r.link_down_s - 0.4).abs() < 1e-9);
    }

    #[test]
    fn an_outage_counts_even_when_the_states_do_not_say_so() {
        // A driver that marked its states down without counting (or one restarted, whose
        // count starts again at 0): the transitions count.
        let mut log = LinkLog::default();
        log.on_state(&state(0, DriveLink::Up, 0, 0.0));
        log.on_state(&state(100, DriveLink::Down, 0, 0.0));
        log.on_state(&state(200, DriveLink::Up, 0, 0.0));
        log.on_state(&state(300, DriveLink::Down, 0, 0.0));
        log.on_state(&state(4_300, DriveLink::Down, 0, 0.0));
        let r = log.report(None, &TruthTrack::default()).unwrap();
        assert_eq!(r.link_outages, 2, "{r:?}");
        assert!(
            r.link_down_at_end && (r.link_down_s - 4.1).abs() < 1e-9,
            "{r:?}"
        );
    }

    #[test]
    fn drift_compares_odometry_with_the_truth_at_its_time() {
        let mut truth = TruthTrack::default();
        for (t, x) in [(0, 0.0), (10, 0.1), (20, 0.2)] {
            let mut s = state(t, DriveLink::Up, 0, x);
            s.pose_source = PoseSource::Truth;
            truth.push(&s);
        }
        assert_eq!(truth.at(15).map(|s| s.pose.x_m), Some(0.0));
        assert_eq!(truth.at(15_000_000).map(|s| s.pose.x_m), Some(0.1));
        let mut log = LinkLog::default();
        let odo = state(15, DriveLink::Up, 0, 0.13);
        log.on_state(&odo);
        let r = log.report(Some(&odo), &truth).unwrap();
        assert!((r.odometry_drift_m.unwrap() - 0.03).abs() < 1e-12);
    }

    #[test]
    fn a_simulated_plant_has_no_drive_report() {
        let mut log = LinkLog::default();
        let mut s = state(0, DriveLink::Up, 0, 0.0);
        s.pose_source = PoseSource::Truth;
        log.on_state(&s);
        assert!(log.report(Some(&s), &TruthTrack::default()).is_none());
    }
}
