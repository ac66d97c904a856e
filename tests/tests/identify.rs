//! `slipstream identify` end to end: the paper's X-HALE verification case (a recorded run against the
//! modal solver), a CSV input against an analytic system, and the bad-input errors.

use serde_json::Value;
use slipstream_tests::{bin, slipstream, stderr, workspace, Scratch};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn ok(o: Output) -> Output {
    assert!(
        o.status.success(),
        "stdout:\n{}\nstderr:\n{}",
        stdout(&o),
        stderr(&o)
    );
    o
}

/// Run `slipstream identify ARGS`, expect failure and return stderr.
fn identify_fails(args: &[&str]) -> String {
    let mut all = vec!["identify"];
    all.extend_from_slice(args);
    let o = slipstream(&all);
    assert!(
        !o.status.success(),
        "identify {args:?} should fail; stdout:\n{}",
        stdout(&o)
    );
    let e = stderr(&o);
    assert!(e.contains("error"), "{e}");
    e
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).expect("JSON written")).expect("valid JSON")
}

/// Run `cases/xhale-identify.toml` into the scratch directory.
fn xhale_run(sc: &Scratch) -> PathBuf {
    let mcap = sc.path("xhale.mcap");
    ok(slipstream(&[
        "run",
        "cases/xhale-identify.toml",
        "--out",
        &s(&mcap),
    ]));
    mcap
}

/// `structure-node modal cases/xhale-structural.toml --model linear-modal --json ...`.
fn xhale_modal(sc: &Scratch) -> PathBuf {
    let json = sc.path("modal.json");
    ok(Command::new(bin("structure-node"))
        .args([
            "modal",
            "cases/xhale-structural.toml",
            "--model",
            "linear-modal",
            "--json",
        ])
        .arg(&json)
        .current_dir(workspace())
        .output()
        .expect("starting structure-node"));
    json
}

