//! Verification of the linear finite-element beam against closed forms and reference data.

use super::*;
use crate::case::StructureCase;
use crate::config::{BeamModel, LinearSettings, StructureConfig};
use std::path::PathBuf;

fn case_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../cases")
        .join(name)
}

fn load_case(name: &str) -> (StructureCase, LinearBeam) {
    let path = case_path(name);
    let case = StructureCase::load(&path).expect("case file parses");
    let beam = case
        .linear_beam(&path.display().to_string())
        .expect("linear model builds");
    (case, beam)
}

#[test]
fn patil_wing_clamped_frequencies() {
    // ref: shared/reference/benchmarks.md §1.2 (closed forms, EI_chord = 4e6): 2.243, 14.06 rad/s
    // (1st, 2nd flatwise), 31.05 (1st torsion), 31.72 (1st chordwise), 39.36 (3rd flatwise);
    // tolerance 0.5 % (issue 4).
    let (_, beam) = load_case("patil-hale-wing.toml");
    let modes = beam.modes(5).expect("modes");
    let expect = [
        (2.2428, ModeType::Bending),
        (14.0555, ModeType::Bending),
        (31.0456, ModeType::Torsion),
        (31.7183, ModeType::InPlane),
        (39.3559, ModeType::Bending),
    ];
    for (i, (m, (w_ref, ty))) in modes.iter().zip(expect).enumerate() {
        let err = (m.omega - w_ref) / w_ref;
        println!(
            "Patil mode {}: {:.4} rad/s vs {w_ref} ({:+.3} %), {}",
            i + 1,
            m.omega,
            100.0 * err,
            m.mode_type().label()
        );
        assert!(err.abs() < 0.005, "mode {}: {} vs {w_ref}", i + 1, m.omega);
        assert_eq!(m.mode_type(), ty, "mode {} type", i + 1);
    }
}

/// A uniform cantilever along +y built in code.
fn cantilever(elements: usize, twist_deg: f64) -> LinearBeam {
    let text = format!(
        r#"
[[beam.sections]]
name = "s"
ea = 1e7
gj = 1e4
ei_oop = 2e4
ei_ip = 4e6
[[beam.masses]]
name = "m"
m = 0.75
jxx = 0.1
[[beam.members]]
name = "wing"
end = [0.0, 16.0, 0.0]
elements = {elements}
section = "s"
mass = "m"
twist_deg = {twist_deg}
"#
    );
    let cfg = StructureConfig::from_toml_str(&text).expect("parses");
    let model = BeamModel::from_config(&cfg.beam).expect("valid");
    LinearBeam::new(model, LinearSettings::default()).expect("builds")
}

#[test]
fn static_tip_loads_match_the_cantilever_formulas() {
    // Euler–Bernoulli cantilever, tip force P: δ = P·L³/(3·EI); tip moment T: θ = T·L/GJ;
    // axial force N: δ = N·L/EA. Cubic Hermite elements are nodally exact, so 1e-9 relative.
    let beam = cantilever(8, 0.0);
    let n = beam.model.node_count();
    let tip = 6 * (n - 1);
    let (l, p) = (16.0f64, 3.0f64);
    let cases = [
        (
            2,
            2,
            p * l.powi(3) / (3.0 * 2e4),
            "out-of-plane PL³/3EI_oop",
        ),
        // in-plane: for a wing along +y, y_B is forward (−x), so a force along x bends in plane
        (0, 0, p * l.powi(3) / (3.0 * 4e6), "in-plane PL³/3EI_ip"),
        (4, 4, p * l / 1e4, "torsion TL/GJ"),
        (1, 1, p * l / 1e7, "extension NL/EA"),
    ];
    for (load_dof, out_dof, expect, what) in cases {
        let mut f = vec![0.0; beam.dof_count()];
        f[tip + load_dof] = p;
        let u = beam.static_solve(&f);
        let got = u[tip + out_dof];
        println!("static {what}: {got:.9e} vs {expect:.9e}");
        assert!(
            ((got - expect) / expect).abs() < 1e-9,
            "{what}: {got} vs {expect}"
        );
    }
    // The same tip force on a twisted section (frame turned 30° about the span) gives the same
    // deflection component along its own principal axes: energy P·δ/2 is frame-invariant only
    // if the transformation is right. Check u·F against the closed form for a force along z_B.
    let beam = cantilever(8, 30.0);
    let zb = beam.model.node_frames[n - 1].column(2).into_owned();
    let mut f = vec![0.0; beam.dof_count()];
    for c in 0..3 {
        f[tip + c] = p * zb[c];
    }
    let u = beam.static_solve(&f);
    let along: f64 = (0..3).map(|c| u[tip + c] * zb[c]).sum();
    let expect = p * l.powi(3) / (3.0 * 2e4);
    assert!(
        ((along - expect) / expect).abs() < 1e-9,
        "twisted: {along} vs {expect}"
    );
}

