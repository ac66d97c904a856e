//! UVLM load transfer, bus component behaviour and the wake tree code.

mod common;

use aero_node::beam::BeamMotion;
use aero_node::component::Factory;
use aero_node::config::AeroConfig;
use aero_node::uvlm::induced::ring_velocity;
use aero_node::uvlm::lattice::SurfaceLattice;
use aero_node::uvlm::transfer::{to_nodes, PointLoad};
use aero_node::uvlm::wake::{dipole_velocity, SurfaceWake, WakeField};
use aero_node::uvlm::UvlmModel;
use common::*;
use nalgebra::{UnitQuaternion, Vector3};
use schemas::component::ComponentFactory;

/// Deterministic pseudo-random numbers in [−1, 1) (a linear congruential generator).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    fn v(&mut self) -> Vector3<f64> {
        Vector3::new(self.next(), self.next(), self.next())
    }
}

/// Random panel forces and random rigid-body virtual displacements: the virtual work of the
/// panel forces equals that of the nodal loads to 1e-10 relative, and the total force and the
/// total moment about a point are preserved (paper §2.6, energy-consistent transfer, with
/// 3 aerodynamic stations per beam element so the linear station-to-node step is exercised).
/// ref: paper §2.6 (virtual-work equivalence); tolerance 1e-10 relative.
#[test]
fn load_transfer_preserves_virtual_work_force_and_moment() {
    let mut g = straight_beam(5, 5.0);
    // A bent, dihedral beam.
    for (i, p) in g.position.iter_mut().enumerate() {
        p.z = 0.02 * (i * i) as f64;
        p.x = 0.01 * i as f64;
    }
    let cfg = AeroConfig::from_toml(
        "[[surfaces]]\nname = \"w\"\nnodes = [0,1,2,3,4,5]\nchord = 0.3\nelastic_axis = 0.35\ntwist_deg = 3.0\nchordwise_panels = 4\nspanwise_panels = 3\n",
    )
    .expect("config");
    let surf = aero_node::surface::Surface::resolve(&cfg.surfaces[0], &g, &|_| unreachable!())
        .expect("surface");
    let lat = SurfaceLattice::build(&surf, &g);
    let mut rng = Lcg(7);
    // A deformed state.
    let mut mo = BeamMotion::at_rest(&g);
    for i in 0..mo.len() {
        mo.orientation[i] = UnitQuaternion::from_scaled_axis(rng.v() * 0.1);
        mo.position[i] += rng.v() * 0.01;
    }
    let st = lat.state(&g, &mo);
    let mut loads = vec![];
    for k in 0..200 {
        let s = (k as f64 / 199.0) * lat.n as f64;
        // A point anywhere on the chord at that station (rigidly attached to the section).
        let (j, v) = aero_node::uvlm::transfer::split_station(s, lat.n);
        let x = st.station_point[j] * (1.0 - v) + st.station_point[j + 1] * v;
        let c = st.station_chord[j] * (1.0 - v) + st.station_chord[j + 1] * v;
        let p = x + c * (0.3 * rng.next()) + rng.v() * 0.01;
        loads.push(PointLoad {
            surface: 0,
            station: s,
            point: p,
            force: rng.v() * 10.0,
        });
    }
    let nodal = to_nodes(&loads, &[lat], &[st], g.position.len());
    let o = Vector3::new(0.3, -1.0, 0.2);
    let (fn_, mn) = nodal.resultant(&mo.position, &o);
    let fp: Vector3<f64> = loads.iter().map(|l| l.force).sum();
    let mp: Vector3<f64> = loads.iter().map(|l| (l.point - o).cross(&l.force)).sum();
    println!(
        "force error {:.2e}, moment error {:.2e}",
        (fn_ - fp).norm() / fp.norm(),
        (mn - mp).norm() / mp.norm()
    );
    assert!((fn_ - fp).norm() < 1e-10 * fp.norm());
    assert!((mn - mp).norm() < 1e-10 * mp.norm());
    for trial in 0..10 {
        let du = rng.v();
        let dth = rng.v();
        let w_panel: f64 = loads
            .iter()
            .map(|l| l.force.dot(&(du + dth.cross(&(l.point - o)))))
            .sum();
        let w_nodes: f64 = (0..mo.len())
            .map(|i| {
                nodal.force[i].dot(&(du + dth.cross(&(mo.position[i] - o))))
                    + nodal.moment[i].dot(&dth)
            })
            .sum();
        let scale: f64 = loads
            .iter()
            .map(|l| l.force.norm() * (du.norm() + dth.norm() * (l.point - o).norm()))
            .sum();
        println!(
            "trial {trial}: δW panels {w_panel:.9}, nodes {w_nodes:.9}, rel. diff {:.2e}",
            (w_panel - w_nodes).abs() / scale
        );
        assert!((w_panel - w_nodes).abs() < 1e-10 * scale);
    }
}

