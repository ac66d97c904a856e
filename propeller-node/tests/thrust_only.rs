//! `model = "thrust-only"` through the bus face (`Factory`).

mod common;
use common::*;
use nalgebra::{Matrix3, Rotation3, Vector3};
use propeller_node::component::Factory;
use schemas::component::{ComponentError, ComponentFactory};

const RHO: f64 = 1.225;
const D: f64 = 0.2794;
const RPM: f64 = 6000.0;

fn config(extra: &str) -> String {
    format!(
        r#"
[[propellers]]
name = "P1"
node = 1
offset = [-0.2, 0.0, -0.03]
axis = [-1.0, 0.0, 0.0]
rpm = {RPM}
diameter = {D}
spin = "cw"
ct_file = "propellers/apc.csv"
cp_file = "propellers/apc.csv"
{extra}
"#
    )
}

fn files() -> Vec<(&'static str, &'static str)> {
    vec![("propellers/apc.csv", APC_CSV)]
}

/// At a tabulated J the thrust is exactly ρ·n²·D⁴·C_T and Q = ρn³D⁵C_P/(2πn).
/// ref: shared/reference/propeller.md §2 (J = 0.39: C_T = 0.0604, C_P = 0.0338).
#[test]
fn thrust_equals_rho_n2_d4_ct_at_tabulated_j() {
    let n = RPM / 60.0;
    let v = 0.39 * n * D; // J = 0.39
    let req = request(
        "thrust-only",
        &config(""),
        &files(),
        beam(3, &Matrix3::identity()),
        [v, 0.0, 0.0],
        0.01,
    );
    let mut c = Factory.configure(&req).expect("configure");
    let out = c.initial_outputs().expect("initial outputs");
    let hub = &out.hub_loads.as_ref().unwrap().hubs[0];
    let t_expected = RHO * n * n * D.powi(4) * 0.0604;
    let q_expected = RHO * n.powi(3) * D.powi(5) * 0.0338 / (2.0 * std::f64::consts::PI * n);
    // Tolerance: round-off only (1e-12 relative).
    assert!(
        (hub.thrust - t_expected).abs() < 1e-12 * t_expected,
        "T = {} vs {t_expected}",
        hub.thrust
    );
    assert!(
        (hub.torque - q_expected).abs() < 1e-12 * q_expected,
        "Q = {} vs {q_expected}",
        hub.torque
    );
    assert!((hub.advance_ratio - 0.39).abs() < 1e-12);
    // Force along the axis (forward, −x); torque reaction opposite to the cw spin vector (+axis).
    let f = v3(&hub.force);
    assert!((f - Vector3::new(-t_expected, 0.0, 0.0)).norm() < 1e-12 * t_expected);
    let arm = Vector3::new(-0.2, 0.0, -0.03);
    let m_expected = arm.cross(&f) - q_expected * Vector3::new(-1.0, 0.0, 0.0);
    assert!((v3(&hub.moment) - m_expected).norm() < 1e-12);
    // The nodal load carries the same force at node 1, dead, body frame.
    let l = &out.loads[0];
    assert_eq!(l.source, "propeller");
    assert_eq!(l.node, vec![1]);
    assert_eq!(l.kind, schemas::v1::LoadKind::Dead as i32);
    assert!((v3(&l.force) - f).norm() < 1e-12);
}

/// The interpolated values of propeller.md §2's [D] table: 6000 RPM, V = 12.5 m/s →
/// T = 3.703 N, Q = 0.1002 N·m (4 significant figures: tolerance 0.05 %).
/// ref: shared/reference/propeller.md §2
#[test]
fn thrust_matches_reference_interpolation_at_12_5_mps() {
    let req = request(
        "thrust-only",
        &config(""),
        &files(),
        beam(3, &Matrix3::identity()),
        [12.5, 0.0, 0.0],
        0.01,
    );
    let mut c = Factory.configure(&req).unwrap();
    let hub = c.initial_outputs().unwrap().hub_loads.unwrap().hubs[0].clone();
    assert!(
        (hub.thrust - 3.703).abs() < 5e-4 * 3.703,
        "T = {}",
        hub.thrust
    );
    assert!(
        (hub.torque - 0.1002).abs() < 5e-4 * 0.1002,
        "Q = {}",
        hub.torque
    );
    assert!((hub.advance_ratio - 0.4474).abs() < 1e-4);
}

