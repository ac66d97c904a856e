//! `model = "ll-vvp"` through the bus face: save/restore, refusals, outputs.

mod common;
use common::*;
use nalgebra::Matrix3;
use propeller_node::component::Factory;
use schemas::component::{ComponentError, ComponentFactory};
use schemas::v1;

const GEOM: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../cases/propellers/apc11x55e_standin_geometry.csv"
));
const POLAR: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../cases/propellers/naca4412_re1.5e6_polar.csv"
));

fn config(rpm: f64, node: u32) -> String {
    format!(
        r#"
substeps = 2
core_radius = 0.0195
cutoff_radius = 0.5
[[propellers]]
name = "P1"
node = {node}
offset = [-0.2574, 0.0, -0.023]
rpm = {rpm}
spin = "ccw"
diameter = 0.2794
geometry_file = "g.csv"
polar_file = "p.csv"
mass = 0.023
polar_inertia = 1.4914e-4
"#
    )
}

fn files() -> Vec<(&'static str, &'static str)> {
    vec![("g.csv", GEOM), ("p.csv", POLAR)]
}

/// One X-HALE propeller at 6000 RPM on node 1 of a 3-node beam at rest, 13 m/s.
fn propeller_at_rest(dt: f64) -> v1::ConfigureRequest {
    propeller_with(&config(6000.0, 1), &files(), dt)
}

/// As [`propeller_at_rest`] with this config and these files.
fn propeller_with(cfg: &str, files: &[(&str, &str)], dt: f64) -> v1::ConfigureRequest {
    request(
        "ll-vvp",
        cfg,
        files,
        beam(3, &Matrix3::identity()),
        [13.0, 0.0, 0.0],
        dt,
    )
}

/// Save after 4 steps, run 3, restore, run the same 3: bit-identical outputs.
#[test]
fn save_restore_is_bit_exact() {
    let dt = 2e-3;
    let req = propeller_at_rest(dt);
    let mut c = Factory.configure(&req).unwrap();
    let init = c.initial_outputs().unwrap();
    assert_eq!(init.hub_loads.as_ref().unwrap().hubs.len(), 1);
    for k in 0..4 {
        c.step(&step_request(k, dt, beam(3, &Matrix3::identity())))
            .unwrap();
    }
    let saved = c.save_state().unwrap();
    let run = |c: &mut Box<dyn schemas::component::Component>| -> Vec<v1::Exchange> {
        (4..7)
            .map(|k| {
                c.step(&step_request(k, dt, beam(3, &Matrix3::identity())))
                    .unwrap()
                    .outputs
            })
            .collect()
    };
    let a = run(&mut c);
    c.restore_state(&saved).unwrap();
    let b = run(&mut c);
    assert_eq!(a, b);
    let p = a[2].particles.as_ref().unwrap();
    assert!(p.count > 100, "the wake grows: {} particles", p.count);
    assert_eq!(p.position.len(), 3 * p.count as usize);
    assert_eq!(p.blades.as_ref().unwrap().gamma.len(), 2 * 4);
    // Thrust forward (−x) on the attachment node, positive torque absorbed.
    let hub = &a[2].hub_loads.as_ref().unwrap().hubs[0];
    assert!(
        hub.thrust > 0.0 && hub.force[0] < 0.0 && hub.torque > 0.0,
        "{hub:?}"
    );
}

#[test]
fn refuses_bad_input() {
    let bs = beam(3, &Matrix3::identity());
    let e = Factory
        .configure(&request(
            "ll-vvp",
            &config(0.0, 1),
            &files(),
            bs.clone(),
            [13.0, 0.0, 0.0],
            1e-3,
        ))
        .err()
        .unwrap();
    assert!(
        matches!(&e, ComponentError::Invalid(m) if m.contains("rpm")),
        "{e}"
    );
    let e = Factory
        .configure(&request(
            "ll-vvp",
            &config(6000.0, 9),
            &files(),
            bs.clone(),
            [13.0, 0.0, 0.0],
            1e-3,
        ))
        .err()
        .unwrap();
    assert!(
        matches!(&e, ComponentError::Invalid(m) if m.contains("node 9")),
        "{e}"
    );
    let mut c = Factory
        .configure(&request(
            "ll-vvp",
            &config(6000.0, 1),
            &files(),
            bs.clone(),
            [13.0, 0.0, 0.0],
            1e-3,
        ))
        .unwrap();
    let mut req = step_request(0, 1e-3, bs);
    req.inputs.as_mut().unwrap().vorticity = Some(v1::LiftingSurfaceVorticity {
        frame: v1::Frame::Body as i32,
        surfaces: vec![v1::SurfaceVorticity {
            name: "wing".into(),
            rows: 1,
            cols: 1,
            vertex: vec![
                0.0,
                0.0,
                0.0,
                0.0,
                1.0,
                0.0,
                0.1,
                0.0,
                0.0,
                0.1,
                1.0,
                f64::NAN,
            ],
            gamma: vec![1.0],
            ..Default::default()
        }],
        freestream: vec![13.0, 0.0, 0.0],
    });
    let e = c.step(&req).err().unwrap();
    assert!(
        matches!(&e, ComponentError::Invalid(m) if m.contains("wing") && m.contains("vertex")),
        "{e}"
    );
}

