//! The Zenoh session configuration of a link, from `[link]` (pure: no network).
//!
//! - Discovery is by the configured endpoints only: multicast scouting and gossip are off, so
//!   two runs on one network (or two tests on one machine) never join each other by accident.
//! - With a credential every session to this host authenticates (Zenoh's user-password
//!   authentication), and Zenoh's access control sorts the peers into roles by their user
//!   name ([`Access`], docs/security.md "Network").
//! - What a peer can make this host hold is bounded: sessions, pending links, message size.

use keepsight_config::{LinkMode, UserPassword, read_credential_file};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// Unicast sessions a link accepts at once (peers and ground stations).
pub const MAX_SESSIONS: usize = 32;
/// Links that may wait in Zenoh's handshake at once.
pub const MAX_PENDING_LINKS: usize = 8;
/// Largest message a peer may send, bytes (a linked frame is under 1 KiB, an offer set a
/// few KiB; Zenoh's default is 1 GiB of reassembly buffer per link).
pub const MAX_MESSAGE_BYTES: usize = 1 << 20;

/// A user-password credential read from a file of one `user:password` line.
#[derive(Clone, PartialEq, Eq)]
pub struct Credential {
    /// The file it came from.
    pub file: PathBuf,
    /// The user name and password.
    pub secret: UserPassword,
}

impl std::fmt::Debug for Credential {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never print the password.
        write!(
            f,
            "Credential({}, user {})",
            self.file.display(),
            self.secret.user
        )
    }
}

impl Credential {
    /// Reads `path` with the checks `keepsight check` applies (owner, mode 0600, one line).
    pub fn read(path: &Path) -> Result<Credential, String> {
        Ok(Credential {
            file: path.to_owned(),
            secret: read_credential_file(path)?,
        })
    }

    /// The user name (the role Zenoh's access control sees).
    pub fn user(&self) -> &str {
        &self.secret.user
    }
}

/// The text of a Zenoh user-password dictionary accepting `credentials`.
pub fn dictionary_text(credentials: &[&Credential]) -> String {
    credentials
        .iter()
        .map(|c| format!("{}:{}\n", c.secret.user, c.secret.password))
        .collect()
}

/// What peers may do on a run member's session (Zenoh's access control; the pipeline role
/// may do everything the carrier's own checks let through).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Access {
    /// Whether sessions authenticate; without, every peer is in the unauthenticated role.
    pub authenticated: bool,
    /// The ground role's user name (`link.ground_credential_file`).
    pub ground_user: Option<String>,
    /// Whether the ground role may send the stop request.
    pub ground_may_stop: bool,
    /// The topics this host imports: no role but the pipeline may put on them.
    pub imports: Vec<String>,
}

/// The Zenoh key expressions of a topic's data channels (see `carrier::channel_key`).
pub fn data_keys(topic: &str) -> String {
    format!("keepsight/link/data/{topic}/**")
}

fn deny(id: &str, messages: &[&str], key_exprs: &[String]) -> Value {
    json!({
        "id": id,
        "messages": messages,
        "flows": ["ingress"],
        "permission": "deny",
        "key_exprs": key_exprs,
    })
}

impl Access {
    /// The roles that are not the pipeline's: the ground role (by user name), or, on a link
    /// without credentials, everybody. Each with the ids of the rules that bind it.
    fn restricted_subjects(&self) -> Vec<(Value, Vec<&'static str>)> {
        // Whoever is not the pipeline never takes part in discovery, never answers a query,
        // never puts on a topic this host takes in.
        let mut read_only = vec!["no-offers", "no-peer-tokens", "no-queryables"];
        if !self.imports.is_empty() {
            read_only.push("no-imported-topics");
        }
        if !self.authenticated {
            read_only.push("no-stop");
            return vec![(json!({ "id": "unauthenticated" }), read_only)];
        }
        let Some(user) = &self.ground_user else {
            return Vec::new();
        };
        if !self.ground_may_stop {
            read_only.push("no-stop");
        }
        vec![(json!({ "id": "ground", "usernames": [user] }), read_only)]
    }

