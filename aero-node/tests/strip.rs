//! Strip-theory model through the bus component (`aero_node::component::Factory`).

mod common;

use aero_node::beam::BeamGeometry;
use aero_node::component::Factory;
use common::*;
use nalgebra::{UnitQuaternion, Vector3};
use schemas::component::ComponentFactory;
use std::f64::consts::PI;

const RHO: f64 = 1.225;
const U: f64 = 20.0;

fn wing_config(extra: &str) -> String {
    format!(
        r#"
[[surfaces]]
name = "wing"
nodes = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
chord = 0.2
elastic_axis = 0.4
{extra}
"#
    )
}

/// Rigid high-AR rectangular wing at α: each strip carries L = ½ρU²·c·b·c_lα·(α − α0)
/// (strip theory, no induced velocity), split half to each end node; drag ½ρU²·c·b·c_d0.
/// ref: analytic (quasi-steady thin-aerofoil strip theory); tolerance 1e-12 relative (round-off).
#[test]
fn rigid_wing_lift_per_strip_matches_formula() {
    let g = straight_beam(10, 10.0);
    let (cla, a0, cd0, alpha) = (5.7, -2.0_f64, 0.012, 4.0_f64);
    let cfg = wing_config(&format!(
        "twist_deg = {alpha}\ncl_alpha = {cla}\nalpha0_deg = {a0}\ncd0 = {cd0}"
    ));
    let req = configure_request(
        "strip",
        &cfg,
        &g.to_wire(),
        [U, 0.0, 0.0],
        RHO,
        0.01,
        vec![],
    );
    let mut comp = Factory.configure(&req).expect("configure");
    let out = comp.initial_outputs().expect("initial outputs");
    let (f, m) = loads_of(&out);
    assert_eq!(f.len(), 11);
    let (c, b) = (0.2, 1.0);
    let q = 0.5 * RHO * U * U;
    let l_strip = q * c * b * cla * (alpha - a0).to_radians();
    let d_strip = q * c * b * cd0;
    println!(
        "strip lift {l_strip:.6} N; node 0 gets {:.6} N, node 5 {:.6} N",
        f[0].z, f[5].z
    );
    for (i, fi) in f.iter().enumerate() {
        let share = if i == 0 || i == 10 { 0.5 } else { 1.0 };
        assert!(
            (fi.z - share * l_strip).abs() < 1e-12 * l_strip,
            "node {i} lift {}",
            fi.z
        );
        assert!(
            (fi.x - share * d_strip).abs() < 1e-12 * l_strip,
            "node {i} drag {}",
            fi.x
        );
        assert!(fi.y.abs() < 1e-12 * l_strip);
    }
    // Lift at the quarter chord, elastic axis at 0.4c: nose-up moment about +y of
    // L·(0.4 − 0.25)·c per strip (cm0 = 0), split like the force.
    let total_my: f64 = m.iter().map(|v| v.y).sum();
    let expected = 10.0 * (l_strip * (0.4 - 0.25) * c + 0.0);
    // Drag acts along x at the quarter chord, which lies on the chord line rotated by α:
    // its lever about the axis adds d·(0.15c·sin α) nose-down... included exactly:
    let arm = 0.15 * c;
    let exact = 10.0
        * (l_strip * arm * alpha.to_radians().cos() + d_strip * arm * alpha.to_radians().sin());
    println!(
        "total pitching moment {total_my:.6} N·m, expected {exact:.6} (lift-only {expected:.6})"
    );
    assert!((total_my - exact).abs() < 1e-12 * exact.abs());
}

