//! Verification of the `linear-modal` component: integrator, loads, gravity, state, bad input;
//! and the settling phase of both structural models.

use super::modal_model::Transition;
use crate::case::StructureCase;
use crate::component::Factory;
use crate::config::Settling;
use schemas::component::{Component, ComponentError, ComponentFactory};
use schemas::v1;
use std::path::PathBuf;

/// The Patil wing case (ref: shared/reference/benchmarks.md §1.1): L = 16 m, EI_oop = 2e4 N·m²,
/// m = 0.75 kg/m; tip node 32.
const L: f64 = 16.0;
const EI: f64 = 2e4;
const TIP: u32 = 32;

fn patil_config(beta: f64, modes: usize) -> String {
    patil_settling_config(beta, modes, None)
}

fn patil_settling_config(beta: f64, modes: usize, settling: Option<Settling>) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../cases/patil-hale-wing.toml");
    let mut case = StructureCase::load(&path).expect("case parses");
    case.config.damping_beta = beta;
    case.config.modes = modes;
    case.config.settling = settling;
    toml::to_string(&case.config).expect("config serialises")
}

fn configure(
    config_toml: String,
    model: &str,
    gravity: Vec<f64>,
) -> Result<Box<dyn Component>, ComponentError> {
    Factory.configure(&v1::ConfigureRequest {
        run_id: "test".into(),
        role: "structure".into(),
        model: model.into(),
        config_toml,
        t0: 0.0,
        dt: 0.01,
        gravity,
        ..Default::default()
    })
}

fn tip_load(source: &str, node: u32, force: [f64; 3]) -> v1::NodalLoads {
    v1::NodalLoads {
        source: source.into(),
        frame: v1::Frame::Body as i32,
        kind: v1::LoadKind::Dead as i32,
        node: vec![node],
        force: force.to_vec(),
        moment: vec![0.0; 3],
    }
}

fn step_req(step: u64, dt: f64, loads: Vec<v1::NodalLoads>) -> v1::StepRequest {
    v1::StepRequest {
        run_id: "test".into(),
        step,
        t: step as f64 * dt,
        dt,
        iteration: 0,
        inputs: Some(v1::Exchange {
            loads,
            ..Default::default()
        }),
    }
}

fn tip_z(out: &schemas::component::StepOutput) -> f64 {
    let bs = out.outputs.beam_state.as_ref().expect("beam_state");
    bs.position[3 * TIP as usize + 2]
}

#[test]
fn transition_is_the_exact_oscillator_response() {
    // Free response of q̈ + 2ζω q̇ + ω² q = 0 from q = 1, q̇ = 0:
    // q(t) = e^{−ζωt}(cos ω_d t + ζω/ω_d sin ω_d t), ω_d = ω√(1 − ζ²) (analytic, 1e-12).
    let (w, z, dt) = (3.0, 0.1, 0.37);
    let t = Transition::new(w, z, dt);
    let wd = w * (1.0 - z * z).sqrt();
    let q = (-z * w * dt).exp() * ((wd * dt).cos() + z * w / wd * (wd * dt).sin());
    assert!((t.phi[0][0] - q).abs() < 1e-12, "{} vs {q}", t.phi[0][0]);
    // A held force f drives q to f/ω² for every damping regime (static limit).
    for z in [0.3, 1.0, 1.0 + 1e-9, 4.0, 40.0] {
        let t = Transition::new(w, z, 1e3);
        assert!(
            (t.gamma[0] - 1.0 / (w * w)).abs() < 1e-9,
            "ζ = {z}: {}",
            t.gamma[0]
        );
        assert!(
            t.phi.iter().flatten().all(|v| v.abs() < 1e-9),
            "ζ = {z}: {:?}",
            t.phi
        );
    }
    // Undamped: energy is conserved over any step, ω²q² + q̇² stays 1·ω² from q = 1.
    let t = Transition::new(w, 0.0, 12.345);
    let (q, qd) = (t.phi[0][0], t.phi[1][0]);
    assert!((w * w * q * q + qd * qd - w * w).abs() < 1e-9);
    // Continuity through critical damping.
    let a = Transition::new(w, 1.0 - 1e-6, dt);
    let b = Transition::new(w, 1.0 + 1e-6, dt);
    let c = Transition::new(w, 1.0, dt);
    for (x, y) in [(a, c), (b, c)] {
        for i in 0..2 {
            for j in 0..2 {
                assert!((x.phi[i][j] - y.phi[i][j]).abs() < 1e-5);
            }
        }
    }
}

