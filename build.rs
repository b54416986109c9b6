//! Stamps the binary with the git revision it was built from (`LIFTERS_REVISION`), so
//! that an experiment's report names the code that computed it, not whatever the
//! checkout holds when the report is written.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok().filter(|o| o.status.success())?;
    Some(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let revision = match git(&["rev-parse", "--short", "HEAD"]) {
        Some(rev) => {
            // Tracked files changed since that commit make it a different build.
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
            if dirty { format!("{rev}+changes") } else { rev }
        }
        None => "unknown (not built in a git checkout)".into(),
    };
    println!("cargo:rustc-env=LIFTERS_REVISION={revision}");
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        for f in ["HEAD", "index"] {
            println!("cargo:rerun-if-changed={dir}/{f}");
        }
    }
    // An edit to the sources changes the "+changes" mark without touching the index.
    for path in ["build.rs", "Cargo.toml", "src", "shaders"] {
        println!("cargo:rerun-if-changed={path}");
    }
}
