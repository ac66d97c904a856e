//! Helpers shared by the aero-node integration tests: wire messages for a straight beam.
#![allow(dead_code)]

pub mod uvlm;

use aero_node::beam::{BeamGeometry, BeamMotion};
use nalgebra::{UnitQuaternion, Vector3};
use schemas::v1;

/// Nodes along +y from the origin, `n` elements of `span / n`.
pub fn straight_beam(n: usize, span: f64) -> BeamGeometry {
    let pts: Vec<Vector3<f64>> = (0..=n)
        .map(|i| Vector3::new(0.0, span * i as f64 / n as f64, 0.0))
        .collect();
    BeamGeometry::from_points(&pts)
}

/// A configure request for `model` with the given config TOML and beam.
pub fn configure_request(
    model: &str,
    config: &str,
    beam: &v1::BeamState,
    u: [f64; 3],
    rho: f64,
    dt: f64,
    files: Vec<(String, Vec<u8>)>,
) -> v1::ConfigureRequest {
    v1::ConfigureRequest {
        run_id: "test".into(),
        role: "aero".into(),
        model: model.into(),
        config_toml: config.into(),
        files: files
            .into_iter()
            .map(|(path, content)| v1::CaseFile { path, content })
            .collect(),
        t0: 0.0,
        dt,
        steps: 10,
        gravity: vec![0.0, 0.0, 0.0],
        freestream: u.to_vec(),
        air_density: rho,
        initial_inputs: Some(v1::Exchange {
            beam_state: Some(beam.clone()),
            ..Default::default()
        }),
        lockstep: false,
    }
}

/// A step request carrying a beam state.
pub fn step_request(step: u64, dt: f64, beam: v1::BeamState) -> v1::StepRequest {
    v1::StepRequest {
        run_id: "test".into(),
        step,
        t: step as f64 * dt,
        dt,
        iteration: 0,
        inputs: Some(v1::Exchange {
            beam_state: Some(beam),
            ..Default::default()
        }),
    }
}

/// The rigid motion of `g` rotated by `rot` about the origin, with angular velocity `omega`
/// and the velocity field ω × x plus `v0`.
pub fn rigid_motion(
    g: &BeamGeometry,
    rot: UnitQuaternion<f64>,
    omega: Vector3<f64>,
    v0: Vector3<f64>,
) -> BeamMotion {
    let position: Vec<Vector3<f64>> = g.position.iter().map(|p| rot * p).collect();
    BeamMotion {
        velocity: position.iter().map(|p| v0 + omega.cross(p)).collect(),
        position,
        orientation: g.orientation.iter().map(|q| rot * q).collect(),
        angular_velocity: vec![omega; g.position.len()],
    }
}

/// Forces and moments of the single "aero" NodalLoads of an exchange, as vectors.
pub fn loads_of(ex: &v1::Exchange) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    assert_eq!(ex.loads.len(), 1);
    let l = &ex.loads[0];
    assert_eq!(l.source, "aero");
    assert_eq!(l.frame, v1::Frame::Body as i32);
    assert_eq!(l.kind, v1::LoadKind::Dead as i32);
    let f = l
        .force
        .chunks_exact(3)
        .map(|c| Vector3::new(c[0], c[1], c[2]))
        .collect();
    let m = l
        .moment
        .chunks_exact(3)
        .map(|c| Vector3::new(c[0], c[1], c[2]))
        .collect();
    (f, m)
}
