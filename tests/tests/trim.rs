//! Static aeroelastic trim before step 0 (`[trim]`): the torsion of a straight wing against its
//! closed-form solution, the run that starts from it staying put, node replay through the trim,
//! and a model that cannot trim refused by name.

use prost::Message;
use recordings::Recording;
use schemas::v1;
use slipstream_tests::{
    run_beside_quickstart, run_case, slipstream, stderr, step_replies, workspace, Scratch,
};

/// Nose-up twist (rad) of node `i`: the rotation about body y between two orientations.
fn twist(b: &v1::BeamState, b0: &v1::BeamState, i: usize) -> f64 {
    let q = |o: &[f64]| [o[4 * i], o[4 * i + 1], o[4 * i + 2], o[4 * i + 3]];
    // q·q0⁻¹ for unit quaternions [w, x, y, z]; for a rotation about y its y part is sin(θ/2).
    let ([w, x, y, z], [w0, x0, y0, z0]) = (q(&b.orientation), q(&b0.orientation));
    let (x0, y0, z0) = (-x0, -y0, -z0);
    let rw = w * w0 - x * x0 - y * y0 - z * z0;
    let ry = w * y0 - x * z0 + y * w0 + z * x0;
    2.0 * ry.atan2(rw)
}

/// The beam state of a structure reply.
fn beam(r: &v1::StepReply) -> v1::BeamState {
    r.outputs
        .as_ref()
        .and_then(|o| o.beam_state.clone())
        .expect("a beam state")
}

fn decode<M: Message + Default>(rec: &Recording, topic: &str) -> Vec<M> {
    rec.on(topic)
        .map(|m| M::decode(m.data.as_slice()).expect("decodable"))
        .collect()
}

