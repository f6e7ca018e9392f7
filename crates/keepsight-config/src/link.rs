//! `[link]`: the run's link to other hosts (a second supervisor running the other half of
//! the pipeline, or a ground station watching), carried by Zenoh.

use crate::link_files::{read_credential_file, read_token_file};
use crate::supervisor::SupervisorConfig;
use crate::validate::Validator;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The topics that may cross a link. `camera/frame` stays on the camera's host: it has one
/// publisher slot (the link would need a second) and a frame is ~300 KB at 640x480.
pub const LINKABLE_TOPICS: [&str; 4] = [
    "vision/pose",
    "control/command",
    "plant/state",
    "control/status",
];

/// The service (a name of `supervisor.services`) that publishes a linkable `topic`.
pub fn publisher_of(topic: &str) -> Option<&'static str> {
    match topic {
        "vision/pose" => Some("pose-estimator"),
        "control/command" | "control/status" => Some("controller"),
        "plant/state" => Some("plant"),
        _ => None,
    }
}

/// Which way a linked topic crosses this host's link: out when its publisher runs here,
/// in when it runs on the other host of a split pipeline. Never both.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkDirection {
    /// This host publishes the topic; the link sends it and takes nothing in on it.
    Export,
    /// The other host publishes it; the link takes it in (from an authenticated peer).
    Import,
}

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
    /// A file holding `user:password`, the credential of the *pipeline* role: the other
    /// half of a split pipeline (and a ground station given it) presents it. Every Zenoh
    /// session to this host must then authenticate (Zenoh's user-password authentication)
    /// with it or with `ground_credential_file`. Required by a split pipeline. A regular file
    /// of the user running keepsight, mode 0600, one line.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub credential_file: Option<PathBuf>,
    /// A file holding `user:password` (another user name than `credential_file`'s), the
    /// credential of the *ground* role: a ground station that presents it reads the linked
    /// topics and the run's info, may ask the run to stop (`ground_may_stop`), and nothing
    /// it publishes is ever imported (Zenoh's access control drops it). Same file rules.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ground_credential_file: Option<PathBuf>,
    /// Whether a ground station of the ground role may stop the run (`keepsight stop
    /// --connect`). The pipeline role always may.
    pub ground_may_stop: bool,
    /// Accept a link that listens on a non-loopback address without any credential (anyone
    /// who reaches it reads the linked topics and the run's info; nothing it sends is
    /// imported, and it cannot stop the run). Without this key such a link is refused.
    pub allow_unauthenticated: bool,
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
            ground_credential_file: None,
            ground_may_stop: true,
            allow_unauthenticated: false,
            token_file: None,
        }
    }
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

/// The host of a `tcp/HOST:PORT` endpoint (without IPv6 brackets), if it has that form.
fn endpoint_host(endpoint: &str) -> Option<&str> {
    let (_, address) = endpoint.split_once('/')?;
    let (host, _) = address.rsplit_once(':')?;
    Some(host.trim_start_matches('[').trim_end_matches(']'))
}

/// Whether a `tcp/HOST:PORT` endpoint names a loopback address (`127.0.0.0/8`, `::1`,
/// `localhost`): only this machine can reach a link listening there. Any other host,
/// `0.0.0.0` and `[::]` (every interface) included, is reachable from the network.
pub fn is_loopback_endpoint(endpoint: &str) -> bool {
    endpoint_host(endpoint).is_some_and(|host| {
        host.eq_ignore_ascii_case("localhost")
            || host
                .parse::<std::net::IpAddr>()
                .is_ok_and(|a| a.is_loopback())
    })
}

impl LinkConfig {
    /// Whether `topic` crosses the link of a run with this section.
    pub fn carries(&self, topic: &str) -> bool {
        self.enabled && self.topics.iter().any(|t| t == topic)
    }

    /// Which way `topic` crosses this host's link, given the services this host runs:
    /// imported when its publisher runs on the other host, else exported; `None` when the
    /// link does not carry it. A host that runs the whole pipeline imports nothing.
    pub fn direction(&self, topic: &str, supervisor: &SupervisorConfig) -> Option<LinkDirection> {
        if !self.carries(topic) {
            return None;
        }
        let publisher = publisher_of(topic)?;
        Some(if supervisor.runs(publisher) {
            LinkDirection::Export
        } else {
            LinkDirection::Import
        })
    }

    /// The linked topics this host imports (see [`LinkConfig::direction`]).
    pub fn imports(&self, supervisor: &SupervisorConfig) -> Vec<String> {
        self.topics
            .iter()
            .filter(|t| self.direction(t, supervisor) == Some(LinkDirection::Import))
            .cloned()
            .collect()
    }