#[test]
fn gravity_loads_carry_the_weight_and_its_moment() {
    // Σ F_g = m_total·g and Σ (M_g + r × F_g) = Σ m·r_cg × g, with the X-HALE's total
    // 11.000 kg and CG (+0.0080, +0.0004, +0.0012) m (ref: shared/reference/xhale.md §4, [D]
    // totals; tolerances: 0.05 % on the mass, 0.3 mm on the CG).
    let (_, beam) = load_case("xhale-structural.toml");
    let g = [0.0, 0.0, -9.807];
    let f = beam.gravity_load(g);
    let n = beam.model.node_count();
    let mut force = nalgebra::Vector3::zeros();
    let mut moment = nalgebra::Vector3::zeros();
    for i in 0..n {
        let fi = nalgebra::Vector3::new(f[6 * i], f[6 * i + 1], f[6 * i + 2]);
        let mi = nalgebra::Vector3::new(f[6 * i + 3], f[6 * i + 4], f[6 * i + 5]);
        force += fi;
        moment += mi + beam.model.nodes[i].cross(&fi);
    }
    let mass = -force.z / 9.807;
    println!(
        "X-HALE mass {mass:.5} kg (ref 11.000), total_mass() {:.5}",
        beam.model.total_mass()
    );
    assert!((mass - 11.0).abs() < 0.0055, "mass {mass}");
    assert!((beam.model.total_mass() - mass).abs() < 1e-9 * mass);
    // r_cg × (0, 0, −W) = (−W·y_cg, W·x_cg, 0).
    let w = mass * 9.807;
    let (x_cg, y_cg) = (moment.y / w, -moment.x / w);
    println!("X-HALE CG x = {x_cg:.5} m (ref 0.0080), y = {y_cg:.5} m (ref 0.0004)");
    assert!((x_cg - 0.0080).abs() < 3e-4, "x_cg {x_cg}");
    assert!((y_cg - 0.0004).abs() < 3e-4, "y_cg {y_cg}");
    // z from gravity along x.
    let f = beam.gravity_load([9.807, 0.0, 0.0]);
    let mut moment = nalgebra::Vector3::zeros();
    for i in 0..n {
        let fi = nalgebra::Vector3::new(f[6 * i], f[6 * i + 1], f[6 * i + 2]);
        let mi = nalgebra::Vector3::new(f[6 * i + 3], f[6 * i + 4], f[6 * i + 5]);
        moment += mi + beam.model.nodes[i].cross(&fi);
    }
    let z_cg = moment.y / w;
    println!("X-HALE CG z = {z_cg:.5} m (ref 0.0012)");
    assert!((z_cg - 0.0012).abs() < 3e-4, "z_cg {z_cg}");
}

