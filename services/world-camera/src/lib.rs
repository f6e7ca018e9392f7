//! `keepsight-world-camera`: the world in front of a live camera, for running the `gstreamer`
//! camera backend without a camera. It joins a running `keepsight run` as an outside node,
//! reads the simulated robot's true pose, renders the landmark as the robot's camera would
//! see it (the synthetic camera's renderer, with the run's config) on its own clock, and
//! pushes each frame into a GStreamer pipeline through OpenCV's `VideoWriter`
//! (`CAP_GSTREAMER`): by default RTP raw video (RFC 4175) over UDP, which the run's camera
//! receives with `udpsrc ... ! rtpvrawdepay ! ... ! appsink`.
//!
//! - **Truth.** The world is the simulator: the true pose is on `plant/state` when
//!   keepsight-plant-sim moves the robot, and on `sim/truth` when keepsight-motor-emulator
//!   moves it behind a motor driver (whose `plant/state` is odometry, not the truth). A
//!   config with a real motor driver has no truth to render from and is refused.
//! - **Clock.** Frames are rendered every 1 / fps on this process's timer (absolute
//!   deadlines, [`Ticker`]), from the newest true pose at that moment: the camera receives
//!   them when they come, as from a real camera, never in step with the run. Like a real
//!   camera it sends before the robot moves: keepsight starts the plant last, once the
//!   camera is ready (at its first frame), so until the simulator's first state the robot
//!   is rendered where the scenario puts it (`scenario.start`).
//!
//! The pure parts live here; `main.rs` is the wiring.

use keepsight_config::{Config, PlantKind};
use keepsight_msgs::{PlantState, topics};
use std::time::{Duration, Instant};

/// The topic with the simulated robot's true pose for `config`, or why there is none.
pub fn truth_topic(config: &Config) -> Result<topics::Topic<PlantState>, String> {
    if config.emulated() {
        Ok(topics::SIM_TRUTH)
    } else if config.plant.kind == PlantKind::Sim {
        Ok(topics::PLANT_STATE)
    } else {
        Err(
            "plant.kind = \"motor-driver\" without the motor emulator drives a real robot: \
             there is no simulated true pose to render from (use plant.kind = \"sim\" or \
             motor.emulator.enabled = true)"
                .into(),
        )
    }
}

/// The sending pipeline for RTP raw video (I420, RFC 4175) over UDP to `host:port`; frames
/// go out as they are written (`sync=false`), in datagrams of up to 60 000 bytes.
pub fn rtp_udp_sender(host: &str, port: u16) -> String {
    format!(
        "appsrc ! videoconvert ! video/x-raw,format=I420 ! rtpvrawpay mtu=60000 ! \
         udpsink host={host} port={port} sync=false"
    )
}

/// The `camera.gstreamer.pipeline` that receives [`rtp_udp_sender`]'s stream of `width_px`
/// x `height_px` frames on `host:port`: RTP caps (RFC 4175 carries no size in the stream),
/// a 4 MB socket buffer (a frame is about 460 kB at 640x480), Gray8 into the appsink, only
/// the newest frame kept.
pub fn rtp_udp_receiver(host: &str, port: u16, width_px: u32, height_px: u32) -> String {
    format!(
        "udpsrc address={host} port={port} buffer-size=4194304 caps=\"application/x-rtp,\
         media=(string)video,clock-rate=(int)90000,encoding-name=(string)RAW,\
         sampling=(string)YCbCr-4:2:0,depth=(string)8,width=(string){width_px},\
         height=(string){height_px},payload=(int)96\" ! rtpvrawdepay ! videoconvert ! \
         video/x-raw,format=GRAY8 ! appsink drop=true max-buffers=1 sync=false"
    )
}

/// A timer of absolute deadlines every `period`: no drift, and after a stall longer than a
/// period (the process was stopped or starved) the schedule restarts instead of bursting
/// the missed frames.
#[derive(Debug, Clone, Copy)]
pub struct Ticker {
    period: Duration,
    due: Instant,
}

impl Ticker {
    /// The first tick at `start`.
    pub fn new(period: Duration, start: Instant) -> Self {
        Ticker { period, due: start }
    }

    /// When the next tick is due.
    pub fn due(&self) -> Instant {
        self.due
    }

    /// Moves to the tick after the current one, at `now`; returns the ticks skipped (0 on
    /// schedule, more after a stall, which restarts the schedule at `now`).
    pub fn advance(&mut self, now: Instant) -> u64 {
        let next = self.due + self.period;
        if next + self.period < now {
            let behind = now.duration_since(next).as_nanos() / self.period.as_nanos().max(1);
            self.due = now;
            behind as u64 + 1
        } else {
            self.due = next;
            0
        }
    }
}

/// What the world camera did, for its last line.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Tally {
    /// Frames rendered and written into the pipeline.
    pub sent: u64,
    /// Of those, frames rendered at `scenario.start`: no true pose had come yet.
    pub before_truth: u64,
    /// Ticks skipped after stalls ([`Ticker::advance`]).
    pub skipped: u64,
}

impl Tally {
    /// One line: frames sent over `elapsed_s`, and the ticks skipped.
    pub fn line(&self, elapsed_s: f64) -> String {
        format!(
            "sent {} frames in {elapsed_s:.1} s ({:.1} fps), {} of them before the first true \
             pose; {} ticks skipped after stalls",
            self.sent,
            self.sent as f64 / elapsed_s.max(1e-9),
            self.before_truth,
            self.skipped
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_truth_is_where_the_simulator_publishes_it() {
        let mut c = Config::default();
        assert_eq!(truth_topic(&c).unwrap().name(), "plant/state");
        c.plant.kind = PlantKind::MotorDriver;
        assert!(truth_topic(&c).unwrap_err().contains("real robot"));
        c.motor.emulator.enabled = true;
        assert_eq!(truth_topic(&c).unwrap().name(), "sim/truth");
    }

    #[test]
    fn the_ticker_keeps_its_schedule_and_restarts_after_a_stall() {
        let p = Duration::from_millis(10);
        let t0 = Instant::now();
        let mut t = Ticker::new(p, t0);
        // A late wake-up within a period keeps the absolute schedule (no drift).
        assert_eq!(t.advance(t0 + Duration::from_millis(13)), 0);
        assert_eq!(t.due(), t0 + p);
        assert_eq!(t.advance(t0 + Duration::from_millis(12)), 0);
        assert_eq!(t.due(), t0 + 2 * p);
        // Stalled until 75 ms: the ticks due at 30 to 70 ms are skipped, not burst.
        let now = t0 + Duration::from_millis(75);
        assert_eq!(t.advance(now), 5);
        assert_eq!(t.due(), now);
    }

    #[test]
    fn the_receiver_matches_the_sender() {
        let rx = rtp_udp_receiver("127.0.0.1", 5600, 640, 480);
        assert!(rx.contains("port=5600") && rx.contains("width=(string)640"));
        assert!(rx.trim_end().ends_with("sync=false"));
        let config = keepsight_config::GstreamerCameraConfig { pipeline: rx };
        assert_eq!(config.problem(), None);
        assert!(rtp_udp_sender("127.0.0.1", 5600).contains("udpsink host=127.0.0.1 port=5600"));
    }
}