/// A far vortex ring acts as a dipole μ = Γ·A·ν (Saffman §3.3): the far-field formula matches the
/// exact four-segment ring to O((size/distance)²), and the wake tree code (θ = 0.2) matches the
/// exact wake to better than 1 % at a point just ahead of the wake.
/// ref: analytic (multipole expansion of the Biot–Savart law); tolerances stated inline.
#[test]
fn dipole_far_field_and_tree_code() {
    let v = |x: f64, y: f64| Vector3::new(x, y, 0.0);
    let ring = [v(0.0, 0.0), v(0.0, 0.1), v(0.1, 0.1), v(0.1, 0.0)];
    let p = Vector3::new(1.3, -0.7, 2.1);
    let exact = ring_velocity(&p, &ring, 0.0);
    let mu = -(ring[2] - ring[0]).cross(&(ring[1] - ring[3])) * 0.5;
    let far = dipole_velocity(&p, &Vector3::new(0.05, 0.05, 0.0), &mu);
    let err = (far - exact).norm() / exact.norm();
    println!("single ring at 25 sizes: dipole error {err:.2e}");
    assert!(err < 1e-2);
    // A wake of 200 × 20 rings with varying circulation.
    let te: Vec<Vector3<f64>> = (0..=20).map(|j| v(1.0, -5.0 + 0.5 * j as f64)).collect();
    let mut w = SurfaceWake::straight(&te, &Vector3::new(0.1, 0.0, 0.0), 200, &[1.0; 20]);
    for (k, g) in w.gamma.iter_mut().enumerate() {
        *g = 1.0 + 0.3 * ((k % 20) as f64 * 0.3).sin() + 0.2 * ((k / 20) as f64 * 0.05).cos();
    }
    let wakes = [w];
    let exact = WakeField::new(&wakes, false, 1e-4, 0.0).velocity(&Vector3::new(0.0, 0.3, 0.0));
    let tree = WakeField::new(&wakes, false, 1e-4, 0.2).velocity(&Vector3::new(0.0, 0.3, 0.0));
    let err = (tree - exact).norm() / exact.norm();
    println!("tree code θ = 0.2: relative error {err:.2e}");
    assert!(err < 1e-2);
}

fn uvlm_case() -> (aero_node::beam::BeamGeometry, String) {
    let g = straight_beam(4, 4.0);
    let cfg = "[uvlm]\nwake_rows = 20\n[[surfaces]]\nname = \"w\"\nnodes = [0,1,2,3,4]\nchord = 0.5\ntwist_deg = 2.0\nchordwise_panels = 4\nspanwise_panels = 2\n".to_string();
    (g, cfg)
}

/// Save / restore of the UVLM component reproduces the run bit for bit (wake, circulation).
/// ref: brief (state save/restore must be bit-exact).
#[test]
fn uvlm_save_restore_is_bit_exact() {
    let (g, cfg) = uvlm_case();
    let dt = 0.5 / (4.0 * 10.0);
    let req = configure_request(
        "uvlm",
        &cfg,
        &g.to_wire(),
        [10.0, 0.0, 0.0],
        1.225,
        dt,
        vec![],
    );
    let mut comp = Factory.configure(&req).expect("configure");
    comp.initial_outputs().expect("initial");
    let motion = |k: u64| {
        let th = 0.02 * (k as f64 * 0.7).sin();
        rigid_motion(
            &g,
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), th),
            Vector3::new(0.0, 0.014 * (k as f64 * 0.7).cos() / dt, 0.0),
            Vector3::zeros(),
        )
        .to_wire()
    };
    for k in 0..5 {
        comp.step(&step_request(k, dt, motion(k))).expect("step");
    }
    let saved = comp.save_state().expect("save");
    let run = |c: &mut Box<dyn schemas::component::Component>| {
        (5..12)
            .map(|k| {
                let o = c.step(&step_request(k, dt, motion(k))).expect("step");
                let v = o.outputs.vorticity.expect("vorticity");
                (
                    o.outputs.loads[0].force.clone(),
                    v.surfaces[0].wake_gamma.clone(),
                )
            })
            .collect::<Vec<_>>()
    };
    let a = run(&mut comp);
    comp.restore_state(&saved).expect("restore");
    let b = run(&mut comp);
    for ((fa, ga), (fb, gb)) in a.iter().zip(&b) {
        assert!(fa.iter().zip(fb).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert!(ga.iter().zip(gb).all(|(x, y)| x.to_bits() == y.to_bits()));
    }
    let v = &a.last().expect("steps").1;
    assert_eq!(v.len(), 20 * 8, "wake of 20 rows × 8 columns");
}

