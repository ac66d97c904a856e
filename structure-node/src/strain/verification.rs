//! Verification of the strain-based beam against reference results
//! (shared/reference/benchmarks.md, xhale.md) and analytic solutions.

use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

use super::kinematics::Kinematics;
use super::loads::{LoadFrame, LoadKind, Loads, NodalLoad};
use super::model::{SectionMass, StrainBeam};
use super::system::{StrainSettings, StrainSystem};

fn diag4(a: f64, b: f64, c: f64, d: f64) -> Matrix4<f64> {
    Matrix4::from_diagonal(&Vector4::new(a, b, c, d))
}

/// Right-wing section frame: x_B = +y (span), y_B = −x (forward), z_B = +z.
fn wing_frame() -> Matrix3<f64> {
    Matrix3::from_columns(&[Vector3::y(), -Vector3::x(), Vector3::z()])
}

/// Patil–Hodges–Cesnik HALE wing (ref: shared/reference/benchmarks.md §1.1, AeroFlex column):
/// L = 16 m, m = 0.75 kg/m, I11 (torsion) = 0.1, I33 (chordwise) = 0.1, I22 = 0 kg·m,
/// EA = 1e10, GJ = 1e4, EI_flat = 2e4, EI_chord = 4e6.
pub(crate) fn patil_wing(elements: usize) -> StrainBeam {
    let mass = SectionMass {
        m: 0.75,
        cg: Vector3::zeros(),
        inertia: Matrix3::from_diagonal(&Vector3::new(0.1, 0.0, 0.1)),
    };
    StrainBeam::uniform_cantilever(
        16.0,
        elements,
        wing_frame(),
        diag4(1e10, 1e4, 2e4, 4e6),
        mass,
    )
    .expect("valid Patil wing")
}

#[test]
fn geradin_cardona_cantilever_matches_the_elastica() {
    // ref: shared/reference/benchmarks.md §3.2: L = 5 m, EI = 9.346e6 N·m², P = 600 kN dead at
    // the tip, perpendicular to the undeformed beam, inextensible and shear-rigid elastica:
    // tip deflection 2.151504 m, shortening 0.595625 m, rotation 0.672162 rad. Tolerance 0.5 %.
    // Inextensible: EA = 1e13 N (axial strain under 600 kN ≈ 6e-8).
    let mass = SectionMass {
        m: 0.0,
        cg: Vector3::zeros(),
        inertia: Matrix3::identity() * 10.0,
    };
    let beam = StrainBeam::uniform_cantilever(
        5.0,
        40,
        Matrix3::identity(),
        diag4(1e13, 1e6, 9.346e6, 9.346e6),
        mass,
    )
    .expect("valid");
    let sys = StrainSystem::new(beam, 0.0, StrainSettings::default());
    let tip = sys.beam.node_count() - 1;
    let loads = Loads {
        nodal: vec![NodalLoad {
            node: tip,
            force: Vector3::new(0.0, 0.0, -6e5),
            moment: Vector3::zeros(),
            frame: LoadFrame::Body,
            kind: LoadKind::Dead,
        }],
        ..Default::default()
    };
    let sol = sys.solve_static(&loads, None).expect("converges");
    let nodes = Kinematics::node_poses(&sys.beam, &sol.strain);
    let p = nodes[tip].position;
    let wx = nodes[tip].frame.column(0);
    let deflection = -p.z;
    let shortening = 5.0 - p.x;
    let rotation = (-wx.z).atan2(wx.x);
    println!(
        "Geradin–Cardona: deflection {deflection:.5} m (2.151504), shortening {shortening:.5} m (0.595625), \
         rotation {rotation:.5} rad (0.672162); {} Newton iterations in {} load steps",
        sol.iterations, sol.load_steps
    );
    for (got, want, what) in [
        (deflection, 2.151504, "deflection"),
        (shortening, 0.595625, "shortening"),
        (rotation, 0.672162, "rotation"),
    ] {
        assert!(
            ((got - want) / want).abs() < 5e-3,
            "{what}: {got} vs {want}"
        );
    }
}

