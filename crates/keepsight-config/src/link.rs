//! `[link]`: the run's link to other hosts (a second supervisor running the other half of
//! the pipeline, or a ground station watching), carried by Zenoh.

use crate::validate::Validator;
use serde::{Deserialize, Serialize};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

/// The topics that may cross a link. `camera/frame` stays on the camera's host: it has one
/// publisher slot (the link would need a second) and a frame is ~300 KB at 640x480.
pub const LINKABLE_TOPICS: [&str; 4] = [
    "vision/pose",
    "control/command",
    "plant/state",
    "control/status",
];

/// How this host's Zenoh session takes part in the Zenoh network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinkMode {
    /// Talks to its peers directly (the default: two hosts, no router).
    Peer,
    /// Talks only through a Zenoh router it connects to.
    Client,
    /// Routes for clients (a ground station's hub, or a router of its own).
    Router,
}

impl LinkMode {
    /// The name Zenoh's configuration uses (`peer`, `client`, `router`).
    pub const fn zenoh_name(self) -> &'static str {
        match self {
            LinkMode::Peer => "peer",
            LinkMode::Client => "client",
            LinkMode::Router => "router",
        }
    }
}

/// `[link]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkConfig {
    /// Run the link service (`keepsight-link`) with the run.
    pub enabled: bool,
    /// Zenoh mode: `peer`, `client` or `router`.
    pub mode: LinkMode,
    /// Zenoh endpoints this host listens on, e.g. `["tcp/0.0.0.0:7447"]`.
    pub listen: Vec<String>,
    /// Zenoh endpoints this host connects to, e.g. `["tcp/192.168.1.20:7447"]`.
    pub connect: Vec<String>,
    /// The topics that cross the link (both ways); see [`LINKABLE_TOPICS`].
    pub topics: Vec<String>,
    /// A file holding `user:password`: every Zenoh session to or from this host must then
    /// authenticate with it (Zenoh's user-password authentication), and only then does the
    /// run accept `keepsight stop --connect` from another host. Must not be readable by
    /// group or others.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub credential_file: Option<PathBuf>,
    /// A file holding the run token (32 hexadecimal digits) that both halves of a split
    /// pipeline stamp into their samples; required when `supervisor.services` runs part of
    /// the pipeline. Must not be readable by group or others.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub token_file: Option<PathBuf>,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            enabled: false,
            mode: LinkMode::Peer,
            listen: Vec::new(),
            connect: Vec::new(),
            topics: LINKABLE_TOPICS.iter().map(|t| (*t).to_owned()).collect(),
            credential_file: None,
            token_file: None,
        }
    }
}

/// Checks that a secret file is a regular file only its owner can read; returns its text.
pub fn read_secret_file(path: &Path) -> Result<String, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("{}: {e}", path.display()))?;
    if !meta.is_file() {
        return Err(format!("{}: not a regular file", path.display()));
    }
    let mode = meta.permissions().mode() & 0o777;
    if mode & 0o077 != 0 {
        return Err(format!(
            "{}: readable by group or others (mode {mode:04o}); `chmod 600` it",
            path.display()
        ));
    }
    std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))
}

/// Checks a Zenoh endpoint of the form `tcp/HOST:PORT` (the transport this build carries);
/// returns the reason it is not one.
pub fn check_endpoint(endpoint: &str) -> Result<(), String> {
    let Some((proto, address)) = endpoint.split_once('/') else {
        return Err(format!(
            "`{endpoint}` is not a Zenoh endpoint; write tcp/HOST:PORT, e.g. tcp/192.168.1.20:7447"
        ));
    };
    if proto != "tcp" {
        return Err(format!(
            "`{endpoint}`: transport `{proto}` is not built in; use tcp/HOST:PORT"
        ));
    }
    let Some((host, port)) = address.rsplit_once(':') else {
        return Err(format!("`{endpoint}`: no port; write tcp/HOST:PORT"));
    };
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let host_ok = !host.is_empty()
        && host
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || ".-:_".contains(c));
    if !host_ok {
        return Err(format!(
            "`{endpoint}`: `{host}` is not a host name or address"
        ));
    }
    match port.parse::<u16>() {
        Ok(p) if p > 0 => Ok(()),
        _ => Err(format!("`{endpoint}`: port `{port}` is not within 1-65535")),
    }
}

impl LinkConfig {
    /// Whether `topic` crosses the link of a run with this section.
    pub fn carries(&self, topic: &str) -> bool {
        self.enabled && self.topics.iter().any(|t| t == topic)
    }

    pub(crate) fn validate(&self, v: &mut Validator) {
        for (key, list) in [
            ("link.listen", &self.listen),
            ("link.connect", &self.connect),
        ] {
            for endpoint in list {
                if let Err(reason) = check_endpoint(endpoint) {
                    v.check(false, key, || reason);
                }
            }
        }
        v.check(
            !self.enabled || !self.listen.is_empty() || !self.connect.is_empty(),
            "link.listen",
            || "the link is enabled but has no endpoint: give link.listen or link.connect".into(),
        );
        for (i, topic) in self.topics.iter().enumerate() {
            v.check(
                LINKABLE_TOPICS.contains(&topic.as_str()),
                "link.topics",
                || {
                    if topic == "camera/frame" {
                        "camera/frame cannot cross a link: frames stay on the camera's host (run \
                         the pose estimator there)"
                            .into()
                    } else {
                        format!(
                            "unknown topic `{topic}`; use some of {}",
                            LINKABLE_TOPICS.join(", ")
                        )
                    }
                },
            );
            v.check(!self.topics[..i].contains(topic), "link.topics", || {
                format!("`{topic}` is listed twice")
            });
        }
        for (key, file) in [
            ("link.credential_file", &self.credential_file),
            ("link.token_file", &self.token_file),
        ] {
            if let Some(f) = file {
                v.check(!f.as_os_str().is_empty(), key, || "is empty".into());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::check_endpoint;

    #[test]
    fn endpoints_are_tcp_host_port() {
        for ok in [
            "tcp/127.0.0.1:7447",
            "tcp/robot.local:1",
            "tcp/[::1]:7447",
            "tcp/0.0.0.0:65535",
        ] {
            assert_eq!(check_endpoint(ok), Ok(()), "{ok}");
        }
        for (bad, why) in [
            ("127.0.0.1:7447", "not a Zenoh endpoint"),
            ("udp/127.0.0.1:7447", "not built in"),
            ("tcp/127.0.0.1", "no port"),
            ("tcp/127.0.0.1:0", "1-65535"),
            ("tcp/127.0.0.1:70000", "1-65535"),
            ("tcp/:7447", "not a host"),
            ("tcp/a b:7447", "not a host"),
        ] {
            let e = check_endpoint(bad).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }
}