/// Trim iterations run the rotor before t0 on a clock of its own: after N trim iterations, step
/// j is step N + j of a run that started N steps earlier (the same wake, the same azimuth), to
/// rounding; each trim iteration answers the mean hub loads over the last revolution.
#[test]
fn trim_iterations_are_the_steps_of_an_earlier_start() {
    let dt = 2e-3;
    let n = 6u64;
    let req = propeller_at_rest(dt);
    let rest = || beam(3, &Matrix3::identity());
    let mut trimmed = Factory.configure(&req).unwrap();
    let mut earlier = Factory.configure(&req).unwrap();
    let mut per_step = Vec::new();
    for k in 0..n {
        let mut t = step_request(k, dt, rest());
        t.t = 0.0;
        let answer = trimmed.trim(&t).unwrap().outputs;
        let own = earlier.step(&step_request(k, dt, rest())).unwrap().outputs;
        per_step.push(own.hub_loads.unwrap().hubs[0].thrust);
        // 6000 rpm: one revolution is 5 steps of 2 ms.
        let m = per_step.len().min(5);
        let mean = per_step[per_step.len() - m..].iter().sum::<f64>() / m as f64;
        let got = answer.hub_loads.unwrap().hubs[0].thrust;
        assert!(
            (got - mean).abs() <= 1e-9 * mean.abs(),
            "trim {k}: {got} vs mean {mean}"
        );
    }
    for j in 0..3 {
        let a = trimmed.step(&step_request(j, dt, rest())).unwrap().outputs;
        let b = earlier
            .step(&step_request(n + j, dt, rest()))
            .unwrap()
            .outputs;
        let (ha, hb) = (&a.hub_loads.unwrap().hubs[0], &b.hub_loads.unwrap().hubs[0]);
        assert!(
            (ha.thrust - hb.thrust).abs() < 1e-9 * hb.thrust.abs(),
            "step {j}: thrust {} after the trim vs {} at step {}",
            ha.thrust,
            hb.thrust,
            n + j
        );
        let (pa, pb) = (a.particles.unwrap(), b.particles.unwrap());
        assert_eq!(pa.count, pb.count);
        let worst = pa
            .position
            .iter()
            .zip(&pb.position)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(worst < 1e-10, "step {j}: particles {worst:e} m apart");
    }
}

/// The particle field sent on the bus closes the blades' vortex lines. Kelvin: the shed, trailing
/// and bound vorticity of a lifting line form closed lines, so the total vector vorticity of the
/// exchanged system, Σα over the particles plus Σ Γ·(end − start) over the bound segments, is
/// zero — up to what the classical stretching term changes in the older particles. The field
/// includes the piece the blades trailed since the last shedding (`LlVvp::pending_sheet`):
/// without it the trailing lines would start one sub-step (36°) behind the blades. Expected for
/// the first three steps from rest: |Σ| below 3e-4 of Σ|Γ·l| over the bound segments (measured
/// 0.9e-4–1.4e-4; without the pending piece 9.4e-4 — the two blades' gaps nearly cancel, so the
/// margin is 3× either way), and the exchanged count larger than the state's ("particles"
/// metric).
#[test]
fn exchanged_field_closes_the_vortex_lines() {
    let dt = 2e-3;
    let mut p = Factory.configure(&propeller_at_rest(dt)).unwrap();
    let rest = || beam(3, &Matrix3::identity());
    for k in 0..3 {
        let out = p.step(&step_request(k, dt, rest())).unwrap();
        let f = out.outputs.particles.unwrap();
        let b = f.blades.as_ref().unwrap();
        let mut total = nalgebra::Vector3::zeros();
        for a in f.strength.chunks_exact(3) {
            total += v3(a);
        }
        let mut bound = 0.0;
        for (i, g) in b.gamma.iter().enumerate() {
            let l = v3(&b.end[3 * i..3 * i + 3]) - v3(&b.start[3 * i..3 * i + 3]);
            total += *g * l;
            bound += (*g * l).norm();
        }
        let state = out.metrics.iter().find(|m| m.0 == "particles").unwrap().1;
        eprintln!(
            "step {k}: |Σα + ΣΓl| = {:.3e} m³/s against Σ|Γl| = {bound:.3e}; {} exchanged, {state} in the state",
            total.norm(),
            f.count
        );
        assert!(
            total.norm() < 3e-4 * bound,
            "step {k}: open vortex lines, |Σ| = {:e}",
            total.norm()
        );
        assert!(f.count as f64 > state);
    }
}

