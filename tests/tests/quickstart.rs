//! The main job, `cases/quickstart.toml`, end to end: three real models in three
//! processes over Zenoh.

use schemas::v1;
use slipstream_tests::{
    comparable_payloads, run_beside_quickstart, run_case, step_replies, workspace, Scratch,
};

fn quickstart() -> std::path::PathBuf {
    workspace().join("cases/quickstart.toml")
}

#[test]
fn quickstart_is_bit_for_bit_deterministic() {
    let s = Scratch::new("quickstart-det");
    let a = run_case(&quickstart(), &s.path("a.mcap"));
    let b = run_case(&quickstart(), &s.path("b.mcap"));
    // 4 s at dt = 5 ms: 800 steps of three nodes, a request and a reply each.
    let (pa, pb) = (comparable_payloads(&a), comparable_payloads(&b));
    assert_eq!(pa.len(), 800 * 3 * 2);
    let first_diff = pa.iter().zip(&pb).position(|(x, y)| x != y);
    assert_eq!(
        first_diff, None,
        "payloads differ from message {first_diff:?} on"
    );
}

/// Step 0 is the undeformed wing at rest, so the strip loads have a closed form:
/// total lift L = ½ρU²·c·c_lα·α·b (ρ = 0.0889, U = 20 m/s, c = 1 m, c_lα = 2π,
/// α = 4° root incidence, b = 16 m), and the thrust is ρn²D⁴·C_T(J) with C_T from the
/// case's table at J = U/(nD).
#[test]
fn quickstart_initial_loads_match_strip_theory_and_the_propeller_map() {
    let s = Scratch::new("quickstart-loads");
    let rec = run_case(&quickstart(), &s.path("q.mcap"));
    let aero = step_replies(&rec, "aero");
    let loads = &aero[0].outputs.as_ref().unwrap().loads[0];
    assert_eq!(loads.source, "aero");
    let lift: f64 = loads.force.chunks(3).map(|f| f[2]).sum();
    let (rho, u, c, b) = (0.0889, 20.0, 1.0, 16.0);
    let alpha = 4f64.to_radians();
    let expected = 0.5 * rho * u * u * c * 2.0 * std::f64::consts::PI * alpha * b;
    assert!(
        (lift - expected).abs() < 1e-3 * expected,
        "lift {lift} N vs strip theory {expected} N (0.1 %)"
    );

    // Propeller: D = 1.5 m at 2400 rpm in 20 m/s.
    let table =
        std::fs::read_to_string(workspace().join("cases/propellers/apc11x55e_jsbsim_ct_cp.csv"))
            .unwrap();
    let rows: Vec<(f64, f64)> = table
        .lines()
        .skip(1)
        .filter_map(|l| {
            let v: Vec<f64> = l.split(',').filter_map(|x| x.trim().parse().ok()).collect();
            (v.len() >= 2).then(|| (v[0], v[1]))
        })
        .collect();
    let (n, d) = (2400.0 / 60.0, 1.5);
    let j = u / (n * d);
    let k = rows
        .windows(2)
        .position(|w| w[0].0 <= j && j <= w[1].0)
        .expect("J inside the table");
    let (a0, a1) = (rows[k], rows[k + 1]);
    let ct = a0.1 + (a1.1 - a0.1) * (j - a0.0) / (a1.0 - a0.0);
    let thrust_expected = rho * n * n * d.powi(4) * ct;
    let prop = step_replies(&rec, "propeller");
    let hub: &v1::Hub = &prop[0]
        .outputs
        .as_ref()
        .unwrap()
        .hub_loads
        .as_ref()
        .unwrap()
        .hubs[0];
    assert!(
        (hub.thrust - thrust_expected).abs() < 1e-9 * thrust_expected,
        "thrust {} N vs ρn²D⁴C_T = {thrust_expected} N",
        hub.thrust
    );
    // The thrust pushes the wing forward (−x in the body frame).
    assert!(hub.force[0] < 0.0);
}

/// Swap the programs: the same models run by the standalone node binaries
/// (`structure-node serve`, ...) give the same recording as the built-in nodes.
#[test]
fn standalone_node_programs_reproduce_the_built_in_nodes() {
    let s = Scratch::new("quickstart-swap");
    let text = std::fs::read_to_string(quickstart()).unwrap();
    let swapped = text
        .replace(
            "[nodes.structure]\nmodel",
            "[nodes.structure]\ncommand = [\"structure-node\"]\nmodel",
        )
        .replace(
            "[nodes.aero]\nmodel",
            "[nodes.aero]\ncommand = [\"aero-node\"]\nmodel",
        )
        .replace(
            "[nodes.propeller]\nmodel",
            "[nodes.propeller]\ncommand = [\"propeller-node\"]\nmodel",
        );
    assert_eq!(swapped.matches("command = ").count(), 3);
    let a = run_case(&quickstart(), &s.path("builtin.mcap"));
    let b = run_beside_quickstart("swap-test", &swapped, &s.path("standalone.mcap"));
    assert!(comparable_payloads(&a) == comparable_payloads(&b));
}

/// The coordinator sends a node only the inputs its description lists (docs/protocol.md §9.1):
/// strip theory gets the beam state and no particles, the thrust-only propeller the beam state
/// and no lattice, the structure its loads and no beam state.
#[test]
fn each_node_is_sent_only_the_inputs_it_reads() {
    use prost::Message;
    let s = Scratch::new("quickstart-inputs");
    let text = std::fs::read_to_string(quickstart()).unwrap();
    let short = text.replace("t_end = 4.0", "t_end = 0.05");
    assert_ne!(short, text);
    let rec = run_beside_quickstart("inputs-test", &short, &s.path("inputs.mcap"));
    let inputs = |role: &str| -> Vec<v1::Exchange> {
        rec.on(&format!("{role}/step/request"))
            .map(|m| {
                v1::StepRequest::decode(m.data.as_slice())
                    .unwrap()
                    .inputs
                    .unwrap()
            })
            .collect()
    };
    // 0.05 s at dt = 5 ms.
    for (role, x) in [("aero", inputs("aero")), ("propeller", inputs("propeller"))] {
        assert_eq!(x.len(), 10, "{role} step requests");
        for e in &x {
            assert!(e.beam_state.is_some(), "{role} is sent the beam state");
            assert!(e.particles.is_none(), "{role} is sent particles");
            assert!(e.vorticity.is_none(), "{role} is sent the vorticity");
            assert!(e.loads.is_empty() && e.hub_loads.is_none());
        }
    }
    for e in inputs("structure") {
        assert!(e.beam_state.is_none() && e.vorticity.is_none() && e.particles.is_none());
        // The aero loads and the propeller's.
        assert_eq!(e.loads.len(), 2);
    }
}
