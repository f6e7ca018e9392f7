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
//!   (SIGSTOP, a debugger) it does not advance at all. While a recorder acks frames on
//!   `record/ack` it does not run ahead of it ([`RecorderGate`]).

use keepsight_config::Timing;
use keepsight_drive::Drive;
use keepsight_drive::drive::DriveNode;
use keepsight_ipc::{
    IpcError, LoopExit, Publisher, Subscriber, WaitInput, Wake, monotonic_ns, try_run_wait_loop,
};
use keepsight_msgs::{PlantState, RecorderAck, VelocityCommand, topics};
use keepsight_plant_sim::{LockstepPlant, Plant, RecorderGate, SimDrive};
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
    // In realtime the plant reads the newest command at each step (its 1 kHz tick), so a
    // command wakes nobody: the controller's hop ends with its publish.
    let commands = match cfg.scenario.timing {
        Timing::Lockstep => ctx.participant.subscriber(topics::CONTROL_COMMAND)?,
        Timing::Realtime => ctx.participant.polled_subscriber(topics::CONTROL_COMMAND)?,
    };
    ctx.mark_ready();
    let exit = match cfg.scenario.timing {
        Timing::Lockstep => {
            let acks = ctx.participant.subscriber(topics::RECORDER_ACK)?;
            lockstep(LockstepPlant::new(cfg), &states, &commands, &acks)?
        }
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

fn warn_no_command(plant: &LockstepPlant) {
    tracing::warn!(
        frame = plant.frame(),
        "no command for frame within 2 x {LOCKSTEP_WAIT:?}; advancing without"
    );
}

/// The lockstep plant's inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Input {
    /// `control/command`.
    Commands,
    /// `record/ack` (a recording's progress).
    Acks,
}

fn lockstep(
    mut plant: LockstepPlant,
    states: &Publisher<PlantState>,
    commands: &Subscriber<VelocityCommand>,
    acks: &Subscriber<RecorderAck>,
) -> Result<LoopExit, IpcError> {
    // Ports (and their services) exist before the first state: the camera renders frame 0
    // only after it, and a recorder acks it.
    publish(states, plant.state(), true)?;
    let mut silent_deadlines = 0u32;
    let mut gate = RecorderGate::default();
    // Frame k's input once decided (its command, or none after two silent waits); the
    // plant may still wait for the recorder before it advances.
    let mut decided: Option<Option<VelocityCommand>> = None;
    let inputs = [
        WaitInput::with_deadline(Input::Commands, commands, LOCKSTEP_WAIT),
        WaitInput::new(Input::Acks, acks),
    ];
    try_run_wait_loop(&inputs, None, |wake| {
        // Never run ahead of a stopped supervisor (SIGSTOP, a debugger): its queues
        // would overflow and the record lose states (looked at every 16 steps, far
        // within the queues). Lockstep time does not move
        // meanwhile, so the result is the same however long the stop lasts.
        while plant.frame().is_multiple_of(16) && keepsight_runtime::process_state::parent_stopped()
        {
            keepsight_ipc::heartbeat::beat();
            std::thread::sleep(SUPERVISOR_STOPPED_POLL);
        }
        match wake {
            Wake::Data(Input::Commands) => {
                let k = plant.frame();
                commands.drain(|c| {
                    if c.source_frame_seq == k {
                        decided = Some(Some(*c));
                        silent_deadlines = 0;
                    }
                })?;
            }
            // The first deadline after commands flowed may only mean that this process
            // (or the whole run, Ctrl-Z) was stopped and has just continued, with the
            // command on its way: advance without one only after a second full wait.
            Wake::Deadline(Input::Commands) if decided.is_none() => {
                silent_deadlines += 1;
                if silent_deadlines >= 2 {
                    warn_no_command(&plant);
                    decided = Some(None);
                }
            }
            Wake::Deadline(_) => tracing::warn!(
                frame = plant.frame(),
                frames_recorded = gate.taken(),
                "waiting for the recorder"
            ),
            Wake::Data(Input::Acks) | Wake::PublisherDied(_) | Wake::Tick | Wake::Rehearse(_) => {}
        }
        acks.drain(|a| {
            if gate.on_ack(a) {
                tracing::warn!(
                    frame = plant.frame(),
                    "the recorder ended its recording early; not waiting for it any more"
                );
            }
        })?;
        if decided.is_some() && gate.allows(plant.frame() + 1, acks.publisher_count() > 0) {
            let cmd = decided.take().flatten();
            let state = plant.step(cmd.as_ref(), |_| {});
            publish(states, state, true)?;
        }
        Ok(ControlFlow::Continue(()))
    })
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
    try_run_wait_loop::<(), _>(&[], Some(step), |wake| {
        let now = monotonic_ns();
        match wake {
            Wake::Tick => {
                commands.drain(|c| node.on_command(c, now))?;
                let steps = now.saturating_sub(t0) / step_ns;
                if steps > last_step {
                    let (mut state, reading, _) = node.cycle(&mut drive, now, &last);
                    last = reading;
                    // Numbered by plant step, as the lockstep plant numbers by frame: a
                    // step the timer skipped shows as a gap.
                    state.seq = steps;
                    let wake = steps / NOTIFY_EVERY_STEPS != last_step / NOTIFY_EVERY_STEPS;
                    last_step = steps;
                    publish(states, state, wake)?;
                }
            }
            Wake::Data(()) | Wake::Deadline(()) | Wake::PublisherDied(()) | Wake::Rehearse(()) => {}
        }
        Ok(ControlFlow::Continue(()))
    })
}