/// The right and left halves of a symmetric wing get the same (upward) lift: the section frame
/// convention makes positive twist nose-up on both sides.
/// ref: analytic (mirror symmetry of strip theory); tolerance 1e-12 relative.
#[test]
fn symmetric_wing_halves_lift_alike() {
    let mut pts = vec![Vector3::zeros()];
    for i in 1..=5 {
        pts.push(Vector3::new(0.0, i as f64, 0.0));
    }
    for i in 1..=5 {
        pts.push(Vector3::new(0.0, -(i as f64), 0.0));
    }
    let g = BeamGeometry::from_points(&pts);
    let cfg = r#"
[[surfaces]]
name = "right"
nodes = [0, 1, 2, 3, 4, 5]
chord = 0.3
twist_deg = 3.0
[[surfaces]]
name = "left"
nodes = [0, 6, 7, 8, 9, 10]
chord = 0.3
twist_deg = 3.0
"#;
    let req = configure_request("strip", cfg, &g.to_wire(), [U, 0.0, 0.0], RHO, 0.01, vec![]);
    let mut comp = Factory.configure(&req).expect("configure");
    let (f, m) = loads_of(&comp.initial_outputs().expect("outputs"));
    let l = 0.5 * RHO * U * U * 0.3 * 1.0 * 2.0 * PI * 3f64.to_radians();
    for k in 1..=5 {
        println!("node {k}: right {:.6}, left {:.6}", f[k].z, f[k + 5].z);
        assert!((f[k].z - f[k + 5].z).abs() < 1e-12 * l);
        assert!(f[k].z > 0.0);
        // Pitching moments (about +y) equal too.
        assert!((m[k].y - m[k + 5].y).abs() < 1e-12 * l);
    }
    assert!((f[0].z - l).abs() < 1e-12 * l);
}

/// A rigid rotation of the whole (rotated-frame) beam by θ about +y raises α by θ, whatever
/// the nodes' own local frames are (the chord follows R = C·C0ᵀ).
/// ref: analytic; tolerance 1e-12 relative.
#[test]
fn rigid_pitch_of_rotated_frames_changes_alpha() {
    let mut g = straight_beam(4, 2.0);
    // Local frames with x along the span (as a structural model would have them).
    let q0 = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), PI / 2.0);
    g.orientation = vec![q0; g.position.len()];
    let cfg =
        "[[surfaces]]\nname = \"w\"\nnodes = [0, 1, 2, 3, 4]\nchord = 0.25\nelastic_axis = 0.25\n";
    let req = configure_request("strip", cfg, &g.to_wire(), [U, 0.0, 0.0], RHO, 0.01, vec![]);
    let mut comp = Factory.configure(&req).expect("configure");
    let theta = 5f64.to_radians();
    let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), theta);
    let m = rigid_motion(&g, rot, Vector3::zeros(), Vector3::zeros());
    let out = comp
        .step(&step_request(0, 0.01, m.to_wire()))
        .expect("step");
    let (f, _) = loads_of(&out.outputs);
    let total: Vector3<f64> = f.iter().sum();
    // Rotating about y keeps spans along y, so the strip width is still 0.5 m.
    let l = 0.5 * RHO * U * U * 0.25 * 2.0 * 2.0 * PI * theta;
    println!(
        "lift after 5° rigid pitch: {:.6} N, expected {l:.6}",
        total.z
    );
    assert!((total.z - l).abs() < 1e-12 * l);
}

