//! `keepsight ls`: the runs under the IPC base directory, as a table or as JSON.

use crate::discover::RunEntry;
use serde_json::{Value, json};

/// `{"runs": [...]}`: every run's info with its `live` flag.
pub fn to_json(runs: &[RunEntry]) -> Value {
    let runs: Vec<Value> = runs
        .iter()
        .map(|r| {
            let mut v = serde_json::to_value(&r.info).expect("plain data");
            v["live"] = r.live.into();
            v
        })
        .collect();
    json!({ "runs": runs })
}

/// `YYYY-MM-DD HH:MM:SS` (UTC) of a Unix time in ms.
pub fn utc_time(unix_ms: u64) -> String {
    let secs = unix_ms / 1000;
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (proleptic Gregorian calendar).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// The table: one line per run, then one per service.
pub fn to_text(runs: &[RunEntry]) -> String {
    if runs.is_empty() {
        return "no keepsight runs\n".into();
    }
    let mut out = format!(
        "{:<20} {:<24} {:<9} {:<20} {:>10}  STATE\n",
        "RUN", "SCENARIO", "TIMING", "STARTED (UTC)", "SUPERVISOR"
    );
    for r in runs {
        let i = &r.info;
        out += &format!(
            "{:<20} {:<24} {:<9} {:<20} {:>10}  {}\n",
            i.run_id,
            i.scenario,
            i.timing,
            utc_time(i.started_unix_ms),
            i.supervisor_pid,
            if r.live { "live" } else { "dead" }
        );
        for s in &i.services {
            out += &format!(
                "  {:<16} pid {:>8}  {:<10} restarts {}\n",
                s.name,
                s.pid.map_or("-".into(), |p| p.to_string()),
                s.state,
                s.restarts
            );
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_times_are_civil_dates() {
        assert_eq!(utc_time(0), "1970-01-01 00:00:00");
        assert_eq!(utc_time(951_782_400_000), "2000-02-29 00:00:00");
        assert_eq!(utc_time(1_797_432_505_000), "2026-12-16 14:48:25");
    }
}
