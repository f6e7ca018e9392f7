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
pub fn parse(file: &str, text: &str, overrides: &[String]) -> Result<Config, ConfigError> {
    let mut table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| syntax_error(file, text, &e))?;
    for ov in overrides {
        apply_override(&mut table, ov)?;
    }
    let config: Config =
        serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let key = e.path().to_string();
            let origin = if overrides.iter().any(|o| o.starts_with(&key)) {
                "--set".to_owned()
            } else {
                file.to_owned()
            };
            ConfigError::new(origin, key, e.into_inner().to_string().replace('\n', " "))
        })?;
    config
        .validate()
        .map_err(|(key, reason)| ConfigError::new(file, key, reason))?;
    Ok(config)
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

/// Applies one `KEY=TOML_VALUE` override, e.g. `scenario.start={x=2.0,y=0.8,psi_deg=190}`.
pub fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), ConfigError> {
    let Some((key, value)) = assignment.split_once('=') else {
        return Err(ConfigError::new(
            "--set",
            assignment,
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
        return Err(ConfigError::new("--set", key, "not a dotted config key"));
    }
    let parsed: toml::Table =
        format!("v = {}", value.trim())
            .parse()
            .map_err(|e: toml::de::Error| {
                ConfigError::new(
                    "--set",
                    key,
                    format!(
                        "value `{}` is not a TOML value ({}); quote strings, e.g. {key}=\"text\"",
                        value.trim(),
                        e.message().trim()
                    ),
                )
            })?;
    let new_value = parsed.get("v").cloned().expect("parsed key v");
    let mut node = table;
    for (i, part) in parts.iter().enumerate() {
        if i + 1 == parts.len() {
            node.insert((*part).to_owned(), new_value);
            return Ok(());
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
    Ok(())
}