/// The thrust is a follower: when the node turns by R (relative to its undeformed frame C0,
/// here not the identity), the thrust direction and the arm turn by R, and J follows the
/// axial inflow U·cos θ. Analytic, tolerance 1e-12.
#[test]
fn thrust_rotates_with_the_node() {
    let c0 = Rotation3::from_euler_angles(0.3, -0.2, 1.1).into_inner();
    let n = RPM / 60.0;
    let theta: f64 = 30f64.to_radians();
    let u = 0.29 * n * D / theta.cos(); // J = 0.29 after the pitch-up: C_T = 0.0755
    let req = request(
        "thrust-only",
        &config(""),
        &files(),
        beam(3, &c0),
        [u, 0.0, 0.0],
        0.01,
    );
    let mut c = Factory.configure(&req).unwrap();
    c.initial_outputs().unwrap();
    let r = Rotation3::from_axis_angle(&Vector3::y_axis(), theta).into_inner();
    let mut bs = beam(3, &c0);
    let x1 = Vector3::new(0.01, 1.02, 0.05);
    set_node(
        &mut bs,
        1,
        &(r * c0),
        x1,
        Vector3::zeros(),
        Vector3::zeros(),
    );
    let out = c.step(&step_request(1, 0.01, bs)).unwrap();
    let hub = &out.outputs.hub_loads.unwrap().hubs[0];
    let axis = r * Vector3::new(-1.0, 0.0, 0.0);
    let t_expected = RHO * n * n * D.powi(4) * 0.0755;
    assert!(
        (hub.advance_ratio - 0.29).abs() < 1e-12,
        "J = {}",
        hub.advance_ratio
    );
    assert!((v3(&hub.force) - t_expected * axis).norm() < 1e-12 * t_expected);
    let arm = r * Vector3::new(-0.2, 0.0, -0.03);
    let q = hub.torque;
    let m_expected = arm.cross(&(t_expected * axis)) - q * axis;
    assert!((v3(&hub.moment) - m_expected).norm() < 1e-12);
}

/// Hub motion enters the inflow: a node moving forward at 3 m/s adds 3 m/s to V
/// (J = (U + 3)/(nD)). Analytic, tolerance 1e-12.
#[test]
fn hub_velocity_adds_to_the_inflow() {
    let n = RPM / 60.0;
    let req = request(
        "thrust-only",
        &config(""),
        &files(),
        beam(3, &Matrix3::identity()),
        [10.0, 0.0, 0.0],
        0.01,
    );
    let mut c = Factory.configure(&req).unwrap();
    let mut bs = beam(3, &Matrix3::identity());
    // Node 1 moves forward (−x) at 3 m/s and spins about z at 2 rad/s: the hub (arm −0.2 x)
    // gains ω × r = 2 ẑ × (−0.2 x̂) = −0.4 ŷ, which is not axial.
    set_node(
        &mut bs,
        1,
        &Matrix3::identity(),
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(-3.0, 0.0, 0.0),
        Vector3::new(0.0, 0.0, 2.0),
    );
    let out = c.step(&step_request(1, 0.01, bs)).unwrap();
    let hub = &out.outputs.hub_loads.unwrap().hubs[0];
    assert!((hub.advance_ratio - 13.0 / (n * D)).abs() < 1e-12);
}

