use super::*;
use keepsight_geometry::wrap_angle;

fn plant(cfg: PlantConfig) -> Plant {
    Plant::new(&cfg, Pose2::default(), 1)
}

#[test]
fn stands_still_until_the_first_command() {
    let mut p = plant(PlantConfig::default());
    p.advance_to(50_000_000);
    assert_eq!(p.pose(), Pose2::default());
    assert_eq!(p.watchdog(), WatchdogState::WaitingForFirstCommand);
    assert_eq!(p.state().applied_command_seq, u64::MAX);
}

#[test]
fn velocity_and_acceleration_limits_hold() {
    let cfg = PlantConfig::default();
    let mut p = plant(cfg.clone());
    p.apply_command(10.0, -10.0, 0);
    p.step();
    let dt = cfg.step_ms * 1e-3;
    assert!((p.state().v_mps - cfg.accel_max_mps2 * dt).abs() < 1e-12);
    assert!((p.state().omega_radps + cfg.angular_accel_max_radps2 * dt).abs() < 1e-12);
    p.apply_command(10.0, -10.0, p.time_ns());
    p.advance_to(150_000_000);
    p.apply_command(10.0, -10.0, p.time_ns());
    p.advance_to(300_000_000);
    assert_eq!(p.state().v_mps, cfg.v_max_mps);
    assert_eq!(p.state().omega_radps, -cfg.omega_max_radps);
}

#[test]
fn zero_order_hold_drives_a_straight_line() {
    let cfg = PlantConfig {
        accel_max_mps2: 1e6,
        watchdog_ms: 10_000.0,
        ..PlantConfig::default()
    };
    let mut p = plant(cfg);
    p.apply_command(0.2, 0.0, 0);
    p.advance_to(1_000_000_000);
    assert!((p.pose().x_m - 0.2).abs() < 1e-9, "{:?}", p.pose());
    assert!((p.state().path_length_m - 0.2).abs() < 1e-9);
    assert_eq!(p.state().time_ns, 1_000_000_000);
}

#[test]
fn rotation_in_place_keeps_position() {
    let mut p = plant(PlantConfig::default());
    p.apply_command(0.0, 1.0, 0);
    p.advance_to(150_000_000);
    assert_eq!((p.pose().x_m, p.pose().y_m), (0.0, 0.0));
    // psi = integral of the ramped omega: ramp 0.125 s to 1 rad/s, then constant.
    let expected = 0.5 * 0.125 + (0.150 - 0.125);
    assert!(
        (p.pose().psi_rad - expected).abs() < 2e-3,
        "{}",
        p.pose().psi_rad
    );
}

#[test]
fn watchdog_stops_within_one_step_of_expiry() {
    let mut p = plant(PlantConfig::default());
    p.apply_command(0.4, 0.5, 0);
    p.advance_to(200_000_000);
    assert!(p.state().v_mps > 0.0, "still commanded at watchdog_ms");
    p.advance_to(201_000_000);
    assert_eq!((p.state().v_mps, p.state().omega_radps), (0.0, 0.0));
    assert_eq!(p.watchdog(), WatchdogState::Stopped);
}

#[test]
fn watchdog_ramp_brakes_to_a_stop_without_commands() {
    let cfg = PlantConfig {
        watchdog_emergency_stop: false,
        ..PlantConfig::default()
    };
    let mut p = plant(cfg.clone());
    p.apply_command(0.4, 0.5, 0);
    p.advance_to(150_000_000);
    assert_eq!(p.watchdog(), WatchdogState::Ok);
    p.advance_to(201_000_000);
    assert_eq!(p.watchdog(), WatchdogState::Braking);
    // Braking from 0.4 m/s at 2 m/s^2 takes 0.2 s (omega 0.5 rad/s at 8 rad/s^2 less).
    p.advance_to(395_000_000);
    assert_eq!(p.watchdog(), WatchdogState::Braking);
    p.advance_to(405_000_000);
    assert_eq!(p.watchdog(), WatchdogState::Stopped);
    assert_eq!((p.state().v_mps, p.state().omega_radps), (0.0, 0.0));
    let parked = p.pose();
    p.advance_to(500_000_000);
    assert_eq!(p.pose(), parked);
    p.apply_command(0.1, 0.0, p.time_ns());
    p.step();
    assert_eq!(p.watchdog(), WatchdogState::Ok);
    assert!(p.state().v_mps > 0.0);
}

#[test]
fn command_provenance_is_reported() {
    let mut p = plant(PlantConfig::default());
    let cmd = VelocityCommand {
        seq: 7,
        source_frame_seq: 41,
        source_capture_time_ns: 123,
        publish_time_ns: 456,
        v_mps: 0.1,
        ..VelocityCommand::default()
    };
    p.apply_velocity_command(&cmd, 789);
    let s = p.state();
    assert_eq!(
        (
            s.applied_command_seq,
            s.applied_source_frame_seq,
            s.applied_source_capture_time_ns,
            s.applied_command_publish_time_ns,
            s.applied_time_ns
        ),
        (7, 41, 123, 456, 789)
    );
}

#[test]
fn non_finite_command_stops() {
    let mut p = plant(PlantConfig::default());
    p.apply_command(f64::NAN, f64::INFINITY, 0);
    p.advance_to(10_000_000);
    assert_eq!(p.pose(), Pose2::default());
}

#[test]
fn rk4_and_exact_agree_on_a_long_arc() {
    let run = |integrator| {
        let mut p = plant(PlantConfig {
            integrator,
            watchdog_ms: 1e5,
            ..PlantConfig::default()
        });
        p.apply_command(0.3, 0.7, 0);
        p.advance_to(5_000_000_000);
        p.pose()
    };
    let (a, b) = (run(Integrator::Exact), run(Integrator::Rk4));
    assert!((a.x_m - b.x_m).abs() < 1e-9 && (a.y_m - b.y_m).abs() < 1e-9);
    assert!(wrap_angle(a.psi_rad - b.psi_rad).abs() < 1e-9);
}

#[test]
fn noise_is_seeded() {
    let cfg = PlantConfig {
        actuation_noise_fraction: 0.05,
        wheel_slip_fraction: 0.1,
        ..PlantConfig::default()
    };
    let run = |seed| {
        let mut p = Plant::new(&cfg, Pose2::default(), seed);
        p.apply_command(0.3, 0.2, 0);
        p.advance_to(150_000_000);
        p.pose()
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}
