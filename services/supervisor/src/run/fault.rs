//! `--fault SERVICE@SECONDS`: kill a service with SIGKILL at a scenario time, and judge how
//! the robot reacted (time to standstill, or a resumed loop within the watchdog).
//! `--fault motor-link@SECONDS` unplugs the motor emulator's serial link for
//! `motor.link_outage_s` instead.

use crate::run::process_set::ProcessSet;
use crate::run::report::FaultReport;
use crate::run::services::ServiceKind;
use keepsight_config::{Config, ConfigError};
use keepsight_ipc::Publisher;
use keepsight_msgs::{MotorFault, PlantState};

/// What a fault does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultTarget {
    /// SIGKILL of a service.
    Kill(ServiceKind),
    /// The motor emulator drops its serial link for `motor.link_outage_s`.
    MotorLink,
}

/// The `--fault` name of the link fault.
pub const MOTOR_LINK: &str = "motor-link";

impl FaultTarget {
    /// Its name in `--fault` and `summary.json`.
    pub const fn name(self) -> &'static str {
        match self {
            FaultTarget::Kill(s) => s.name(),
            FaultTarget::MotorLink => MOTOR_LINK,
        }
    }
}

/// One fault to inject.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSpec {
    /// What to do.
    pub target: FaultTarget,
    /// Scenario time of the fault, seconds.
    pub at_s: f64,
}

/// Parses `SERVICE@SECONDS` (e.g. `controller@5`, `pose-estimator@2.5`) or
/// `motor-link@SECONDS`, and checks it against the run of `config`: the service or the
/// emulator must be part of it, and the time within `scenario.time_limit_s`.
pub fn parse_fault(text: &str, config: &Config) -> Result<FaultSpec, ConfigError> {
    let bad = |reason: String| ConfigError::new("--fault", text, reason);
    let Some((name, at)) = text.split_once('@') else {
        return Err(bad("expected SERVICE@SECONDS, e.g. controller@5".into()));
    };
    let services = ServiceKind::of_run(config);
    let target = match name.trim() {
        MOTOR_LINK => FaultTarget::MotorLink,
        n => FaultTarget::Kill(
            ServiceKind::from_name(n)
                .filter(|s| services.contains(s))
                .ok_or_else(|| {
                    let mut names: Vec<&str> = services.iter().map(|s| s.name()).collect();
                    if config.emulated() {
                        names.push(MOTOR_LINK);
                    }
                    bad(format!(
                        "unknown service `{n}` in this run; one of {}",
                        names.join(", ")
                    ))
                })?,
        ),
    };
    if target == FaultTarget::MotorLink && !config.emulated() {
        return Err(bad(
            "needs the motor emulator (plant.kind = \"motor-driver\", motor.emulator.enabled = true); \
             on real hardware, unplug the cable"
                .into(),
        ));
    }
    let at_s: f64 = at
        .trim()
        .parse()
        .map_err(|_| bad(format!("`{}` is not a number of seconds", at.trim())))?;
    if !at_s.is_finite() || at_s < 0.0 {
        return Err(bad(format!("time must be >= 0 seconds, got {at_s}")));
    }
    if at_s > config.scenario.time_limit_s {
        return Err(bad(format!(
            "{at_s} s is after the run ends (scenario.time_limit_s = {} s), so it would never fire",
            config.scenario.time_limit_s
        )));
    }
    Ok(FaultSpec { target, at_s })
}

/// A fault in flight.
struct ActiveFault {
    spec: FaultSpec,
    /// Time of the kill: in realtime the clock reading at the kill (CLOCK_MONOTONIC, the
    /// clock of the plant's and the camera's stamps); in lockstep the plant time of the
    /// newest state the supervisor had when it killed (see [`FaultInjector::batch_done`]).
    fired_at_ns: Option<u64>,
    /// Killed while a batch of states was being drained; `fired_at_ns` is set at its end.
    killed: bool,
    /// Plant time from the kill to the first state at standstill, ms.
    stopped_after_ms: Option<f64>,
    /// A command computed from a frame captured after the kill was applied before the
    /// robot had to stop (the service came back within the watchdog / pose timeout).
    resumed_without_stop: bool,
}

impl ActiveFault {
    /// Updates the fault's outcome with a plant state.
    fn observe(&mut self, s: &PlantState) {
        let Some(t) = self.fired_at_ns else { return };
        if self.stopped_after_ms.is_some() || self.resumed_without_stop || s.time_ns < t {
            return;
        }
        if s.v_mps == 0.0 && s.omega_radps == 0.0 {
            self.stopped_after_ms = Some((s.time_ns - t) as f64 * 1e-6);
        } else if s.applied_source_frame_seq != u64::MAX && s.applied_source_capture_time_ns > t {
            self.resumed_without_stop = true;
        }
    }
}

/// Fires the run's faults at their scenario times and follows their outcome.
pub struct FaultInjector {
    faults: Vec<ActiveFault>,
    /// Plant time of the newest state seen.
    last_state_ns: Option<u64>,
    /// A realtime run: stamps are CLOCK_MONOTONIC.
    realtime: bool,
    /// `motor/fault`, when a link fault is to be injected.
    motor: Option<Publisher<MotorFault>>,
    link_outage_ns: u64,
}

