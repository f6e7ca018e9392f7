//! Which files keepsight writes in a run or sweep directory and how (never half-written, a
//! reused directory cleaned by its manifest): [`keepsight_report::output`] and
//! [`keepsight_report::output_files`], re-exported here with the run's services.

pub use keepsight_report::output::*;
pub use keepsight_report::output_files::{RUN_FILES, SWEEP_FILES, log_file};

fn services() -> Vec<&'static str> {
    crate::run::services::ServiceKind::ALL
        .iter()
        .map(|k| k.name())
        .collect()
}

/// Every file keepsight writes in a run directory (outputs and logs).
pub fn run_dir_files() -> Vec<String> {
    keepsight_report::output_files::run_dir_files(&services())
}

/// Every name keepsight may have written in an output directory (a run's or a sweep's).
pub fn known_outputs() -> Vec<String> {
    keepsight_report::output_files::known_outputs(&services())
}