/// Column `name` of shared/reference/xhale/frequencies_clamped.csv.
fn table2(name: &str) -> Vec<f64> {
    let path = workspace().join("../shared/reference/xhale/frequencies_clamped.csv");
    let text = std::fs::read_to_string(&path).expect("frequencies_clamped.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let c = header
        .iter()
        .position(|h| *h == name)
        .expect("column present");
    lines
        .map(|l| l.split(',').nth(c).expect("field").parse().expect("number"))
        .collect()
}

/// The paper's verification (§4.2, Table 2): clamped, undeformed, undamped X-HALE, step loads at the
/// right wing tip from 1.5 s (5 N·m torsion, 1 N vertical, 1 N chordwise), 5 POD modes, order 18,
/// the five modes with the largest columns of C·E. Against structure-node's modal solution of the same
/// beam: every frequency within 1 % and every MAC above 0.99 (the paper reached 2 % and 0.988–0.998
/// against UM/NAST); the five matched reference modes are the right-wing halves of the first five
/// pairs, which are within 0.5 % of the independent FE column of Table 2, and the identified
/// frequencies are within the paper's 2 % of its UM/NAST column. No damping in the model: |ζ| < 1e-3.
#[test]
fn xhale_verification_case_matches_the_modal_solver() {
    // ref: shared/reference/xhale.md §10 and xhale/frequencies_clamped.csv (paper Table 2)
    let sc = Scratch::new("identify-xhale");
    let mcap = xhale_run(&sc);
    let modal = xhale_modal(&sc);
    let json = sc.path("id.json");
    let plots = sc.path("plots");
    let o = ok(slipstream(&[
        "identify",
        &s(&mcap),
        "--pod",
        "5",
        "--order",
        "18",
        "--reference",
        &s(&modal),
        "--json",
        &s(&json),
        "--plots",
        &s(&plots),
    ]));
    println!("{}", stdout(&o));
    let v = read_json(&json);
    let modes = v["modes"].as_array().expect("modes array");
    assert_eq!(modes.len(), 5, "{}", stdout(&o));
    let fe = table2("f_linearFE_SHARPy_data_Hz");
    let umnast = table2("f_UMNAST_Hz");
    let mut matched = Vec::new();
    for (q, m) in modes.iter().enumerate() {
        let f = m["frequency_hz"].as_f64().expect("frequency");
        let f_ref = m["reference_frequency_hz"].as_f64().expect("reference");
        let mac = m["mac"].as_f64().expect("mac");
        let zeta = m["damping_ratio"].as_f64().expect("damping");
        let shape = m["shape"].as_array().expect("shape");
        println!(
            "mode {}: f = {f:.6} Hz, modal solver {f_ref:.6} Hz ({:+.2e} %), zeta {zeta:.2e}, MAC {mac:.8}",
            q + 1,
            100.0 * (f - f_ref) / f_ref
        );
        assert!(
            ((f - f_ref) / f_ref).abs() < 0.01,
            "mode {q}: {f} vs {f_ref}"
        );
        assert!(mac > 0.99, "mode {q}: MAC {mac}");
        assert!(zeta.abs() < 1e-3, "mode {q}: zeta {zeta}");
        assert_eq!(shape.len(), 111 * 3, "one value per node and axis");
        assert!(
            ((f_ref - fe[q]) / fe[q]).abs() < 0.005,
            "reference mode {q}: {f_ref} vs FE {}",
            fe[q]
        );
        assert!(
            ((f - umnast[q]) / umnast[q]).abs() < 0.02,
            "mode {q}: {f} vs UM/NAST {}",
            umnast[q]
        );
        matched.push(m["reference_mode"].as_u64().expect("reference mode"));
    }
    matched.dedup();
    assert_eq!(matched.len(), 5, "five distinct reference modes");
    assert_eq!(
        v["identification"]["inputs"],
        serde_json::json!([
            "perturbation.n32.fx",
            "perturbation.n32.fz",
            "perturbation.n32.my"
        ])
    );
    for f in ["stabilisation", "root-locus", "mac", "fits"] {
        let text = std::fs::read_to_string(plots.join(format!("{f}.svg"))).expect("plot written");
        assert!(text.contains("<svg"), "{f}.svg is not SVG");
    }
}

/// The same X-HALE run with twice the modes in the response (`modes = 20`: up to 58.4 Hz, all below the
/// 100 Hz Nyquist frequency of dt = 5 ms), so the data hold the 3rd bending, 2nd in-plane and higher
/// modes besides the five compared. 8 POD modes and a stabilisation diagram over orders 2..40 against
/// the 20-mode modal solution: each of the first five right-wing modes is found stable within 1 % in
/// frequency with MAC above 0.99, and |ζ| < 1e-3 (undamped model).
#[test]
fn xhale_richer_response_stabilisation_diagram() {
    // ref: shared/reference/xhale.md §10 and xhale/frequencies_clamped.csv
    let sc = Scratch::new("identify-xhale-20");
    let text =
        std::fs::read_to_string(workspace().join("cases/xhale-identify.toml")).expect("case");
    assert!(text.contains("\nmodes = 10\n") && text.contains("\ndt = 0.01\n"));
    let case = sc.write(
        "xhale-20.toml",
        &text
            .replace("\nmodes = 10\n", "\nmodes = 20\n")
            .replace("\ndt = 0.01\n", "\ndt = 0.005\n"),
    );
    let mcap = sc.path("xhale-20.mcap");
    ok(slipstream(&["run", &s(&case), "--out", &s(&mcap)]));
    let modal = sc.path("modal-20.json");
    ok(Command::new(bin("structure-node"))
        .args([
            "modal",
            "cases/xhale-structural.toml",
            "--model",
            "linear-modal",
            "--modes",
            "20",
            "--json",
        ])
        .arg(&modal)
        .current_dir(workspace())
        .output()
        .expect("starting structure-node"));
    let json = sc.path("stab.json");
    let o = ok(slipstream(&[
        "identify",
        &s(&mcap),
        "--pod",
        "8",
        "--orders",
        "2..40",
        "--reference",
        &s(&modal),
        "--json",
        &s(&json),
    ]));
    println!("{}", stdout(&o));
    let v = read_json(&json);
    let modes = v["modes"].as_array().expect("modes");
    let fe = table2("f_linearFE_SHARPy_data_Hz");
    for (q, f_fe) in fe.iter().enumerate() {
        let found = modes.iter().find(|m| {
            let f_ref = m["reference_frequency_hz"].as_f64().unwrap_or(f64::NAN);
            ((f_ref - f_fe) / f_fe).abs() < 0.005
        });
        let m = found
            .unwrap_or_else(|| panic!("no stable mode matched to reference mode {q} ({f_fe} Hz)"));
        let f = m["frequency_hz"].as_f64().expect("f");
        let f_ref = m["reference_frequency_hz"].as_f64().expect("ref");
        let mac = m["mac"].as_f64().expect("mac");
        let zeta = m["damping_ratio"].as_f64().expect("zeta");
        println!(
            "mode {}: f {f:.6} Hz vs {f_ref:.6} Hz, zeta {zeta:.2e}, MAC {mac:.6}",
            q + 1
        );
        assert!(
            ((f - f_ref) / f_ref).abs() < 0.01,
            "mode {q}: {f} vs {f_ref}"
        );
        assert!(mac > 0.99, "mode {q}: MAC {mac}");
        assert!(zeta.abs() < 1e-3, "mode {q}: zeta {zeta}");
    }
}

/// Bad input on a recording: a window after the step leaves constant inputs, an unknown input or
/// output name, a reference for another node count, a window too short for the horizon.
#[test]
fn recording_bad_input_is_a_clear_error() {
    let sc = Scratch::new("identify-xhale-bad");
    let mcap = s(&xhale_run(&sc));
    let e = identify_fails(&[&mcap, "--start", "2.0"]);
    assert!(
        e.contains("perturbation.n32.fx") && e.contains("is constant"),
        "{e}"
    );
    let e = identify_fails(&[&mcap, "--inputs", "perturbation.n5.fz"]);
    assert!(
        e.contains("unknown input `perturbation.n5.fz`") && e.contains("perturbation.n32.my"),
        "{e}"
    );
    let e = identify_fails(&[&mcap, "--outputs", "n17.z,n999.z"]);
    assert!(
        e.contains("unknown output `n999.z`") && e.contains("111 nodes"),
        "{e}"
    );
    let other = sc.write(
        "two-nodes.json",
        r#"{"model":"linear-modal","nodes":2,"normalisation":"mass","modes":[
            {"frequency_hz":1.0,"shape":{"displacement":[[0,0,0],[0,0,1]],"rotation":[[0,0,0],[0,0,0]]}}]}"#,
    );
    let e = identify_fails(&[&mcap, "--pod", "5", "--reference", &s(&other)]);
    assert!(e.contains("for 2 nodes") && e.contains("111 nodes"), "{e}");
    // 1.45 .. 1.6 s: 16 samples; order 18 with 5 POD outputs uses horizon 8, which with 3 inputs
    // needs 2·8 − 1 + 2·8·(3 + 5) = 143.
    let e = identify_fails(&[
        &mcap, "--start", "1.45", "--end", "1.6", "--pod", "5", "--order", "18",
    ]);
    assert!(
        e.contains("16 snapshots are too few") && e.contains("at least 143"),
        "{e}"
    );
}

