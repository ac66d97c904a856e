//! Coupling overhead: the quickstart topology (structure, aero, propeller) with
//! the null models, which do no physics work, so what is timed is the bus, the
//! coordinator and the recording.
//!
//! 1. over Zenoh: three node processes and the coordinator, as `slipstream run` does;
//! 2. in one process: the same three components behind the same protocol
//!    (encode → node server → decode) and the same recording, without Zenoh.
//!
//! Prints the median wall time per coupled step of each and their ratio.
//! Run: `cargo bench -p coordinator --bench coupling`.

use coordinator::case::LoadedCase;
use coordinator::master::{self, RunOptions};
use prost::Message;
use runtime::null::NullFactory;
use runtime::serve::NodeServer;
use schemas::keys::Verb;
use schemas::v1;
use std::path::{Path, PathBuf};
use std::time::Instant;

const STEPS: u64 = 2000;

/// The bench case; with `reads_vorticity` the propeller declares the aero's `vorticity` as an
/// input (as `ll-vvp` does), so Gauss–Seidel steps it after the aero node instead of with it.
fn case_text(scheme: &str, reads_vorticity: bool) -> String {
    let propeller_config = if reads_vorticity {
        "config = { reads = [\"beam_state\", \"vorticity\"] }"
    } else {
        ""
    };
    format!(
        r#"
[run]
name = "coupling-bench"
t_end = {}
dt = 0.001
scheme = "{scheme}"
[environment]
freestream = [25.0, 0.0, 0.0]
air_density = 0.0889
[nodes.structure]
model = "null"
config = {{ nodes = 17 }}
[nodes.aero]
model = "null"
[nodes.propeller]
model = "null"
{propeller_config}
[[perturbation]]
node = 16
start = 1.5
force = [0.0, 0.0, 10.0]
"#,
        STEPS as f64 * 0.001
    )
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("bench path");
    exe.parent()
        .and_then(Path::parent)
        .expect("target/<profile>")
        .to_path_buf()
}

fn over_zenoh(case: &LoadedCase, out: &Path, tag: &str) -> (f64, f64) {
    let opts = RunOptions {
        out: out.to_path_buf(),
        listen: None,
        no_spawn: false,
        run_id: Some(format!("bench-{}-{tag}", std::process::id())),
        progress: false,
        node_program: Some(target_dir().join("slipstream")),
        resume: None,
    };
    let s = master::run(case, &opts).expect("coupled run over zenoh");
    let mut t = s.step_times.clone();
    (median(&mut t), s.startup.as_secs_f64())
}

