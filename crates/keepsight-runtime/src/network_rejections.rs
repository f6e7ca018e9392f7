//! Samples the link rejected from the network, per topic and per peer: the link service
//! leaves its counts in the run namespace (one file per incarnation, rewritten as they grow,
//! so a killed link's counts survive it), the supervisor adds them up into `summary.json`'s
//! `network_samples_rejected`.

use keepsight_ipc::RunNamespace;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// topic -> peer -> samples rejected.
pub type NetworkRejections = BTreeMap<String, BTreeMap<String, u64>>;

/// Directory in the namespace root where link incarnations leave their counts.
pub fn rejections_dir(ns: &RunNamespace) -> PathBuf {
    ns.root().join("network-rejections")
}

/// Writes this process's counts as `<pid>.json`, through a temporary file renamed into
/// place (a reader never sees half a file).
pub fn write_rejections(ns: &RunNamespace, counts: &NetworkRejections) -> std::io::Result<()> {
    write_into(&rejections_dir(ns), std::process::id(), counts)
}

fn write_into(dir: &Path, pid: u32, counts: &NetworkRejections) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let file = dir.join(format!("{pid}.json"));
    let tmp = dir.join(format!(".{pid}.json.tmp"));
    let json = serde_json::to_vec(counts).map_err(std::io::Error::other)?;
    std::fs::write(&tmp, json)?;
    std::fs::rename(&tmp, &file)
}

/// Every incarnation's counts in `ns`, added up (empty when nothing was rejected).
pub fn read_rejections(ns: &RunNamespace) -> NetworkRejections {
    read_from(&rejections_dir(ns))
}

fn read_from(dir: &Path) -> NetworkRejections {
    let mut total = NetworkRejections::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return total;
    };
    for entry in entries.flatten() {
        let is_report = entry
            .file_name()
            .to_str()
            .is_some_and(|n| n.ends_with(".json") && !n.starts_with('.'));
        let counts = is_report
            .then(|| std::fs::read(entry.path()).ok())
            .flatten()
            .and_then(|bytes| serde_json::from_slice::<NetworkRejections>(&bytes).ok());
        for (topic, peers) in counts.into_iter().flatten() {
            let into = total.entry(topic).or_default();
            for (peer, n) in peers {
                *into.entry(peer).or_default() += n;
            }
        }
    }
    total
}

/// One line naming what was rejected, e.g. `control/command: 3000 from 1f2e...`, topics
/// and peers in order; empty when nothing was.
pub fn summary_line(counts: &NetworkRejections) -> String {
    counts
        .iter()
        .map(|(topic, peers)| {
            let from: Vec<String> = peers.iter().map(|(p, n)| format!("{n} from {p}")).collect();
            format!("{topic}: {}", from.join(", "))
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// Samples counted over every topic and peer.
pub fn total(counts: &NetworkRejections) -> u64 {
    counts.values().flat_map(|p| p.values()).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn counts(topic: &str, peer: &str, n: u64) -> NetworkRejections {
        BTreeMap::from([(topic.to_owned(), BTreeMap::from([(peer.to_owned(), n)]))])
    }

    #[test]
    fn incarnations_add_up_and_half_files_are_skipped() {
        let dir = tempfile::tempdir().unwrap();
        write_into(dir.path(), 10, &counts("control/command", "aa", 3)).unwrap();
        write_into(dir.path(), 11, &counts("control/command", "aa", 4)).unwrap();
        write_into(dir.path(), 12, &counts("plant/state", "bb", 1)).unwrap();
        std::fs::write(dir.path().join(".13.json.tmp"), "{\"x\":").unwrap();
        std::fs::write(dir.path().join("14.json"), "not json").unwrap();
        let all = read_from(dir.path());
        assert_eq!(all["control/command"]["aa"], 7);
        assert_eq!(all["plant/state"]["bb"], 1);
        assert_eq!(total(&all), 8);
        assert_eq!(
            summary_line(&all),
            "control/command: 7 from aa; plant/state: 1 from bb"
        );
        assert!(read_from(&dir.path().join("missing")).is_empty());
    }
}