#[test]
fn patil_wing_clamped_frequencies() {
    // ref: shared/reference/benchmarks.md §1.2 (closed form, rad/s): 1st flatwise 2.2428,
    // 2nd flatwise 14.0555, 1st torsion 31.0456, 1st chordwise 31.7183, 3rd flatwise 39.3559.
    // Tolerance 0.5 % (issue 4).
    let sys = StrainSystem::new(patil_wing(40), 0.0, StrainSettings::default());
    let modes = sys.modes(&vec![0.0; sys.dof()], None, 5).expect("modes");
    let want = [2.243, 14.06, 31.05, 31.72, 39.36];
    // Mode types: out-of-plane (κ_y), torsion (κ_x), in-plane (κ_z).
    let kinds = [2, 2, 1, 3, 2];
    for (i, m) in modes.iter().enumerate() {
        let err = (m.omega - want[i]) / want[i];
        println!(
            "Patil mode {}: {:.4} rad/s (ref {}) error {:+.3} %",
            i + 1,
            m.omega,
            want[i],
            100.0 * err
        );
        assert!(
            err.abs() < 5e-3,
            "mode {}: {} vs {}",
            i + 1,
            m.omega,
            want[i]
        );
        let dominant = (0..4)
            .max_by(|&a, &b| m.energy_fraction[a].total_cmp(&m.energy_fraction[b]))
            .unwrap_or(0);
        assert_eq!(
            dominant,
            kinds[i],
            "mode {} type: energy {:?}",
            i + 1,
            m.energy_fraction
        );
    }
}

/// The system of a case file in `cases/`.
pub(crate) fn case_system(name: &str) -> StrainSystem {
    let path = format!("{}/../cases/{name}", env!("CARGO_MANIFEST_DIR"));
    let case = crate::case::StructureCase::load(std::path::Path::new(&path)).expect("case parses");
    StrainSystem::from_config(&case.config)
        .expect("valid strain model")
        .0
}

#[test]
fn xhale_clamped_undeformed_frequencies() {
    // ref: shared/reference/xhale.md §10 (seed paper Table 2, UM/NAST): 0.5943 (1st bending),
    // 2.5747 (1st torsion), 3.6986 (2nd bending), 4.4491 (1st in-plane), 6.5696 Hz (2nd
    // torsion); each appears as a near-identical left/right pair. Tolerance 1.5 % (issue 4).
    let sys = case_system("xhale-structural.toml");
    let modes = sys.modes(&vec![0.0; sys.dof()], None, 10).expect("modes");
    let want = [0.5943, 2.5747, 3.6986, 4.4491, 6.5696];
    // Dominant strain energy: 2 = out-of-plane bending, 1 = torsion, 3 = in-plane bending.
    let kinds = [2, 1, 2, 3, 1];
    for (i, m) in modes.iter().enumerate() {
        let k = i / 2;
        let err = (m.frequency_hz - want[k]) / want[k];
        println!(
            "X-HALE mode {:2}: {:.4} Hz (ref {}) error {:+.2} %, energy [ext {:.2} tor {:.2} oop {:.2} ip {:.2}]",
            i + 1,
            m.frequency_hz,
            want[k],
            100.0 * err,
            m.energy_fraction[0],
            m.energy_fraction[1],
            m.energy_fraction[2],
            m.energy_fraction[3]
        );
        assert!(
            err.abs() < 0.015,
            "mode {}: {} Hz vs {}",
            i + 1,
            m.frequency_hz,
            want[k]
        );
        let dominant = (0..4)
            .max_by(|&a, &b| m.energy_fraction[a].total_cmp(&m.energy_fraction[b]))
            .unwrap_or(0);
        assert_eq!(
            dominant,
            kinds[k],
            "mode {} type: energy {:?}",
            i + 1,
            m.energy_fraction
        );
    }
}

/// Tip deflection of a uniform Euler–Bernoulli cantilever under a step tip force F from rest,
/// by modal superposition: w(L, t) = Σ_n 4F/(m·L·ω_n²)·(1 − cos ω_n t), with φ_n(L)² = 4 for
/// modes normalised to ∫φ² = L and ω_n = (β_nL)²·√(EI/(m L⁴)) (ref: shared/reference/
/// benchmarks.md §1.2 for β_nL; the higher roots by (2n−1)π/2).
fn cantilever_step_response(f: f64, m: f64, l: f64, ei: f64, t: f64) -> f64 {
    let roots = [1.875104, 4.694091, 7.854757, 10.995541];
    (1..=30)
        .map(|n| {
            let bl = if n <= 4 {
                roots[n - 1]
            } else {
                (2.0 * n as f64 - 1.0) * std::f64::consts::FRAC_PI_2
            };
            let w = bl * bl * (ei / (m * l.powi(4))).sqrt();
            4.0 * f / (m * l * w * w) * (1.0 - (w * t).cos())
        })
        .sum()
}

