//! Bad input and faults: each gets a clear error naming what and where, a
//! non-zero exit, and a recording that still reads back.

use recordings::Recording;
use slipstream_tests::{bin, slipstream, stderr, step_replies, Scratch, Tmpfs};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const NULL_CASE: &str = include_str!("../cases/null.toml");

fn case_with(scratch: &Scratch, name: &str, edit: impl Fn(&str) -> String) -> String {
    scratch
        .write(name, &edit(NULL_CASE))
        .to_string_lossy()
        .into_owned()
}

#[test]
fn unknown_key_is_refused_with_file_line_and_column() {
    let s = Scratch::new("unknown-key");
    let case = case_with(&s, "c.toml", |c| {
        c.replace("dt = 0.01", "dt = 0.01\ntimestep = 2")
    });
    let out = slipstream(&["run", &case, "--out", &s.path("o.mcap").to_string_lossy()]);
    let err = stderr(&out);
    assert!(!out.status.success());
    // `timestep` is on line 6 of the edited case.
    assert!(err.contains("c.toml:6:1"), "{err}");
    assert!(err.contains("timestep"), "{err}");
}

#[test]
fn malformed_toml_is_refused_with_its_position() {
    let s = Scratch::new("malformed");
    let case = case_with(&s, "c.toml", |c| c.replace("t_end = 0.5", "t_end = = 0.5"));
    let out = slipstream(&["run", &case, "--out", &s.path("o.mcap").to_string_lossy()]);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(err.contains("c.toml:4:"), "{err}");
}

#[test]
fn missing_case_file_is_named() {
    let out = slipstream(&["run", "no/such/case.toml"]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("no/such/case.toml"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn missing_node_program_is_named_with_its_role() {
    let s = Scratch::new("missing-bin");
    let case = case_with(&s, "c.toml", |c| {
        c.replace(
            "[nodes.aero]\nmodel = \"null\"",
            "[nodes.aero]\nmodel = \"null\"\ncommand = [\"no-such-aero-program\"]",
        )
    });
    let out = slipstream(&["run", &case, "--out", &s.path("o.mcap").to_string_lossy()]);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(
        err.contains("aero node") && err.contains("no-such-aero-program"),
        "{err}"
    );
}

#[test]
fn unknown_model_is_refused_naming_what_the_node_offers() {
    let s = Scratch::new("unknown-model");
    let case = case_with(&s, "c.toml", |c| {
        c.replace(
            "[nodes.propeller]\nmodel = \"null\"",
            "[nodes.propeller]\nmodel = \"warp-drive\"",
        )
    });
    let out = slipstream(&["run", &case, "--out", &s.path("o.mcap").to_string_lossy()]);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(
        err.contains("no model `warp-drive`") && err.contains("null"),
        "{err}"
    );
}

#[test]
fn mesh_size_mismatch_names_both_sides() {
    let s = Scratch::new("mismatch");
    let case = case_with(&s, "c.toml", |c| {
        c.replace(
            "[nodes.aero]\nmodel = \"null\"",
            "[nodes.aero]\nmodel = \"null\"\nconfig = { mismatch_nodes = 9 }",
        )
    });
    let out = slipstream(&["run", &case, "--out", &s.path("o.mcap").to_string_lossy()]);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(err.contains("interface mismatch"), "{err}");
    assert!(err.contains("aero") && err.contains("structure"), "{err}");
    assert!(err.contains("[9, 3]") && err.contains("[17, 3]"), "{err}");
}

#[test]
fn nan_load_is_refused_naming_node_step_and_channel() {
    let s = Scratch::new("nan");
    let out_file = s.path("o.mcap");
    let case = case_with(&s, "c.toml", |c| {
        c.replace(
            "[nodes.aero]\nmodel = \"null\"",
            "[nodes.aero]\nmodel = \"null\"\nconfig = { nan_at_step = 7 }",
        )
    });
    let out = slipstream(&["run", &case, "--out", &out_file.to_string_lossy()]);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(err.contains("aero") && err.contains("step 7"), "{err}");
    assert!(err.contains("loads[aero].force"), "{err}");
    // Everything up to the failure is in the recording.
    let rec = Recording::open(&out_file).expect("recording readable");
    assert!(rec.truncated.is_none(), "{:?}", rec.truncated);
    assert_eq!(step_replies(&rec, "structure").len(), 7);
}

/// A model that panics (a bug) answers ERROR naming itself and the step, instead of the node
/// process ending with a bare exit status.
#[test]
fn panicking_model_is_named_with_its_step() {
    let s = Scratch::new("panic");
    let out_file = s.path("o.mcap");
    let case = case_with(&s, "c.toml", |c| {
        c.replace(
            "[nodes.propeller]\nmodel = \"null\"",
            "[nodes.propeller]\nmodel = \"null\"\nconfig = { panic_at_step = 5 }",
        )
    });
    let started = Instant::now();
    let out = slipstream(&["run", &case, "--out", &out_file.to_string_lossy()]);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(
        err.contains("the propeller model panicked at step 5")
            && err.contains("null model told to panic at step 5"),
        "{err}"
    );
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "{:?}",
        started.elapsed()
    );
    let rec = Recording::open(&out_file).expect("recording readable");
    assert!(rec.truncated.is_none(), "{:?}", rec.truncated);
    assert_eq!(step_replies(&rec, "structure").len(), 5);
}

#[test]
fn step_timeout_is_reported_with_node_and_step() {
    let s = Scratch::new("timeout");
    let case = case_with(&s, "c.toml", |c| {
        c.replace("step_timeout_s = 5.0", "step_timeout_s = 0.5")
            .replace(
                "[nodes.structure.config]\nnodes = 17",
                "[nodes.structure.config]\nnodes = 17\nsleep_at_step = 3\nsleep_s = 5.0",
            )
    });
    let started = Instant::now();
    let out = slipstream(&["run", &case, "--out", &s.path("o.mcap").to_string_lossy()]);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(
        err.contains("structure node did not answer step within its timeout of 0.5 s"),
        "{err}"
    );
    assert!(err.contains("step 3"), "{err}");
    // It gave up at the timeout, not after the node's 5 s stall.
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "{:?}",
        started.elapsed()
    );
}

/// Start a long null run (the propeller sleeps 2 ms a step) and wait until more than 20 structure
/// steps are recorded; returns the coordinator and the pid of each node, from their recorded
/// descriptions, in the order aero, propeller, structure.
// The coordinator is returned to the caller, which waits for it; on a failure here it is killed.
#[allow(clippy::zombie_processes)]
fn start_long_run(s: &Scratch, out_file: &std::path::Path) -> (std::process::Child, Vec<u32>) {
    let case = case_with(s, "c.toml", |c| {
        c.replace("t_end = 0.5", "t_end = 100.0").replace(
            "[nodes.propeller]\nmodel = \"null\"",
            "[nodes.propeller]\nmodel = \"null\"\nconfig = { step_sleep_s = 0.002 }",
        )
    });
    let mut coordinator = Command::new(bin("slipstream"))
        .args(["run", &case, "--out", &out_file.to_string_lossy()])
        .stderr(Stdio::piped())
        .spawn()
        .expect("start slipstream");
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        if Instant::now() >= deadline {
            // Not left running (100 s of simulated time) beside the other tests.
            let _ = coordinator.kill();
            let _ = coordinator.wait();
            panic!("the run did not start");
        }
        std::thread::sleep(Duration::from_millis(100));
        let Ok(rec) = Recording::open(out_file) else {
            continue;
        };
        if step_replies(&rec, "structure").len() <= 20 {
            continue;
        }
        let pids = recorded_pids(&rec);
        if pids.len() == 3 {
            return (coordinator, pids);
        }
    }
}

