//! The commit the `slipstream` binary is built from, as `SLIPSTREAM_COMMIT` (short hash, with
//! `-dirty` when the compiled sources had uncommitted changes; `unknown` outside a git
//! checkout): the recordings' metadata and the study reports name the binary that made a run,
//! which need not be the checkout's HEAD when the report is written.

use std::path::Path;
use std::process::Command;

/// The crates compiled into the binary, and the files that pin their dependencies.
const SOURCES: [&str; 10] = [
    "schemas",
    "runtime",
    "coordinator",
    "structure-node",
    "aero-node",
    "propeller-node",
    "vpm",
    "recordings",
    "Cargo.toml",
    "Cargo.lock",
];

fn git(root: &Path, args: &[&str]) -> Option<String> {
    let o = Command::new("git")
        .arg("-C")
        .arg(root)
        .args(args)
        .output()
        .ok()?;
    o.status
        .success()
        .then(|| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the coordinator crate lives in the workspace");
    for s in SOURCES {
        println!("cargo:rerun-if-changed={}", root.join(s).display());
    }
    // A new commit moves HEAD or the branch it points at. Only files that exist: cargo takes a
    // missing one as changed and would rerun this script (and rebuild the crate) every time.
    if let Some(dir) = git(root, &["rev-parse", "--absolute-git-dir"]) {
        let dir = Path::new(&dir);
        let mut watch = vec![dir.join("HEAD"), dir.join("packed-refs")];
        if let Some(branch) = git(root, &["symbolic-ref", "-q", "HEAD"]) {
            watch.push(dir.join(branch));
        }
        for f in watch.iter().filter(|f| f.exists()) {
            println!("cargo:rerun-if-changed={}", f.display());
        }
    }
    let commit = git(root, &["rev-parse", "--short", "HEAD"]);
    let mut status = vec!["status", "--porcelain", "--untracked-files=no", "--"];
    status.extend(SOURCES);
    let dirty = git(root, &status).is_some_and(|s| !s.is_empty());
    let value = match commit {
        Some(c) if dirty => format!("{c}-dirty"),
        Some(c) => c,
        None => "unknown".into(),
    };
    println!("cargo:rustc-env=SLIPSTREAM_COMMIT={value}");
}