#[test]
fn damped_step_load_settles_on_the_static_deflection() {
    // A 1 N tip force on the Patil cantilever: static δ = P·L³/(3·EI) = 0.068267 m (Euler–Bernoulli
    // closed form). β = 0.18 s gives ζ_1 = β·ω_1/2 = 0.2 on the first mode (ω_1 = 2.243 rad/s,
    // ref: shared/reference/benchmarks.md §1.2); after 35 s the transient is below 1e-6.
    // Tolerance 0.2 % (10 retained modes).
    let mut c = configure(patil_config(0.18, 10), "linear-modal", vec![]).expect("configures");
    let init = c.initial_outputs().expect("initial outputs");
    assert_eq!(init.beam_state.as_ref().map(|b| b.node_count), Some(33));
    let dt = 0.05;
    let mut z = 0.0;
    for k in 0..700 {
        let out = c
            .step(&step_req(
                k,
                dt,
                vec![tip_load("perturbation", TIP, [0.0, 0.0, 1.0])],
            ))
            .expect("steps");
        z = tip_z(&out);
    }
    let expect = L.powi(3) / (3.0 * EI);
    println!(
        "damped step load: tip z = {z:.6} m vs PL³/3EI = {expect:.6} m ({:+.4} %)",
        100.0 * (z - expect) / expect
    );
    assert!(((z - expect) / expect).abs() < 0.002);
}

#[test]
fn gravity_sag_settles_on_the_uniform_load_deflection() {
    // Gravity as dead loads: uniform w = m·g on the Patil cantilever, static tip deflection
    // δ = w·L⁴/(8·EI) (Euler–Bernoulli closed form); damped as above; tolerance 0.5 %.
    let g = 9.81;
    let mut c =
        configure(patil_config(0.18, 10), "linear-modal", vec![0.0, 0.0, -g]).expect("configures");
    let mut z = 0.0;
    for k in 0..700 {
        z = tip_z(&c.step(&step_req(k, 0.05, vec![])).expect("steps"));
    }
    let expect = -0.75 * g * L.powi(4) / (8.0 * EI);
    println!(
        "gravity sag: tip z = {z:.5} m vs wL⁴/8EI = {expect:.5} m ({:+.4} %)",
        100.0 * (z - expect) / expect
    );
    assert!(((z - expect) / expect).abs() < 0.005);
}

#[test]
fn undamped_free_vibration_oscillates_at_the_first_frequency() {
    // Undamped response to a step tip force oscillates about the static deflection at
    // ω_1 = 2.2428 rad/s (ref: shared/reference/benchmarks.md §1.2, closed form), peaking near
    // twice the static value. Period from the upward crossings of the mean over ~5 periods;
    // tolerance 0.5 %.
    let mut c = configure(patil_config(0.0, 10), "linear-modal", vec![]).expect("configures");
    let dt = 0.01;
    let mean = L.powi(3) / (3.0 * EI);
    let mut prev = 0.0 - mean;
    let mut crossings = Vec::new();
    let mut peak: f64 = 0.0;
    for k in 0..1500u64 {
        let out = c
            .step(&step_req(
                k,
                dt,
                vec![tip_load("perturbation", TIP, [0.0, 0.0, 1.0])],
            ))
            .expect("steps");
        let x = tip_z(&out) - mean;
        peak = peak.max(x + mean);
        if prev < 0.0 && x >= 0.0 {
            let t1 = (k + 1) as f64 * dt;
            crossings.push(t1 - dt * x / (x - prev));
        }
        prev = x;
    }
    assert!(crossings.len() >= 5, "{crossings:?}");
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    let w = 2.0 * std::f64::consts::PI / period;
    println!(
        "free vibration: ω = {w:.4} rad/s vs 2.2428 ({:+.3} %), peak/static = {:.4}",
        100.0 * (w - 2.2428) / 2.2428,
        peak / mean
    );
    assert!(((w - 2.2428) / 2.2428).abs() < 0.005);
    assert!(
        peak / mean > 1.9 && peak / mean < 2.1,
        "peak ratio {}",
        peak / mean
    );
}

