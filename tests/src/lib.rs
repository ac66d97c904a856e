//! Support for the end-to-end tests in `tests/tests/`: finding the built
//! programs, running them, scratch directories, reading recordings back.

use prost::Message;
use recordings::Recording;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ sits in the workspace")
        .to_path_buf()
}

/// A program built by this workspace (`slipstream`, `structure-node`, ...), next to the
/// test executable's `deps/` directory. `cargo test --workspace` builds every binary of a
/// package that has integration tests, which each program's package does.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>/deps/<test>");
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "{} is not built; run the tests with `cargo test --release --workspace`",
        path.display()
    );
    path
}

/// A fresh scratch directory under the target directory, removed when dropped.
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(name: &str) -> Scratch {
        let exe = std::env::current_exe().expect("test executable path");
        let dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("target dir")
            .join("e2e-scratch")
            .join(format!("{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("creating scratch dir");
        Scratch(dir)
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// Write a file in the scratch directory and return its path.
    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, text).expect("writing scratch file");
        p
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Run `slipstream` with `args` from the workspace root.
pub fn slipstream(args: &[&str]) -> Output {
    Command::new(bin("slipstream"))
        .args(args)
        .current_dir(workspace())
        .output()
        .expect("starting slipstream")
}

/// `slipstream run CASE --out OUT`, which must succeed; returns the recording.
pub fn run_case(case: &Path, out: &Path) -> Recording {
    let o = slipstream(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        o.status.success(),
        "slipstream run {} failed: {}",
        case.display(),
        stderr(&o)
    );
    Recording::open(out).expect("recording reads back")
}

/// `run_case` of `text` written as `cases/NAME-PID.toml`, beside the quickstart, so that the
/// files it references resolve as the quickstart's do; the case file is removed however the run
/// ends.
pub fn run_beside_quickstart(name: &str, text: &str, out: &Path) -> Recording {
    struct Remove(PathBuf);
    impl Drop for Remove {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }
    let case = Remove(
        workspace()
            .join("cases")
            .join(format!("{name}-{}.toml", std::process::id())),
    );
    std::fs::write(&case.0, text).unwrap();
    run_case(&case.0, out)
}

/// stderr as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Decoded step replies of `role` in a recording, in order.
pub fn step_replies(rec: &Recording, role: &str) -> Vec<schemas::v1::StepReply> {
    rec.on(&format!("{role}/step/reply"))
        .map(|m| schemas::v1::StepReply::decode(m.data.as_slice()).expect("decodable StepReply"))
        .collect()
}

/// Every step payload of a recording with the fields that legitimately differ
/// between two runs cleared: the run id and the wall-clock time of each reply.
pub fn comparable_payloads(rec: &Recording) -> Vec<(String, u64, Vec<u8>)> {
    use schemas::v1::{StepReply, StepRequest};
    rec.messages
        .iter()
        .filter_map(|m| {
            let topic = rec.topic(m).to_string();
            let data = if topic.ends_with("/step/request") {
                let mut r = StepRequest::decode(m.data.as_slice()).ok()?;
                r.run_id.clear();
                r.encode_to_vec()
            } else if topic.ends_with("/step/reply") {
                let mut r = StepReply::decode(m.data.as_slice()).ok()?;
                r.run_id.clear();
                if let Some(d) = r.diagnostics.as_mut() {
                    d.wall_time_s = 0.0;
                }
                r.encode_to_vec()
            } else {
                return None;
            };
            Some((topic, m.log_time, data))
        })
        .collect()
}

/// A tmpfs of `size` mounted at `dir` for the life of the guard (the test runs as root, as CI
/// does; where it cannot mount, it fails saying so rather than passing unchecked).
pub struct Tmpfs(pub PathBuf);

impl Tmpfs {
    pub fn mount(dir: PathBuf, size: &str) -> Tmpfs {
        std::fs::create_dir_all(&dir).expect("mount point");
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&dir)
            .output()
            .expect("running mount");
        assert!(
            out.status.success(),
            "cannot mount a {size} tmpfs at {} to fill a disk (needs root): {}",
            dir.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        Tmpfs(dir)
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}
