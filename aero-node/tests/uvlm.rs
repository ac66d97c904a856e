//! Vortex-lattice model against analytic and reference results.

mod common;

use aero_node::beam::{BeamGeometry, BeamMotion};
use aero_node::uvlm::{ExternalInduction, UvlmStepResult};
use common::uvlm::{model, nodes_list, theodorsen_c, theodorsen_lift, uniform_beam, RHO};
use nalgebra::{UnitQuaternion, Vector3};
use std::f64::consts::PI;

/// Beam nodes along y from −b/2 to +b/2 with cosine spacing (N elements).
fn cosine_beam(n: usize, span: f64) -> BeamGeometry {
    let pts: Vec<Vector3<f64>> = (0..=n)
        .map(|k| Vector3::new(0.0, -0.5 * span * (PI * k as f64 / n as f64).cos(), 0.0))
        .collect();
    BeamGeometry::from_points(&pts)
}

/// Lift (normal to the free stream, in the x–z plane) and drag of a result.
fn lift_drag(r: &UvlmStepResult, u: &Vector3<f64>) -> (f64, f64) {
    let d = u.normalize();
    let l = Vector3::new(-d.z, 0.0, d.x);
    (r.total_force.dot(&l), r.total_force.dot(&d))
}

/// Flat rectangular wing, aspect ratio 10⁴ (2-D limit): lift slope within 1 % of 2π per rad.
/// ref: shared/reference/benchmarks.md §7 (thin-aerofoil limit of the lift slope); tolerance 1 %.
#[test]
fn high_aspect_ratio_lift_slope() {
    let (c, ar) = (1.0, 1.0e4);
    let n = 16;
    let g = cosine_beam(n, ar * c);
    let cfg = format!(
        "[[surfaces]]\nname = \"w\"\nnodes = {}\nchord = {c}\nelastic_axis = 0.25\nchordwise_panels = 4\n",
        nodes_list(n)
    );
    let alpha = 1f64.to_radians();
    let u = Vector3::new(alpha.cos(), 0.0, alpha.sin()) * 10.0;
    let mut m = model(&cfg, &g, u, 0.01);
    let r = m.steady(&BeamMotion::at_rest(&g)).expect("steady");
    let (l, _) = lift_drag(&r, &u);
    let cla = l / (0.5 * RHO * 100.0 * ar * c * c) / alpha;
    println!(
        "AR 1e4: C_Lα = {cla:.5}/rad, 2π = {:.5}, error {:.3} %",
        2.0 * PI,
        100.0 * (cla / (2.0 * PI) - 1.0)
    );
    assert!((cla / (2.0 * PI) - 1.0).abs() < 0.01);
}

/// Steady lattice of the elliptic AR 8 wing (span b = 8): `n` cosine-spaced strips, one
/// chordwise panel (Weissinger's ¾-chord arrangement: bound vortex at ¼ chord, collocation at
/// ¾ chord), chord c0·√(1 − (2y/b)²) at the strip edges, straight quarter-chord line.
/// Returns (C_Lα, C_Di/(C_L²/(π·AR)), lattice area / (π·b·c0/4)), coefficients on S = b²/AR.
fn elliptic_wing(n: usize, alpha_deg: f64) -> (f64, f64, f64) {
    let (b, ar) = (8.0, 8.0);
    // S = π·b·c0/4 = b²/AR.
    let c0 = 4.0 * b / (PI * ar);
    let g = cosine_beam(n, b);
    let chords: Vec<String> = g
        .position
        .iter()
        .map(|p| {
            let e = (1.0 - (2.0 * p.y / b).powi(2)).max(0.0).sqrt();
            format!("{}", (c0 * e).max(1e-3 * c0))
        })
        .collect();
    let cfg = format!(
        "[[surfaces]]\nname = \"w\"\nnodes = {}\nchord = [{}]\nelastic_axis = 0.25\nchordwise_panels = 1\n",
        nodes_list(n),
        chords.join(", "),
    );
    let alpha = alpha_deg.to_radians();
    let u = Vector3::new(alpha.cos(), 0.0, alpha.sin()) * 10.0;
    let mut m = model(&cfg, &g, u, 0.01);
    let rest = BeamMotion::at_rest(&g);
    let r = m.steady(&rest).expect("steady");
    let area: f64 = m.lattices[0].state(&m.geometry, &rest).area.iter().sum();
    let (l, d) = lift_drag(&r, &u);
    let s = b * b / ar;
    let q = 0.5 * RHO * 100.0;
    let (cl, cd) = (l / (q * s), d / (q * s));
    (cl / alpha, cd / (cl * cl / (PI * ar)), area / s)
}