#[test]
fn refuses_bad_configs_and_inputs() {
    let bs = beam(3, &Matrix3::identity());
    let bad_rpm = config("").replace("rpm = 6000", "rpm = 0");
    let e = Factory
        .configure(&request(
            "thrust-only",
            &bad_rpm,
            &files(),
            bs.clone(),
            [10.0, 0.0, 0.0],
            0.01,
        ))
        .err()
        .unwrap();
    assert!(
        matches!(&e, ComponentError::Invalid(m) if m.contains("rpm")),
        "{e}"
    );
    let bad_node = config("").replace("node = 1", "node = 7");
    let e = Factory
        .configure(&request(
            "thrust-only",
            &bad_node,
            &files(),
            bs.clone(),
            [10.0, 0.0, 0.0],
            0.01,
        ))
        .err()
        .unwrap();
    assert!(
        matches!(&e, ComponentError::Invalid(m) if m.contains("node 7")),
        "{e}"
    );
    let e = Factory
        .configure(&request(
            "thrust-only",
            &config("colour = 3"),
            &files(),
            bs.clone(),
            [10.0, 0.0, 0.0],
            0.01,
        ))
        .err()
        .unwrap();
    assert!(
        matches!(&e, ComponentError::Invalid(m) if m.contains("colour")),
        "{e}"
    );
    let e = Factory
        .configure(&request(
            "thrust-only",
            &config(""),
            &[],
            bs.clone(),
            [10.0, 0.0, 0.0],
            0.01,
        ))
        .err()
        .unwrap();
    assert!(
        matches!(&e, ComponentError::Invalid(m) if m.contains("propellers/apc.csv")),
        "{e}"
    );
    let mut c = Factory
        .configure(&request(
            "thrust-only",
            &config(""),
            &files(),
            bs.clone(),
            [10.0, 0.0, 0.0],
            0.01,
        ))
        .unwrap();
    let mut nan = bs.clone();
    nan.velocity[4] = f64::NAN;
    let e = c.step(&step_request(1, 0.01, nan)).err().unwrap();
    assert!(
        matches!(&e, ComponentError::Invalid(m) if m.contains("velocity")),
        "{e}"
    );
}

/// Out-of-table J clamps with one warning; save/restore reproduces the outputs bit for bit.
#[test]
fn clamps_once_and_restores_bit_exact() {
    let n = RPM / 60.0;
    let v = 0.9 * n * D; // beyond the table's J = 0.70
    let bs = beam(3, &Matrix3::identity());
    let mut c = Factory
        .configure(&request(
            "thrust-only",
            &config(""),
            &files(),
            bs.clone(),
            [v, 0.0, 0.0],
            0.01,
        ))
        .unwrap();
    let mut moving = bs.clone();
    let run = |c: &mut Box<dyn schemas::component::Component>,
               k: u64,
               bs: &mut schemas::v1::BeamState| {
        let w = Vector3::new(0.0, 0.1 * k as f64, 0.0);
        let r = Rotation3::new(w * 0.3).into_inner();
        set_node(
            bs,
            1,
            &r,
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(0.0, 0.0, 0.1 * k as f64),
            w,
        );
        c.step(&step_request(k, 0.01, bs.clone())).unwrap()
    };
    let first = run(&mut c, 1, &mut moving);
    assert_eq!(first.warnings.len(), 2, "{:?}", first.warnings); // C_T and C_P once each
    assert_eq!(
        first.outputs.hub_loads.as_ref().unwrap().hubs[0].thrust,
        0.0
    ); // C_T(0.70) = 0
    let saved = c.save_state().unwrap();
    let a: Vec<_> = (2..5).map(|k| run(&mut c, k, &mut moving)).collect();
    assert!(a.iter().all(|s| s.warnings.is_empty()));
    c.restore_state(&saved).unwrap();
    let b: Vec<_> = (2..5).map(|k| run(&mut c, k, &mut moving)).collect();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.outputs, y.outputs);
        assert_eq!(x.warnings, y.warnings);
    }
}