/// Bad input for the UVLM: NaN geometry refused with step and node; zero panel counts and
/// a missing node refused at configure.
/// ref: brief (bad-input rules).
#[test]
fn uvlm_bad_input() {
    let (g, cfg) = uvlm_case();
    let req = configure_request(
        "uvlm",
        &cfg,
        &g.to_wire(),
        [10.0, 0.0, 0.0],
        1.225,
        0.01,
        vec![],
    );
    let mut comp = Factory.configure(&req).expect("configure");
    let mut bad = g.to_wire();
    bad.orientation[4 * 3 + 1] = f64::NAN;
    let e = comp
        .step(&step_request(2, 0.01, bad))
        .expect_err("refused")
        .to_string();
    println!("{e}");
    assert!(e.contains("step 2") && e.contains("node 3"), "{e}");
    let zero = cfg.replace("spanwise_panels = 2", "spanwise_panels = 0");
    let req = configure_request(
        "uvlm",
        &zero,
        &g.to_wire(),
        [10.0, 0.0, 0.0],
        1.225,
        0.01,
        vec![],
    );
    let e = Factory
        .configure(&req)
        .err()
        .expect("zero panels")
        .to_string();
    assert!(e.contains("spanwise_panels"), "{e}");
    let missing = cfg.replace("nodes = [0,1,2,3,4]", "nodes = [0,1,2,3,4,12]");
    let req = configure_request(
        "uvlm",
        &missing,
        &g.to_wire(),
        [10.0, 0.0, 0.0],
        1.225,
        0.01,
        vec![],
    );
    let e = Factory
        .configure(&req)
        .err()
        .expect("missing node")
        .to_string();
    assert!(e.contains("nodes[5] = 12"), "{e}");
}

/// The rigid-geometry step re-uses the LU factorisation (explicit Kutta condition: the
/// influence matrix depends on the bound lattice only) and a steady start stays steady:
/// constant loads step after step to 1e-9 relative.
/// ref: analytic (steady flow is a fixed point of the time stepping).
#[test]
fn steady_start_stays_steady_and_reuses_lu() {
    let (g, cfg) = uvlm_case();
    let cfg = AeroConfig::from_toml(&cfg).expect("config");
    let dt = 0.5 / 40.0;
    let mut m = UvlmModel::new(
        &cfg,
        g.clone(),
        Vector3::new(10.0, 0.0, 0.0),
        1.225,
        dt,
        &|_| unreachable!(),
    )
    .expect("model");
    let rest = BeamMotion::at_rest(&g);
    let ext = Default::default();
    let r0 = m.initial(&rest, &ext).expect("initial");
    let mut last = None;
    for k in 0..30 {
        let r = m.step(&rest, k as f64 * dt, dt, &ext).expect("step");
        let d = (r.total_force - r0.total_force).norm() / r0.total_force.norm();
        assert!(d < 1e-9, "step {k}: drift {d:.2e}");
        last = Some(r);
    }
    let fac = last
        .expect("steps")
        .metrics
        .iter()
        .find(|(k, _)| k == "uvlm_factorisations")
        .map(|x| x.1)
        .expect("metric");
    println!("lift {:.6} N, factorisations {fac}", r0.total_force.z);
    assert_eq!(
        fac, 2.0,
        "one for the steady start, one for the time stepping"
    );
}