/// tests/cases/trim-torsion.toml: θ(y) = α0·(cos λ(L − y)/cos λL − 1) with λ² = q·c·e·c_lα/GJ
/// (Bisplinghoff, Ashley & Halfman §8-2); the strain-based beam and strip theory, 40 elements,
/// must give the tip and mid-span twist within 0.5 %: the beam and strips are nonlinear where the
/// closed form is linear (the moment arm of the lift is e·cos(α0 + θ), −0.2 % at the tip), and the
/// strips' midpoint twist and lumped nodal loads are second-order in the element length.
#[test]
fn trimmed_wing_twist_matches_the_torsional_divergence_solution_and_stays_put() {
    let s = Scratch::new("trim-torsion");
    let case = workspace().join("tests/cases/trim-torsion.toml");
    let out = s.path("trim.mcap");
    let rec = run_case(&case, &out);

    let conf: Vec<v1::ConfigureReply> = decode(&rec, "structure/configure/reply");
    let b0 = conf[0]
        .outputs
        .as_ref()
        .unwrap()
        .beam_state
        .clone()
        .unwrap();
    let trims: Vec<v1::StepReply> = decode(&rec, "structure/trim/reply");
    let meta = rec
        .metadata_named(recordings::TRIM_METADATA)
        .expect("trim metadata");
    assert_eq!(meta["converged"], "true");
    let iterations: usize = meta["iterations"].parse().unwrap();
    assert_eq!(iterations, trims.len());
    // The twist feeds back into the lift: a fixed point, not one static solve.
    assert!(iterations >= 5, "{iterations} trim iterations");
    assert_eq!(
        decode::<v1::StepRequest>(&rec, "aero/trim/request").len(),
        iterations
    );

    let b = beam(trims.last().unwrap());
    let (rho, u, c, e, cla, gj, l) = (
        1.225,
        10.0,
        1.0,
        0.25,
        2.0 * std::f64::consts::PI,
        1e4,
        10.0,
    );
    let alpha0 = 2f64.to_radians();
    let q = 0.5 * rho * u * u;
    let lambda = (q * c * e * cla / gj).sqrt();
    let exact = |y: f64| alpha0 * ((lambda * (l - y)).cos() / (lambda * l).cos() - 1.0);
    for (node, y) in [(40, 10.0), (20, 5.0)] {
        let got = twist(&b, &b0, node);
        let want = exact(y);
        let err = (got - want) / want;
        eprintln!(
            "twist at y = {y} m: {got:.6e} rad, closed form {want:.6e} rad ({:+.3} %)",
            err * 100.0
        );
        assert!(
            err.abs() < 5e-3,
            "twist at y = {y}: {got} vs {want} rad ({err:+.2e})"
        );
    }

    // Without relaxation the iterations contract by the largest eigenvalue of the aeroelastic
    // operator, q/q_D = (2λL/π)² for the first torsion mode: the trim measures how far the wing
    // is from divergence. Within 2 % (the discretisation, and cos(α0 + θ) ≈ 0.998 on the arm).
    let turns: Vec<f64> = meta["turns_rad"]
        .split(' ')
        .map(|v| v.parse().unwrap())
        .collect();
    let ratio = turns[turns.len() - 2] / turns[turns.len() - 3];
    let q_over_qd = (2.0 * lambda * l / std::f64::consts::PI).powi(2);
    eprintln!("trim contraction {ratio:.4}, q/q_D = {q_over_qd:.4}");
    assert!(
        (ratio / q_over_qd - 1.0).abs() < 0.02,
        "contraction {ratio} vs q/q_D {q_over_qd}"
    );

    // Step 0 starts from the trimmed state: quasi-steady strip theory on a beam at rest in
    // equilibrium gives no motion (within what the trim tolerance of 1e-8 rad leaves).
    let steps = step_replies(&rec, "structure");
    assert_eq!(steps.len(), 10);
    let last = beam(steps.last().unwrap());
    let drift = (twist(&last, &b0, 40) - twist(&b, &b0, 40)).abs();
    let speed = last.velocity.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        drift < 1e-6,
        "tip twist drifts {drift:e} rad over 10 steps after the trim"
    );
    assert!(speed < 1e-5, "a node moves at {speed:e} m/s after the trim");

    // `slipstream info` says how the run was trimmed.
    let info = slipstream(&["info", out.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(
        text.contains(&format!("trim       {iterations} iterations (converged")),
        "{text}"
    );

    // Node replay drives the trim iterations too: bit for bit.
    for role in ["structure", "aero"] {
        let o = slipstream(&["replay", out.to_str().unwrap(), "--json", "--node", role]);
        assert!(o.status.success(), "replay {role}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["differing_values"], 0, "{role}: {v}");
    }
}

/// A model without a steady answer is refused before step 0, by role and model.
#[test]
fn a_node_that_cannot_trim_is_named() {
    let s = Scratch::new("trim-refused");
    let text = std::fs::read_to_string(workspace().join("tests/cases/trim-torsion.toml"))
        .unwrap()
        .replace(
            "[nodes.aero]\nmodel = \"strip\"",
            "[nodes.aero]\nmodel = \"null\"",
        );
    let case = s.write("case.toml", &text);
    let out = s.path("refused.mcap");
    let o = slipstream(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("aero node's model `null` cannot trim"),
        "{err}"
    );
    // The recording stays readable.
    Recording::open(&out).expect("recording reads back");
}

/// The quickstart (linear-modal beam, thrust-only propeller) trimmed, with its strip theory
/// swapped for the UVLM (4 chordwise panels, 10 wake rows), which reads the propellers'
/// particles: the lattice gets none during the trim (`[trim] slipstream = false`, the default)
/// and does in the steps. With strip theory, which reads no particles, the run from the trim
/// starts at rest (no node faster than 1e-3 m/s after 5 steps: the quasi-steady strip loads
/// are in equilibrium with the beam).
#[test]
fn the_trim_keeps_the_slipstream_off_the_wing_unless_asked() {
    let quickstart = std::fs::read_to_string(workspace().join("cases/quickstart.toml"))
        .unwrap()
        .replace("t_end = 4.0", "t_end = 0.025")
        .replace(
            "[environment]",
            "[trim]\ntolerance_m = 1e-8\ntolerance_rad = 1e-8\n\n[environment]",
        );
    let uvlm = quickstart
        .replace(
            "[nodes.aero]\nmodel = \"strip\"\n",
            "[nodes.aero]\nmodel = \"uvlm\"\n[nodes.aero.config.uvlm]\nwake_rows = 10\n",
        )
        .replace(
            "cd0 = 0.02\n",
            "cd0 = 0.02\nchordwise_panels = 4\nspanwise_panels = 1\n",
        );
    assert_eq!(uvlm.matches("chordwise_panels").count(), 1);
    let s = Scratch::new("trim-quickstart");
    let rec = run_beside_quickstart("trim-test", &uvlm, &s.path("uvlm.mcap"));
    let trims: Vec<v1::StepRequest> = decode(&rec, "aero/trim/request");
    assert!(trims.len() >= 2, "{} trim iterations", trims.len());
    assert!(trims
        .iter()
        .all(|r| r.inputs.as_ref().unwrap().particles.is_none()));
    let steps: Vec<v1::StepRequest> = decode(&rec, "aero/step/request");
    assert_eq!(steps.len(), 5);
    assert!(steps
        .iter()
        .all(|r| r.inputs.as_ref().unwrap().particles.is_some()));

    let rec = run_beside_quickstart("trim-test", &quickstart, &s.path("q.mcap"));
    let steps: Vec<v1::StepRequest> = decode(&rec, "aero/step/request");
    assert!(steps
        .iter()
        .all(|r| r.inputs.as_ref().unwrap().particles.is_none()));
    let last = beam(step_replies(&rec, "structure").last().unwrap());
    let speed = last.velocity.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(speed < 1e-3, "a node moves at {speed:e} m/s after the trim");
}
