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

/// `structure-node dynamic CASE --out FILE.mcap` writes a Slipstream recording: the
/// unloaded X-HALE (no gravity, no driver loads) stays in its undeformed configuration,
/// so every recorded node position equals the undeformed one from the configure reply
/// (ref: the node coordinates of shared/reference/xhale/nodes.csv, within 1e-9 m).
#[test]
fn dynamic_driver_writes_a_recording() {
    use prost::Message;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let text = std::fs::read_to_string(root.join("cases/xhale-identify.toml"))
        .unwrap()
        .replace("model = \"linear-modal\"", "model = \"strain-based\"")
        .replace("t_end = 6.0", "t_end = 0.1");
    let dir = std::env::temp_dir().join(format!("dyn-mcap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let case = dir.join("x.toml");
    std::fs::write(&case, text).unwrap();
    let out = dir.join("x.mcap");
    let o = Command::new(env!("CARGO_BIN_EXE_structure-node"))
        .arg("dynamic")
        .arg(&case)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rec = recordings::Recording::open(&out).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let cfg = rec
        .on("structure/configure/reply")
        .next()
        .expect("configure reply");
    let cfg = schemas::v1::ConfigureReply::decode(cfg.data.as_slice()).unwrap();
    let undeformed = cfg.outputs.unwrap().beam_state.unwrap().undeformed_position;
    assert_eq!(undeformed.len(), 111 * 3);
    let steps: Vec<_> = rec.on("structure/step/reply").collect();
    assert_eq!(steps.len(), 10);
    for m in steps {
        let r = schemas::v1::StepReply::decode(m.data.as_slice()).unwrap();
        let pos = r.outputs.unwrap().beam_state.unwrap().position;
        let worst = pos
            .iter()
            .zip(&undeformed)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-9,
            "step {}: moved {worst} m without load",
            r.step
        );
    }
}