/// Elliptic planform, AR 8, one chordwise panel (Weissinger ¾-chord lattice), cosine spanwise
/// spacing with N = 40, 80, 160 strips.
///
/// What is compared with what:
/// - Planform: the lattice area equals the ellipse's π·b·c0/4 within 0.1 % at N = 80 (so
///   normalising by S = b²/AR is exact to that level).
/// - Convergence: C_Lα decreases monotonically with N and the error is first order in the
///   strip width (successive differences halve: ratio within 0.3…0.7; benchmarks.md §7 finds the
///   same linear decay for the lattice), so 2·C(160) − C(80) is the converged lattice value.
/// - Lift slope, converged: a lifting-surface solution lies below lifting-line theory
///   2π·AR/(AR+2) = 5.027 (asserted), and is compared with R. T. Jones's edge-corrected
///   lifting-surface estimate 2π·AR/(AR·E + 2) = 4.892 (NACA Rep. 722, 1941; E = semi-perimeter
///   / span) within 3 %. The 2 % of lifting-line theory is NOT met and cannot be by a
///   converged lattice: the converged value, 4.779, is 4.9 % below it (printed). Both Jones's
///   and Helmbold's 2π·AR/(2 + √(AR²+4)) = 4.906 are closed-form approximations (Helmbold is 7 %
///   above Tuck's exact solution for the rectangular AR 8 wing, benchmarks.md §7), hence 3 %.
///   The one-panel lattice is Weissinger's ¾-chord method, itself a lifting-surface
///   approximation: it is not Prandtl's lifting line, and more chordwise panels change C_Lα by
///   only +0.2 % (N = 80: 4.805 with M = 1, 4.815 with M = 4 and 8).
/// - Induced drag (Kutta–Joukowski on the bound segments, α = 2°, N = 160): within 3 % of
///   C_L²/(π·AR), elliptic loading (e = 1).
///
/// ref: analytic (lifting-line theory; Jones's edge correction; elliptic loading); tolerances
/// stated above.
#[test]
fn elliptic_wing_lift_slope_and_induced_drag() {
    let ar: f64 = 8.0;
    let cla_ll = 2.0 * PI * ar / (ar + 2.0);
    let cla_helmbold = 2.0 * PI * ar / (2.0 + (ar * ar + 4.0).sqrt());
    // Ellipse semi-axes b/2 and c0/2 (Ramanujan's perimeter) for Jones's E.
    let (b, c0) = (8.0, 4.0 * 8.0 / (PI * ar));
    let (ea, eb) = (0.5 * b, 0.5 * c0);
    let perim = PI * (3.0 * (ea + eb) - ((3.0 * ea + eb) * (ea + 3.0 * eb)).sqrt());
    let cla_jones = 2.0 * PI * ar / (ar * (0.5 * perim / b) + 2.0);
    let mut cla = vec![];
    for n in [40, 80, 160] {
        let (c, e_inv, area) = elliptic_wing(n, 2.0);
        println!(
            "elliptic AR 8, N = {n:3}: C_Lα = {c:.4} (lifting line {:+.2} %, Jones {:+.2} %, Helmbold {:+.2} %), C_Di/(C_L²/πAR) = {e_inv:.4}, area/S = {area:.5}",
            100.0 * (c / cla_ll - 1.0),
            100.0 * (c / cla_jones - 1.0),
            100.0 * (c / cla_helmbold - 1.0)
        );
        if n == 80 {
            assert!((area - 1.0).abs() < 1e-3, "lattice area / S = {area}");
        }
        if n == 160 {
            assert!((e_inv - 1.0).abs() < 0.03, "C_Di/(C_L²/πAR) = {e_inv}");
        }
        cla.push(c);
    }
    let (d1, d2) = (cla[0] - cla[1], cla[1] - cla[2]);
    let ratio = d2 / d1;
    let converged = 2.0 * cla[2] - cla[1];
    println!(
        "converged (2·C160 − C80): C_Lα = {converged:.4}; lifting line {cla_ll:.4} ({:+.2} %), Jones {cla_jones:.4} ({:+.2} %), Helmbold {cla_helmbold:.4} ({:+.2} %); difference ratio {ratio:.2}",
        100.0 * (converged / cla_ll - 1.0),
        100.0 * (converged / cla_jones - 1.0),
        100.0 * (converged / cla_helmbold - 1.0)
    );
    assert!(d1 > 0.0 && d2 > 0.0, "C_Lα not monotone in N: {cla:?}");
    assert!((0.3..0.7).contains(&ratio), "not first order: {ratio}");
    assert!(converged < cla_ll);
    assert!((converged / cla_jones - 1.0).abs() < 0.03);
}