impl FaultInjector {
    /// The faults to inject, none fired yet; `motor` publishes the link faults (an outage of
    /// `link_outage_s`); `realtime` for a realtime run.
    pub fn new(
        specs: &[FaultSpec],
        motor: Option<Publisher<MotorFault>>,
        link_outage_s: f64,
        realtime: bool,
    ) -> Self {
        FaultInjector {
            last_state_ns: None,
            realtime,
            motor,
            link_outage_ns: (link_outage_s * 1e9).round() as u64,
            faults: specs
                .iter()
                .map(|&spec| ActiveFault {
                    spec,
                    fired_at_ns: None,
                    killed: false,
                    stopped_after_ms: None,
                    resumed_without_stop: false,
                })
                .collect(),
        }
    }

    /// On every plant state: kills the services whose fault time has come (so the kill
    /// lands on the frame where scenario time `t_s` passes the fault time), then updates
    /// every fired fault's outcome.
    pub fn on_state(&mut self, processes: &ProcessSet<'_>, state: &PlantState, t_s: f64) {
        for f in self
            .faults
            .iter_mut()
            .filter(|f| !f.killed && t_s >= f.spec.at_s)
        {
            let fired = match f.spec.target {
                FaultTarget::Kill(service) => processes.signal(service, libc::SIGKILL),
                FaultTarget::MotorLink => self.motor.as_ref().is_some_and(|p| {
                    p.send(MotorFault {
                        seq: 0,
                        link_outage_ns: self.link_outage_ns,
                    })
                    .inspect_err(|e| tracing::error!(error = %e, "cannot request the link fault"))
                    .is_ok()
                }),
            };
            if fired {
                f.killed = true;
                if self.realtime {
                    f.fired_at_ns = Some(keepsight_ipc::monotonic_ns());
                }
                tracing::warn!(target = f.spec.target.name(), at_s = t_s, "fault injected");
            }
        }
        self.last_state_ns = Some(state.time_ns);
        for f in self.faults.iter_mut() {
            f.observe(state);
        }
    }

    /// After each drain of the plant's states. The supervisor reads them in batches (every
    /// few milliseconds), so states still queued behind the one that fired a kill were
    /// published before the kill landed: in lockstep the kill's plant time is the newest
    /// state of the batch, and only later states tell what the kill did (a frame captured
    /// in between would otherwise count as one captured after the kill). Realtime kills are
    /// stamped with the clock at once.
    pub fn batch_done(&mut self) {
        for f in self
            .faults
            .iter_mut()
            .filter(|f| f.killed && f.fired_at_ns.is_none())
        {
            f.fired_at_ns = self.last_state_ns;
        }
    }

    /// What happened to each fault, for `summary.json`.
    pub fn reports(&self) -> Vec<FaultReport> {
        self.faults
            .iter()
            .map(|f| FaultReport {
                service: f.spec.target.name().to_owned(),
                at_s: f.spec.at_s,
                fired: f.killed,
                fired_at_ns: f.fired_at_ns,
                stop_latency_ms: f.stopped_after_ms,
                resumed_without_stop: f.resumed_without_stop,
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use keepsight_config::PlantKind;

    fn emulated() -> Config {
        let mut c = Config::default();
        c.plant.kind = PlantKind::MotorDriver;
        c.motor.emulator.enabled = true;
        c
    }

    #[test]
    fn parses_service_and_time() {
        let c = Config::default();
        let f = parse_fault("controller@5", &c).unwrap();
        assert_eq!(f.target, FaultTarget::Kill(ServiceKind::Controller));
        assert_eq!(f.at_s, 5.0);
        assert_eq!(parse_fault("pose-estimator@2.5", &c).unwrap().at_s, 2.5);
    }

    #[test]
    fn the_link_fault_and_the_emulator_belong_to_emulated_runs_only() {
        let e = emulated();
        assert_eq!(
            parse_fault("motor-link@3", &e).unwrap().target,
            FaultTarget::MotorLink
        );
        assert_eq!(
            parse_fault("motor-emulator@3", &e).unwrap().target,
            FaultTarget::Kill(ServiceKind::MotorEmulator)
        );
        let sim = Config::default();
        let err = parse_fault("motor-link@3", &sim).unwrap_err();
        assert!(err.reason.contains("needs the motor emulator"), "{err}");
        let err = parse_fault("motor-emulator@3", &sim).unwrap_err();
        assert!(err.reason.contains("unknown service"), "{err}");
        assert!(!err.reason.contains("motor-link"), "{err}");
    }

    #[test]
    fn rejects_bad_specs_with_the_reason() {
        let c = Config::default();
        let late = format!("camera@{}", c.scenario.time_limit_s + 1.0);
        for (spec, needle) in [
            ("controller", "SERVICE@SECONDS"),
            ("motor@5", "unknown service"),
            ("camera@soon", "not a number"),
            ("camera@-1", ">= 0"),
            (late.as_str(), "after the run ends"),
        ] {
            let e = parse_fault(spec, &c).unwrap_err();
            assert_eq!(e.file, "--fault");
            assert!(e.reason.contains(needle), "{spec}: {e}");
        }
    }
}
