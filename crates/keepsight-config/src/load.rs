//! Reading a config file, applying `--set KEY=TOML_VALUE` overrides and validating, with
//! errors that name the file, the key and the reason.

use crate::Config;
use std::path::Path;

/// A config problem: which file, which key, and why. Displayed as one line
/// `FILE: KEY: REASON`; binaries exit with code 2 on it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}: {key}: {reason}")]
pub struct ConfigError {
    /// The config file (or `--set` / `--fault` for command-line input).
    pub file: String,
    /// The dotted key, or `(file)` / `(syntax, line L column C)` when no key applies.
    pub key: String,
    /// What is wrong and, where possible, what is expected.
    pub reason: String,
}

impl ConfigError {
    /// A new error.
    pub fn new(file: impl Into<String>, key: impl Into<String>, reason: impl Into<String>) -> Self {
        ConfigError {
            file: file.into(),
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// Loads `path`, applies `overrides` (each `KEY=TOML_VALUE`), fills defaults and validates.
pub fn load(path: &Path, overrides: &[String]) -> Result<Config, ConfigError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| ConfigError::new(&file, "(file)", format!("cannot read: {e}")))?;
    parse(&file, &text, overrides)
}

/// Parses config text (named `file` in errors), applies overrides, fills defaults, validates.
/// A problem with a key that an override set is blamed on `--set`, not on the file.
pub fn parse(file: &str, text: &str, overrides: &[String]) -> Result<Config, ConfigError> {
    parse_then(file, text, overrides, |_| {})
}

/// Like [`load`], but `adjust` may change the config before it is validated (e.g. `sweep`
/// replaces `scenario.start`, which it does not use, by its own starts).
pub fn load_then(
    path: &Path,
    overrides: &[String],
    adjust: impl FnOnce(&mut Config),
) -> Result<Config, ConfigError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| ConfigError::new(&file, "(file)", format!("cannot read: {e}")))?;
    parse_then(&file, &text, overrides, adjust)
}

/// Like [`parse`], with `adjust` applied before validation.
pub fn parse_then(
    file: &str,
    text: &str,
    overrides: &[String],
    adjust: impl FnOnce(&mut Config),
) -> Result<Config, ConfigError> {
    let mut table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| syntax_error(file, text, &e))?;
    let mut set_keys = Vec::with_capacity(overrides.len());
    for ov in overrides {
        set_keys.push(apply_override(&mut table, ov)?);
    }
    let origin = |key: &str| {
        if set_keys.iter().any(|k| keys_overlap(k, key)) {
            "--set".to_owned()
        } else {
            file.to_owned()
        }
    };
    let mut config: Config = deserialize(&table).map_err(|(key, reason)| {
        let words = (!reason.contains("unknown variant"))
            .then(|| allowed_values(&table, &key))
            .flatten();
        let reason = match words {
            Some((value, allowed)) => {
                format!("`{value}` is not one of the allowed values {allowed}")
            }
            None => reason,
        };
        ConfigError::new(origin(&key), key, reason)
    })?;
    adjust(&mut config);
    config
        .validate()
        .map_err(|(key, reason)| ConfigError::new(origin(&key), key, reason))?;
    Ok(config)
}

fn deserialize(table: &toml::Table) -> Result<Config, (String, String)> {
    serde_path_to_error::deserialize(toml::Value::Table(table.clone())).map_err(|e| {
        let key = e.path().to_string();
        (key, e.into_inner().to_string().replace('\n', " "))
    })
}

/// Whether two dotted keys name the same value or one contains the other
/// (`scenario.goal` and `scenario.goal.psi_deg`; not `scenario.goal` and `scenario.goals`).
fn keys_overlap(a: &str, b: &str) -> bool {
    let within = |long: &str, short: &str| {
        long.strip_prefix(short)
            .is_some_and(|rest| rest.is_empty() || rest.starts_with('.') || rest.starts_with('['))
    };
    within(a, b) || within(b, a)
}