/// A particle whose strength leaves the bound (`max_strength`, here below what the blades shed)
/// stops the run with an error naming the propeller and the step, instead of returning loads.
#[test]
fn a_blown_up_particle_stops_the_run_naming_propeller_and_step() {
    let dt = 2e-3;
    let cfg = format!("max_strength = 1e-9\n{}", config(6000.0, 1));
    let mut c = Factory
        .configure(&propeller_with(&cfg, &files(), dt))
        .unwrap();
    let e = c
        .step(&step_request(0, dt, beam(3, &Matrix3::identity())))
        .expect_err("the first shed particles exceed 1e-9 m³/s");
    assert!(
        matches!(&e, ComponentError::Failed(m)
            if m.contains("propeller `P1`") && m.contains("step 0") && m.contains("blew up")),
        "{e}"
    );
}

/// The step's `max_alpha` metric is the strength the blow-up check compares with
/// `max_strength`: the same first step fails with `max_strength` 1 % below it and runs with it
/// 1 % above (so a recording shows a blow-up coming as this metric's growth).
#[test]
fn max_alpha_is_what_the_blow_up_check_sees() {
    let dt = 2e-3;
    let run = |extra: &str| {
        let cfg = format!("{extra}{}", config(6000.0, 1));
        let mut c = Factory
            .configure(&propeller_with(&cfg, &files(), dt))
            .unwrap();
        c.step(&step_request(0, dt, beam(3, &Matrix3::identity())))
    };
    let out = run("").expect("a step at the default max_strength");
    let m = out.metrics.iter().find(|m| m.0 == "max_alpha").unwrap().1;
    assert!(m > 0.0 && m < 1.0, "max_alpha = {m}");
    assert!(run(&format!("max_strength = {}\n", 0.99 * m)).is_err());
    assert!(run(&format!("max_strength = {}\n", 1.01 * m)).is_ok());
}

/// Blade sections below the polar's Reynolds range (a table at 1e6 and 2e6; the X-HALE blade
/// runs at ~1e5): the coefficients are clamped to the 1e6 table and the run warns once, naming
/// the propeller, over several steps; the loads stay finite.
#[test]
fn sections_outside_the_polars_re_range_warn_once() {
    let dt = 2e-3;
    let mut polar = String::from("alpha_deg,cl,cd,cm,re\n");
    for re in [1e6, 2e6] {
        for (a, cl, cd) in [
            (-30.0, -0.9, 0.30),
            (-10.0, -0.7, 0.02),
            (0.0, 0.4, 0.01),
            (10.0, 1.4, 0.02),
            (30.0, 1.0, 0.30),
        ] {
            polar += &format!("{a},{cl},{cd},0.0,{re}\n");
        }
    }
    let files = [("g.csv", GEOM), ("p.csv", polar.as_str())];
    let mut c = Factory
        .configure(&propeller_with(&config(6000.0, 1), &files, dt))
        .unwrap();
    let mut warned = Vec::new();
    for k in 0..3 {
        let out = c
            .step(&step_request(k, dt, beam(3, &Matrix3::identity())))
            .unwrap();
        let hub = &out.outputs.hub_loads.as_ref().unwrap().hubs[0];
        assert!(hub.thrust.is_finite() && hub.thrust > 0.0, "{hub:?}");
        warned.extend(
            out.warnings
                .into_iter()
                .filter(|w| w.contains("outside the polar's")),
        );
    }
    assert_eq!(warned.len(), 1, "{warned:?}");
    assert!(
        warned[0].contains("propeller `P1`") && warned[0].contains("clamped"),
        "{}",
        warned[0]
    );
}
