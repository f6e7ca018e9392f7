//! Who may publish in a run: the run token (a per-run secret the supervisor hands to its
//! children), the incarnation of each publishing process, and the check every subscriber
//! applies to every sample. See `docs/security.md ("Who may publish")` for what this does and does not protect.

use crate::error::IpcError;
use keepsight_msgs::SampleOrigin;
use std::io::Read;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Environment variable carrying the run token (32 hex digits) from the supervisor to its
/// children.
pub const RUN_TOKEN_ENV: &str = "KEEPSIGHT_RUN_TOKEN";
/// Environment variable carrying a service process's incarnation (0 for its first start in
/// the run, +1 per restart).
pub const INCARNATION_ENV: &str = "KEEPSIGHT_INCARNATION";

/// A run's secret: 128 random bits. Samples stamped with another token are dropped.
#[derive(Clone, Copy, PartialEq, Eq, Default)]
pub struct RunToken([u64; 2]);

impl std::fmt::Debug for RunToken {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never print the secret itself.
        f.write_str(if self.is_none() {
            "RunToken(none)"
        } else {
            "RunToken(..)"
        })
    }
}

impl RunToken {
    /// The token of processes outside a supervised run (no secret).
    pub const NONE: RunToken = RunToken([0, 0]);

    /// A fresh token from the operating system's random number generator (`/dev/urandom`).
    pub fn generate() -> std::io::Result<RunToken> {
        let mut bytes = [0u8; 16];
        std::fs::File::open("/dev/urandom")?.read_exact(&mut bytes)?;
        let word = |b: &[u8]| u64::from_le_bytes(b.try_into().expect("8 bytes"));
        let token = RunToken([word(&bytes[..8]), word(&bytes[8..])]);
        if token.is_none() {
            // 2^-128: the OS RNG returned zeros, which is the "no token" value.
            return Err(std::io::Error::other(
                "/dev/urandom returned all zero bytes",
            ));
        }
        Ok(token)
    }

    /// Whether this is [`RunToken::NONE`].
    pub fn is_none(&self) -> bool {
        self.0 == [0, 0]
    }

    /// The 32-hex-digit form passed in [`RUN_TOKEN_ENV`].
    pub fn to_hex(&self) -> String {
        format!("{:016x}{:016x}", self.0[0], self.0[1])
    }

    /// Parses the 32-hex-digit form.
    pub fn from_hex(text: &str) -> Result<RunToken, IpcError> {
        let bad = || IpcError::BadCredentials {
            variable: RUN_TOKEN_ENV,
            reason: "expected 32 hexadecimal digits".into(),
        };
        if text.len() != 32 || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(bad());
        }
        let word = |s: &str| u64::from_str_radix(s, 16).map_err(|_| bad());
        Ok(RunToken([word(&text[..16])?, word(&text[16..])?]))
    }

    /// The words stamped into [`SampleOrigin::run_token`].
    pub fn words(&self) -> [u64; 2] {
        self.0
    }
}

/// What a process stamps into every sample it publishes and expects on every sample it
/// receives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Credentials {
    /// The run's token.
    pub token: RunToken,
    /// This process's incarnation within its service.
    pub incarnation: u32,
}

impl Credentials {
    /// The credentials the supervisor passed in [`RUN_TOKEN_ENV`] and [`INCARNATION_ENV`];
    /// without them, [`RunToken::NONE`] and incarnation 0 (a process outside a supervised run
    /// then talks only to other such processes).
    pub fn from_env() -> Result<Credentials, IpcError> {
        let token = match std::env::var(RUN_TOKEN_ENV) {
            Ok(hex) => RunToken::from_hex(hex.trim())?,
            Err(std::env::VarError::NotPresent) => RunToken::NONE,
            Err(std::env::VarError::NotUnicode(_)) => {
                return Err(IpcError::BadCredentials {
                    variable: RUN_TOKEN_ENV,
                    reason: "not valid UTF-8".into(),
                });
            }
        };
        let incarnation = match std::env::var(INCARNATION_ENV) {
            Ok(n) => n.trim().parse().map_err(|_| IpcError::BadCredentials {
                variable: INCARNATION_ENV,
                reason: format!("`{n}` is not a count from 0 to {}", u32::MAX),
            })?,
            Err(_) => 0,
        };
        Ok(Credentials { token, incarnation })
    }