fn in_process(case: &LoadedCase, out: &Path) -> f64 {
    let factories = [
        NullFactory("structure"),
        NullFactory("aero"),
        NullFactory("propeller"),
    ];
    let mut servers: Vec<NodeServer> = factories
        .iter()
        .map(|f| NodeServer::new("inproc", schemas::component::ComponentFactory::role(f), f))
        .collect();
    let mut rec = recordings::Recorder::create(out).expect("recording");
    let mut beam = None;
    for (i, s) in servers.iter_mut().enumerate() {
        let spec = &case.case.nodes[s.role];
        let req = v1::ConfigureRequest {
            run_id: "inproc".into(),
            role: s.role.into(),
            model: spec.model.clone(),
            config_toml: toml::to_string(&spec.config).unwrap(),
            initial_inputs: (i > 0).then(|| v1::Exchange {
                beam_state: beam.clone(),
                ..Default::default()
            }),
            ..Default::default()
        };
        let (bytes, _) = s.handle(Verb::Configure, &req.encode_to_vec());
        let reply = v1::ConfigureReply::decode(bytes.as_slice()).unwrap();
        assert_eq!(reply.status, v1::Status::Ok as i32, "{}", reply.message);
        if i == 0 {
            beam = reply.outputs.unwrap().beam_state;
        }
    }
    let (mut aero_out, mut prop_out) = (v1::Exchange::default(), v1::Exchange::default());
    let mut times = Vec::new();
    for k in 0..case.steps() {
        let t0 = Instant::now();
        let t = case.time(k);
        let order = [1usize, 2, 0];
        for idx in order {
            let inputs = match idx {
                // What the null nodes read (`slipstream run` sends each node only that).
                1 | 2 => v1::Exchange {
                    beam_state: beam.clone(),
                    ..Default::default()
                },
                _ => v1::Exchange {
                    loads: aero_out
                        .loads
                        .iter()
                        .chain(&prop_out.loads)
                        .cloned()
                        .collect(),
                    ..Default::default()
                },
            };
            let req = v1::StepRequest {
                run_id: "inproc".into(),
                step: k,
                t,
                dt: case.case.run.dt,
                iteration: 0,
                inputs: Some(inputs),
            };
            let role = servers[idx].role;
            rec.write(&format!("{role}/step/request"), t, &req).unwrap();
            let (bytes, _) = servers[idx].handle(Verb::Step, &req.encode_to_vec());
            let reply = v1::StepReply::decode(bytes.as_slice()).unwrap();
            rec.write(&format!("{role}/step/reply"), t, &reply).unwrap();
            let out = reply.outputs.unwrap_or_default();
            match idx {
                1 => aero_out = out,
                2 => prop_out = out,
                _ => beam = out.beam_state,
            }
        }
        times.push(t0.elapsed().as_secs_f64());
    }
    rec.finish().unwrap();
    median(&mut times)
}

fn main() {
    runtime::init_logging();
    let dir = std::env::temp_dir().join(format!("slipstream-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let parse = |name: &str, scheme: &str, reads_vorticity: bool| {
        LoadedCase::parse(&dir.join(name), case_text(scheme, reads_vorticity)).unwrap()
    };
    let case = parse("bench.toml", "gauss-seidel", false);
    let jacobi = parse("jacobi.toml", "jacobi", false);
    let chained = parse("chained.toml", "gauss-seidel", true);
    let local = in_process(&case, &dir.join("inproc.mcap"));
    // Gauss–Seidel: aero and propeller at once (the quickstart's thrust-only propeller reads
    // only the beam state), then the structure: two round trips per step.
    let (zenoh, startup) = over_zenoh(&case, &dir.join("zenoh.mcap"), "gs");
    // A propeller that reads the aero step's vorticity (ll-vvp): three round trips.
    let (zenoh_c, _) = over_zenoh(&chained, &dir.join("chained.mcap"), "chained");
    // Jacobi: the three requests of a step in flight at once, one round trip per step.
    let (zenoh_j, _) = over_zenoh(&jacobi, &dir.join("jacobi.mcap"), "jacobi");
    println!("coupling overhead, quickstart topology (3 null nodes, 17 beam nodes), {STEPS} steps");
    println!(
        "  over zenoh (3 processes + coordinator), Gauss-Seidel (the default): median {:8.1} µs/step",
        zenoh * 1e6
    );
    println!(
        "  over zenoh, Jacobi (three requests in flight):                   median {:8.1} µs/step",
        zenoh_j * 1e6
    );
    println!(
        "  over zenoh, Gauss-Seidel, a propeller reading the aero step:     median {:8.1} µs/step",
        zenoh_c * 1e6
    );
    println!(
        "  in one process (same protocol, no bus), Gauss-Seidel:            median {:8.1} µs/step",
        local * 1e6
    );
    println!(
        "  ratio zenoh / in-process (Gauss-Seidel): {:.1}",
        zenoh / local
    );
    println!(
        "  start-up (spawn, join, describe, configure): {:.3} s",
        startup
    );
    let verdict = |t: f64| if t < 300e-6 { "met" } else { "NOT met" };
    println!(
        "  goal: < 300 µs/step over zenoh — Gauss-Seidel {}, Jacobi {}",
        verdict(zenoh),
        verdict(zenoh_j)
    );
    let _ = std::fs::remove_dir_all(&dir);
}