/// Pitch-rate and plunge terms of the quasi-steady angle of attack, evaluated at ¾ chord:
/// α = atan[(ḣ_down + (¾ − x_ea/c)·c·θ̇)/U] (quasi-steady thin-aerofoil theory,
/// α_qs = α + ḣ/U + (½ − a)·b·θ̇/U, Bisplinghoff–Ashley–Halfman §5-6).
/// ref: analytic; tolerance 1e-12 relative on the force magnitude.
#[test]
fn pitch_rate_and_plunge_terms() {
    let g = straight_beam(4, 4.0);
    let ea = 0.35;
    let c = 0.5;
    let cfg = format!(
        "[[surfaces]]\nname = \"w\"\nnodes = [0, 1, 2, 3, 4]\nchord = {c}\nelastic_axis = {ea}\n"
    );
    let req = configure_request(
        "strip",
        &cfg,
        &g.to_wire(),
        [U, 0.0, 0.0],
        RHO,
        0.01,
        vec![],
    );
    let mut comp = Factory.configure(&req).expect("configure");
    let cla = 2.0 * PI;
    let span = 4.0;
    // Pitch rate θ̇ = 0.8 rad/s nose up (about +y), no plunge.
    let qdot = 0.8;
    let mot = rigid_motion(
        &g,
        UnitQuaternion::identity(),
        Vector3::new(0.0, qdot, 0.0),
        Vector3::zeros(),
    );
    let (f, _) = loads_of(
        &comp
            .step(&step_request(0, 0.01, mot.to_wire()))
            .expect("step")
            .outputs,
    );
    let total: Vector3<f64> = f.iter().sum();
    let w = (0.75 - ea) * c * qdot;
    let alpha = (w / U).atan();
    let l = 0.5 * RHO * (U * U + w * w) * c * span * cla * alpha;
    println!(
        "pitch rate: |F| = {:.6} N, expected {l:.6} (α = {:.5}°)",
        total.norm(),
        alpha.to_degrees()
    );
    assert!((total.norm() - l).abs() < 1e-12 * l);
    // Lift normal to the relative wind: tilted forward by α.
    assert!(total.x < 0.0 && total.z > 0.0);
    assert!((total.x / total.z + alpha.tan()).abs() < 1e-12);
    // Plunge down at 1 m/s: α = atan(1/U).
    let mot = rigid_motion(
        &g,
        UnitQuaternion::identity(),
        Vector3::zeros(),
        Vector3::new(0.0, 0.0, -1.0),
    );
    let (f, _) = loads_of(
        &comp
            .step(&step_request(1, 0.01, mot.to_wire()))
            .expect("step")
            .outputs,
    );
    let total: Vector3<f64> = f.iter().sum();
    let l = 0.5 * RHO * (U * U + 1.0) * c * span * cla * (1.0 / U).atan();
    println!("plunge: |F| = {:.6} N, expected {l:.6}", total.norm());
    assert!((total.norm() - l).abs() < 1e-12 * l);
}

/// The polar is clamped outside its range, with one warning per surface (not per step).
/// ref: brief (bad-input rule); the clamped c_l/c_d are the polar's last row values.
#[test]
fn polar_clamping_warns_once_per_surface() {
    let polar = "alpha_deg,cl,cd,cm\n-5,-0.5,0.02,-0.01\n0,0.0,0.01,0.0\n5,0.5,0.02,0.01\n";
    let mut pts: Vec<Vector3<f64>> = (0..=3).map(|i| Vector3::new(0.0, i as f64, 0.0)).collect();
    pts.extend((1..=3).map(|i| Vector3::new(0.0, -(i as f64), 0.0)));
    let g = BeamGeometry::from_points(&pts);
    let cfg = r#"
[[surfaces]]
name = "right"
nodes = [0, 1, 2, 3]
chord = 0.2
twist_deg = 10.0
polar_file = "polars/tiny.csv"
lift = "table"
[[surfaces]]
name = "left"
nodes = [0, 4, 5, 6]
chord = 0.2
twist_deg = 10.0
polar_file = "polars/tiny.csv"
lift = "table"
"#;
    let files = vec![("polars/tiny.csv".to_string(), polar.as_bytes().to_vec())];
    let req = configure_request("strip", cfg, &g.to_wire(), [U, 0.0, 0.0], RHO, 0.01, files);
    let mut comp = Factory.configure(&req).expect("configure");
    let mut total_warnings = vec![];
    for k in 0..4 {
        let out = comp
            .step(&step_request(k, 0.01, g.to_wire()))
            .expect("step");
        println!("step {k}: {:?}", out.warnings);
        total_warnings.push(out.warnings.len());
        let (f, _) = loads_of(&out.outputs);
        // c_l clamped to 0.5 (last row), c_d to 0.02.
        let q = 0.5 * RHO * U * U * 0.2 * 1.0;
        assert!((f[2].z - q * 0.5).abs() < 1e-12 * q);
        assert!((f[2].x - q * 0.02).abs() < 1e-12 * q);
        if k == 0 {
            assert!(out.warnings.iter().any(|w| w.contains("`right`")));
            assert!(out.warnings.iter().any(|w| w.contains("`left`")));
        }
    }
    assert_eq!(total_warnings, vec![2, 0, 0, 0]);
}