    /// The header this process stamps into each sample it publishes.
    pub fn origin(&self) -> SampleOrigin {
        SampleOrigin {
            run_token: self.token.words(),
            incarnation: self.incarnation,
            pid: std::process::id(),
        }
    }
}

/// A subscriber's admission check: admits samples carrying the run's token, counts the
/// others and warns once per topic. A subscriber without a token (an observer outside the
/// run) admits every sample.
#[derive(Debug)]
pub(crate) struct Admission {
    expected: [u64; 2],
    rejected: AtomicU64,
    warned: AtomicBool,
}

impl Admission {
    pub(crate) fn new(token: RunToken) -> Self {
        Admission {
            expected: token.words(),
            rejected: AtomicU64::new(0),
            warned: AtomicBool::new(false),
        }
    }

    /// Whether a sample with header `origin` may be handed to the service; counts (and on
    /// the first one, logs) samples that may not.
    pub(crate) fn admit(&self, topic: &str, origin: &SampleOrigin) -> bool {
        // A process started without a run token is an observer outside the run (a user's
        // node, a monitoring tool): it reads everything, and what it publishes carries no
        // token, so the run's own services drop it.
        if self.expected == RunToken::NONE.words() || admits(self.expected, origin) {
            return true;
        }
        self.rejected.fetch_add(1, Ordering::Relaxed);
        if !self.warned.swap(true, Ordering::Relaxed) {
            tracing::warn!(
                topic,
                publisher_pid = origin.pid,
                "dropping samples that do not carry this run's token (a process outside the run \
                 is publishing here); further ones are counted, not logged"
            );
        }
        false
    }

    pub(crate) fn rejected(&self) -> u64 {
        self.rejected.load(Ordering::Relaxed)
    }
}

/// The admission rule: the sample's token equals the subscriber's.
pub fn admits(expected: [u64; 2], origin: &SampleOrigin) -> bool {
    origin.run_token == expected
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_observer_without_a_token_reads_everything_and_a_run_service_only_its_run() {
        let run = RunToken::generate().unwrap();
        let stray = SampleOrigin::default();
        let ours = SampleOrigin {
            run_token: run.words(),
            ..SampleOrigin::default()
        };
        let observer = Admission::new(RunToken::NONE);
        assert!(observer.admit("t", &stray) && observer.admit("t", &ours));
        let service = Admission::new(run);
        assert!(service.admit("t", &ours));
        assert!(!service.admit("t", &stray));
        assert_eq!(service.rejected(), 1);
    }

    #[test]
    fn tokens_round_trip_and_differ() {
        let a = RunToken::generate().unwrap();
        let b = RunToken::generate().unwrap();
        assert_ne!(a, b);
        assert!(!a.is_none());
        assert_eq!(RunToken::from_hex(&a.to_hex()).unwrap(), a);
        assert!(RunToken::from_hex("xyz").is_err());
        assert!(RunToken::from_hex(&"g".repeat(32)).is_err());
        assert!(!format!("{a:?}").contains(&a.to_hex()[..8]));
    }

    #[test]
    fn admission_drops_and_counts_foreign_samples() {
        let run = RunToken::generate().unwrap();
        let ours = Credentials {
            token: run,
            incarnation: 3,
        };
        let gate = Admission::new(run);
        assert!(gate.admit("t", &ours.origin()));
        let stray = Credentials::default().origin();
        assert!(!gate.admit("t", &stray));
        let guessed = SampleOrigin {
            run_token: [run.words()[0], 0],
            ..ours.origin()
        };
        assert!(!gate.admit("t", &guessed));
        assert_eq!(gate.rejected(), 2);
    }
}
