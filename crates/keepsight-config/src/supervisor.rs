//! `[supervisor]`: how `keepsight run` starts, watches and restarts the services.

use crate::validate::Validator;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The services `supervisor.cpu_affinity` may name.
pub const AFFINITY_SERVICES: [&str; 4] = ["camera", "pose-estimator", "controller", "plant"];
/// Highest CPU index `supervisor.cpu_affinity` accepts (the kernel's `CPU_SETSIZE` - 1).
pub const MAX_CPU_INDEX: usize = 1023;

/// Upper bound of `ready_timeout_ms`, `topic_deadline_ms` and `restart.*.backoff_ms`: ten
/// minutes.
pub const MAX_SUPERVISOR_TIMEOUT_MS: f64 = 600_000.0;
/// Upper bound of `restart.*.window_s`: one day.
pub const MAX_RESTART_WINDOW_S: f64 = 86_400.0;
/// Upper bound of `restart.*.max_restarts`.
pub const MAX_RESTARTS: u64 = 1_000;

/// When the supervisor restarts a service that exited.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// Never restart; a dead service ends the run as failed.
    Never,
    /// Restart after a non-zero exit or a signal.
    OnFailure,
    /// Restart after any exit while the run is going.
    Always,
}

/// Restart settings of one service.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RestartConfig {
    /// `never`, `on-failure` or `always`.
    pub policy: RestartPolicy,
    /// At most this many restarts within `window_s`; one more is an unrecoverable fault.
    pub max_restarts: u32,
    /// Window for `max_restarts`, seconds.
    pub window_s: f64,
    /// Delay before the first restart, milliseconds; doubles per restart within the window.
    pub backoff_ms: f64,
}

impl Default for RestartConfig {
    fn default() -> Self {
        RestartConfig {
            policy: RestartPolicy::OnFailure,
            max_restarts: 3,
            window_s: 30.0,
            backoff_ms: 50.0,
        }
    }
}

/// `[supervisor.restart]`: one table per service.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct RestartTable {
    /// The camera service.
    pub camera: RestartConfig,
    /// The pose estimator service.
    pub pose_estimator: RestartConfig,
    /// The controller service.
    pub controller: RestartConfig,
    /// The plant simulator or motor driver. Default `never`: the plant holds the robot's
    /// state, so a crashed motor driver ends the run with the robot stopped rather than
    /// being restarted under a moving controller.
    pub plant: RestartConfig,
    /// The link service (`[link]`): restarted, so a crashed link comes back and the loop
    /// resumes.
    pub link: RestartConfig,
}

impl Default for RestartTable {
    fn default() -> Self {
        RestartTable {
            camera: RestartConfig::default(),
            pose_estimator: RestartConfig::default(),
            controller: RestartConfig::default(),
            plant: RestartConfig {
                policy: RestartPolicy::Never,
                ..RestartConfig::default()
            },
            link: RestartConfig::default(),
        }
    }
}

/// `[supervisor]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorConfig {
    /// A service must report ready within this time, milliseconds.
    pub ready_timeout_ms: f64,
    /// A topic silent for this long counts as a fault, milliseconds.
    pub topic_deadline_ms: f64,
    /// Show the live progress line on stderr.
    pub progress: bool,
    /// SCHED_FIFO priority (1-99) for every service process, as on a robot's onboard
    /// computer; 0 keeps the default scheduler. Needs CAP_SYS_NICE (or root); without it the
    /// run warns and uses the default scheduler.
    pub realtime_priority: u32,
    /// While the run lasts, no CPU may sleep in an idle state that takes longer than this to
    /// leave, microseconds (the kernel's PM QoS, `/dev/cpu_dma_latency`). 0 keeps idle CPUs
    /// polling: the lowest wake-up latency for every hop, at the price of idle power. Unset:
    /// the kernel's own power management. Needs root; without it the run warns and goes on.
    pub cpu_latency_limit_us: Option<u32>,
    /// Lock every service's memory into RAM (`mlockall`, current and future pages), so no
    /// page fault waits for the disk during the run. Needs RLIMIT_MEMLOCK (systemd
    /// `LimitMEMLOCK=infinity`) or CAP_IPC_LOCK; without it each service warns and goes on.
    /// `summary.json` reports the page faults each service took (`page_faults`).
    pub lock_memory: bool,
    /// In lockstep, start every pipeline service on one CPU (the one picked is in
    /// `summary.json` `tuning.lockstep_cpu`). Only one of them works at any moment (each
    /// waits for the previous one's message), so on one CPU every hand-over is a context
    /// switch there instead of a wake-up of another, idle CPU (an inter-processor interrupt,
    /// on a VM a trip through the hypervisor): on a 2-vCPU VM this more than doubles the
    /// frames per second. Services named in `cpu_affinity` keep their own cores. Realtime
    /// runs are not affected.
    pub lockstep_shared_cpu: bool,
    /// CPU cores per service, e.g. `{ camera = [1], controller = [2, 3] }` (keys: camera,
    /// pose-estimator, controller, plant); a service not named runs on any core.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub cpu_affinity: BTreeMap<String, Vec<usize>>,
    /// Per-service restart settings.
    pub restart: RestartTable,
    /// The services this host's supervisor runs (names as in `cpu_affinity`), for a
    /// pipeline split across two hosts whose supervisors are joined by `[link]`; unset: all.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub services: Option<Vec<String>>,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        SupervisorConfig {
            ready_timeout_ms: 10_000.0,
            topic_deadline_ms: 2_000.0,
            progress: true,
            realtime_priority: 0,
            cpu_latency_limit_us: None,
            lock_memory: false,
            lockstep_shared_cpu: true,
            cpu_affinity: BTreeMap::new(),
            restart: RestartTable::default(),
            services: None,
        }
    }
}