/// Two masses in a chain, M = I, K = k·[[2, −1], [−1, 1]] with k = (2π)² N/m: natural frequencies
/// f = √((3 ∓ √5)/2) Hz, shapes [1, φ] and [1, −1/φ] (φ the golden ratio); modal damping 2 %.
struct Chain;

impl Chain {
    const ZETA: f64 = 0.02;

    fn frequencies() -> [f64; 2] {
        let r5 = 5f64.sqrt();
        [((3.0 - r5) / 2.0).sqrt(), ((3.0 + r5) / 2.0).sqrt()]
    }

    /// Unit-norm shapes.
    fn shapes() -> [[f64; 2]; 2] {
        let phi = (1.0 + 5f64.sqrt()) / 2.0;
        let n1 = (1.0 + phi * phi).sqrt();
        let n2 = (1.0 + 1.0 / (phi * phi)).sqrt();
        [[1.0 / n1, phi / n1], [1.0 / n2, -1.0 / phi / n2]]
    }

    /// Exact response to a force on mass 2 held over each sample (zero-order hold), from rest: each
    /// mode q̈ + 2ζω·q̇ + ω²·q = φ₂·F advanced with e^{AΔt} and A⁻¹(e^{AΔt} − I)·b. Returns the CSV text
    /// `t,F,q1,q2,C` (C a constant column).
    fn csv(samples: usize, dt: f64) -> String {
        let mut state = [[0.0f64; 2]; 2];
        let shapes = Self::shapes();
        let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
        let mut text = String::from("t,F,q1,q2,C\n");
        for k in 0..samples {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let force = ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0;
            let q: Vec<f64> = (0..2)
                .map(|a| (0..2).map(|m| shapes[m][a] * state[m][0]).sum())
                .collect();
            text.push_str(&format!(
                "{:e},{force:e},{:e},{:e},3.5\n",
                k as f64 * dt,
                q[0],
                q[1]
            ));
            for (m, st) in state.iter_mut().enumerate() {
                let w = 2.0 * std::f64::consts::PI * Self::frequencies()[m];
                let z = Self::ZETA;
                let (s, wd) = (-z * w, w * (1.0 - z * z).sqrt());
                let (e, c, sn) = ((s * dt).exp(), (wd * dt).cos(), (wd * dt).sin());
                // e^{At} = e^{st}[cos(ωd t)·I + sin(ωd t)/ωd·(A − sI)], A − sI = [[−s, 1], [−ω², −2ζω − s]].
                let g = e * sn / wd;
                let p = [
                    [e * c - s * g, g],
                    [-w * w * g, e * c + (-2.0 * z * w - s) * g],
                ];
                let gamma = [-2.0 * z / w * p[0][1] - (p[1][1] - 1.0) / (w * w), p[0][1]];
                let f = shapes[m][1] * force;
                let x = *st;
                st[0] = p[0][0] * x[0] + p[0][1] * x[1] + gamma[0] * f;
                st[1] = p[1][0] * x[0] + p[1][1] * x[1] + gamma[1] * f;
            }
        }
        text
    }
}

