//! The `slipstream` command line itself (this file also makes `cargo test`
//! build the `slipstream` binary that the end-to-end tests in `tests/` start).

use std::process::Command;

fn slipstream(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_slipstream"))
        .args(args)
        .output()
        .expect("run slipstream")
}

#[test]
fn help_lists_the_user_commands() {
    let out = slipstream(&["--help"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for cmd in ["run", "info"] {
        assert!(text.contains(cmd), "`{cmd}` missing from --help:\n{text}");
    }
}

#[test]
fn info_on_a_file_that_is_not_mcap_says_so() {
    let path = std::env::temp_dir().join(format!("not-mcap-{}.mcap", std::process::id()));
    std::fs::write(&path, b"hello, I am not a recording").unwrap();
    let out = slipstream(&["info", path.to_str().unwrap()]);
    let _ = std::fs::remove_file(&path);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("is not an MCAP recording"), "{err}");
}
