//! `keepsight-plant-sim`: the simulated unicycle as a service. Subscribes `control/command`,
//! publishes `plant/state`.
//!
//! - `realtime`: the drive kit's loop (`DriveNode` over [`SimDrive`]: held command, watchdog,
//!   provenance, as in the motor driver), one cycle per `plant.step_ms` on the wall clock
//!   (CLOCK_MONOTONIC); every step's state is published, listeners are woken every 10 ms.
//! - `lockstep`: publishes state k, waits for the command computed from frame k (its
//!   `source_frame_seq`), then advances one camera period and publishes state k + 1. If no
//!   command arrives within two consecutive [`LOCKSTEP_WAIT`]s of wall time (a service died;
//!   one wait alone may be a stop and continue of this process), it advances without one, so
//!   the watchdog still stops the robot in scenario time. While the supervisor is stopped
//!   (SIGSTOP, a debugger) it does not advance at all.

use keepsight_config::Timing;
use keepsight_drive::Drive;
use keepsight_drive::drive::DriveNode;
use keepsight_ipc::{
    IpcError, LoopExit, Publisher, Subscriber, WaitInput, Wake, monotonic_ns, try_run_wait_loop,
};
use keepsight_msgs::{PlantState, VelocityCommand, topics};
use keepsight_plant_sim::{LockstepPlant, Plant, SimDrive};
use keepsight_runtime::{Failure, ServiceContext};
use std::ops::ControlFlow;
use std::process::ExitCode;
use std::time::Duration;

/// Wall time of one lockstep wait for a frame's command; after two in a row without it the
/// plant advances without a command.
const LOCKSTEP_WAIT: Duration = Duration::from_millis(500);
/// How often a lockstep plant looks again whether its stopped supervisor continued.
const SUPERVISOR_STOPPED_POLL: Duration = Duration::from_millis(5);
/// Wake the realtime plant's listeners once per this many steps.
const NOTIFY_EVERY_STEPS: u64 = 10;

fn main() -> ExitCode {
    keepsight_runtime::service_main(
        "keepsight-plant-sim",
        "plant",
        "Simulated unicycle plant (stand-in for the motor driver)",
        run,
    )
}

fn run(ctx: &ServiceContext) -> Result<(), Failure> {
    let cfg = &ctx.config;
    let states = ctx.participant.publisher(topics::PLANT_STATE)?;
    let commands = ctx.participant.subscriber(topics::CONTROL_COMMAND)?;
    ctx.mark_ready();
    let exit = match cfg.scenario.timing {
        Timing::Lockstep => lockstep(LockstepPlant::new(cfg), &states, &commands)?,
        Timing::Realtime => {
            let plant = Plant::new(&cfg.plant, cfg.scenario.start.to_pose(), cfg.scenario.seed);
            realtime(plant, cfg, &states, &commands)?
        }
    };
    tracing::info!(?exit, "plant stopped");
    Ok(())
}

/// Publishes `state`; `wake` notifies the listeners.
fn publish(states: &Publisher<PlantState>, state: PlantState, wake: bool) -> Result<(), IpcError> {
    if wake {
        states.send(state)
    } else {
        states.send_quiet(state)
    }
    .map(|_| ())
}

/// Frame k's command (if it came) through the library's plant step; publishes state k+1.
fn advance(
    plant: &mut LockstepPlant,
    states: &Publisher<PlantState>,
    cmd: Option<VelocityCommand>,
) -> Result<(), IpcError> {
    if cmd.is_none() {
        tracing::warn!(
            frame = plant.frame(),
            "no command for frame within 2 x {LOCKSTEP_WAIT:?}; advancing without"
        );
    }
    let state = plant.step(cmd.as_ref(), |_| {});
    publish(states, state, true)
}

fn lockstep(
    mut plant: LockstepPlant,
    states: &Publisher<PlantState>,
    commands: &Subscriber<VelocityCommand>,
) -> Result<LoopExit, IpcError> {
    publish(states, plant.state(), true)?;
    let mut silent_deadlines = 0u32;
    try_run_wait_loop(
        &[WaitInput::with_deadline((), commands, LOCKSTEP_WAIT)],
        None,
        |wake| {
            // Never run ahead of a stopped supervisor (SIGSTOP, a debugger): its queues
            // would overflow and the record lose states (looked at every 16 steps, far
            // within the queues). Lockstep time does not move
            // meanwhile, so the result is the same however long the stop lasts.
            while plant.frame().is_multiple_of(16)
                && keepsight_runtime::process_state::parent_stopped()
            {
                keepsight_ipc::heartbeat::beat();
                std::thread::sleep(SUPERVISOR_STOPPED_POLL);
            }
            match wake {
                Wake::Data(()) => {
                    let k = plant.frame();
                    let mut matching = None;
                    commands.drain(|c| {
                        if c.source_frame_seq == k {
                            matching = Some(*c);
                        }
                    })?;
                    if matching.is_some() {
                        silent_deadlines = 0;
                        advance(&mut plant, states, matching)?;
                    }
                }
                // The first deadline after commands flowed may only mean that this process
                // (or the whole run, Ctrl-Z) was stopped and has just continued, with the
                // command on its way: advance without one only after a second full wait.
                Wake::Deadline(()) => {
                    silent_deadlines += 1;
                    if silent_deadlines >= 2 {
                        advance(&mut plant, states, None)?;
                    }
                }
                Wake::PublisherDied(()) | Wake::Tick => {}
            }
            Ok(ControlFlow::Continue(()))
        },
    )
}

/// The realtime plant: the drive kit's loop ([`DriveNode`]) over the simulated plant, one
/// cycle per plant step on the wall clock. A command is held on arrival and given to the
/// plant on the next step, where the watchdog also decides.
fn realtime(
    plant: Plant,
    config: &keepsight_config::Config,
    states: &Publisher<PlantState>,
    commands: &Subscriber<VelocityCommand>,
) -> Result<LoopExit, IpcError> {
    let step = Duration::from_nanos(plant.step_ns());
    let step_ns = plant.step_ns();
    let t0 = monotonic_ns();
    let mut drive = SimDrive::new(plant, t0, config.plant.watchdog_emergency_stop);
    let mut node = DriveNode::new((config.plant.watchdog_ms * 1e6).round() as u64);
    let Ok(mut last) = drive.read(t0);
    publish(states, node.state(&last, t0), true)?;
    let mut last_step = 0u64;
    try_run_wait_loop(&[WaitInput::new((), commands)], Some(step), |wake| {
        let now = monotonic_ns();
        match wake {
            Wake::Data(()) => {
                commands.drain(|c| node.on_command(c, now))?;
            }
            Wake::Tick => {
                let steps = now.saturating_sub(t0) / step_ns;
                if steps > last_step {
                    let (state, reading, _) = node.cycle(&mut drive, now, &last);
                    last = reading;
                    let wake = steps / NOTIFY_EVERY_STEPS != last_step / NOTIFY_EVERY_STEPS;
                    last_step = steps;
                    publish(states, state, wake)?;
                }
            }
            Wake::Deadline(()) | Wake::PublisherDied(()) => {}
        }
        Ok(ControlFlow::Continue(()))
    })
}