    /// Whether every Zenoh session to this host must authenticate (some credential is set).
    pub fn authenticated(&self) -> bool {
        self.credential_file.is_some() || self.ground_credential_file.is_some()
    }

    /// The endpoints of `link.listen` that the network can reach (not loopback).
    pub fn exposed_endpoints(&self) -> Vec<&str> {
        self.listen
            .iter()
            .map(String::as_str)
            .filter(|e| !is_loopback_endpoint(e))
            .collect()
    }

    /// What a run with this section must warn about at start and in `summary.json`: a link
    /// reachable from the network without a credential, accepted by
    /// `link.allow_unauthenticated`.
    pub fn warnings(&self) -> Vec<String> {
        let exposed = self.exposed_endpoints();
        if !self.enabled || self.authenticated() || exposed.is_empty() {
            return Vec::new();
        }
        vec![format!(
            "link.allow_unauthenticated = true: the link listens on {} without a credential: \
             anyone who reaches it reads every linked topic and the run's info (nothing it \
             sends is imported, and it cannot stop the run)",
            exposed.join(", ")
        )]
    }

    /// Reads every file the section names exactly as the link and the supervisor read them
    /// at start (owner, mode, content; two credentials need two user names); returns (key,
    /// reason) for the first that is unusable. `keepsight check` and `run` call it.
    pub fn check_files(&self) -> Result<(), (String, String)> {
        fn fail(key: &'static str) -> impl Fn(String) -> (String, String) {
            move |reason| (key.to_owned(), reason)
        }
        if let Some(f) = &self.token_file {
            read_token_file(f).map_err(fail("link.token_file"))?;
        }
        if !self.enabled {
            return Ok(());
        }
        let pipeline = self
            .credential_file
            .as_deref()
            .map(read_credential_file)
            .transpose()
            .map_err(fail("link.credential_file"))?;
        let ground = self
            .ground_credential_file
            .as_deref()
            .map(read_credential_file)
            .transpose()
            .map_err(fail("link.ground_credential_file"))?;
        if let (Some(p), Some(g)) = (&pipeline, &ground)
            && p.user == g.user
        {
            return Err(fail("link.ground_credential_file")(format!(
                "names the user `{}` as link.credential_file does: the roles are told apart by \
                 the user name, so give the ground station a user of its own",
                g.user
            )));
        }
        Ok(())
    }

    pub(crate) fn validate(&self, v: &mut Validator) {
        self.validate_endpoints(v);
        self.validate_topics(v);
        self.validate_authentication(v);
    }

    fn validate_endpoints(&self, v: &mut Validator) {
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
    }

    fn validate_topics(&self, v: &mut Validator) {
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
    }

    /// A link the network can reach needs a credential unless explicitly accepted.
    fn validate_authentication(&self, v: &mut Validator) {
        for (key, file) in [
            ("link.credential_file", &self.credential_file),
            ("link.ground_credential_file", &self.ground_credential_file),
            ("link.token_file", &self.token_file),
        ] {
            if let Some(f) = file {
                v.check(!f.as_os_str().is_empty(), key, || "is empty".into());
            }
        }
        if !self.enabled {
            return;
        }
        let exposed = self.exposed_endpoints();
        v.check(
            self.authenticated() || exposed.is_empty() || self.allow_unauthenticated,
            "link.listen",
            || {
                format!(
                    "{} is reachable from the network and the link has no credential: set \
                     link.credential_file (and link.ground_credential_file for ground stations), \
                     listen on a loopback address, or accept an open link with \
                     link.allow_unauthenticated = true",
                    exposed.join(", ")
                )
            },
        );
        v.check(
            !(self.allow_unauthenticated && self.authenticated()),
            "link.allow_unauthenticated",
            || {
                "the link has a credential, so every session authenticates and this key means \
                 nothing: remove it (or the credential)"
                    .into()
            },
        );
    }
}

#[cfg(test)]
mod tests {
    use super::{check_endpoint, is_loopback_endpoint};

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

    #[test]
    fn only_loopback_endpoints_are_private_to_this_machine() {
        for private in [
            "tcp/127.0.0.1:7447",
            "tcp/127.1.2.3:1",
            "tcp/[::1]:7447",
            "tcp/localhost:9",
        ] {
            assert!(is_loopback_endpoint(private), "{private}");
        }
        for exposed in [
            "tcp/0.0.0.0:7447",
            "tcp/[::]:7447",
            "tcp/192.168.1.20:7447",
            "tcp/robot.local:7447",
        ] {
            assert!(!is_loopback_endpoint(exposed), "{exposed}");
        }
    }
}
