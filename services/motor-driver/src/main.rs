//! `keepsight-motor-driver`: subscribes `control/command`, drives the motor controller on
//! `motor.port` and publishes encoder odometry on `plant/state` every `1 / motor.rate_hz`.

use keepsight_drive::drive::DriveNode;
use keepsight_drive::{Drive, DriveReading};
use keepsight_ipc::{WaitInput, Wake, monotonic_ns, try_run_wait_loop};
use keepsight_motor_driver::drive::{MotorDrive, PortSettings};
use keepsight_motor_driver::{geometry, limits, probe};
use keepsight_msgs::{DriveLink, PoseSource, topics};
use keepsight_runtime::{Failure, ServiceContext};
use std::ops::ControlFlow;
use std::process::ExitCode;
use std::time::Duration;

fn main() -> ExitCode {
    keepsight_runtime::service_main(
        "keepsight-motor-driver",
        "plant",
        "Motor driver: ROSArduinoBridge or RoboClaw over a serial port, encoder odometry on plant/state",
        run,
    )
}

fn run(ctx: &ServiceContext) -> Result<(), Failure> {
    let cfg = &ctx.config;
    let m = &cfg.motor;
    let settings = PortSettings {
        path: m.port.clone(),
        baud: m.baud,
        reply_timeout: Duration::from_secs_f64(m.reply_timeout_ms * 1e-3),
        failures_to_down: m.failures_to_down,
        boot_wait: Duration::from_secs_f64(m.boot_wait_ms * 1e-3),
    };
    let (port, protocol) =
        probe::connect(m).map_err(|e| Failure::bad_input(format!("{}: {e}", e.key())))?;
    let states = ctx.participant.publisher(topics::PLANT_STATE)?;
    let commands = ctx.participant.subscriber(topics::CONTROL_COMMAND)?;
    let start = cfg.scenario.start.to_pose();
    let mut drive = MotorDrive::new(settings, protocol, port, geometry(m), limits(m), start);
    let mut node = DriveNode::new((cfg.plant.watchdog_ms * 1e6).round() as u64);
    let mut last = DriveReading {
        pose: start,
        pose_source: PoseSource::Odometry,
        link: DriveLink::Up,
        ..DriveReading::default()
    };
    tracing::info!(
        protocol = m.protocol.name(),
        port = %m.port,
        baud = m.baud,
        rate_hz = m.rate_hz,
        bytes_per_cycle = drive.bytes_per_cycle(),
        "motor driver up"
    );
    ctx.mark_ready();
    let period = Duration::from_nanos(m.period_ns());
    let exit = try_run_wait_loop(&[WaitInput::new((), &commands)], Some(period), |wake| {
        let now = monotonic_ns();
        match wake {
            Wake::Data(()) => {
                commands.drain(|c| node.on_command(c, now))?;
            }
            Wake::Tick => {
                let was = last.link;
                let (state, reading, error) = node.cycle(&mut drive, now, &last);
                if reading.link != was {
                    tracing::warn!(link = %reading.link, outages = drive.outages(), "motor link state");
                }
                if let Some(e) = error
                    && reading.link == DriveLink::Up
                {
                    tracing::debug!(error = %e, "motor exchange failed");
                }
                last = reading;
                states.send(state)?;
            }
            Wake::Deadline(_) | Wake::PublisherDied(_) | Wake::Rehearse(_) => {}
        }
        Ok::<_, keepsight_ipc::IpcError>(ControlFlow::Continue(()))
    })?;
    if let Err(e) = drive.stop(monotonic_ns()) {
        tracing::warn!(error = %e, "could not stop the wheels on exit (the firmware timeout will)");
    }
    tracing::info!(?exit, outages = drive.outages(), "motor driver stopped");
    Ok(())
}