/// CSV data of the 2-mass chain (noise-free, random held force): identified without POD at order 4,
/// and by a stabilisation diagram over orders 2..12. Frequencies within 1e-6 relative and damping
/// within 1e-6 of the analytic values, shapes with MAC above 1 − 1e-9 (the sampled model is exact).
#[test]
fn csv_input_matches_the_analytic_chain() {
    // ref: analytic eigen-solution of the chain (frequencies √((3 ∓ √5)/2) Hz, ζ = 0.02)
    let sc = Scratch::new("identify-csv");
    let csv = sc.write("chain.csv", &Chain::csv(2000, 0.05));
    let truth = Chain::frequencies();
    let shapes = Chain::shapes();
    for extra in [vec!["--order", "4"], vec!["--orders", "2..12"]] {
        let json = sc.path("chain.json");
        let mut args = vec![
            "identify",
            &csv_s(&csv),
            "--inputs",
            "F",
            "--outputs",
            "q1,q2",
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
        args.extend(extra.iter().map(|a| a.to_string()));
        args.extend(["--json".to_string(), s(&json)]);
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = ok(slipstream(&refs));
        println!("{}", stdout(&o));
        let v = read_json(&json);
        assert_eq!(v["source"], "csv");
        let modes = v["modes"].as_array().expect("modes");
        assert_eq!(modes.len(), 2, "{extra:?}: {}", stdout(&o));
        for (q, m) in modes.iter().enumerate() {
            let f = m["frequency_hz"].as_f64().expect("f");
            let z = m["damping_ratio"].as_f64().expect("zeta");
            let shape: Vec<f64> = m["shape"]
                .as_array()
                .expect("shape")
                .iter()
                .map(|x| x.as_f64().expect("number"))
                .collect();
            let dot = shape[0] * shapes[q][0] + shape[1] * shapes[q][1];
            let mac = dot * dot / (shape[0] * shape[0] + shape[1] * shape[1]);
            println!(
                "{extra:?} mode {}: f {f:.9} (truth {:.9}), zeta {z:.9}, MAC {mac:.12}",
                q + 1,
                truth[q]
            );
            assert!(
                ((f - truth[q]) / truth[q]).abs() < 1e-6,
                "{extra:?} mode {q}: f {f}"
            );
            assert!(
                (z - Chain::ZETA).abs() < 1e-6,
                "{extra:?} mode {q}: zeta {z}"
            );
            assert!(mac > 1.0 - 1e-9, "{extra:?} mode {q}: MAC {mac}");
        }
    }
}

fn csv_s(p: &Path) -> String {
    s(p)
}

/// Bad CSV input: too few rows for the horizon (with the count needed), a constant input, no input
/// named, NaN, a ragged row, unknown column names — each a non-zero exit naming the problem.
#[test]
fn csv_bad_input_is_a_clear_error() {
    let sc = Scratch::new("identify-csv-bad");
    let good = Chain::csv(400, 0.05);
    let lines: Vec<&str> = good.lines().collect();
    // 30 samples; order 4 with 2 outputs uses horizon max(⌈8/2⌉, ⌈4/2⌉ + 1) = 4, which with 1 input
    // needs 2·4 − 1 + 2·4·(1 + 2) = 31.
    let short = sc.write("short.csv", &(lines[..31].join("\n") + "\n"));
    let e = identify_fails(&[
        &s(&short),
        "--inputs",
        "F",
        "--outputs",
        "q1,q2",
        "--order",
        "4",
    ]);
    assert!(
        e.contains("30 snapshots are too few") && e.contains("at least 31"),
        "{e}"
    );
    let csv = sc.write("chain.csv", &good);
    let c = s(&csv);
    let e = identify_fails(&[&c, "--inputs", "C", "--outputs", "q1,q2", "--order", "4"]);
    assert!(e.contains("input `C` is constant"), "{e}");
    let e = identify_fails(&[&c, "--order", "4"]);
    assert!(e.contains("no input channel"), "{e}");
    let e = identify_fails(&[&c, "--inputs", "G", "--order", "4"]);
    assert!(
        e.contains("unknown input column `G`") && e.contains("F, q1, q2, C"),
        "{e}"
    );
    let e = identify_fails(&[&c, "--inputs", "F", "--outputs", "q1,q9", "--order", "4"]);
    assert!(e.contains("unknown output column `q9`"), "{e}");
    // NaN in q1 of the 4th sample: line 5 of the file.
    let mut bad: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let f: Vec<&str> = lines[4].split(',').collect();
    bad[4] = format!("{},{},NaN,{},{}", f[0], f[1], f[3], f[4]);
    let nan = sc.write("nan.csv", &(bad.join("\n") + "\n"));
    let e = identify_fails(&[&s(&nan), "--inputs", "F", "--order", "4"]);
    assert!(e.contains("CSV line 5") && e.contains("`q1`"), "{e}");
    // A ragged row: line 8 loses its last field.
    let mut ragged: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    ragged[7] = lines[7].rsplit_once(',').expect("fields").0.to_string();
    let rag = sc.write("ragged.csv", &(ragged.join("\n") + "\n"));
    let e = identify_fails(&[&s(&rag), "--inputs", "F", "--order", "4"]);
    assert!(
        e.contains("CSV line 8") && e.contains("4 fields, but the header has 5 columns"),
        "{e}"
    );
}