#[test]
fn save_and_restore_reproduce_the_run_bit_for_bit() {
    // Determinism requirement of the protocol (brief: save/restore must be bit-exact).
    let cfg = patil_config(0.005, 10);
    let load = |k: u64| {
        vec![tip_load(
            "aero",
            TIP,
            [0.1 * (k as f64).sin(), 0.0, 1.0 + 0.01 * k as f64],
        )]
    };
    let mut a = configure(cfg.clone(), "linear-modal", vec![0.0, 0.0, -9.81]).expect("configures");
    a.initial_outputs().expect("initial");
    for k in 0..20 {
        a.step(&step_req(k, 0.01, load(k))).expect("steps");
    }
    let saved = a.save_state().expect("saves");
    let run = |c: &mut Box<dyn Component>| -> Vec<Vec<f64>> {
        (20..40)
            .map(|k| {
                let out = c.step(&step_req(k, 0.01, load(k))).expect("steps");
                let bs = out.outputs.beam_state.expect("beam_state");
                [
                    bs.position,
                    bs.orientation,
                    bs.velocity,
                    bs.acceleration,
                    bs.angular_velocity,
                    bs.angular_acceleration,
                ]
                .concat()
            })
            .collect()
    };
    let first = run(&mut a);
    a.restore_state(&saved).expect("restores");
    let again = run(&mut a);
    let mut fresh = configure(cfg, "linear-modal", vec![0.0, 0.0, -9.81]).expect("configures");
    fresh
        .restore_state(&saved)
        .expect("restores into a new component");
    let other = run(&mut fresh);
    let bits = |v: &Vec<Vec<f64>>| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&first), bits(&again));
    assert_eq!(bits(&first), bits(&other));
    assert!(first.iter().flatten().all(|x| x.is_finite()));
}

#[test]
fn a_repeated_step_request_redoes_the_step_from_its_start() {
    // Coupling iterations re-send step k: the result must be that of a single step k with the
    // last inputs (linear superposition makes the difference visible).
    let cfg = patil_config(0.0, 6);
    let mut a = configure(cfg.clone(), "linear-modal", vec![]).expect("configures");
    let mut b = configure(cfg, "linear-modal", vec![]).expect("configures");
    a.step(&step_req(0, 0.01, vec![])).expect("steps");
    b.step(&step_req(0, 0.01, vec![])).expect("steps");
    a.step(&step_req(
        1,
        0.01,
        vec![tip_load("aero", TIP, [0.0, 0.0, 5.0])],
    ))
    .expect("steps");
    let redo = a
        .step(&step_req(
            1,
            0.01,
            vec![tip_load("aero", TIP, [0.0, 0.0, 1.0])],
        ))
        .expect("redo");
    let once = b
        .step(&step_req(
            1,
            0.01,
            vec![tip_load("aero", TIP, [0.0, 0.0, 1.0])],
        ))
        .expect("steps");
    assert_eq!(tip_z(&redo).to_bits(), tip_z(&once).to_bits());
    assert!(tip_z(&once) > 0.0);
    // Skipping ahead is refused.
    let e = a.step(&step_req(5, 0.01, vec![])).expect_err("must refuse");
    assert!(e.to_string().contains("step 5"), "{e}");
}

