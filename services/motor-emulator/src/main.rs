//! `keepsight-motor-emulator`: the motor controller and robot on a pseudo-terminal.
//! Links the slave at `motor.port`, answers the driver in `motor.protocol`, publishes the
//! true pose on `sim/truth` and takes link faults from `motor/fault`.

use keepsight_ipc::{heartbeat, monotonic_ns, signals};
use keepsight_motor_emulator::{Emulator, firmware_baud, link};
use keepsight_msgs::{DriveLink, PlantState, PoseSource, topics};
use keepsight_runtime::{Failure, ServiceContext};
use std::path::Path;
use std::process::ExitCode;

/// Publish the truth this often, ns.
const TRUTH_PERIOD_NS: u64 = 5_000_000;

fn main() -> ExitCode {
    keepsight_runtime::service_main(
        "keepsight-motor-emulator",
        "motor-emulator",
        "Motor-controller firmware emulator on a pseudo-terminal (ROSArduinoBridge, RoboClaw)",
        run,
    )
}

fn run(ctx: &ServiceContext) -> Result<(), Failure> {
    let cfg = &ctx.config;
    let m = &cfg.motor;
    let port = Path::new(&m.port);
    if m.port.is_empty() {
        return Err(Failure::bad_input(
            "motor.port: must name the path to link the emulator's port at",
        ));
    }
    link::clear_stale(port)
        .map_err(|link::PathInUse(msg)| Failure::bad_input(format!("motor.port: {msg}")))?;
    let truth = ctx.participant.publisher(topics::SIM_TRUTH)?;
    let faults = ctx.participant.subscriber(topics::MOTOR_FAULT)?;
    let mut pty = Some(
        link::PtyLink::open(port)
            .map_err(|e| Failure::failed(format!("{}: {e}", port.display())))?,
    );
    let firmware_baud = firmware_baud(m);
    tracing::info!(
        protocol = m.protocol.name(),
        port = %port.display(),
        device = %pty.as_ref().map(|p| p.device().display().to_string()).unwrap_or_default(),
        firmware_baud,
        "emulator listening"
    );
    let mut emu = Emulator::new(m, cfg.scenario.start.to_pose(), cfg.scenario.seed);
    let t0 = monotonic_ns();
    let mut seq = 0u64;
    let mut next_truth_ns = 0;
    let mut outage_until_ns: Option<u64> = None;
    let mut outages = 0u32;
    let mut buf = [0u8; 512];
    ctx.mark_ready();
    while !signals::stop_requested() {
        heartbeat::beat();
        let now = monotonic_ns() - t0;
        faults.drain(|f| {
            if f.link_outage_ns > 0 {
                outage_until_ns = Some(now + f.link_outage_ns);
            }
        })?;
        if outage_until_ns.is_some_and(|t| now < t) && pty.is_some() {
            pty = None;
            emu.drop_output();
            outages += 1;
            tracing::warn!(t_ns = now + t0, "link dropped (port unplugged)");
        }
        if pty.is_none() {
            if outage_until_ns.is_none_or(|t| now >= t) {
                outage_until_ns = None;
                match link::PtyLink::open(port) {
                    Ok(p) => {
                        tracing::info!(t_ns = now + t0, device = %p.device().display(), "link restored");
                        pty = Some(p);
                    }
                    Err(e) => tracing::warn!(error = %e, "cannot restore the link"),
                }
            } else {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
        }
        if let Some(p) = pty.as_mut() {
            let n = p
                .read(&mut buf)
                .map_err(|e| Failure::failed(format!("{}: {e}", port.display())))?;
            let now = monotonic_ns() - t0;
            if p.take_host_opened() {
                tracing::debug!(t_ns = now + t0, "host opened the port");
                emu.host_opened(now);
            }
            if n > 0 {
                let garbled = p.host_baud().is_some_and(|b| b != firmware_baud);
                emu.on_input(&buf[..n], now, garbled);
            }
            let out = emu.take_output(now);
            if !out.is_empty() {
                p.write(&out)
                    .map_err(|e| Failure::failed(format!("{}: {e}", port.display())))?;
            }
        }
        let now = monotonic_ns() - t0;
        if let Some(e) = emu.advance(now) {
            tracing::info!(t_ns = e.time_ns + t0, cause = ?e.cause, "wheel set-points zero");
        }
        if now >= next_truth_ns {
            next_truth_ns = now + TRUTH_PERIOD_NS;
            let w = emu.wheels();
            let (v, omega) = w.body_velocity();
            truth.send(PlantState {
                seq,
                time_ns: now + t0,
                pose: w.pose(),
                v_mps: v,
                omega_radps: omega,
                path_length_m: w.path_length_m(),
                pose_source: PoseSource::Truth,
                link: if pty.is_some() {
                    DriveLink::Up
                } else {
                    DriveLink::Down
                },
                link_outages: outages,
                applied_command_seq: u64::MAX,
                applied_source_frame_seq: u64::MAX,
                ..PlantState::default()
            })?;
            seq += 1;
        }
    }
    tracing::info!(
        rejected = emu.rejected(),
        "emulator stopped (rejected: host bytes that formed no valid packet, or commands answered Invalid Command)"
    );
    Ok(())
}
