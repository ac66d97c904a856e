//! Cost of the strain-based beam's dynamic step: one Newton iteration (residual with the
//! inertial, stiffness and load terms, the generalised mass, the tangent factorisation and
//! solve) and one whole Newmark step, for straight cantilevers of 16, 32, 64 and 128 elements
//! and for the X-HALE case. Prints the figures; run with
//! `cargo bench -p structure-node --bench strain_step`.

use std::time::Instant;

use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};
use structure_node::strain::dense::Cholesky;
use structure_node::strain::inertia::MassPoints;
use structure_node::strain::kinematics::Kinematics;
use structure_node::strain::{
    LoadFrame, LoadKind, Loads, NodalLoad, SectionMass, StrainBeam, StrainSettings, StrainSystem,
};

/// Median wall time of `f` over enough repetitions to fill about `budget` seconds.
fn time<F: FnMut()>(mut f: F, budget: f64) -> f64 {
    let t0 = Instant::now();
    f();
    let once = t0.elapsed().as_secs_f64().max(1e-7);
    let reps = ((budget / once) as usize).clamp(3, 2000);
    let mut samples: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[reps / 2]
}

fn measure(name: &str, sys: &StrainSystem, loads: &Loads, dt: f64) {
    let n = sys.dof();
    // A moving state: a few steps under the load from rest.
    let mut state = sys
        .initial_state(0.0, vec![0.0; n], vec![0.0; n], loads)
        .expect("initial");
    for _ in 0..5 {
        state = sys.step(&state, loads, dt).expect("step").0;
    }
    let (eps, rate, acc) = (&state.strain, &state.rate, &state.accel);
    let t_kin = time(
        || drop(std::hint::black_box(Kinematics::evaluate(&sys.beam, eps))),
        0.3,
    );
    let t_res = time(
        || {
            drop(std::hint::black_box(sys.dynamic_residual(
                eps,
                rate,
                acc,
                loads,
                sys.damping_beta,
            )))
        },
        0.3,
    );
    let t_mass = time(
        || {
            let kin = Kinematics::evaluate(&sys.beam, eps);
            let mp = MassPoints::new(&sys.beam, &kin);
            drop(std::hint::black_box(mp.generalised_mass(&sys.beam, &kin)));
        },
        0.3,
    ) - t_kin;
    let kin = Kinematics::evaluate(&sys.beam, eps);
    let m = MassPoints::new(&sys.beam, &kin).generalised_mass(&sys.beam, &kin);
    let tangent = m / (0.25 * dt * dt) + &sys.stiffness;
    let r = vec![1.0; n];
    let t_fact = time(
        || {
            let f = Cholesky::new(&tangent, "bench").expect("spd");
            drop(std::hint::black_box(f.solve(&r)));
        },
        0.3,
    );
    let mut iters = 0;
    let t_step = time(
        || {
            let (_, rep) = sys.step(&state, loads, dt).expect("step");
            iters = rep.iterations;
        },
        0.5,
    );
    println!(
        "{name:>22} {:>5} dof | kinematics {:>9.1} µs | residual {:>9.1} µs | mass {:>9.1} µs | factor+solve {:>9.1} µs | \
         Newton iteration {:>9.1} µs | step {:>9.1} µs ({iters} iterations)",
        n,
        1e6 * t_kin,
        1e6 * t_res,
        1e6 * t_mass,
        1e6 * t_fact,
        1e6 * (t_res + t_mass + t_fact),
        1e6 * t_step
    );
}

fn main() {
    println!("strain-based beam, one dynamic step (Newmark, dt as given), medians:");
    for &ne in &[16usize, 32, 64, 128] {
        let mass = SectionMass {
            m: 0.75,
            cg: Vector3::new(0.0, 0.02, 0.0),
            inertia: Matrix3::from_diagonal(&Vector3::new(0.1, 1e-4, 0.1)),
        };
        let frame = Matrix3::from_columns(&[Vector3::y(), -Vector3::x(), Vector3::z()]);
        let beam = StrainBeam::uniform_cantilever(
            16.0,
            ne,
            frame,
            Matrix4::from_diagonal(&Vector4::new(1e8, 1e4, 2e4, 4e6)),
            mass,
        )
        .expect("beam");
        let sys = StrainSystem::new(beam, 0.005, StrainSettings::default());
        let loads = Loads {
            nodal: vec![NodalLoad {
                node: ne,
                force: Vector3::new(0.0, 0.0, 5.0),
                moment: Vector3::new(0.0, 1.0, 0.0),
                frame: LoadFrame::Body,
                kind: LoadKind::Dead,
            }],
            gravity: Vector3::new(0.0, 0.0, -9.81),
            ..Default::default()
        };
        measure(&format!("cantilever {ne} elements"), &sys, &loads, 0.002);
    }
    let path = format!(
        "{}/../cases/xhale-structural.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    match structure_node::case::StructureCase::load(std::path::Path::new(&path)) {
        Ok(case) => {
            let (sys, _) = StrainSystem::from_config(&case.config).expect("X-HALE strain model");
            let loads = Loads {
                nodal: vec![NodalLoad {
                    node: 32,
                    force: Vector3::new(0.0, 5.0, 5.0),
                    moment: Vector3::new(0.0, 5.0, 0.0),
                    frame: LoadFrame::Body,
                    kind: LoadKind::Dead,
                }],
                gravity: Vector3::new(0.0, 0.0, -9.807),
                ..Default::default()
            };
            measure(
                &format!("X-HALE {} elements", sys.beam.element_count()),
                &sys,
                &loads,
                0.002,
            );
        }
        Err(e) => println!("X-HALE case not measured: {e}"),
    }
}