impl SupervisorConfig {
    /// Whether this host's supervisor runs `service` (a name of [`AFFINITY_SERVICES`]).
    pub fn runs(&self, service: &str) -> bool {
        self.services
            .as_ref()
            .is_none_or(|list| list.iter().any(|s| s == service))
    }

    /// Whether this host runs only part of the pipeline (`services` leaves some out).
    pub fn split(&self) -> bool {
        !AFFINITY_SERVICES.iter().all(|s| self.runs(s))
    }

    pub(crate) fn validate(&self, v: &mut Validator) {
        if let Some(list) = &self.services {
            v.check(!list.is_empty(), "supervisor.services", || {
                format!(
                    "lists no service; name some of {} or remove the key",
                    AFFINITY_SERVICES.join(", ")
                )
            });
            for (i, name) in list.iter().enumerate() {
                v.check(
                    AFFINITY_SERVICES.contains(&name.as_str()),
                    "supervisor.services",
                    || {
                        format!(
                            "unknown service `{name}`; use some of {}",
                            AFFINITY_SERVICES.join(", ")
                        )
                    },
                );
                v.check(!list[..i].contains(name), "supervisor.services", || {
                    format!("`{name}` is listed twice")
                });
            }
            v.check(
                self.runs("camera") == self.runs("pose-estimator"),
                "supervisor.services",
                || {
                    "camera and pose-estimator must run on the same host: camera frames do not \
                     cross a link"
                        .into()
                },
            );
        }
        v.positive_at_most(
            "supervisor.ready_timeout_ms",
            self.ready_timeout_ms,
            MAX_SUPERVISOR_TIMEOUT_MS,
            "ms",
        );
        v.positive_at_most(
            "supervisor.topic_deadline_ms",
            self.topic_deadline_ms,
            MAX_SUPERVISOR_TIMEOUT_MS,
            "ms",
        );
        v.check(
            self.realtime_priority <= 99,
            "supervisor.realtime_priority",
            || {
                format!(
                    "must be 0 (default scheduler) or a SCHED_FIFO priority 1-99, got {}",
                    self.realtime_priority
                )
            },
        );
        if let Some(us) = self.cpu_latency_limit_us {
            v.check(us <= 1_000_000, "supervisor.cpu_latency_limit_us", || {
                format!("must be at most 1000000 µs (1 s), got {us}")
            });
        }
        for (service, cores) in &self.cpu_affinity {
            let key = format!("supervisor.cpu_affinity.{service}");
            v.check(AFFINITY_SERVICES.contains(&service.as_str()), &key, || {
                format!(
                    "unknown service; use one of {}",
                    AFFINITY_SERVICES.join(", ")
                )
            });
            v.check(!cores.is_empty(), &key, || {
                "lists no core; name at least one (e.g. [1]) or remove the key".into()
            });
            if let Some(&bad) = cores.iter().find(|&&c| c > MAX_CPU_INDEX) {
                v.check(false, &key, || {
                    format!("core {bad} is out of range [0, {MAX_CPU_INDEX}]")
                });
            }
        }
        for (name, r) in [
            ("camera", &self.restart.camera),
            ("pose-estimator", &self.restart.pose_estimator),
            ("controller", &self.restart.controller),
            ("plant", &self.restart.plant),
            ("link", &self.restart.link),
        ] {
            v.count_in(
                &format!("supervisor.restart.{name}.max_restarts"),
                r.max_restarts.into(),
                0,
                MAX_RESTARTS,
            );
            v.positive_at_most(
                &format!("supervisor.restart.{name}.window_s"),
                r.window_s,
                MAX_RESTART_WINDOW_S,
                "s",
            );
            v.non_negative_at_most(
                &format!("supervisor.restart.{name}.backoff_ms"),
                r.backoff_ms,
                MAX_SUPERVISOR_TIMEOUT_MS,
                "ms",
            );
        }
    }
}
