//! Hands the target triple this crate is compiled for to the crate, so a test executable can
//! tell `<target_dir>/<triple>/<profile>/deps` (a `--target` build) from
//! `<target_dir>/<profile>/deps` without guessing from the files in the directory.

fn main() {
    let triple = std::env::var("TARGET").expect("cargo sets TARGET for build scripts");
    println!("cargo:rustc-env=KEEPSIGHT_TEST_SUPPORT_TRIPLE={triple}");
    println!("cargo:rerun-if-changed=build.rs");
}