/// R. T. Jones's approximation of Wagner's function, φ(s) = 1 − 0.165e^(−0.0455s) − 0.335e^(−0.3s).
/// ref: shared/reference/benchmarks.md §5.
fn wagner(s: f64) -> f64 {
    1.0 - 0.165 * (-0.0455 * s).exp() - 0.335 * (-0.3 * s).exp()
}

/// Jones's approximation of Küssner's function.
/// ref: shared/reference/benchmarks.md §5.
fn kussner(s: f64) -> f64 {
    1.0 - 0.236 * (-0.058 * s).exp() - 0.513 * (-0.364 * s).exp() - 0.171 * (-2.42 * s).exp()
}

/// Impulsively started flat plate (high AR): C_L(s)/(2πα) within 2 % of Wagner's φ(s) for s > 2.
/// ref: shared/reference/benchmarks.md §5 (Wagner, Jones approximation); tolerance 2 %.
#[test]
fn wagner_impulsive_start() {
    let (c, uinf, mc) = (1.0, 10.0, 8usize);
    let n = 4;
    let g = uniform_beam(n, 1.0e4 * c);
    let dt = c / (mc as f64 * uinf);
    let s_end = 20.0;
    let steps = (s_end * c / (2.0 * uinf * dt)).ceil() as usize;
    let cfg = format!(
        "[uvlm]\nstart = \"impulsive\"\nwake_rows = {}\n[[surfaces]]\nname = \"w\"\nnodes = {}\nchord = {c}\nchordwise_panels = {mc}\n",
        steps + 2,
        nodes_list(n)
    );
    let alpha = 1f64.to_radians();
    let u = Vector3::new(alpha.cos(), 0.0, alpha.sin()) * uinf;
    let mut m = model(&cfg, &g, u, dt);
    let rest = BeamMotion::at_rest(&g);
    let ext = ExternalInduction::default();
    m.initial(&rest, &ext).expect("initial");
    let area = 1.0e4 * c * c;
    let mut worst: f64 = 0.0;
    for k in 0..steps {
        let r = m.step(&rest, k as f64 * dt, dt, &ext).expect("step");
        let (l, _) = lift_drag(&r, &u);
        let ratio = l / (0.5 * RHO * uinf * uinf * area) / (2.0 * PI * alpha);
        // The flow starts one step before t0 (impulsive start): time since start (k+1)·dt.
        let s = 2.0 * uinf * (k + 1) as f64 * dt / c;
        if s > 2.0 {
            let err = ratio / wagner(s) - 1.0;
            worst = worst.max(err.abs());
            if k % 16 == 15 {
                println!(
                    "s = {s:5.2}: C_L/2πα = {ratio:.4}, Wagner {:.4} ({:+.2} %)",
                    wagner(s),
                    100.0 * err
                );
            }
        }
    }
    println!("Wagner: worst error for s > 2: {:.2} %", 100.0 * worst);
    assert!(worst < 0.02);
}