    /// Zenoh's `access_control` section: default allow, deny rules on the ingress of the
    /// restricted roles. Deny rules match keys they include, so a stop denied on
    /// `keepsight/run/*/stop` leaves a wildcard query (`keepsight/**`) to the queryable's own
    /// by-name check (`control.rs`), which answers nothing to it.
    pub fn to_json(&self) -> Value {
        let subjects = self.restricted_subjects();
        if subjects.is_empty() {
            return json!({ "enabled": false });
        }
        let imported: Vec<String> = self.imports.iter().map(|t| data_keys(t)).collect();
        let rules = vec![
            deny(
                "no-offers",
                &["put", "delete"],
                &["keepsight/link/offers/**".into()],
            ),
            deny(
                "no-peer-tokens",
                &["liveliness_token"],
                &["keepsight/**".into()],
            ),
            deny("no-queryables", &["declare_queryable"], &["**".into()]),
            deny("no-imported-topics", &["put", "delete"], &imported),
            deny("no-stop", &["query"], &["keepsight/run/*/stop".into()]),
        ];
        let used: Vec<&str> = subjects.iter().flat_map(|(_, r)| r.clone()).collect();
        let rules: Vec<Value> = rules
            .into_iter()
            .filter(|r| used.contains(&r["id"].as_str().unwrap_or("")))
            .collect();
        let policies: Vec<Value> = subjects
            .iter()
            .map(|(s, r)| json!({ "rules": r, "subjects": [s["id"]] }))
            .collect();
        json!({
            "enabled": true,
            "default_permission": "allow",
            "rules": rules,
            "subjects": subjects.into_iter().map(|(s, _)| s).collect::<Vec<_>>(),
            "policies": policies,
        })
    }
}

/// What a link's session needs to know.
#[derive(Debug, Clone)]
pub struct SessionPlan {
    /// Peer, client or router.
    pub mode: LinkMode,
    /// Endpoints to listen on.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// The credential this session presents when it connects to a peer.
    pub credential: Option<Credential>,
    /// Zenoh's dictionary of accepted `user:password` lines; sessions to this host must
    /// authenticate with one of them (none: no authentication).
    pub dictionary: Option<PathBuf>,
    /// What peers may do here (a ground station's own session has none).
    pub access: Option<Access>,
}

/// Longest wait between two attempts to reach a `connect` endpoint that is down, ms: a link
/// that dropped comes back within about this long of its peer being reachable again.
pub const RECONNECT_MAX_MS: u64 = 1_000;

impl SessionPlan {
    fn transport_json(&self) -> Value {
        let mut transport = json!({
            "unicast": { "max_sessions": MAX_SESSIONS, "accept_pending": MAX_PENDING_LINKS },
            "link": { "rx": { "max_message_size": MAX_MESSAGE_BYTES } },
        });
        let mut usrpwd = serde_json::Map::new();
        if let Some(c) = &self.credential {
            usrpwd.insert("user".into(), c.secret.user.clone().into());
            usrpwd.insert("password".into(), c.secret.password.clone().into());
        }
        if let Some(d) = &self.dictionary {
            usrpwd.insert("dictionary_file".into(), d.display().to_string().into());
        }
        if !usrpwd.is_empty() {
            transport["auth"] = json!({ "usrpwd": usrpwd });
        }
        transport
    }

    /// The Zenoh configuration as JSON.
    pub fn to_json(&self) -> Value {
        let mut config = json!({
            "mode": self.mode.zenoh_name(),
            "listen": { "endpoints": self.listen },
            "connect": {
                "endpoints": self.connect,
                // Keep trying: the other host may start later, or come back after a drop.
                "timeout_ms": -1,
                "exit_on_failure": false,
                "retry": { "period_init_ms": 200, "period_max_ms": RECONNECT_MAX_MS, "period_increase_factor": 2.0 },
            },
            "scouting": {
                "multicast": { "enabled": false },
                "gossip": { "enabled": false },
            },
            "transport": self.transport_json(),
        });
        if let Some(access) = &self.access {
            config["access_control"] = access.to_json();
        }
        config
    }