#[test]
fn initial_outputs_carry_topology_and_reference_geometry() {
    // Brief conventions: parent −1 at the root, undeformed positions/orientations, names; the
    // orientation quaternion turns local x into the member direction (+y for the Patil wing).
    let mut c = configure(patil_config(0.0, 4), "linear-modal", vec![]).expect("configures");
    let out = c.initial_outputs().expect("initial");
    let bs = out.beam_state.expect("beam_state");
    assert_eq!(bs.parent.len(), 33);
    assert_eq!(bs.parent[0], -1);
    assert_eq!(bs.parent[5], 4);
    assert_eq!(bs.node_name[32], "wing:32");
    assert!((bs.undeformed_position[3 * 32 + 1] - 16.0).abs() < 1e-12);
    let q = &bs.undeformed_orientation[4..8];
    let uq = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q[0], q[1], q[2], q[3],
    ));
    let x = uq * nalgebra::Vector3::x();
    assert!((x - nalgebra::Vector3::y()).norm() < 1e-12, "{x}");
    assert_eq!(bs.orientation, bs.undeformed_orientation);
    let d = c.description();
    assert_eq!(d.role, "structure");
    assert_eq!(d.inputs[0].name, "loads");
    assert_eq!(d.outputs[0].shape, vec![33, 3]);
    assert_eq!(d.outputs[1].shape, vec![33, 4]);
}

#[test]
fn bad_inputs_are_refused_with_their_source_and_node() {
    let mut c = configure(patil_config(0.0, 4), "linear-modal", vec![]).expect("configures");
    let e = c
        .step(&step_req(
            0,
            0.01,
            vec![tip_load("aero", TIP, [0.0, f64::NAN, 0.0])],
        ))
        .expect_err("NaN refused")
        .to_string();
    assert!(
        e.contains("aero") && e.contains("non-finite") && e.contains("step 0"),
        "{e}"
    );
    let e = c
        .step(&step_req(
            0,
            0.01,
            vec![tip_load("propeller", 99, [0.0, 0.0, 1.0])],
        ))
        .expect_err("node refused")
        .to_string();
    assert!(e.contains("propeller") && e.contains("node 99"), "{e}");
    let mut hub = tip_load("propeller", 3, [1.0, 0.0, 0.0]);
    hub.frame = v1::Frame::Hub as i32;
    let e = c
        .step(&step_req(0, 0.01, vec![hub]))
        .expect_err("frame refused")
        .to_string();
    assert!(e.contains("Hub"), "{e}");
    let mut short = tip_load("aero", 3, [1.0, 0.0, 0.0]);
    short.moment.pop();
    assert!(c.step(&step_req(0, 0.01, vec![short])).is_err());
    let e = c
        .step(&step_req(0, f64::NAN, vec![]))
        .expect_err("dt refused")
        .to_string();
    assert!(e.contains("dt"), "{e}");
    // The refused steps left the state untouched: step 0 is still next.
    assert!(c.step(&step_req(0, 0.01, vec![])).is_ok());
    assert!(c.restore_state(b"{not json").is_err());
    let Err(e) = configure(patil_config(0.0, 4), "spaghetti", vec![]) else {
        panic!("unknown model accepted")
    };
    assert!(e.to_string().contains("spaghetti"), "{e}");
    let Err(e) = configure("beam = 3".into(), "linear-modal", vec![]) else {
        panic!("bad config accepted")
    };
    assert!(e.to_string().contains("beam"), "{e}");
    let Err(e) = configure(patil_config(0.0, 4), "linear-modal", vec![0.0, 1.0]) else {
        panic!("bad gravity accepted")
    };
    assert!(e.to_string().contains("gravity"), "{e}");
    for model in ["linear-modal", "strain-based"] {
        for (until, beta, what) in [
            (-1.0, 0.1, "settling.until"),
            (1.0, f64::NAN, "settling.damping_beta"),
        ] {
            let bad = Settling {
                until,
                damping_beta: beta,
            };
            let Err(e) = configure(patil_settling_config(0.0, 4, Some(bad)), model, vec![]) else {
                panic!("{model}: {bad:?} accepted")
            };
            assert!(e.to_string().contains(what), "{model}: {e}");
        }
    }
}