#[test]
fn small_step_load_follows_the_linear_modal_response() {
    // Linear limit (issue 4): a 0.05 N step tip force on the Patil wing (tip deflection
    // 3.4 mm = 2e-4·L, deep in the linear range), from rest, undamped, over 1.5 periods of the
    // first mode; reference the analytic modal response of the Euler–Bernoulli cantilever
    // (EI = 2e4, m = 0.75, L = 16; benchmarks.md §1.1). Tolerance: 1 % of the peak response.
    let sys = StrainSystem::new(patil_wing(32), 0.0, StrainSettings::default());
    let tip = sys.beam.node_count() - 1;
    let f = 0.05;
    let loads = Loads {
        nodal: vec![NodalLoad {
            node: tip,
            force: Vector3::new(0.0, 0.0, f),
            moment: Vector3::zeros(),
            frame: LoadFrame::Body,
            kind: LoadKind::Dead,
        }],
        ..Default::default()
    };
    let n = sys.dof();
    let mut state = sys
        .initial_state(0.0, vec![0.0; n], vec![0.0; n], &loads)
        .expect("initial");
    let period = 2.0 * std::f64::consts::PI / 2.2428;
    let dt = period / 400.0;
    let mut worst: f64 = 0.0;
    let mut peak: f64 = 0.0;
    for k in 1..=600 {
        state = sys.step(&state, &loads, dt).expect("step").0;
        let z = Kinematics::node_poses(&sys.beam, &state.strain)[tip]
            .position
            .z;
        let want = cantilever_step_response(f, 0.75, 16.0, 2e4, k as f64 * dt);
        worst = worst.max((z - want).abs());
        peak = peak.max(want.abs());
    }
    println!(
        "linear limit: max |w − w_modal| = {:.3e} m, peak {:.4e} m, ratio {:.3} %",
        worst,
        peak,
        100.0 * worst / peak
    );
    assert!(worst < 0.01 * peak, "{worst} vs peak {peak}");
}

