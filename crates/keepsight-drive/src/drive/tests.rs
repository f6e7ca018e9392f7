use super::*;

fn cmd(seq: u64) -> VelocityCommand {
    VelocityCommand {
        seq,
        source_frame_seq: seq,
        v_mps: 0.2,
        omega_radps: -0.1,
        ..Default::default()
    }
}

#[test]
fn holds_the_command_until_the_watchdog_expires() {
    let mut n = DriveNode::new(200);
    assert_eq!(n.target(0, false), None);
    assert_eq!(n.watchdog(), WatchdogState::WaitingForFirstCommand);
    n.on_command(&cmd(0), 10);
    assert_eq!(n.target(100, false), Some((0.2, -0.1)));
    assert_eq!(n.target(210, true), Some((0.2, -0.1)));
    assert_eq!(n.target(211, true), None);
    assert_eq!(n.watchdog(), WatchdogState::Braking);
}

#[test]
fn after_a_link_loss_only_a_fresh_command_moves() {
    let mut n = DriveNode::new(1_000);
    n.on_command(&cmd(0), 0);
    n.observe_link(DriveLink::Up);
    assert!(n.target(10, false).is_some());
    n.observe_link(DriveLink::Down);
    // A command during the outage does not count as fresh.
    n.on_command(&cmd(1), 15);
    n.observe_link(DriveLink::Up);
    // The held command is still within the watchdog but older than the link's return.
    assert_eq!(n.target(20, false), None);
    n.on_command(&cmd(1), 30);
    assert_eq!(n.target(40, false), Some((0.2, -0.1)));
}

#[test]
fn state_carries_provenance_and_counts_up() {
    let mut n = DriveNode::new(1_000);
    n.on_command(&cmd(7), 5);
    let r = DriveReading {
        pose_source: PoseSource::Odometry,
        link: DriveLink::Up,
        link_outages: 2,
        v_mps: 0.1,
        ..Default::default()
    };
    let a = n.state(&r, 50);
    let b = n.state(&r, 60);
    assert_eq!((a.seq, b.seq), (0, 1));
    assert_eq!((a.applied_command_seq, a.applied_time_ns), (7, 5));
    assert_eq!(
        (a.pose_source, a.link, a.link_outages),
        (PoseSource::Odometry, DriveLink::Up, 2)
    );
}

/// A drive that notes what it was told (the node's logic only; the serial drive is tested
/// over a real pseudo-terminal in `keepsight-motor-driver`).
#[derive(Default)]
struct Log {
    applied: Vec<(f64, f64, u64)>,
    stops: Vec<u64>,
}

impl Drive for Log {
    type Error = std::convert::Infallible;
    fn apply(&mut self, v_mps: f64, omega_radps: f64, now_ns: u64) -> Result<(), Self::Error> {
        self.applied.push((v_mps, omega_radps, now_ns));
        Ok(())
    }
    fn stop(&mut self, now_ns: u64) -> Result<(), Self::Error> {
        self.stops.push(now_ns);
        Ok(())
    }
    fn read(&mut self, _now_ns: u64) -> Result<DriveReading, Self::Error> {
        Ok(DriveReading {
            link: DriveLink::Up,
            ..Default::default()
        })
    }
}

#[test]
fn the_first_cycle_that_sends_a_command_stamps_it() {
    let mut n = DriveNode::new(1_000);
    let mut d = Log::default();
    let last = DriveReading::default();
    n.on_command(&cmd(3), 100);
    let (s, _, _) = n.cycle(&mut d, 120, &last);
    assert_eq!(d.applied, vec![(0.2, -0.1, 120)]);
    assert_eq!((s.applied_command_seq, s.applied_time_ns), (3, 120));
    // Held and sent again: the stamp stays that of the first send.
    let (s, _, _) = n.cycle(&mut d, 140, &last);
    assert_eq!(d.applied.len(), 2);
    assert_eq!(s.applied_time_ns, 120);
    // Past the watchdog the drive is stopped, not given the stale command.
    n.cycle(&mut d, 2_010, &last);
    assert_eq!(d.stops, vec![2_010]);
}