#[test]
fn settling_damps_the_start_and_then_hands_over_to_the_model_damping() {
    // The Patil cantilever, undamped (β = 0), takes a 1 N step tip force at t = 0, with a
    // settling phase of β_s = 0.4/ω₁ (ζ₁ = β_s·ω₁/2 = 0.2, ω₁ = 2.2428 rad/s, ref:
    // shared/reference/benchmarks.md §1.2) until T_s = 5 s. A linear oscillator's step response
    // (closed form) y = x − x_s = −x_s·e^{−ζωt}(cos ω_d·t + ζω/ω_d·sin ω_d·t),
    // ẏ = x_s·ω²/ω_d·e^{−ζωt}·sin ω_d·t leaves the undamped oscillation of amplitude
    // r·x_s = √(y² + (ẏ/ω)²) at T_s; the higher modes are overdamped in the phase (ζ₂ = 1.25)
    // and gone. So after T_s the tip oscillates at r = 0.1107 of the amplitude it has without
    // the phase, within 5 % (the higher modes' few per cent of the tip's response, in the run
    // without), and undamped: over four periods its two halves' amplitudes within 1 %.
    let w: f64 = 2.2428;
    let (zeta, t_s, dt): (f64, f64, f64) = (0.2, 5.0, 0.02);
    let wd = w * (1.0 - zeta * zeta).sqrt();
    let env = (-zeta * w * t_s).exp();
    let y = -env * ((wd * t_s).cos() + zeta * w / wd * (wd * t_s).sin());
    let yd = env * w * w / wd * (wd * t_s).sin();
    let r = (y * y + (yd / w).powi(2)).sqrt();
    let settling = Settling {
        until: t_s,
        damping_beta: 2.0 * zeta / w,
    };
    let period = 2.0 * std::f64::consts::PI / w;
    // Half the peak-to-peak of the tip about its mean over [t_s, t_s + 2 periods) and the
    // next two periods.
    let amplitudes = |model: &str, settling: Option<Settling>| -> [f64; 2] {
        let mut c =
            configure(patil_settling_config(0.0, 10, settling), model, vec![]).expect("configures");
        c.initial_outputs().expect("initial outputs");
        let n = ((t_s + 4.0 * period) / dt).ceil() as u64;
        let mut win = [(f64::INFINITY, f64::NEG_INFINITY); 2];
        for k in 0..n {
            let out = c
                .step(&step_req(
                    k,
                    dt,
                    vec![tip_load("perturbation", TIP, [0.0, 0.0, 1.0])],
                ))
                .expect("steps");
            let t = (k + 1) as f64 * dt;
            if t > t_s {
                let w = &mut win[usize::from(t > t_s + 2.0 * period)];
                let z = tip_z(&out);
                *w = (w.0.min(z), w.1.max(z));
            }
        }
        win.map(|(lo, hi)| 0.5 * (hi - lo))
    };
    for model in ["linear-modal", "strain-based"] {
        let free = amplitudes(model, None);
        let settled = amplitudes(model, Some(settling));
        let ratio = settled[0] / free[0];
        println!(
            "{model}: tip amplitude after settling {:.4e} m against {:.4e} m without: {ratio:.4} (closed form {r:.4}); next two periods {:.4e} m",
            settled[0], free[0], settled[1]
        );
        assert!(
            (ratio / r - 1.0).abs() < 0.05,
            "{model}: ratio {ratio} against {r}"
        );
        assert!(
            (settled[1] / settled[0] - 1.0).abs() < 0.01,
            "{model}: {settled:?} (the model's β = 0 after the phase)"
        );
    }
}
