//! The Zenoh session configuration of a link, from `[link]` (pure: no network).
//!
//! Discovery is by the configured endpoints only: multicast scouting and gossip are off, so
//! two runs on one network (or two tests on one machine) never join each other by accident.

use keepsight_config::{LinkMode, read_secret_file};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// A user-password credential (Zenoh's `usrpwd` authentication), read from a file of one
/// `user:password` line.
#[derive(Clone, PartialEq, Eq)]
pub struct Credential {
    /// The file it came from (also Zenoh's dictionary of accepted peers).
    pub file: PathBuf,
    /// The user name.
    pub user: String,
    /// The password.
    pub password: String,
}

impl std::fmt::Debug for Credential {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never print the password.
        write!(f, "Credential({}, user {})", self.file.display(), self.user)
    }
}

impl Credential {
    /// Reads `path`: one line `user:password`, both non-empty.
    pub fn read(path: &Path) -> Result<Credential, String> {
        let text = read_secret_file(path)?;
        let line = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
        match line.trim().split_once(':') {
            Some((user, password)) if !user.is_empty() && !password.is_empty() => Ok(Credential {
                file: path.to_owned(),
                user: user.to_owned(),
                password: password.to_owned(),
            }),
            _ => Err(format!(
                "{}: expected one line `user:password`",
                path.display()
            )),
        }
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
    /// The credential every session must present and check, if any.
    pub credential: Option<Credential>,
}

/// Longest wait between two attempts to reach a `connect` endpoint that is down, ms: a link
/// that dropped comes back within about this long of its peer being reachable again.
pub const RECONNECT_MAX_MS: u64 = 1_000;

impl SessionPlan {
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
        });
        if let Some(c) = &self.credential {
            config["transport"] = json!({
                "auth": { "usrpwd": {
                    "user": c.user,
                    "password": c.password,
                    "dictionary_file": c.file.display().to_string(),
                } }
            });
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
    use std::os::unix::fs::PermissionsExt;

    fn plan(credential: Option<Credential>) -> SessionPlan {
        SessionPlan {
            mode: LinkMode::Peer,
            listen: vec!["tcp/127.0.0.1:17447".into()],
            connect: vec!["tcp/127.0.0.1:17448".into()],
            credential,
        }
    }

    #[test]
    fn the_plan_is_a_zenoh_config_without_scouting() {
        let json = plan(None).to_json();
        assert_eq!(json["scouting"]["multicast"]["enabled"], false);
        assert_eq!(json["listen"]["endpoints"][0], "tcp/127.0.0.1:17447");
        assert!(json.get("transport").is_none());
        plan(None).to_zenoh().expect("zenoh accepts it");
    }

    #[test]
    fn a_credential_file_must_be_private_and_well_formed() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cred");
        std::fs::write(&path, "robot:s3cret\n").unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
        let e = Credential::read(&path).unwrap_err();
        assert!(
            e.contains("readable by group or others") && e.contains("0644"),
            "{e}"
        );
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
        let c = Credential::read(&path).unwrap();
        assert_eq!((c.user.as_str(), c.password.as_str()), ("robot", "s3cret"));
        assert!(
            !format!("{c:?}").contains("s3cret"),
            "the password is never printed"
        );
        let json = plan(Some(c)).to_json();
        assert_eq!(json["transport"]["auth"]["usrpwd"]["user"], "robot");
        std::fs::write(&path, "no-colon\n").unwrap();
        assert!(
            Credential::read(&path)
                .unwrap_err()
                .contains("user:password")
        );
        std::fs::write(&path, ":pw\n").unwrap();
        assert!(Credential::read(&path).is_err());
        assert!(Credential::read(&dir.path().join("missing")).is_err());
    }
}
