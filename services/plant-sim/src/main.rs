//! `keepsight-plant-sim`: the simulated unicycle as a service. Subscribes `control/command`,
//! publishes `plant/state`.
//!
//! - `realtime`: steps at `plant.step_ms` on the wall clock (CLOCK_MONOTONIC); every step's
//!   state is published, listeners are woken every 10 ms.
//! - `lockstep`: publishes state k, waits for the command computed from frame k (its
//!   `source_frame_seq`), then advances one camera period and publishes state k + 1. If no
//!   command arrives within [`LOCKSTEP_WAIT`] of wall time (a service died), it advances
//!   without one, so the watchdog still stops the robot in scenario time.

use keepsight_config::Timing;
use keepsight_ipc::{
    IpcError, LoopExit, Publisher, Subscriber, WaitInput, Wake, monotonic_ns, try_run_wait_loop,
};
use keepsight_msgs::{PlantState, VelocityCommand, topics};
use keepsight_plant_sim::Plant;
use keepsight_runtime::{Failure, ServiceContext};
use std::ops::ControlFlow;
use std::process::ExitCode;
use std::time::Duration;

/// Wall time the lockstep plant waits for a frame's command before advancing without it.
const LOCKSTEP_WAIT: Duration = Duration::from_millis(1000);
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
    let states = ctx
        .participant
        .publisher::<PlantState>(topics::PLANT_STATE)?;
    let commands = ctx
        .participant
        .subscriber::<VelocityCommand>(topics::CONTROL_COMMAND)?;
    let plant = Plant::new(&cfg.plant, cfg.scenario.start.to_pose(), cfg.scenario.seed);
    ctx.mark_ready();
    let exit = match cfg.scenario.timing {
        Timing::Lockstep => lockstep(plant, &states, &commands, cfg.camera.period_ns())?,
        Timing::Realtime => realtime(plant, &states, &commands)?,
    };
    tracing::info!(?exit, "plant stopped");
    Ok(())
}

/// Publishes the plant's state with frame/state sequence `seq`, times shifted by `t0_ns`.
fn publish(
    states: &Publisher<PlantState>,
    plant: &Plant,
    seq: u64,
    t0_ns: u64,
    wake: bool,
) -> Result<(), IpcError> {
    let mut s = plant.state();
    s.seq = seq;
    s.time_ns += t0_ns;
    if s.applied_command_seq != u64::MAX {
        s.applied_time_ns += t0_ns;
    }
    if wake {
        states.send(s)
    } else {
        states.send_quiet(s)
    }
    .map(|_| ())
}

/// Applies frame k's command (if it came), advances one camera period, publishes state k+1.
fn advance(
    plant: &mut Plant,
    states: &Publisher<PlantState>,
    k: &mut u64,
    period_ns: u64,
    cmd: Option<VelocityCommand>,
) -> Result<(), IpcError> {
    match cmd {
        Some(c) => plant.apply_velocity_command(&c, plant.time_ns()),
        None => tracing::warn!(
            frame = *k,
            "no command for frame within {LOCKSTEP_WAIT:?}; advancing without"
        ),
    }
    *k += 1;
    plant.advance_to(*k * period_ns);
    publish(states, plant, *k, 0, true)
}

fn lockstep(
    mut plant: Plant,
    states: &Publisher<PlantState>,
    commands: &Subscriber<VelocityCommand>,
    period_ns: u64,
) -> Result<LoopExit, IpcError> {
    let mut k = 0u64;
    publish(states, &plant, k, 0, true)?;
    try_run_wait_loop(
        &[WaitInput::with_deadline(commands, LOCKSTEP_WAIT)],
        None,
        |wake| {
            // Never run ahead of a stopped supervisor (SIGSTOP, a debugger): its queues
            // would overflow and the record lose states (looked at every 16 steps, far
            // within the queues). Lockstep time does not move
            // meanwhile, so the result is the same however long the stop lasts.
            while k % 16 == 0 && keepsight_runtime::supervisor_state::parent_stopped() {
                keepsight_ipc::heartbeat::beat();
                std::thread::sleep(SUPERVISOR_STOPPED_POLL);
            }
            match wake {
                Wake::Data(_) => {
                    let mut matching = None;
                    commands.drain(|c| {
                        if c.source_frame_seq == k {
                            matching = Some(*c);
                        }
                    })?;
                    if matching.is_some() {
                        advance(&mut plant, states, &mut k, period_ns, matching)?;
                    }
                }
                Wake::Deadline(_) => advance(&mut plant, states, &mut k, period_ns, None)?,
                Wake::PublisherDied(_) | Wake::Tick => {}
            }
            Ok(ControlFlow::Continue(()))
        },
    )
}

fn realtime(
    mut plant: Plant,
    states: &Publisher<PlantState>,
    commands: &Subscriber<VelocityCommand>,
) -> Result<LoopExit, IpcError> {
    let step = Duration::from_nanos(plant.step_ns());
    let t0 = monotonic_ns();
    publish(states, &plant, 0, t0, true)?;
    try_run_wait_loop(&[WaitInput::new(commands)], Some(step), |wake| {
        let now = monotonic_ns().saturating_sub(t0);
        match wake {
            Wake::Data(_) => {
                plant.advance_to(now);
                commands.drain(|c| plant.apply_velocity_command(c, now))?;
            }
            Wake::Tick => {
                let before = plant.time_ns() / plant.step_ns();
                plant.advance_to(now);
                let steps = plant.time_ns() / plant.step_ns();
                if steps > before {
                    let wake = steps / NOTIFY_EVERY_STEPS != before / NOTIFY_EVERY_STEPS;
                    publish(states, &plant, steps, t0, wake)?;
                }
            }
            Wake::Deadline(_) | Wake::PublisherDied(_) => {}
        }
        Ok(ControlFlow::Continue(()))
    })
}
