//! The protocol and the recording, end to end with the null models: real
//! processes over Zenoh, no physics.

use prost::Message;
use recordings::Recording;
use schemas::v1;
use slipstream_tests::{bin, comparable_payloads, slipstream, stderr, step_replies, Scratch};
use std::process::{Command, Stdio};

const NULL_CASE: &str = include_str!("../cases/null.toml");

fn run_null(s: &Scratch, name: &str, case_text: &str, extra: &[&str]) -> Recording {
    let case = s.write(&format!("{name}.toml"), case_text);
    let out = s.path(&format!("{name}.mcap"));
    let mut args = vec![
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = slipstream(&args);
    assert!(o.status.success(), "slipstream run failed: {}", stderr(&o));
    Recording::open(&out).expect("recording reads back")
}

#[test]
fn every_request_and_reply_is_recorded_in_order() {
    let s = Scratch::new("recorded");
    let rec = run_null(&s, "null", NULL_CASE, &[]);
    assert!(rec.truncated.is_none());
    // t_end 0.5 s at dt 0.01 s: 50 steps for each of the three nodes.
    for role in ["aero", "propeller", "structure"] {
        let replies = step_replies(&rec, role);
        assert_eq!(replies.len(), 50, "{role}");
        assert!(replies.iter().all(|r| r.status == v1::Status::Ok as i32));
        assert_eq!(rec.on(&format!("{role}/step/request")).count(), 50);
        assert_eq!(rec.on(&format!("{role}/describe/reply")).count(), 1);
        assert_eq!(rec.on(&format!("{role}/configure/reply")).count(), 1);
    }
    // log_time is simulation time: t_k = k·dt.
    let times: Vec<u64> = rec
        .on("structure/step/request")
        .map(|m| m.log_time)
        .collect();
    assert_eq!(times[0], 0);
    assert_eq!(times[49], 490_000_000);
    // Staggered order within a step: aero, propeller, structure.
    let order: Vec<&str> = rec
        .messages
        .iter()
        .map(|m| rec.topic(m))
        .filter(|t| t.ends_with("/step/request"))
        .take(3)
        .collect();
    assert_eq!(
        order,
        [
            "aero/step/request",
            "propeller/step/request",
            "structure/step/request"
        ]
    );
    // The perturbation (node 16, from 0.25 s) reaches the structure from step 25 on.
    let reqs = rec
        .decode_all::<v1::StepRequest>("structure/step/request")
        .unwrap();
    let has_pert = |r: &v1::StepRequest| {
        r.inputs.as_ref().is_some_and(|i| {
            i.loads
                .iter()
                .any(|l| l.source == "perturbation" && l.node == [16])
        })
    };
    assert!(!has_pert(&reqs[24].1));
    assert!(has_pert(&reqs[25].1));
    // Metadata: the case text and every node's description; the case attached.
    let meta = rec
        .metadata_named(recordings::RUN_METADATA)
        .expect("run metadata");
    assert_eq!(meta["case"], NULL_CASE);
    assert_eq!(meta["node.aero.model"], "null");
    assert!(meta["node.structure.description"].contains("beam_state"));
    assert!(rec.attachments.iter().any(|a| a.0 == "null.toml"));
    // Schemas are embedded: protobuf, with the full message names.
    let schema_names: Vec<&str> = rec.channels.values().map(|c| c.schema.as_str()).collect();
    assert!(schema_names.contains(&"slipstream.v1.StepReply"));
}

/// A beam of 20 000 nodes: ≈ 3 MB per beam state, many zenoh batches per message, in both
/// directions (the structure's reply and the requests carrying it to aero and propeller), as
/// an X-HALE lattice with its wake or a particle field are. Every message must arrive whole
/// (payload size checked) and none may stall the link (a node that answered inside zenoh's
/// receive callback did: its blocking reply waited for the task it was blocking).
#[test]
fn messages_of_megabytes_cross_the_bus() {
    let s = Scratch::new("large");
    let text = NULL_CASE
        .replace("nodes = 17", "nodes = 20000")
        .replace("t_end = 0.5", "t_end = 0.05")
        .replace("node = 16", "node = 19999");
    let rec = run_null(&s, "large", &text, &[]);
    let replies = step_replies(&rec, "structure");
    assert_eq!(replies.len(), 5);
    for r in &replies {
        let beam = r
            .outputs
            .as_ref()
            .and_then(|o| o.beam_state.as_ref())
            .expect("beam state in every structure reply");
        assert_eq!(beam.position.len(), 3 * 20000);
        assert!(r.encoded_len() > 2_000_000, "{} bytes", r.encoded_len());
    }
    let aero = rec
        .decode_all::<v1::StepRequest>("aero/step/request")
        .unwrap();
    assert_eq!(aero.len(), 5);
}

#[test]
fn jacobi_runs_every_node_from_the_previous_step() {
    let s = Scratch::new("jacobi");
    let text = NULL_CASE.replace(
        "step_timeout_s = 5.0",
        "step_timeout_s = 5.0\nscheme = \"jacobi\"",
    );
    let rec = run_null(&s, "jacobi", &text, &[]);
    let structure = rec
        .decode_all::<v1::StepRequest>("structure/step/request")
        .unwrap();
    assert_eq!(structure.len(), 50);
    // In Jacobi the structure's step-k request carries the aero loads of step k−1 (the
    // configure outputs at step 0), so it is sent before the aero node answers step k.
    let first_aero_reply = rec
        .messages
        .iter()
        .position(|m| rec.topic(m) == "aero/step/reply")
        .unwrap();
    let first_structure_request = rec
        .messages
        .iter()
        .position(|m| rec.topic(m) == "structure/step/request")
        .unwrap();
    assert!(first_structure_request < first_aero_reply);
}

/// Gauss–Seidel steps the propeller after the aero node only when it reads the aero's output of
/// the step (`vorticity`, as `ll-vvp` does): then its step-k request is sent after the aero's
/// step-k reply and carries that reply's vorticity. A propeller that reads only the beam state
/// (thrust only, and the null model) is stepped together with the aero node, its request sent
/// before the aero's reply (docs/protocol.md §9.2).
#[test]
fn gauss_seidel_waits_for_the_aero_step_only_when_the_propeller_reads_it() {
    let s = Scratch::new("gs-dependency");
    let first = |rec: &Recording, topic: &str| {
        rec.messages
            .iter()
            .position(|m| rec.topic(m) == topic)
            .unwrap()
    };
    let together = run_null(&s, "together", NULL_CASE, &[]);
    assert!(
        first(&together, "propeller/step/request") < first(&together, "aero/step/reply"),
        "a propeller that reads only the beam state waited for the aero step"
    );
    let reads = NULL_CASE.replace(
        "[nodes.propeller]\nmodel = \"null\"\n",
        "[nodes.propeller]\nmodel = \"null\"\n[nodes.propeller.config]\nreads = [\"beam_state\", \"vorticity\"]\n",
    );
    assert_ne!(reads, NULL_CASE);
    let after = run_null(&s, "after", &reads, &[]);
    // Within every step: aero request, aero reply, then the propeller's request.
    let order: Vec<&str> = after
        .messages
        .iter()
        .map(|m| after.topic(m))
        .filter(|t| t.ends_with("/step/request") || t.ends_with("/step/reply"))
        .collect();
    assert_eq!(order.len(), 50 * 6);
    for step in order.chunks(6) {
        assert_eq!(
            step,
            [
                "aero/step/request",
                "aero/step/reply",
                "propeller/step/request",
                "propeller/step/reply",
                "structure/step/request",
                "structure/step/reply"
            ]
        );
    }
    let requests = after
        .decode_all::<v1::StepRequest>("propeller/step/request")
        .unwrap();
    assert!(requests
        .iter()
        .all(|(_, r)| r.inputs.as_ref().unwrap().vorticity.is_some()));
    let plain = together
        .decode_all::<v1::StepRequest>("propeller/step/request")
        .unwrap();
    assert!(plain
        .iter()
        .all(|(_, r)| r.inputs.as_ref().unwrap().vorticity.is_none()));
}

#[test]
fn two_runs_record_identical_payloads() {
    let s = Scratch::new("determinism-null");
    let a = run_null(&s, "a", NULL_CASE, &[]);
    let b = run_null(&s, "b", NULL_CASE, &[]);
    let (pa, pb) = (comparable_payloads(&a), comparable_payloads(&b));
    assert_eq!(pa.len(), 300);
    assert!(
        pa == pb,
        "payloads differ between two runs of the same case"
    );
}

#[test]
fn info_lists_channels_counts_span_and_models() {
    let s = Scratch::new("info");
    let text = NULL_CASE
        .replace(
            "step_timeout_s = 5.0",
            "step_timeout_s = 5.0\ncheckpoint_every = 10",
        )
        .replace(
            "[nodes.aero]\nmodel = \"null\"\n",
            "[nodes.aero]\nmodel = \"null\"\n[nodes.aero.config]\nstep_sleep_s = 0.002\n",
        );
    run_null(&s, "info", &text, &[]);
    let out = slipstream(&["info", s.path("info.mcap").to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(v["nodes"]["structure"]["model"], "null");
    let ch = v["channels"].as_array().unwrap();
    let step = ch.iter().find(|c| c["topic"] == "aero/step/reply").unwrap();
    assert_eq!(step["messages"], 50);
    assert_eq!(step["schema"], "slipstream.v1.StepReply");
    // Every 10 steps of 50: checkpoints at steps 10, 20, 30, 40, 50.
    assert_eq!(
        v["checkpoints"]["structure"],
        serde_json::json!([10, 20, 30, 40, 50])
    );
    assert!((v["end_time_s"].as_f64().unwrap() - 0.5).abs() < 1e-9);
    // The nodes' own step times: the aero node sleeps 2 ms per step.
    let aero = &v["step_times"]["aero"];
    assert_eq!(aero["steps"], 50);
    let median = aero["median_s"].as_f64().unwrap();
    assert!(
        (0.002..0.5).contains(&median),
        "aero median step {median} s"
    );
    let text_out = slipstream(&["info", s.path("info.mcap").to_str().unwrap()]);
    let t = String::from_utf8_lossy(&text_out.stdout);
    assert!(
        t.contains("aero/step/reply") && t.contains("model null") && t.contains("step time  aero"),
        "{t}"
    );
    // `slipstream info F | head`: the reader gone before the first line, the process ends as
    // `ls` does (SIGPIPE), without a panic on stderr. The pipe's read end is closed before the
    // child starts (closing it after the spawn raced the child's writes on a loaded machine,
    // which then fitted in the pipe's buffer and exited 0).
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let child = Command::new(bin("slipstream"))
        .args(["info", s.path("info.mcap").to_str().unwrap()])
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(out.status.signal(), Some(13), "{:?}", out.status);
}

/// A node of another run, on the same Zenoh network, neither answers nor disturbs this one.
#[test]
fn a_node_of_another_run_cannot_answer_or_disturb() {
    let s = Scratch::new("isolation");
    let case = s.write("iso.toml", &NULL_CASE.replace("t_end = 0.5", "t_end = 1.0"));
    let port = runtime::session::free_port("127.0.0.1").unwrap();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    // Stray nodes of run "other" join this coordinator's network first, for every role.
    let strays: Vec<_> = ["structure", "aero", "propeller"]
        .iter()
        .map(|role| {
            Command::new(bin("slipstream"))
                .args([
                    "node",
                    role,
                    "serve",
                    "--run",
                    "other",
                    "--connect",
                    &endpoint,
                ])
                .stderr(Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    let out = s.path("iso.mcap");
    let o = slipstream(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--listen",
        &endpoint,
        "--run-id",
        "mine",
    ]);
    for mut p in strays {
        let _ = p.kill();
        let _ = p.wait();
    }
    assert!(o.status.success(), "{}", stderr(&o));
    let rec = Recording::open(&out).unwrap();
    for role in ["structure", "aero", "propeller"] {
        let replies = step_replies(&rec, role);
        assert_eq!(replies.len(), 100);
        assert!(replies.iter().all(|r| r.run_id == "mine"));
        let d = v1::ConfigureReply::decode(
            rec.on(&format!("{role}/configure/reply"))
                .next()
                .unwrap()
                .data
                .as_slice(),
        )
        .unwrap();
        assert_eq!(d.status, v1::Status::Ok as i32);
    }
}
