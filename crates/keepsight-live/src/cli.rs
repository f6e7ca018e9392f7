//! The live commands' arguments (clap) and what each does; the `keepsight` binary flattens
//! [`LiveCommand`] into its own subcommands.

use crate::discover::{self, RunEntry};
use crate::error::LiveError;
use crate::observer::Observer;
use crate::remote::{Mirror, Remote};
use crate::stream::{self, StreamEnd};
use crate::tap::{self, TopicTap};
use crate::{ls, top};
use std::io::Write;
use std::time::Duration;

/// The live commands.
#[derive(Debug, clap::Subcommand)]
pub enum LiveCommand {
    /// List the runs of this user: id, scenario, timing, start, supervisor and services.
    Ls(LsArgs),
    /// Print a live run's TOPIC, one message per line.
    Echo(EchoArgs),
    /// Print a live run's TOPIC rate once a second, like `ros2 topic hz`.
    Hz(HzArgs),
    /// A terminal view of a live run (services, topics, controller, plant, frames).
    Top(TopArgs),
    /// Stop a live run as Ctrl-C does: robot to zero first, outputs written.
    Stop(StopArgs),
}

/// Which run.
#[derive(Debug, clap::Args)]
pub struct RunSelect {
    /// The run id (see `keepsight ls`); may be left out when exactly one run is live.
    #[arg(long = "run", value_name = "ID")]
    pub run: Option<String>,
    /// A run of another host.
    #[command(flatten)]
    pub remote: Remote,
}

/// Arguments of `ls`.
#[derive(Debug, clap::Args)]
pub struct LsArgs {
    /// Print `{"runs": [...]}` instead of a table.
    #[arg(long)]
    pub json: bool,
    /// The runs of another host.
    #[command(flatten)]
    pub remote: Remote,
}

/// Arguments of `echo`.
#[derive(Debug, clap::Args)]
pub struct EchoArgs {
    /// The topic: camera/frame (headers only), vision/pose, control/command, plant/state, control/status.
    pub topic: String,
    /// Which run.
    #[command(flatten)]
    pub run: RunSelect,
    /// Stop after N messages.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub count: Option<u64>,
    /// One JSON object per line (JSON Lines).
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `hz`.
#[derive(Debug, clap::Args)]
pub struct HzArgs {
    /// The topic.
    pub topic: String,
    /// Which run.
    #[command(flatten)]
    pub run: RunSelect,
    /// Window of the statistics, seconds.
    #[arg(long, value_name = "S", default_value_t = 2.0)]
    pub window: f64,
    /// Stop after N reports.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub count: Option<u64>,
    /// One JSON object per report.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `top`.
#[derive(Debug, clap::Args)]
pub struct TopArgs {
    /// Which run.
    #[command(flatten)]
    pub run: RunSelect,
    /// Watch for two seconds, print one snapshot and exit.
    #[arg(long)]
    pub once: bool,
    /// With --once: print the snapshot as JSON.
    #[arg(long, requires = "once")]
    pub json: bool,
}

/// Arguments of `stop`.
#[derive(Debug, clap::Args)]
pub struct StopArgs {
    /// Which run.
    #[command(flatten)]
    pub run: RunSelect,
    /// How long to wait for the run to end, seconds.
    #[arg(long, value_name = "S", default_value_t = 60)]
    pub timeout_s: u64,
}

/// Prints `text` to stdout, a closed pipe ignored.
fn print(text: &str) {
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes()).and_then(|_| out.flush());
}

/// A live run to observe: this host's, or (with `--connect`) a remote one's mirror, which
/// lives as long as the returned [`Mirror`].
fn attach(run: &RunSelect, role: &str) -> Result<(RunEntry, Observer, Option<Mirror>), LiveError> {
    let mirror = match run.remote.connect {
        Some(_) => Some(Mirror::start(&run.remote, run.run.as_deref())?),
        None => None,
    };
    let (base, id) = match &mirror {
        Some(m) => (m.base().to_owned(), Some(m.run_id())),
        None => (keepsight_ipc::ipc_base(), run.run.as_deref()),
    };
    let entry = discover::resolve(&base, id)?;
    let observer = Observer::attach(&entry, &format!("observe-{role}-{}", std::process::id()))?;
    Ok((entry, observer, mirror))
}

fn stream_exit(end: StreamEnd, run_id: &str) -> u8 {
    match end {
        StreamEnd::RunEnded => {
            eprintln!("keepsight: run {run_id} ended");
            0
        }
        StreamEnd::Count | StreamEnd::PipeClosed => 0,
        StreamEnd::Signal => {
            keepsight_ipc::signals::stop_signal().map_or(0, keepsight_ipc::signals::exit_code_for)
        }
    }
}

/// Runs a live command; returns its exit code.
pub fn dispatch(cmd: &LiveCommand) -> Result<u8, LiveError> {
    keepsight_ipc::signals::install();
    match cmd {
        LiveCommand::Ls(a) => {
            let mirror = match a.remote.connect {
                Some(_) => Some(Mirror::start(&a.remote, None)?),
                None => None,
            };
            let base = mirror
                .as_ref()
                .map_or_else(keepsight_ipc::ipc_base, |m| m.base().to_owned());
            let runs = discover::list_runs(&base)?;
            if a.json {
                print(&format!("{}\n", ls::to_json(&runs)));
            } else {
                print(&ls::to_text(&runs));
            }
            Ok(0)
        }
        LiveCommand::Echo(a) => {
            let topic = tap::topic_by_name(&a.topic)?;
            let (entry, observer, _mirror) = attach(&a.run, "echo")?;
            let tap = TopicTap::open(&observer, topic)?;
            let end = stream::echo(&observer, &tap, a.count, a.json)?;
            Ok(stream_exit(end, &entry.info.run_id))
        }
        LiveCommand::Hz(a) => {
            let topic = tap::topic_by_name(&a.topic)?;
            if !(a.window.is_finite() && (0.1..=600.0).contains(&a.window)) {
                return Err(LiveError::BadInput(format!(
                    "--window: {}: expected 0.1 to 600 seconds",
                    a.window
                )));
            }
            let (entry, observer, _mirror) = attach(&a.run, "hz")?;
            let tap = TopicTap::open(&observer, topic)?;
            let end = stream::hz(&observer, &tap, a.window, a.count, a.json)?;
            Ok(stream_exit(end, &entry.info.run_id))
        }
        LiveCommand::Top(a) => {
            let (_, observer, _mirror) = attach(&a.run, "top")?;
            if a.once {
                let s = top::once(&observer, Duration::from_secs(2))?;
                if a.json {
                    print(&format!(
                        "{}\n",
                        serde_json::to_string(&s).expect("plain data")
                    ));
                } else {
                    print(&format!("{s:#?}\n"));
                }
                Ok(0)
            } else {
                top::interactive(&observer)
            }
        }
        LiveCommand::Stop(a) if a.run.remote.connect.is_some() => {
            crate::remote::stop(&a.run.remote, a.run.run.as_deref())?;
            Ok(0)
        }
        LiveCommand::Stop(a) => {
            let entry = discover::resolve(&keepsight_ipc::ipc_base(), a.run.run.as_deref())?;
            crate::stop::stop(&entry, Duration::from_secs(a.timeout_s))?;
            print(&format!(
                "stopped run {} (supervisor pid {}): the robot was commanded to zero and the outputs are in {}\n",
                entry.info.run_id, entry.info.supervisor_pid, entry.info.out_dir
            ));
            Ok(0)
        }
    }
}
