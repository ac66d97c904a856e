//! The isolated-propeller driver: the momentum (impulse) balance of the wake and the MCAP recording.

use propeller_node::isolated::{run_point, IsolatedCase};
use std::path::{Path, PathBuf};
use std::process::Command;

fn case_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/apc-11x5.5e-isolated.toml")
}

/// The X-HALE case shortened to `revolutions` (averaging over `average`), `spr` steps per revolution.
fn short_case(revolutions: f64, average: f64, spr: u32) -> IsolatedCase {
    let mut c = IsolatedCase::read(&case_path()).unwrap();
    c.settings.revolutions = revolutions;
    c.settings.average_revolutions = average;
    c.settings.steps_per_revolution = spr;
    c
}

/// Momentum balance of the wake. In an unbounded inviscid fluid the force on the blades is
/// F = −ρ·dI/dt with I = ½∫x × ω dV the hydrodynamic impulse (Saffman, *Vortex Dynamics*, 1992,
/// §3.2), so the lift (Kutta–Joukowski, ρ·Γ·U_t) part of the thrust must reappear as the growth
/// of the wake's axial impulse. Each sub-step the blade sheds its trailing lines along the helix
/// each lifting-line node swept (36° of azimuth at the paper's T_P/10, the X-HALE setting), so the
/// sheet encloses the whole swept sector (a chord would enclose sin Δψ/Δψ = 0.935 of it).
/// Expected: ρ·dI/dt = T_L within 1.5 % (the rest: swirl and contraction of the old line, the hub
/// motion of the nodes), and the convection and stretching of the older particles change the
/// impulse by less than 1.5 % of it (exact dynamics conserve it).
#[test]
fn wake_impulse_balances_the_lift_thrust() {
    impulse_balance(0.0);
}

/// The same balance with the X-HALE case's relaxation of the strengths (0.3 per sub-step,
/// cases/xhale-coupled.toml), which is not an exact dynamics: the force law must still hold,
/// ρ·dI/dt = T_L within the same 1.5 %. (Pedrizzetti's relaxation as FLOWVPM applies it,
/// keeping |α|, gave 1.045 here; the projection in `ll_vvp/wake.rs` 0.9945.) How the impulse
/// splits between the step's new particles and the older ones is not checked: the relaxation of
/// the young sheet moves some of it (3.4 % measured, 2026-12-21).
#[test]
fn wake_impulse_balances_the_lift_thrust_with_relaxation() {
    impulse_balance(0.3);
}

fn impulse_balance(relaxation: f64) {
    let mut c = short_case(2.0, 1.0, 5);
    c.model.relaxation = relaxation;
    let p = run_point(&c.model, &c.files, &c.settings, 0.45, None).unwrap();
    let m = &p.momentum;
    let ratio = m.impulse_thrust / m.lift_thrust;
    let evolution = (m.impulse_thrust - m.shed_impulse_thrust) / m.impulse_thrust;
    eprintln!(
        "relaxation {relaxation}: T {:.4} N, T_lift {:.4} N, ρ dI/dt {:.4} N (shed {:.4} N): ratio {ratio:.4}, older particles {evolution:.4}",
        p.thrust, m.lift_thrust, m.impulse_thrust, m.shed_impulse_thrust
    );
    // The impulse balance needs every particle shed to stay (no cut-off within 2 revolutions).
    assert_eq!(m.removed, 0, "the cut-off removed particles in the window");
    assert!((ratio - 1.0).abs() < 0.015, "ρ·dI/dt / T_L = {ratio:.4}");
    if relaxation == 0.0 {
        assert!(
            evolution.abs() < 0.015,
            "older particles changed the impulse by {evolution:.4}"
        );
    }
    // Profile drag lowers the thrust below its lift part by D·sin φ: < 2 % for c_d/c_l ≈ 0.02.
    assert!(p.thrust < m.lift_thrust && p.thrust > 0.98 * m.lift_thrust);
    // The bound vortices induce no mean axial velocity on the disc (odd about each blade).
    assert!(m.bound_mean_w.abs() < 1e-3 * m.disc_mean_w, "{m:?}");
}

/// Thrust against momentum theory for the induced velocity the wake produces (issue: within 5 %).
/// Glauert's annular momentum theory, dT = 4πρ·r·w̄·(V + w̄)·dr with w̄(r) the axial induced
/// velocity on the disc averaged over azimuth and time (Leishman, *Principles of Helicopter
/// Aerodynamics*, 2nd ed., §3.2), holds for a wake that has developed: the starting vortex of a
/// wake of length L lowers w̄ on the disc by ≈ 1 − L/√(L² + R²) (a semi-infinite vortex cylinder),
/// 1.4 % at the 6 radii of the case's 6 revolutions and more while it grows in the averaging
/// window, so this run is 20 revolutions (≈ 20 R of wake, nothing cut off) at the X-HALE settings
/// (T_P/10, 4 segments, σ = 0.0195 m), J = 0.45. Expected: the annular thrust over 0 ≤ r ≤ 2R and
/// the far-wake momentum flux ρ∫(V + w)·w dA 8R behind the disc within 5 % of the lift thrust
/// (what the wake carries; the profile drag is not in a vortex wake). Measured 0.955 and 0.971
/// (2026-12-18); with the trailing lines as chords and the disc sampled without the piece the
/// blades trailed since the last shedding, the annular ratio was 0.825.
///
/// With the X-HALE case's relaxation (0.3 per sub-step) the same run must keep the far-wake flux
/// within the same 5 % and move the annular ratio by less than 0.01 (measured 2026-12-21: 0.947
/// against 0.955, far-wake flux 0.975 against 0.971): the relaxation removes the strengths'
/// components across the local vorticity, which carry little of the wake's momentum.
#[test]
fn thrust_matches_annular_momentum_theory_for_a_developed_wake() {
    let plain = developed_wake(0.0);
    assert!(
        (plain.0 - 1.0).abs() < 0.05,
        "annular / lift thrust = {:.4}",
        plain.0
    );
    assert!(
        (plain.1 - 1.0).abs() < 0.05,
        "far-wake flux / lift thrust = {:.4}",
        plain.1
    );
    let relaxed = developed_wake(0.3);
    assert!(
        (relaxed.1 - 1.0).abs() < 0.05,
        "relaxed: far-wake flux / lift thrust = {:.4}",
        relaxed.1
    );
    assert!(
        (relaxed.0 - plain.0).abs() < 0.01,
        "relaxed: annular / lift thrust {:.4} against {:.4}",
        relaxed.0,
        plain.0
    );
}

