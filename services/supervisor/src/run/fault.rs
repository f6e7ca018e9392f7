//! `--fault SERVICE@SECONDS`: kill a service with SIGKILL at a scenario time.

use crate::run::services::ServiceKind;
use keepsight_config::ConfigError;

/// One fault to inject.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultSpec {
    /// The service to kill.
    pub service: ServiceKind,
    /// Scenario time of the kill, seconds.
    pub at_s: f64,
}

/// Parses `SERVICE@SECONDS`, e.g. `controller@5` or `pose-estimator@2.5`.
pub fn parse_fault(text: &str) -> Result<FaultSpec, ConfigError> {
    let bad = |reason: String| ConfigError::new("--fault", text, reason);
    let Some((name, at)) = text.split_once('@') else {
        return Err(bad("expected SERVICE@SECONDS, e.g. controller@5".into()));
    };
    let service = ServiceKind::from_name(name.trim()).ok_or_else(|| {
        bad(format!(
            "unknown service `{}`; one of {}",
            name.trim(),
            ServiceKind::ALL.map(|s| s.name()).join(", ")
        ))
    })?;
    let at_s: f64 = at
        .trim()
        .parse()
        .map_err(|_| bad(format!("`{}` is not a number of seconds", at.trim())))?;
    if !at_s.is_finite() || at_s < 0.0 {
        return Err(bad(format!("time must be >= 0 seconds, got {at_s}")));
    }
    Ok(FaultSpec { service, at_s })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_service_and_time() {
        let f = parse_fault("controller@5").unwrap();
        assert_eq!(f.service, ServiceKind::Controller);
        assert_eq!(f.at_s, 5.0);
        assert_eq!(parse_fault("pose-estimator@2.5").unwrap().at_s, 2.5);
    }

    #[test]
    fn rejects_bad_specs_with_the_reason() {
        for (spec, needle) in [
            ("controller", "SERVICE@SECONDS"),
            ("motor@5", "unknown service"),
            ("camera@soon", "not a number"),
            ("camera@-1", ">= 0"),
        ] {
            let e = parse_fault(spec).unwrap_err();
            assert_eq!(e.file, "--fault");
            assert!(e.reason.contains(needle), "{spec}: {e}");
        }
    }
}
