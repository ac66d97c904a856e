//! Inertial and gyroscopic hub loads (paper §2.5) through the ll-vvp component, aerodynamics off.

mod common;
use common::*;
use nalgebra::{Matrix3, Vector3};
use propeller_node::component::Factory;
use schemas::component::ComponentFactory;

const GEOM: &str = "r_over_R,c_over_R,beta_deg\n0,0.15,20\n1,0.1,10\n";
const POLAR: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../cases/propellers/naca4412_re1.5e6_polar.csv"
));

fn config(blades: u32, mass: f64, jp: f64) -> String {
    format!(
        r#"
aerodynamics = false
gyroscopic = true
hub_mass_loads = true
[[propellers]]
name = "P"
node = 1
offset = [-0.2, 0.0, -0.028]
axis = [-1.0, 0.0, 0.0]
rpm = 6000.0
spin = "ccw"
diameter = 0.2794
blades = {blades}
segments = 4
geometry_file = "g.csv"
polar_file = "p.csv"
mass = {mass}
polar_inertia = {jp}
"#
    )
}

fn files() -> Vec<(&'static str, &'static str)> {
    vec![("g.csv", GEOM), ("p.csv", POLAR)]
}

/// Hub yawing at constant rate ω about body z with the rotor spinning at Ω about its axis:
/// the moment on the airframe is −ω × (J_p·Ω_vec), magnitude J_p·Ω·ω about body y (the axis
/// normal to both), exact at every azimuth for 3 blades and on the azimuth average for 2.
/// Analytic (rigid-body gyroscope; paper §2.5 eqs. 19–21); tolerance 0.5 % (issue 6).
#[test]
fn gyroscopic_moment_of_a_yawing_hub() {
    let jp = 1.4914e-4; // ref: shared/reference/propeller.md §2 (JSBSim ixx)
    let omega_spin = 6000.0 * std::f64::consts::PI / 30.0;
    let yaw = 0.5; // rad/s about body z
    for blades in [3u32, 2] {
        let req = request(
            "ll-vvp",
            &config(blades, 0.0, jp),
            &files(),
            beam(3, &Matrix3::identity()),
            [13.0, 0.0, 0.0],
            1e-3,
        );
        let mut c = Factory.configure(&req).expect("configure");
        let mut bs = beam(3, &Matrix3::identity());
        set_node(
            &mut bs,
            1,
            &Matrix3::identity(),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::zeros(),
            Vector3::new(0.0, 0.0, yaw),
        );
        // ccw: Ω_vec = −Ω·axis = +Ω x̂; expected −ω ẑ × (J Ω x̂) = −J Ω ω ŷ. The arm × F_hub
        // part vanishes (m_p = 0), so the whole moment is gyroscopic plus the centripetal
        // term of the blades, which is zero for a rotor symmetric about its axis.
        let expected = Vector3::new(0.0, -jp * omega_spin * yaw, 0.0);
        let steps = 40; // two revolutions at 1e-3 s... sampled at 20 azimuths per rev
        let mut mean = Vector3::zeros();
        for k in 0..steps {
            let out = c.step(&step_request(k, 0.5e-3, bs.clone())).unwrap();
            let hub = &out.outputs.hub_loads.unwrap().hubs[0];
            let m = v3(&hub.inertial_moment);
            if blades == 3 {
                assert!(
                    (m - expected).norm() < 5e-3 * expected.norm(),
                    "3 blades, step {k}: {m:?} vs {expected:?}"
                );
            }
            mean += m / steps as f64;
        }
        println!("{blades} blades: mean gyroscopic moment {mean:?}, expected {expected:?}");
        assert!(
            (mean - expected).norm() < 5e-3 * expected.norm(),
            "{blades} blades: {mean:?} vs {expected:?}"
        );
    }
}

/// A hub accelerating linearly: F = −m_p·a, moment about the node r × F (paper eq. 17–18).
/// Analytic; tolerance 1e-12 relative.
#[test]
fn linear_acceleration_gives_minus_m_a() {
    let mp = 0.023; // ref: shared/reference/propeller.md §1
    let req = request(
        "ll-vvp",
        &config(2, mp, 0.0),
        &files(),
        beam(3, &Matrix3::identity()),
        [13.0, 0.0, 0.0],
        1e-3,
    );
    let mut c = Factory.configure(&req).unwrap();
    let mut bs = beam(3, &Matrix3::identity());
    let a = Vector3::new(1.5, -2.0, 9.0);
    bs.acceleration[3..6].copy_from_slice(a.as_slice());
    let out = c.step(&step_request(1, 1e-3, bs)).unwrap();
    let hub = &out.outputs.hub_loads.unwrap().hubs[0];
    let f = v3(&hub.inertial_force);
    assert!((f + mp * a).norm() < 1e-12 * mp * a.norm(), "{f:?}");
    let arm = Vector3::new(-0.2, 0.0, -0.028);
    assert!((v3(&hub.inertial_moment) - arm.cross(&(-mp * a))).norm() < 1e-12);
    // Aerodynamics off: no aero loads, no particles.
    assert_eq!(v3(&hub.aero_force).norm(), 0.0);
    assert_eq!(out.outputs.particles.unwrap().count, 0);
}
