//! What several test files need: the `lifters` binary and a scratch folder.

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs the `lifters` binary that cargo built for these tests.
pub fn lifters(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lifters")).args(args).output().expect("the binary runs")
}

/// An empty folder of the system's temporary folder, unique to `name` and this process.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lifters-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