/// For a key whose value has the wrong type: if it takes one of a fixed set of words (an
/// enum), the value given and the allowed words (`"realtime", "lockstep"`), found by asking
/// the schema with a word it cannot know.
fn allowed_values(table: &toml::Table, key: &str) -> Option<(String, String)> {
    if key.contains('[') || key.is_empty() {
        return None;
    }
    let mut probe = table.clone();
    let parts: Vec<&str> = key.split('.').collect();
    let (last, parents) = parts.split_last()?;
    let mut node = &mut probe;
    for part in parents {
        node = node.get_mut(*part)?.as_table_mut()?;
    }
    let given = node.insert((*last).to_owned(), toml::Value::String("\u{1}".into()))?;
    let (probe_key, reason) = deserialize(&probe).err()?;
    if probe_key != key || !reason.contains("unknown variant") {
        return None;
    }
    let expected = reason.split_once("expected ")?.1;
    let expected = expected.split_once(" in `").map_or(expected, |(e, _)| e);
    let words: Vec<String> = expected
        .split('`')
        .skip(1)
        .step_by(2)
        .map(|w| format!("\"{w}\""))
        .collect();
    (!words.is_empty()).then(|| (given.to_string(), words.join(", ")))
}

fn syntax_error(file: &str, text: &str, e: &toml::de::Error) -> ConfigError {
    let key = match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            format!("(syntax, line {line} column {col})")
        }
        None => "(syntax)".to_owned(),
    };
    ConfigError::new(file, key, e.message().replace('\n', " "))
}

/// Applies one `KEY=TOML_VALUE` override, e.g. `scenario.start={x=2.0,y=0.8,psi_deg=190}`;
/// returns the key. The value must be exactly one TOML value (nothing after it, such as a
/// newline and another key).
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<String, ConfigError> {
    let Some((key, value)) = assignment.split_once('=') else {
        return Err(ConfigError::new(
            "--set",
            assignment.escape_debug().to_string(),
            "expected KEY=TOML_VALUE, e.g. controller.law=\"ideal\"",
        ));
    };
    let key = key.trim();
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| {
        p.is_empty()
            || !p
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    }) {
        return Err(ConfigError::new(
            "--set",
            key.escape_debug().to_string(),
            "not a dotted config key",
        ));
    }
    let value = value.trim();
    let not_a_value = |why: String| {
        ConfigError::new(
            "--set",
            key,
            format!(
                "value `{}` is not a TOML value ({why}); quote strings, e.g. {key}=\"text\"",
                value.escape_debug()
            ),
        )
    };
    let parsed: toml::Table = format!("v = {value}")
        .parse()
        .map_err(|e: toml::de::Error| not_a_value(e.message().trim().replace('\n', " ")))?;
    if parsed.len() != 1 {
        return Err(not_a_value(
            "more follows the value, e.g. a newline and another key; pass one --set per key".into(),
        ));
    }
    let new_value = parsed.get("v").cloned().expect("parsed key v");
    let mut node = table;
    for (i, part) in parts.iter().enumerate() {
        if i + 1 == parts.len() {
            node.insert((*part).to_owned(), new_value);
            return Ok(key.to_owned());
        }
        let entry = node
            .entry((*part).to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        node = entry.as_table_mut().ok_or_else(|| {
            ConfigError::new(
                "--set",
                key,
                format!("`{}` is not a table", parts[..=i].join(".")),
            )
        })?;
    }
    Ok(key.to_owned())
}

#[cfg(test)]
mod tests {
    use super::keys_overlap;

    #[test]
    fn keys_overlap_on_whole_path_segments_only() {
        assert!(keys_overlap("scenario.goal", "scenario.goal.psi_deg"));
        assert!(keys_overlap("scenario.goal.psi_deg", "scenario.goal"));
        assert!(keys_overlap("camera.distortion", "camera.distortion[2]"));
        assert!(keys_overlap("scenario.seed", "scenario.seed"));
        assert!(!keys_overlap(
            "scenario.time_limit_s_x",
            "scenario.time_limit_s"
        ));
        assert!(!keys_overlap("scenario.goal", "scenario.start"));
    }
}