/// Harmonic motion of a rigid high-AR plate: returns the simulated and Theodorsen lift per span
/// (amplitude, phase in degrees) over the last full period.
fn harmonic(k_red: f64, plunge: bool) -> ((f64, f64), (f64, f64)) {
    let (c, uinf) = (1.0, 10.0);
    let mc: usize = if k_red < 0.3 { 4 } else { 16 };
    let b = 0.5 * c;
    let ea = 0.25; // pitch axis at the quarter chord: a = 2·0.25 − 1 = −0.5
    let n = 2;
    let span = 1.0e4 * c;
    let g = uniform_beam(n, span);
    let omega = k_red * uinf / b;
    let period = 2.0 * PI / omega;
    let dt = c / (mc as f64 * uinf);
    let spp = (period / dt).round() as usize;
    // Three periods, the last one fitted, with two periods of wake. The lattice's lift lags the
    // motion by half a step (ω·dt/2), so the chordwise count (dt = c/(M·U)) is chosen to keep
    // that lag below 1.5°.
    let cycles = 3;
    let steps = cycles * spp;
    let cfg = format!(
        "[uvlm]\nwake_rows = {}\n[[surfaces]]\nname = \"w\"\nnodes = {}\nchord = {c}\nelastic_axis = {ea}\nchordwise_panels = {mc}\n",
        steps.min(2 * spp + 40),
        nodes_list(n)
    );
    let u = Vector3::new(uinf, 0.0, 0.0);
    let mut m = model(&cfg, &g, u, dt);
    let ext = ExternalInduction::default();
    m.initial(&BeamMotion::at_rest(&g), &ext).expect("initial");
    let (z0, a0) = if plunge {
        (0.01 * c, 0.0)
    } else {
        (0.0, 1f64.to_radians())
    };
    let mut hist = vec![];
    for k in 0..steps {
        let t = k as f64 * dt;
        let (s, co) = (omega * t).sin_cos();
        let mut mo = BeamMotion::at_rest(&g);
        for i in 0..mo.len() {
            mo.position[i].z = z0 * s;
            mo.velocity[i].z = z0 * omega * co;
            mo.orientation[i] = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), a0 * s);
            mo.angular_velocity[i].y = a0 * omega * co;
        }
        let r = m.step(&mo, t, dt, &ext).expect("step");
        hist.push((t, r.total_force.z / span));
    }
    // Least-squares fit of L = A sin ωt + B cos ωt + C over the last period.
    let last = &hist[hist.len() - spp..];
    let (mut ss, mut sc, mut cc, mut s1, mut c1, mut nn) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut ls, mut lc, mut l1) = (0.0, 0.0, 0.0);
    for (t, l) in last {
        let (s, co) = (omega * t).sin_cos();
        ss += s * s;
        sc += s * co;
        cc += co * co;
        s1 += s;
        c1 += co;
        nn += 1.0;
        ls += l * s;
        lc += l * co;
        l1 += l;
    }
    let a = nalgebra::Matrix3::new(ss, sc, s1, sc, cc, c1, s1, c1, nn);
    let x = a.lu().solve(&Vector3::new(ls, lc, l1)).expect("fit");
    // L = Re(L̂ e^{iωt}) = Re(L̂)cos − Im(L̂) sin → L̂ = B − iA.
    let sim = (x[1], -x[0]);
    let th = theodorsen_lift(
        RHO,
        uinf,
        b,
        2.0 * ea - 1.0,
        omega,
        z0,
        a0,
        theodorsen_c(k_red),
    );
    let polar = |z: (f64, f64)| ((z.0 * z.0 + z.1 * z.1).sqrt(), z.1.atan2(z.0).to_degrees());
    (polar(sim), polar(th))
}

fn check_harmonic(k: f64, plunge: bool) {
    let (sim, th) = harmonic(k, plunge);
    let mut dphi = sim.1 - th.1;
    while dphi > 180.0 {
        dphi -= 360.0;
    }
    while dphi < -180.0 {
        dphi += 360.0;
    }
    println!(
        "{} k = {k}: |L| = {:.5} vs Theodorsen {:.5} ({:+.2} %); phase {:.2}° vs {:.2}° (Δ {:+.2}°)",
        if plunge { "plunge" } else { "pitch" },
        sim.0, th.0, 100.0 * (sim.0 / th.0 - 1.0), sim.1, th.1, dphi
    );
    assert!((sim.0 / th.0 - 1.0).abs() < 0.03);
    assert!(dphi.abs() < 3.0);
}

/// Harmonic plunge at k = 0.1: lift amplitude within 3 % and phase within 3° of Theodorsen's.
/// ref: shared/reference/benchmarks.md §6 (C(k) table); tolerances 3 %, 3°.
#[test]
fn theodorsen_plunge_k01() {
    check_harmonic(0.1, true);
}

