//! What keepsight's command-line binaries share (`keepsight` and `keepsight-media`): output
//! macros that survive a closed stdout, the error type of a subcommand, turning its result
//! into the exit code, and handing a subcommand to a sibling binary.

use std::ffi::OsString;
use std::os::unix::process::CommandExt;
use std::process::ExitCode;

/// Like `println!`, but a closed stdout (`keepsight check ... | head -1`, `| true`) is not
/// an error: the line is dropped quietly instead of panicking, and the command goes on.
#[macro_export]
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout().lock(), $($arg)*);
    }};
}

/// Like `print!`, with a closed stdout ignored (see `outln!`).
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout().lock(), $($arg)*);
    }};
}

/// Like `eprintln!`, with a closed stderr ignored (see `outln!`).
#[macro_export]
macro_rules! errln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

/// How a subcommand failed: bad input (exit 2, one line `FILE: KEY: REASON`) or a failure
/// while running (exit 1).
#[derive(Debug)]
pub enum CliError {
    /// Bad config, arguments or input file; the line to print.
    BadInput(String),
    /// Anything else.
    Failed(anyhow::Error),
    /// Stopped by a signal: the line to print and the exit code (128 + the signal).
    Stopped(String, u8),
}

impl From<keepsight_config::ConfigError> for CliError {
    fn from(e: keepsight_config::ConfigError) -> Self {
        CliError::BadInput(e.to_string())
    }
}

impl From<anyhow::Error> for CliError {
    fn from(e: anyhow::Error) -> Self {
        CliError::Failed(e)
    }
}

/// A subcommand's result as the process's exit code, its error printed as one line.
pub fn finish(result: Result<ExitCode, CliError>) -> ExitCode {
    match result {
        Ok(code) => code,
        Err(CliError::BadInput(line)) => {
            errln!("{line}");
            ExitCode::from(2)
        }
        Err(CliError::Failed(e)) => {
            errln!("keepsight: {e:#}");
            ExitCode::from(1)
        }
        Err(CliError::Stopped(line, code)) => {
            errln!("keepsight: {line}");
            ExitCode::from(code)
        }
    }
}

/// Replaces this process with the sibling `binary` (next to `keepsight`, else on `PATH`),
/// program name `arg0`, arguments `args`; returns only when that fails.
pub fn exec_tool(binary: &str, arg0: &str, args: &[OsString]) -> CliError {
    let Some(program) = keepsight_runtime::locate_binary(binary) else {
        return CliError::Failed(anyhow::anyhow!(
            "cannot find {binary} next to keepsight or on PATH: {}",
            keepsight_runtime::build_hint()
        ));
    };
    let e = std::process::Command::new(&program)
        .arg0(arg0)
        .args(args)
        .exec();
    CliError::Failed(anyhow::anyhow!("cannot start {}: {e}", program.display()))
}