/// Bad input is refused with a message naming what and where.
/// ref: brief (bad-input rules).
#[test]
fn bad_input_is_refused_with_location() {
    let g = straight_beam(4, 2.0);
    let ok = "[[surfaces]]\nname = \"w\"\nnodes = [0, 1, 2, 3, 4]\nchord = 0.2\n";
    let req = configure_request("strip", ok, &g.to_wire(), [U, 0.0, 0.0], RHO, 0.01, vec![]);
    let mut comp = Factory.configure(&req).expect("configure");
    let mut bad = g.to_wire();
    bad.position[3 * 2 + 2] = f64::NAN;
    let e = comp
        .step(&step_request(3, 0.01, bad))
        .expect_err("NaN refused")
        .to_string();
    println!("{e}");
    assert!(e.contains("step 3") && e.contains("node 2"), "{e}");
    let mut bad = g.to_wire();
    bad.angular_velocity[3 * 4] = f64::INFINITY;
    let e = comp
        .step(&step_request(7, 0.01, bad))
        .expect_err("inf refused")
        .to_string();
    assert!(e.contains("step 7") && e.contains("node 4"), "{e}");

    let missing = "[[surfaces]]\nname = \"w\"\nnodes = [0, 1, 9]\nchord = 0.2\n";
    let req = configure_request(
        "strip",
        missing,
        &g.to_wire(),
        [U, 0.0, 0.0],
        RHO,
        0.01,
        vec![],
    );
    let e = Factory
        .configure(&req)
        .err()
        .expect("missing node")
        .to_string();
    println!("{e}");
    assert!(e.contains("nodes[2] = 9") && e.contains("`w`"), "{e}");

    let zero = "[[surfaces]]\nname = \"w\"\nnodes = [0, 1]\nchord = 0.2\nchordwise_panels = 0\n";
    let req = configure_request(
        "strip",
        zero,
        &g.to_wire(),
        [U, 0.0, 0.0],
        RHO,
        0.01,
        vec![],
    );
    let e = Factory
        .configure(&req)
        .err()
        .expect("zero panels")
        .to_string();
    assert!(e.contains("chordwise_panels"), "{e}");

    let unknown = "[[surfaces]]\nname = \"w\"\nnodes = [0, 1]\nchord = 0.2\nchrod = 1\n";
    let req = configure_request(
        "strip",
        unknown,
        &g.to_wire(),
        [U, 0.0, 0.0],
        RHO,
        0.01,
        vec![],
    );
    let e = Factory
        .configure(&req)
        .err()
        .expect("unknown key")
        .to_string();
    assert!(e.contains("chrod"), "{e}");

    let nofile =
        "[[surfaces]]\nname = \"w\"\nnodes = [0, 1]\nchord = 0.2\npolar_file = \"p.csv\"\n";
    let req = configure_request(
        "strip",
        nofile,
        &g.to_wire(),
        [U, 0.0, 0.0],
        RHO,
        0.01,
        vec![],
    );
    let e = Factory
        .configure(&req)
        .err()
        .expect("file not shipped")
        .to_string();
    assert!(e.contains("p.csv"), "{e}");
}

/// Total force and moment of the nodal loads equal those of the strip loads, for a deformed
/// (bent and twisted) beam.
/// ref: analytic (statics); tolerance 1e-12 relative.
#[test]
fn lumped_loads_preserve_resultant() {
    use aero_node::config::AeroConfig;
    use aero_node::strip::StripModel;
    let g = straight_beam(6, 3.0);
    let cfg = AeroConfig::from_toml(
        "[[surfaces]]\nname = \"w\"\nnodes = [0,1,2,3,4,5,6]\nchord = [0.3,0.3,0.28,0.26,0.24,0.22,0.2]\nelastic_axis = 0.45\ntwist_deg = 2.0\ncm0 = -0.05\ncd0 = 0.01\n",
    )
    .expect("config");
    let model = StripModel::new(&cfg, g.clone(), Vector3::new(U, 0.0, 2.0), RHO, &|_| {
        unreachable_file()
    })
    .expect("model");
    // Bend up (quadratic) and twist nose-up linearly along the span.
    let mut m = aero_node::beam::BeamMotion::at_rest(&g);
    for i in 0..=6 {
        let y = g.position[i].y;
        m.position[i] = Vector3::new(0.01 * y, y, 0.05 * y * y);
        let bend = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), (0.1 * y).atan());
        let tw = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.02 * y);
        m.orientation[i] = bend * tw;
        m.velocity[i] = Vector3::new(0.0, 0.0, 0.3 * y);
    }
    let r = model.evaluate(&m, 0.0);
    let o = Vector3::new(0.3, -0.2, 0.1);
    let (fn_, mn) = r.loads.resultant(&m.position, &o);
    let mut fs = Vector3::zeros();
    let mut ms = Vector3::zeros();
    for s in &r.sections[0] {
        fs += s.force;
        ms += s.moment + (s.quarter_chord - o).cross(&s.force);
    }
    println!("force {fn_:?} vs {fs:?}; moment {mn:?} vs {ms:?}");
    assert!((fn_ - fs).norm() < 1e-12 * fs.norm());
    assert!((mn - ms).norm() < 1e-12 * ms.norm());
}