/// Harmonic plunge at k = 0.5. ref: shared/reference/benchmarks.md §6; tolerances 3 %, 3°.
#[test]
fn theodorsen_plunge_k05() {
    check_harmonic(0.5, true);
}

/// Harmonic pitch about the quarter chord at k = 0.1.
/// ref: shared/reference/benchmarks.md §6; tolerances 3 %, 3°.
#[test]
fn theodorsen_pitch_k01() {
    check_harmonic(0.1, false);
}

/// Harmonic pitch about the quarter chord at k = 0.5.
/// ref: shared/reference/benchmarks.md §6; tolerances 3 %, 3°.
#[test]
fn theodorsen_pitch_k05() {
    check_harmonic(0.5, false);
}

/// Sharp-edged gust entering at the leading edge: C_L/(2π·w/U) within 3 % of Küssner's ψ(s) for
/// s > 2. ref: shared/reference/benchmarks.md §5 (Küssner, Jones approximation); tolerance 3 %.
#[test]
fn kussner_sharp_edged_gust() {
    let (c, uinf, mc) = (1.0, 10.0, 8usize);
    let n = 4;
    let span = 1.0e4 * c;
    let g = uniform_beam(n, span);
    let dt = c / (mc as f64 * uinf);
    let steps = (20.0 * c / (2.0 * uinf * dt)).ceil() as usize;
    let w = 0.01 * uinf;
    // Elastic axis at the quarter chord: the LE is at x = −0.25c.
    let cfg = format!(
        "[uvlm]\nwake_rows = {}\n[gust]\nshape = \"sharp-edged\"\namplitude = {w}\nx0 = {}\n[[surfaces]]\nname = \"w\"\nnodes = {}\nchord = {c}\nelastic_axis = 0.25\nchordwise_panels = {mc}\n",
        steps + 2, -0.25 * c, nodes_list(n)
    );
    let u = Vector3::new(uinf, 0.0, 0.0);
    let mut m = model(&cfg, &g, u, dt);
    let rest = BeamMotion::at_rest(&g);
    let ext = ExternalInduction::default();
    m.initial(&rest, &ext).expect("initial");
    let mut worst: f64 = 0.0;
    for k in 0..steps {
        let t = k as f64 * dt;
        let r = m.step(&rest, t, dt, &ext).expect("step");
        let ratio = r.total_force.z / (0.5 * RHO * uinf * uinf * span * c) / (2.0 * PI * w / uinf);
        let s = 2.0 * uinf * t / c;
        if s > 2.0 {
            let err = ratio / kussner(s) - 1.0;
            worst = worst.max(err.abs());
            if k % 16 == 0 {
                println!(
                    "s = {s:5.2}: C_L/(2π w/U) = {ratio:.4}, Küssner {:.4} ({:+.2} %)",
                    kussner(s),
                    100.0 * err
                );
            }
        }
    }
    println!("Küssner: worst error for s > 2: {:.2} %", 100.0 * worst);
    assert!(worst < 0.03);
}

/// The lattice's time-step finding as a guard: wake panels U·dt far from the bound panels c/M
/// give a warning naming the surface (the plunge lift at k = 0.5 is 9–16 % off Theodorsen at
/// ratios 1/2–1/8 with M = 8: examples/uvlm_dt_study.rs), a ratio of 1 none.
#[test]
fn wake_panels_far_from_the_bound_panels_are_warned() {
    let (c, mc, u) = (1.0, 4, 10.0);
    let g = uniform_beam(4, 8.0);
    let cfg = format!(
        "[[surfaces]]\nname = \"plate\"\nnodes = {}\nchord = {c}\nchordwise_panels = {mc}\n",
        nodes_list(4)
    );
    let fs = Vector3::new(u, 0.0, 0.0);
    let matched = c / (mc as f64 * u);
    assert!(model(&cfg, &g, fs, matched).warnings.is_empty());
    assert!(model(&cfg, &g, fs, 1.9 * matched).warnings.is_empty());
    for dt in [matched / 4.0, 3.0 * matched] {
        let w = model(&cfg, &g, fs, dt).warnings;
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].contains("surface `plate`"), "{}", w[0]);
    }
}