    /// The Zenoh configuration.
    pub fn to_zenoh(&self) -> Result<zenoh::Config, String> {
        zenoh::Config::from_json5(&self.to_json().to_string()).map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn credential(user: &str) -> Credential {
        Credential {
            file: PathBuf::from(format!("/etc/keepsight/{user}")),
            secret: UserPassword {
                user: user.into(),
                password: "s3cret".into(),
            },
        }
    }

    fn plan(credential: Option<Credential>, access: Option<Access>) -> SessionPlan {
        SessionPlan {
            mode: LinkMode::Peer,
            listen: vec!["tcp/127.0.0.1:17447".into()],
            connect: vec!["tcp/127.0.0.1:17448".into()],
            dictionary: credential.as_ref().map(|c| c.file.clone()),
            credential,
            access,
        }
    }

    fn rules_of(json: &Value, subject: &str) -> Vec<String> {
        json["access_control"]["policies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| p["subjects"][0] == subject)
            .flat_map(|p| p["rules"].as_array().unwrap().clone())
            .map(|r| r.as_str().unwrap().to_owned())
            .collect()
    }

    #[test]
    fn the_plan_is_a_bounded_zenoh_config_without_scouting() {
        let json = plan(None, None).to_json();
        assert_eq!(json["scouting"]["multicast"]["enabled"], false);
        assert_eq!(json["listen"]["endpoints"][0], "tcp/127.0.0.1:17447");
        assert!(json["transport"].get("auth").is_none());
        assert_eq!(
            json["transport"]["link"]["rx"]["max_message_size"],
            MAX_MESSAGE_BYTES
        );
        plan(None, None).to_zenoh().expect("zenoh accepts it");
    }

    #[test]
    fn an_open_link_gives_everybody_the_read_only_role() {
        let access = Access {
            authenticated: false,
            ground_user: None,
            ground_may_stop: true,
            imports: Vec::new(),
        };
        let p = plan(None, Some(access));
        let json = p.to_json();
        assert_eq!(
            json["access_control"]["subjects"][0]["id"],
            "unauthenticated"
        );
        assert!(
            json["access_control"]["subjects"][0]
                .get("usernames")
                .is_none()
        );
        let rules = rules_of(&json, "unauthenticated");
        for r in ["no-offers", "no-peer-tokens", "no-queryables", "no-stop"] {
            assert!(rules.contains(&r.to_owned()), "{rules:?}");
        }
        p.to_zenoh().expect("zenoh accepts the access control");
    }

    #[test]
    fn the_ground_role_is_read_only_and_never_puts_on_an_import() {
        let access = Access {
            authenticated: true,
            ground_user: Some("ground".into()),
            ground_may_stop: false,
            imports: vec!["vision/pose".into()],
        };
        let p = plan(Some(credential("pipeline")), Some(access.clone()));
        let json = p.to_json();
        assert_eq!(json["transport"]["auth"]["usrpwd"]["user"], "pipeline");
        assert_eq!(
            json["access_control"]["subjects"][0]["usernames"][0],
            "ground"
        );
        let rules = rules_of(&json, "ground");
        assert!(
            rules.contains(&"no-imported-topics".to_owned()),
            "{rules:?}"
        );
        assert!(rules.contains(&"no-stop".to_owned()), "{rules:?}");
        let imported = json["access_control"]["rules"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["id"] == "no-imported-topics")
            .unwrap()
            .clone();
        assert_eq!(
            imported["key_exprs"][0],
            "keepsight/link/data/vision/pose/**"
        );
        p.to_zenoh().expect("zenoh accepts the access control");
        let may_stop = Access {
            ground_may_stop: true,
            ..access
        };
        let json = plan(Some(credential("pipeline")), Some(may_stop)).to_json();
        assert!(!rules_of(&json, "ground").contains(&"no-stop".to_owned()));
    }

    #[test]
    fn a_link_with_only_the_pipeline_credential_restricts_nobody() {
        let access = Access {
            authenticated: true,
            ground_user: None,
            ground_may_stop: true,
            imports: Vec::new(),
        };
        let json = plan(Some(credential("pipeline")), Some(access)).to_json();
        assert_eq!(json["access_control"]["enabled"], false);
        assert_eq!(
            dictionary_text(&[&credential("a"), &credential("b")]),
            "a:s3cret\nb:s3cret\n"
        );
    }
}