fn unreachable_file() -> aero_node::Result<String> {
    Err(aero_node::AeroError::MissingFile("none expected".into()))
}

/// Save / restore reproduces the run bit for bit (including the once-only warning state).
/// ref: brief (state save/restore must be bit-exact).
#[test]
fn save_restore_is_bit_exact() {
    let polar = "alpha_deg,cl,cd,cm\n-5,-0.5,0.02,-0.01\n0,0.0,0.01,0.0\n5,0.5,0.02,0.01\n";
    let g = straight_beam(4, 2.0);
    let cfg = "[[surfaces]]\nname = \"w\"\nnodes = [0, 1, 2, 3, 4]\nchord = 0.2\npolar_file = \"p.csv\"\nlift = \"table\"\n";
    let files = vec![("p.csv".to_string(), polar.as_bytes().to_vec())];
    let req = configure_request("strip", cfg, &g.to_wire(), [U, 0.0, 0.0], RHO, 0.01, files);
    let mut comp = Factory.configure(&req).expect("configure");
    let motion = |k: u64| {
        let th = 0.03 * k as f64;
        rigid_motion(
            &g,
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), th),
            Vector3::new(0.0, 0.3, 0.0),
            Vector3::zeros(),
        )
        .to_wire()
    };
    for k in 0..2 {
        comp.step(&step_request(k, 0.01, motion(k))).expect("step");
    }
    let saved = comp.save_state().expect("save");
    let run = |c: &mut Box<dyn schemas::component::Component>| {
        (2..6)
            .map(|k| {
                let o = c.step(&step_request(k, 0.01, motion(k))).expect("step");
                (o.outputs.loads[0].force.clone(), o.warnings.len())
            })
            .collect::<Vec<_>>()
    };
    let first = run(&mut comp);
    comp.restore_state(&saved).expect("restore");
    let second = run(&mut comp);
    assert!(
        first.iter().any(|(_, w)| *w > 0),
        "the run should clamp once (α reaches 6°)"
    );
    for (a, b) in first.iter().zip(&second) {
        assert_eq!(a.1, b.1);
        assert!(a
            .0
            .iter()
            .zip(&b.0)
            .all(|(x, y)| x.to_bits() == y.to_bits()));
    }
}

/// The NACA 4412 polar's fitted attached-flow slope and zero-lift angle are those of the
/// aerofoil: thin-aerofoil theory gives c_lα = 2π/rad (real sections ≈ 0.9–1.0 of that) and
/// α0 ≈ −4° for 4 % camber at 40 % chord (Abbott & von Doenhoff, NACA 4412: α0 ≈ −4°).
/// ref: shared/reference/propeller.md (NACA 4412 polar); tolerance: c_lα within 15 % of 2π,
/// α0 within 1° of −4°.
#[test]
fn naca4412_polar_fit() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../cases/polars/naca4412_re1.5e6.csv"
    ))
    .expect("reference polar");
    let t = aero_node::polar::PolarTable::parse_csv("naca4412", &text).expect("parse");
    let (cla, a0) = t.linear_fit("naca4412").expect("fit");
    println!(
        "NACA 4412: c_lα = {cla:.4}/rad ({:.3} of 2π), α0 = {:.3}°",
        cla / (2.0 * PI),
        a0.to_degrees()
    );
    assert!((cla / (2.0 * PI) - 1.0).abs() < 0.15);
    assert!((a0.to_degrees() + 4.0).abs() < 1.0);
}
