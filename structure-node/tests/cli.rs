//! The `structure-node` driver from the command line (this file also makes
//! `cargo test` build the binary that the end-to-end tests start as a node).

use std::process::Command;

/// `structure-node modal` on the Patil wing with the linear beam: first flatwise
/// bending ω₁ = (1.875104)²·√(EI/(m L⁴)) = 2.2428 rad/s
/// (ref: shared/reference/benchmarks.md §1.2), within 0.5 %.
#[test]
fn modal_driver_writes_the_first_bending_frequency() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let json = std::env::temp_dir().join(format!("patil-modes-{}.json", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_structure-node"))
        .args(["modal"])
        .arg(root.join("cases/patil-hale-wing.toml"))
        .args(["--model", "linear-modal", "--json"])
        .arg(&json)
        .output()
        .expect("run structure-node");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let _ = std::fs::remove_file(&json);
    let f1 = v["modes"][0]["frequency_hz"]
        .as_f64()
        .expect("frequency_hz");
    let w1 = 2.0 * std::f64::consts::PI * f1;
    assert!((w1 - 2.2428).abs() < 0.005 * 2.2428, "ω₁ = {w1} rad/s");
}

#[test]
fn missing_case_file_is_named() {
    let out = Command::new(env!("CARGO_BIN_EXE_structure-node"))
        .args(["modal", "no/such/case.toml"])
        .output()
        .expect("run structure-node");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/case.toml"));
}