/// The 20-revolution run at J = 0.45 with `relaxation`: (annular, far-wake flux at 8R) over the
/// lift thrust.
fn developed_wake(relaxation: f64) -> (f64, f64) {
    let mut c = short_case(20.0, 2.0, 5);
    c.model.cutoff_radius = None;
    c.model.relaxation = relaxation;
    let p = run_point(&c.model, &c.files, &c.settings, 0.45, None).unwrap();
    let m = &p.momentum;
    let far = m.far.iter().find(|f| f.x_over_r == 8.0).unwrap();
    eprintln!(
        "relaxation {relaxation}: T_lift {:.4} N, annular {:.4} N (ratio {:.4}), far-wake flux at 8R {:.4} N, w̄ disc {:.3} far {:.3} m/s",
        m.lift_thrust, m.annular_thrust, m.ratio, far.momentum_flux, m.disc_mean_w, far.w_mean
    );
    (m.ratio, far.momentum_flux / m.lift_thrust)
}

/// `propeller-node isolated CASE --out FILE.mcap` writes one channel per J with one `StepReply` per
/// structural step; the particle count grows by what each step sheds (no cut-off reached in one
/// revolution: 8 radii) and the recorded count equals the particle field's length.
#[test]
fn isolated_driver_writes_the_wake_as_mcap() {
    use prost::Message;
    let dir = std::env::temp_dir().join(format!("iso-mcap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(case_path())
        .unwrap()
        .replace("revolutions = 6.0", "revolutions = 1.0")
        .replace("average_revolutions = 2.0", "average_revolutions = 0.4")
        .replace(
            "propellers/",
            &format!(
                "{}/",
                case_path().parent().unwrap().join("propellers").display()
            ),
        );
    let case = dir.join("iso.toml");
    std::fs::write(&case, text).unwrap();
    let out = dir.join("iso.mcap");
    let o = Command::new(env!("CARGO_BIN_EXE_propeller-node"))
        .args([
            "isolated",
            case.to_str().unwrap(),
            "--j",
            "0.3,0.5",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rec = recordings::Recording::open(&out).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(rec.truncated.is_none());
    let meta = rec.metadata_named(recordings::RUN_METADATA).unwrap();
    assert_eq!(meta["run_id"], "propeller-node-isolated");
    assert_eq!(meta["node.propeller.model"], "ll-vvp");
    assert_eq!(meta["steps"], "5");
    for topic in ["propeller-j0.300/step/reply", "propeller-j0.500/step/reply"] {
        let msgs: Vec<_> = rec.on(topic).collect();
        assert_eq!(msgs.len(), 5, "{topic}: one message per step");
        let mut last = 0;
        for (k, m) in msgs.iter().enumerate() {
            let r = schemas::v1::StepReply::decode(m.data.as_slice()).unwrap();
            assert_eq!(r.step, k as u64);
            let ex = r.outputs.unwrap();
            let pf = ex.particles.unwrap();
            let d = r.diagnostics.unwrap();
            assert_eq!(pf.position.len(), 3 * pf.count as usize);
            assert_eq!(pf.count as f64, d.metrics["particles"]);
            assert_eq!(
                pf.count as f64,
                last as f64 + d.metrics["particles_shed"] - d.metrics["particles_removed"]
            );
            assert!(
                pf.count > last,
                "{topic} step {k}: {} after {last}",
                pf.count
            );
            last = pf.count;
            let hub = &ex.hub_loads.unwrap().hubs[0];
            assert!(hub.thrust > 0.0, "{topic} step {k}: thrust {}", hub.thrust);
        }
    }
}

/// Convergence of the lifting line in the number of blade sections (4, 8, 16 segments at the
/// X-HALE core and time step, a short 2-revolution run): C_T falls monotonically as the lifting
/// line is refined and the successive changes shrink with an observed order between 0.5 and 3
/// (a lifting line with discrete trailing vortices converges at first to second order in the
/// segment width; Richardson's estimate, ref: the definition of Richardson extrapolation), and the
/// Richardson-extrapolated C_T lies within 3 % of the 16-segment value.
#[test]
fn thrust_converges_with_the_blade_sections() {
    use propeller_node::isolated::convergence::{convergence, Parameter};
    let c = short_case(2.0, 1.0, 5);
    let s = convergence(&c, 0.45, &[Parameter::Sections], &mut |_| {}).unwrap();
    let ct: Vec<f64> = s.rows.iter().map(|r| r.ct).collect();
    eprintln!("C_T at 4, 8, 16 segments: {ct:?}; {:?}", s.summaries[0]);
    assert!(ct[0] > ct[1] && ct[1] > ct[2], "{ct:?}");
    let p = s.summaries[0].order.unwrap();
    assert!((0.5..3.0).contains(&p), "observed order {p}");
    let ext = s.summaries[0].ct_extrapolated.unwrap();
    assert!((ext / ct[2] - 1.0).abs() < 0.03, "{ext} vs {}", ct[2]);
}