#[test]
fn xhale_frames_follow_sharpy_triads() {
    // ref: shared/reference/xhale/members.csv (x_B, y_B, z_B in frame A, 4 decimals).
    let (_, beam) = load_case("xhale-structural.toml");
    let m = &beam.model;
    let by_name = |name: &str| {
        m.members
            .iter()
            .find(|x| x.name == name)
            .unwrap_or_else(|| panic!("member {name}"))
            .frame
    };
    let expect = [
        (
            "R_inboard",
            [
                [0.0, 1.0, 0.0],
                [-0.9962, 0.0, 0.0872],
                [0.0872, 0.0, 0.9962],
            ],
        ),
        (
            "L_dihedral",
            [
                [0.0, -0.9848, 0.1736],
                [0.9962, -0.0151, -0.0858],
                [0.0872, 0.1730, 0.9811],
            ],
        ),
        (
            "C_tail_up",
            [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]],
        ),
        (
            "C_tail_down",
            [[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]],
        ),
        (
            "vfin_R1",
            [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        ),
        (
            "tail_L2_minus_y",
            [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        ),
    ];
    for (name, axes) in expect {
        let c = by_name(name);
        for (k, axis) in axes.iter().enumerate() {
            for r in 0..3 {
                assert!(
                    (c[(r, k)] - axis[r]).abs() < 1e-4,
                    "{name} axis {k}: {:?} vs {axis:?}",
                    c.column(k)
                );
            }
        }
    }
    // Node numbering as xhale/nodes.csv: R tip 32, L tip 64, C boom end 66, node 96 pod fin C tip.
    assert_eq!(m.node_count(), 111);
    let at = |i: usize| m.nodes[i];
    assert!((at(32) - nalgebra::Vector3::new(0.0, 2.984808, 0.173648)).norm() < 1e-9);
    assert!((at(64) - nalgebra::Vector3::new(0.0, -2.984808, 0.173648)).norm() < 1e-9);
    assert!((at(66) - nalgebra::Vector3::new(1.106, 0.0, 0.0)).norm() < 1e-9);
    assert!((at(67) - nalgebra::Vector3::new(1.106, 0.0, 0.12)).norm() < 1e-9);
    assert!((at(96) - nalgebra::Vector3::new(0.0, 0.0, -0.184)).norm() < 1e-9);
    assert_eq!(m.parent[65], Some(0));
    assert_eq!(m.parent[71], Some(8));
}

#[test]
fn xhale_clamped_frequencies_match_the_linear_fe_check() {
    // ref: shared/reference/xhale/frequencies_clamped.csv, column f_linearFE_SHARPy_data_Hz
    // ([D] linear 3-D Euler–Bernoulli FE on the same data): 0.5948, 2.5780, 3.6548, 4.4515,
    // 6.5686 Hz, each a nearly equal left/right pair (xhale.md §10). Tolerance 1.2 % (issue 4),
    // and the mode types must match: 1st bending, 1st torsion, 2nd bending, 1st in-plane,
    // 2nd torsion.
    let (case, beam) = load_case("xhale-structural.toml");
    assert_eq!(case.model, "strain-based");
    let modes = beam.modes(10).expect("modes");
    let expect = [
        (0.5948, ModeType::Bending),
        (2.5780, ModeType::Torsion),
        (3.6548, ModeType::Bending),
        (4.4515, ModeType::InPlane),
        (6.5686, ModeType::Torsion),
    ];
    let um_nast = [0.5943, 2.5747, 3.6986, 4.4491, 6.5696];
    for (k, (f_ref, ty)) in expect.into_iter().enumerate() {
        for m in &modes[2 * k..2 * k + 2] {
            let f = m.frequency_hz();
            let err = (f - f_ref) / f_ref;
            println!(
                "X-HALE pair {}: {f:.5} Hz vs [D] {f_ref} ({:+.3} %), UM/NAST {} ({:+.3} %), {}",
                k + 1,
                100.0 * err,
                um_nast[k],
                100.0 * (f - um_nast[k]) / um_nast[k],
                m.mode_type().label()
            );
            assert!(err.abs() < 0.012, "pair {}: {f} Hz vs {f_ref}", k + 1);
            assert_eq!(m.mode_type(), ty, "pair {} type", k + 1);
        }
    }
}

#[test]
fn lumped_and_consistent_mass_agree_on_the_first_mode() {
    // Both mass models converge to the same first bending frequency of the Patil wing,
    // 2.2428 rad/s (ref: shared/reference/benchmarks.md §1.2); 32 elements, tolerance 0.5 %.
    let (mut case, _) = load_case("patil-hale-wing.toml");
    case.config.linear.mass_matrix = crate::config::MassMatrix::Lumped;
    let beam = case.linear_beam("patil (lumped)").expect("builds");
    let w = beam.modes(1).expect("modes")[0].omega;
    println!("Patil 1st mode, lumped mass: {w:.4} rad/s vs 2.2428");
    assert!(((w - 2.2428) / 2.2428).abs() < 0.005);
}

#[test]
fn pazy_wing_frequencies_match_um_nast() {
    // ref: shared/reference/benchmarks.md §4.2 (benchmarks/pazy_frequencies.csv, no skin,
    // UM/NAST): OOP1 4.2222, OOP2 28.389, T1 41.466, OOP3 82.522, IP1 108.65 Hz. The linear FE
    // of the same beam data must land within 2 % (the issue-4 tolerance), types matching.
    let (_, beam) = load_case("pazy-wing.toml");
    let modes = beam.modes(5).expect("modes");
    let expect = [
        (4.2222, ModeType::Bending),
        (28.389, ModeType::Bending),
        (41.466, ModeType::Torsion),
        (82.522, ModeType::Bending),
        (108.65, ModeType::InPlane),
    ];
    for (i, (m, (f_ref, ty))) in modes.iter().zip(expect).enumerate() {
        let f = m.frequency_hz();
        let err = (f - f_ref) / f_ref;
        println!(
            "Pazy mode {}: {f:.4} Hz vs UM/NAST {f_ref} ({:+.3} %), {}",
            i + 1,
            100.0 * err,
            m.mode_type().label()
        );
        assert!(err.abs() < 0.02, "mode {}: {f} vs {f_ref}", i + 1);
        assert_eq!(m.mode_type(), ty, "mode {} type", i + 1);
    }
    // Total mass 0.34733 kg [D] (benchmarks.md §4.1), 0.01 %.
    let mass = beam.model.total_mass();
    assert!((mass - 0.34733).abs() < 3.5e-5, "mass {mass}");
}

#[test]
fn geradin_tip_mass_under_gravity_gives_the_linear_tip_deflection() {
    // The Geradin–Cardona case's 600 kN dead load is a tip mass under gravity; linearly the tip
    // deflects P·L³/(3·EI) = 6e5·125/(3·9.346e6) = 2.67494 m down (ref: shared/reference/
    // benchmarks.md §3.1 data, Euler–Bernoulli closed form; 1e-6 relative).
    let (case, beam) = load_case("geradin-cantilever.toml");
    let f = beam.gravity_load(case.gravity);
    let u = beam.static_solve(&f);
    let tip = 6 * (beam.model.node_count() - 1);
    let expect = -6e5 * 125.0 / (3.0 * 9.346e6);
    println!(
        "Geradin linear tip deflection {:.6} m vs {expect:.6} m",
        u[tip + 2]
    );
    assert!(((u[tip + 2] - expect) / expect).abs() < 1e-6);
}