#[test]
fn free_vibration_conserves_energy() {
    // Undamped free vibration of the clamped X-HALE (cases/xhale-structural.toml at half its
    // element count, no gravity),
    // released from the static deflection under 1 N up and 0.1 N·m nose-up twist at both
    // wing tips, 2000 steps of dt = 2 ms (the case's step): total energy T + U must stay within
    // 0.1 % of its initial value (issue 4). Newmark average acceleration conserves the energy
    // of a linear system exactly; the drift measures the nonlinear terms and the Newton error.
    let path = format!(
        "{}/../cases/xhale-structural.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut case =
        crate::case::StructureCase::load(std::path::Path::new(&path)).expect("case parses");
    // Half the case's elements per member (one per SHARPy three-node element) to keep the
    // 2000 steps within seconds; the lumped masses move to the same physical nodes.
    let full = crate::config::BeamModel::from_config(&case.config.beam).expect("valid");
    for m in case.config.beam.members.iter_mut() {
        m.elements = (m.elements / 2).max(1);
    }
    let half = crate::config::BeamModel::from_config(&case.config.beam).expect("valid");
    for lm in case.config.beam.lumped_masses.iter_mut() {
        if lm.node == 0 {
            continue;
        }
        let mi = full.node_member[lm.node];
        let k = full.members[mi]
            .nodes
            .iter()
            .position(|&n| n == lm.node)
            .expect("member node")
            + 1;
        let kh = (k * half.members[mi].nodes.len()) / full.members[mi].nodes.len();
        lm.node = half.members[mi].nodes[kh - 1];
        assert!((half.nodes[lm.node] - full.nodes[k_node(&full, mi, k)]).norm() < 1e-9);
    }
    let mut sys = StrainSystem::from_config(&case.config).expect("valid").0;
    // The average-acceleration rule itself (γ = ½, β = ¼; the default adds numerical
    // dissipation, which this test is not about).
    sys.settings.newmark_gamma = 0.5;
    sys.settings.newmark_beta = 0.25;
    let tips = [
        *half.members[2].nodes.last().expect("right tip"),
        *half.members[5].nodes.last().expect("left tip"),
    ];
    let loads = Loads {
        nodal: tips
            .iter()
            .map(|&n| NodalLoad {
                node: n,
                force: Vector3::new(0.0, 0.0, 1.0),
                moment: Vector3::new(0.0, if n == tips[0] { 0.1 } else { -0.1 }, 0.0),
                frame: LoadFrame::Body,
                kind: LoadKind::Dead,
            })
            .collect(),
        ..Default::default()
    };
    let eps0 = sys.solve_static(&loads, None).expect("static").strain;
    let free = Loads::default();
    let n = sys.dof();
    let mut state = sys
        .initial_state(0.0, eps0, vec![0.0; n], &free)
        .expect("initial");
    let (t0, u0) = sys.energy(&state.strain, &state.rate);
    let e0 = t0 + u0;
    let mut worst: f64 = 0.0;
    let mut iters = 0;
    for _ in 0..2000 {
        let (s, r) = sys.step(&state, &free, 0.002).expect("step");
        iters += r.iterations;
        state = s;
        let (t, u) = sys.energy(&state.strain, &state.rate);
        worst = worst.max(((t + u) - e0).abs() / e0);
    }
    println!("X-HALE free vibration: E0 = {e0:.6e} J, max drift {:.3e} ({:.4} %), {iters} Newton iterations", worst, 100.0 * worst);
    assert!(worst < 1e-3, "energy drift {worst}");
}

fn k_node(model: &crate::config::BeamModel, member: usize, k: usize) -> usize {
    model.members[member].nodes[k - 1]
}

/// Read a reference CSV (header line, numbers) from shared/reference/benchmarks/.
fn reference_csv(name: &str) -> Vec<Vec<f64>> {
    let path = format!(
        "{}/../../shared/reference/benchmarks/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).expect("reference file");
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|l| {
            l.split(',')
                .map(|v| v.trim().parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect()
}

/// UM/NAST Pazy wing without skin (ref: shared/reference/benchmarks.md §4.1): 15 elements
/// with the per-element strain-based K_ij, rigid nodal masses at the keypoints (offsets and
/// inertia about their CG, x aft, y span, z up), reference axis at 44 % chord, clamped at
/// keypoint 1. Extra lumped masses (tip mass) are `(node, mass, offset body)`.
fn pazy_beam(extra: &[(usize, f64, Vector3<f64>)]) -> StrainBeam {
    use super::model::{skew, NodeMass, StrainElement};
    let kp = reference_csv("pazy_technion_keypoints.csv");
    let stiff = reference_csv("pazy_technion_skin0_stiffness.csv");
    let inertia = reference_csv("pazy_technion_skin0_nodal_inertia.csv");
    let c = wing_frame();
    let none = SectionMass {
        m: 0.0,
        cg: Vector3::zeros(),
        inertia: Matrix3::zeros(),
    };
    let elements = stiff
        .iter()
        .enumerate()
        .map(|(e, k)| {
            #[rustfmt::skip]
            let km = Matrix4::new(
                k[1], k[5], k[6], k[7],
                k[5], k[2], k[8], k[9],
                k[6], k[8], k[3], k[10],
                k[7], k[9], k[10], k[4],
            );
            StrainElement {
                parent: if e == 0 { None } else { Some(e - 1) },
                start_node: e,
                length: kp[e + 1][2] - kp[e][2],
                kink: if e == 0 { c } else { Matrix3::identity() },
                stiffness: km,
                mass: none.clone(),
            }
        })
        .collect();
    let to_node = |node: usize, m: f64, r: Vector3<f64>, j_cg: Matrix3<f64>| {
        let j = j_cg + skew(&r).transpose() * skew(&r) * m;
        NodeMass {
            node,
            mass: m,
            offset: c.transpose() * r,
            inertia: c.transpose() * j * c,
        }
    };
    let mut masses: Vec<NodeMass> = inertia
        .iter()
        .skip(1)
        .map(|row| {
            let node = row[0] as usize - 1;
            let j = Matrix3::new(
                row[5], row[8], row[9], row[8], row[6], row[10], row[9], row[10], row[7],
            );
            to_node(node, row[1], Vector3::new(row[2], row[3], row[4]), j)
        })
        .collect();
    for &(node, m, r) in extra {
        masses.push(to_node(node, m, r, Matrix3::zeros()));
    }
    StrainBeam::new(Vector3::zeros(), c, elements, masses).expect("valid Pazy beam")
}

#[test]
fn pazy_wing_frequencies_and_tip_mass_sweep() {
    // ref: shared/reference/benchmarks.md §4.2 (UM/NAST, no skin): OOP1 4.2222, OOP2 28.389,
    // T1 41.466, OOP3 82.522, IP1 108.65 Hz, compared by mode type; tolerance 2 % (issue 4).
    let sys = StrainSystem::new(pazy_beam(&[]), 0.0, StrainSettings::default());
    let modes = sys.modes(&vec![0.0; sys.dof()], None, 5).expect("modes");
    let kind = |m: &super::modal::Mode| {
        (0..4)
            .max_by(|&a, &b| m.energy_fraction[a].total_cmp(&m.energy_fraction[b]))
            .unwrap_or(0)
    };
    let want = [
        (4.2222, 2),
        (28.389, 2),
        (41.466, 1),
        (82.522, 2),
        (108.65, 3),
    ];
    for (i, m) in modes.iter().enumerate() {
        println!(
            "Pazy mode {}: {:.4} Hz type {} energy {:?}",
            i + 1,
            m.frequency_hz,
            kind(m),
            m.energy_fraction
        );
    }
    for (f, k) in want {
        let best = modes
            .iter()
            .filter(|m| kind(m) == k)
            .min_by(|a, b| {
                (a.frequency_hz - f)
                    .abs()
                    .total_cmp(&(b.frequency_hz - f).abs())
            })
            .expect("a mode of that type");
        let err = (best.frequency_hz - f) / f;
        println!(
            "Pazy {f} Hz (type {k}): {:.4} Hz, error {:+.2} %",
            best.frequency_hz,
            100.0 * err
        );
        assert!(err.abs() < 0.02, "{f}: {}", best.frequency_hz);
    }
    // ref: benchmarks.md §4.3: 3.5 kg at the tip mid-chord (0.06 chord = 6 mm aft of the 44 %
    // reference axis), gravity 9.81 down; tip vertical displacement minus the self-weight
    // one, in % of the 0.549844 m semispan: UM/NAST −51.380 %. Tolerance 2 % of that.
    let semispan = 0.549844;
    let tip_z = |extra: &[(usize, f64, Vector3<f64>)]| {
        let sys = StrainSystem::new(pazy_beam(extra), 0.0, StrainSettings::default());
        let loads = Loads {
            gravity: Vector3::new(0.0, 0.0, -9.81),
            ..Default::default()
        };
        let sol = sys.solve_static(&loads, None).expect("static converges");
        Kinematics::node_poses(&sys.beam, &sol.strain)[15]
            .position
            .z
    };
    let z0 = tip_z(&[]);
    let z = tip_z(&[(15, 3.5, Vector3::new(0.006, 0.0, 0.0))]);
    let pct = 100.0 * (z - z0) / semispan;
    println!("Pazy 3.5 kg tip mass: {pct:.3} % semispan (UM/NAST −51.380 %)");
    assert!(((pct + 51.38) / 51.38).abs() < 0.02, "{pct}");
}

#[test]
fn small_step_load_matches_the_linear_modal_model() {
    // Linear limit against crate::linear (issue 4: "matches the linear modal model within
    // 1 %"): the Patil wing case (cases/patil-hale-wing.toml, 32 elements, undamped), a 0.05 N
    // step tip force from rest; tip vertical displacement of the strain-based model (Newmark)
    // versus the linear-modal component (10 modes, exact modal transitions), over 1.5 periods
    // of the first mode. Tolerance 1 % of the peak.
    let path = format!(
        "{}/../cases/patil-hale-wing.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let case = crate::case::StructureCase::load(std::path::Path::new(&path)).expect("case");
    let sys = StrainSystem::from_config(&case.config).expect("valid").0;
    let mut linear =
        crate::linear::modal_model::LinearModal::new(&case.config, [0.0; 3]).expect("linear");
    let tip = sys.beam.node_count() - 1;
    let f = Vector3::new(0.0, 0.0, 0.05);
    let loads = Loads {
        nodal: vec![NodalLoad {
            node: tip,
            force: f,
            moment: Vector3::zeros(),
            frame: LoadFrame::Body,
            kind: LoadKind::Dead,
        }],
        ..Default::default()
    };
    let wire_load = [crate::wire::NodalLoad {
        node: tip,
        force: f,
        moment: Vector3::zeros(),
        frame: schemas::v1::Frame::Body,
        kind: schemas::v1::LoadKind::Dead,
    }];
    let n = sys.dof();
    let mut state = sys
        .initial_state(0.0, vec![0.0; n], vec![0.0; n], &loads)
        .expect("initial");
    let dt = 2.0 * std::f64::consts::PI / 2.2428 / 400.0;
    let (mut worst, mut peak) = (0.0_f64, 0.0_f64);
    for _ in 0..600 {
        state = sys.step(&state, &loads, dt).expect("step").0;
        linear
            .advance(state.time, dt, &wire_load)
            .expect("linear step");
        let z = Kinematics::node_poses(&sys.beam, &state.strain)[tip]
            .position
            .z;
        let z_lin = linear.displacements()[6 * tip + 2];
        worst = worst.max((z - z_lin).abs());
        peak = peak.max(z_lin.abs());
    }
    println!(
        "vs linear-modal: max |w − w_lin| = {worst:.3e} m, peak {peak:.4e} m, ratio {:.3} %",
        100.0 * worst / peak
    );
    assert!(worst < 0.01 * peak, "{worst} vs peak {peak}");
}

#[test]
fn xhale_tip_step_load_converges_at_the_case_step() {
    // Regression (cases/xhale-identify.toml with model = "strain-based"): the clamped X-HALE,
    // no gravity, undamped, the step loads at the right wing tip (node 32: 5 N·m about y, 1 N
    // up, 1 N aft, body frame, dead) from rest, 200 steps of dt = 0.01 s with the default
    // settings. Every step must converge, and the tip's vertical displacement must stay within
    // the step-response envelope of the static deflection δ_s (ref: undamped step response of a
    // linear system, peak 2·δ_s; 15 % margin for the nonlinearity at ≈ 0.25 rad of twist), and
    // must reach at least δ_s within the 2 s (> half a period of the first mode, 0.5943 Hz;
    // shared/reference/xhale.md §10).
    let sys = case_system("xhale-identify.toml");
    let loads = Loads {
        nodal: vec![NodalLoad {
            node: 32,
            force: Vector3::new(1.0, 0.0, 1.0),
            moment: Vector3::new(0.0, 5.0, 0.0),
            frame: LoadFrame::Body,
            kind: LoadKind::Dead,
        }],
        ..Default::default()
    };
    let z0 = sys.reference.nodes[32].position.z;
    // One load step (halved by the solver if needed) keeps the static reference cheap.
    let mut one_step = sys.clone();
    one_step.settings.load_steps = 1;
    let eq = one_step.solve_static(&loads, None).expect("static").strain;
    let dz_static = Kinematics::node_poses(&sys.beam, &eq)[32].position.z - z0;
    let n = sys.dof();
    let mut state = sys
        .initial_state(0.0, vec![0.0; n], vec![0.0; n], &loads)
        .expect("initial");
    let (mut peak, mut iters, mut worst_iters) = (0.0_f64, 0, 0);
    for k in 1..=200 {
        let (s, r) = sys
            .step(&state, &loads, 0.01)
            .unwrap_or_else(|e| panic!("step {k}: {e}"));
        state = s;
        iters += r.iterations;
        worst_iters = worst_iters.max(r.iterations);
        let dz = Kinematics::node_poses(&sys.beam, &state.strain)[32]
            .position
            .z
            - z0;
        peak = peak.max(dz);
    }
    println!(
        "X-HALE tip step: static δz {dz_static:.4} m, peak {peak:.4} m ({:.2}×), {iters} Newton \
         iterations (at most {worst_iters} per step)",
        peak / dz_static
    );
    assert!(dz_static > 0.0, "static tip deflection {dz_static}");
    assert!(
        peak >= dz_static && peak <= 2.3 * dz_static,
        "peak {peak} vs static {dz_static}"
    );
}
