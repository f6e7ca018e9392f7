//! Finding a keepsight binary: next to the running one, else on `PATH`.

/// Finds `binary` next to the running executable (the `keepsight` supervisor starting its
/// services, `keepsight bench` starting `keepsight-bench`, the bench starting `keepsight`),
/// else on `PATH`; a path with a directory is taken as given.
pub fn locate_binary(binary: &str) -> Option<std::path::PathBuf> {
    let candidate = std::path::Path::new(binary);
    if candidate.components().count() > 1 {
        return candidate.is_file().then(|| candidate.to_path_buf());
    }
    let beside = std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(|d| d.join(binary)))
        .filter(|p| p.is_file());
    beside.or_else(|| {
        std::env::var_os("PATH").and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|d| d.join(binary))
                .find(|p| p.is_file())
        })
    })
}