/// Kill a node with SIGKILL mid-run: the coordinator names it, exits non-zero
/// within 2 s, and the recording reads back up to the last finished step.
#[test]
fn killed_node_is_named_and_the_run_stops_within_two_seconds() {
    let s = Scratch::new("killed");
    let out_file = s.path("o.mcap");
    let (coordinator, pids) = start_long_run(&s, &out_file);
    let pid = pids[1];
    std::thread::sleep(Duration::from_millis(300));
    let killed_at = Instant::now();
    let status = Command::new("kill")
        .args(["-9", &pid.to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
    let out = coordinator.wait_with_output().expect("coordinator exit");
    let took = killed_at.elapsed();
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(err.contains("propeller node died"), "{err}");
    assert!(
        took < Duration::from_secs(2),
        "the coordinator took {took:?} to stop"
    );
    // The recording reads back, complete up to the last finished step.
    let rec = Recording::open(&out_file).expect("recording readable after the failure");
    let structure = step_replies(&rec, "structure");
    assert!(structure.len() > 20);
    for (k, r) in structure.iter().enumerate() {
        assert_eq!(
            r.step, k as u64,
            "structure steps recorded in order without gaps"
        );
    }
}

/// A node that speaks another protocol version is refused before configure, with
/// both versions named. The node here is a stand-in written with zenoh directly,
/// as a third-party node in another language would be.
#[test]
fn a_node_of_another_protocol_version_is_refused_naming_both() {
    use prost::Message;
    use zenoh::Wait;
    let s = Scratch::new("protocol-version");
    let case = case_with(&s, "c.toml", |c| {
        c.replace(
            "[nodes.aero]\nmodel = \"null\"",
            "[nodes.aero]\nmodel = \"null\"\nremote = true",
        )
        .replace(
            "step_timeout_s = 5.0",
            "step_timeout_s = 5.0\njoin_timeout_s = 10.0",
        )
    });
    let port = runtime::session::free_port("127.0.0.1").unwrap();
    let ep = format!("tcp/127.0.0.1:{port}");
    let run = format!("pv-{}", std::process::id());
    let coordinator = Command::new(bin("slipstream"))
        .args(["run", &case, "--out", &s.path("o.mcap").to_string_lossy()])
        .args(["--listen", &ep, "--run-id", &run])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The stand-in aero node: answers `describe` claiming protocol version 99.
    let session = runtime::session::open(
        &runtime::session::Endpoints {
            connect: vec![ep],
            listen: vec![],
        },
        None,
    )
    .unwrap();
    let queryable = session
        .declare_queryable(format!("slipstream/{run}/node/aero/*"))
        .callback(|q| {
            let d = schemas::v1::NodeDescription {
                role: "aero".into(),
                model: String::new(),
                version: "9.9.9".into(),
                protocol_version: 99,
                models: vec!["null".into()],
                ..Default::default()
            };
            let _ = q.reply(q.key_expr().clone(), d.encode_to_vec()).wait();
        })
        .wait()
        .unwrap();
    let _token = session
        .liveliness()
        .declare_token(schemas::keys::alive(&run, "aero"))
        .wait()
        .unwrap();
    let out = coordinator.wait_with_output().unwrap();
    drop(queryable);
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(
        err.contains("aero node speaks protocol version 99")
            && err.contains(&format!("coordinator speaks {}", schemas::PROTOCOL_VERSION)),
        "{err}"
    );
}

/// SIGTERM (as SIGINT, a Ctrl-C) to the coordinator: it stops at the next step boundary, ends
/// every node and closes the recording, which reads back whole (not cut) with the reason in its
/// summary; the nodes, in their own process group, are not killed by the signal but ended.
#[test]
fn an_interrupted_run_ends_its_nodes_and_closes_its_recording() {
    let s = Scratch::new("interrupted");
    let out_file = s.path("o.mcap");
    let (coordinator, pids) = start_long_run(&s, &out_file);
    let status = Command::new("kill")
        .args(["-TERM", &coordinator.id().to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
    let out = coordinator.wait_with_output().expect("coordinator exit");
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(err.contains("interrupted by SIGTERM before step"), "{err}");
    let rec = Recording::open(&out_file).expect("recording readable");
    assert!(rec.truncated.is_none(), "{:?}", rec.truncated);
    let summary = rec
        .metadata_named(recordings::RUN_SUMMARY_METADATA)
        .expect("summary record");
    assert!(
        summary["outcome"].contains("interrupted by SIGTERM"),
        "{summary:?}"
    );
    for role in ["aero", "propeller", "structure"] {
        assert_eq!(
            rec.on(&format!("{role}/terminate/reply")).count(),
            1,
            "{role}"
        );
    }
    assert_exited(&pids);
}

/// The pid of each node that the recording's configure replies describe, in the order aero,
/// propeller, structure.
fn recorded_pids(rec: &Recording) -> Vec<u32> {
    ["aero", "propeller", "structure"]
        .iter()
        .filter_map(|r| {
            rec.decode_all::<schemas::v1::ConfigureReply>(&format!("{r}/configure/reply"))
                .ok()?
                .into_iter()
                .next()?
                .1
                .description
                .map(|d| d.pid)
        })
        .collect()
}

/// Every node process has exited (a /proc entry lingers only as a zombie of a dead parent).
fn assert_exited(pids: &[u32]) {
    std::thread::sleep(Duration::from_millis(500));
    for pid in pids {
        let state = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        assert!(
            state.is_empty() || state.split_whitespace().nth(2) == Some("Z"),
            "node {pid} still running: {state}"
        );
    }
}

/// The recording's disk fills up mid-run (a 256 KiB tmpfs, full within seconds even on a loaded
/// machine; with 1 MiB the 60 s bound failed beside a full X-HALE replay): the coordinator names
/// the file and the cause, exits non-zero, ends its nodes, and what reached the disk reads back:
/// the structure's steps in order without gaps up to where the writing stopped.
#[test]
fn a_full_disk_is_named_and_the_recording_reads_back_to_its_last_chunk() {
    let s = Scratch::new("disk-full");
    let disk = Tmpfs::mount(s.path("tiny"), "256k");
    let out_file = disk.0.join("o.mcap");
    // 10⁴ steps of 17 beam nodes: several MB of recording, more than the disk holds.
    let case = case_with(&s, "c.toml", |c| c.replace("t_end = 0.5", "t_end = 100.0"));
    let started = Instant::now();
    let out = Command::new(bin("slipstream"))
        .args(["run", &case, "--out", &out_file.to_string_lossy()])
        .output()
        .expect("run slipstream");
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains(&*out_file.to_string_lossy()), "{err}");
    assert!(err.contains("No space left on device"), "{err}");
    assert!(
        started.elapsed() < Duration::from_secs(60),
        "the run took {:?} to stop",
        started.elapsed()
    );
    let rec = Recording::open(&out_file).expect("recording readable after the disk filled");
    let structure = step_replies(&rec, "structure");
    assert!(!structure.is_empty(), "no step reached the disk");
    for (k, r) in structure.iter().enumerate() {
        assert_eq!(r.step, k as u64, "structure steps in order without gaps");
    }
    let pids = recorded_pids(&rec);
    assert_eq!(pids.len(), 3, "every node's description recorded");
    assert_exited(&pids);
}
