//! Helpers shared by the integration tests: a straight beam and configure requests.
#![allow(dead_code)]

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use schemas::v1;

pub const APC_CSV: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../cases/propellers/apc11x55e_jsbsim_ct_cp.csv"
));

/// Quaternion [w, x, y, z] of a rotation matrix.
pub fn quat(c: &Matrix3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_matrix(c);
    [q.w, q.i, q.j, q.k]
}

/// A straight beam of `n` nodes along +y, 1 m apart, local frames `c0`.
pub fn beam(n: usize, c0: &Matrix3<f64>) -> v1::BeamState {
    let mut pos = Vec::new();
    let mut ori = Vec::new();
    for i in 0..n {
        pos.extend_from_slice(&[0.0, i as f64, 0.0]);
        ori.extend_from_slice(&quat(c0));
    }
    v1::BeamState {
        node_count: n as u32,
        position: pos.clone(),
        orientation: ori.clone(),
        velocity: vec![0.0; 3 * n],
        acceleration: vec![0.0; 3 * n],
        angular_velocity: vec![0.0; 3 * n],
        angular_acceleration: vec![0.0; 3 * n],
        frame: v1::Frame::Body as i32,
        node_name: vec![],
        parent: (0..n as i32).map(|i| i - 1).collect(),
        undeformed_position: pos,
        undeformed_orientation: ori,
    }
}

/// Set node `i` of `bs`: rotation `c`, position shift `dx`, velocity, angular velocity.
pub fn set_node(
    bs: &mut v1::BeamState,
    i: usize,
    c: &Matrix3<f64>,
    x: Vector3<f64>,
    v: Vector3<f64>,
    w: Vector3<f64>,
) {
    bs.orientation[4 * i..4 * i + 4].copy_from_slice(&quat(c));
    bs.position[3 * i..3 * i + 3].copy_from_slice(x.as_slice());
    bs.velocity[3 * i..3 * i + 3].copy_from_slice(v.as_slice());
    bs.angular_velocity[3 * i..3 * i + 3].copy_from_slice(w.as_slice());
}

pub fn request(
    model: &str,
    config: &str,
    files: &[(&str, &str)],
    bs: v1::BeamState,
    freestream: [f64; 3],
    dt: f64,
) -> v1::ConfigureRequest {
    v1::ConfigureRequest {
        run_id: "test".into(),
        role: "propeller".into(),
        model: model.into(),
        config_toml: config.into(),
        files: files
            .iter()
            .map(|(p, c)| v1::CaseFile {
                path: p.to_string(),
                content: c.as_bytes().to_vec(),
            })
            .collect(),
        t0: 0.0,
        dt,
        steps: 10,
        gravity: vec![0.0, 0.0, -9.81],
        freestream: freestream.to_vec(),
        air_density: 1.225,
        initial_inputs: Some(v1::Exchange {
            beam_state: Some(bs),
            ..Default::default()
        }),
        lockstep: false,
    }
}

pub fn step_request(step: u64, dt: f64, bs: v1::BeamState) -> v1::StepRequest {
    v1::StepRequest {
        run_id: "test".into(),
        step,
        t: step as f64 * dt,
        dt,
        iteration: 0,
        inputs: Some(v1::Exchange {
            beam_state: Some(bs),
            ..Default::default()
        }),
    }
}

pub fn v3(x: &[f64]) -> Vector3<f64> {
    Vector3::new(x[0], x[1], x[2])
}
