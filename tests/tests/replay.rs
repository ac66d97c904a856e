//! Replay, resume and swap: recordings that drive nodes, restart a run, and
//! compare alternative models.

use recordings::{Recorder, Recording};
use slipstream_tests::{
    bin, comparable_payloads, run_case as run, slipstream, stderr, step_replies, workspace, Scratch,
};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const NULL_CASE: &str = include_str!("../cases/null.toml");

fn node_replay_json(file: &std::path::Path, extra: &[&str]) -> (bool, serde_json::Value, String) {
    let mut args = vec!["replay", file.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    let o = slipstream(&args);
    let v = serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null);
    (o.status.success(), v, stderr(&o))
}

/// The quickstart recording with checkpoints every 100 steps, in `dir`.
fn quickstart_with_checkpoints(s: &Scratch) -> std::path::PathBuf {
    let text = std::fs::read_to_string(workspace().join("cases/quickstart.toml"))
        .unwrap()
        .replace(
            "step_timeout_s = 10.0",
            "step_timeout_s = 10.0\ncheckpoint_every = 100",
        );
    let case = workspace()
        .join("cases")
        .join(format!("replay-test-{}.toml", std::process::id()));
    std::fs::write(&case, text).unwrap();
    let out = s.path("full.mcap");
    run(&case, &out);
    let _ = std::fs::remove_file(&case);
    out
}

#[test]
fn node_replay_reproduces_every_node_bit_for_bit_and_resume_matches() {
    let s = Scratch::new("replay-quickstart");
    let full = quickstart_with_checkpoints(&s);
    for role in ["structure", "aero", "propeller"] {
        let (ok, v, err) = node_replay_json(&full, &["--node", role]);
        assert!(ok, "{role}: {err}");
        assert_eq!(v["steps"], 800, "{role}");
        assert_eq!(v["differing_values"], 0, "{role}: {v}");
        assert!(v["channels"].as_array().unwrap().len() >= 2, "{role}");
    }

    // Resume from the checkpoint at step 400: bit for bit the uninterrupted run from there on.
    let resumed = s.path("resumed.mcap");
    let o = slipstream(&[
        "run",
        "--resume",
        full.to_str().unwrap(),
        "--from-step",
        "450",
        "--out",
        resumed.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let a = Recording::open(&full).unwrap();
    let b = Recording::open(&resumed).unwrap();
    let from_400 = |r: &Recording| -> Vec<(String, u64, Vec<u8>)> {
        comparable_payloads(r)
            .into_iter()
            .filter(|(_, t, _)| *t >= 2_000_000_000) // step 400 at dt 5 ms
            .collect()
    };
    let (pa, pb) = (from_400(&a), from_400(&b));
    assert_eq!(
        pb.len(),
        400 * 3 * 2,
        "the resumed run takes steps 400..800"
    );
    assert!(
        pa == pb,
        "the resumed run differs from the uninterrupted one"
    );
    assert_eq!(step_replies(&b, "structure")[0].step, 400);
}

/// Kill the coordinator itself mid-run: its recording, cut where it stopped, still
/// holds the checkpoints, and resuming from it finishes the run exactly as an
/// uninterrupted run does.
#[test]
fn a_killed_run_resumes_bit_for_bit_from_its_last_checkpoint() {
    let s = Scratch::new("resume-killed");
    let text = NULL_CASE
        .replace("t_end = 0.5", "t_end = 20.0")
        .replace(
            "step_timeout_s = 5.0",
            "step_timeout_s = 5.0\ncheckpoint_every = 100",
        )
        .replace(
            "[nodes.aero]\nmodel = \"null\"",
            "[nodes.aero]\nmodel = \"null\"\nconfig = { step_sleep_s = 0.001 }",
        );
    let case = s.write("long.toml", &text);
    let killed = s.path("killed.mcap");
    let mut child = Command::new(bin("slipstream"))
        .args([
            "run",
            case.to_str().unwrap(),
            "--out",
            killed.to_str().unwrap(),
        ])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait for at least three checkpoints on disk, then SIGKILL the coordinator.
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        assert!(Instant::now() < deadline, "no checkpoints appeared");
        std::thread::sleep(Duration::from_millis(200));
        if let Ok(r) = Recording::open(&killed) {
            if r.on("structure/save/reply").count() >= 3 {
                break;
            }
        }
    }
    child.kill().unwrap();
    let _ = child.wait();
    let cut = Recording::open(&killed).unwrap();
    assert!(cut.truncated.is_some(), "a killed writer leaves no footer");
    let resumed = s.path("resumed.mcap");
    let o = slipstream(&[
        "run",
        "--resume",
        killed.to_str().unwrap(),
        "--out",
        resumed.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let full = run(&case, &s.path("full.mcap"));
    let b = Recording::open(&resumed).unwrap();
    let k = step_replies(&b, "structure")[0].step;
    assert!(k >= 300 && k.is_multiple_of(100), "resumed at step {k}");
    let from_k = |r: &Recording| -> Vec<(String, u64, Vec<u8>)> {
        comparable_payloads(r)
            .into_iter()
            .filter(|(_, t, _)| *t >= k * 10_000_000)
            .collect()
    };
    assert!(from_k(&full) == from_k(&b));
}

#[test]
fn node_replay_swap_reports_where_the_models_differ() {
    // Replay quickstart roles with the null model swapped in: node replay names the
    // variable whose mesh or presence differs from the recording.
    let s = Scratch::new("replay-swap");
    let rec = s.path("q.mcap");
    run(&workspace().join("cases/quickstart.toml"), &rec);
    // Swap the structure for the null model (17 nodes by default): the mesh differs.
    let (ok, _, err) = node_replay_json(&rec, &["--node", "structure", "--model", "null"]);
    assert!(!ok);
    assert!(
        err.contains("interface mismatch") && err.contains("beam_state"),
        "{err}"
    );
    assert!(err.contains("[21") && err.contains("[17"), "{err}");
    // Swap the propeller for the null model: it has no `loads` output, and says which.
    let (ok, _, err) = node_replay_json(&rec, &["--node", "propeller", "--model", "null"]);
    assert!(!ok);
    assert!(
        err.contains("interface mismatch") && err.contains("`loads`"),
        "{err}"
    );
}

#[test]
fn node_replay_of_a_dying_node_names_it_and_the_step() {
    let s = Scratch::new("replay-dies");
    let text = NULL_CASE.replace("t_end = 0.5", "t_end = 10.0").replace(
        "[nodes.structure.config]\nnodes = 17",
        "[nodes.structure.config]\nnodes = 17\nstep_sleep_s = 0.002",
    );
    let case = s.write("n.toml", &text);
    let rec = s.path("n.mcap");
    run(&case, &rec);
    // A wrapper that starts the real node and kills it half a second later.
    let script = s.write(
        "dying-node.sh",
        &format!(
            "#!/bin/sh\n\"{}\" node structure \"$@\" &\npid=$!\nsleep 0.5\nkill -9 $pid\nwait $pid\n",
            bin("slipstream").display()
        ),
    );
    Command::new("chmod")
        .args(["+x", script.to_str().unwrap()])
        .status()
        .unwrap();
    let o = slipstream(&[
        "replay",
        rec.to_str().unwrap(),
        "--node",
        "structure",
        "--command",
        script.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(
        err.contains("structure node died") && err.contains("replaying step"),
        "{err}"
    );
}

#[test]
fn a_cut_recording_exports_and_replays_up_to_its_last_complete_message() {
    let s = Scratch::new("replay-cut");
    let rec = s.path("q.mcap");
    run(&workspace().join("cases/quickstart.toml"), &rec);
    let bytes = std::fs::read(&rec).unwrap();
    let cut = s.path("cut.mcap");
    // Cut in the middle of the data: mid-chunk for a file of several chunks.
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 5]).unwrap();
    let csv = s.path("cut.csv");
    let o = slipstream(&[
        "export",
        cut.to_str().unwrap(),
        "--topic",
        "structure/step/reply",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("cut short"), "{}", stderr(&o));
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count() - 1;
    assert!(rows > 0 && rows < 800, "{rows} rows exported");
    let (ok, v, err) = node_replay_json(&cut, &["--node", "structure"]);
    assert!(ok, "{err}");
    assert!(err.contains("cut short"), "{err}");
    assert_eq!(v["differing_values"], 0);
    let info = slipstream(&["info", cut.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&info.stdout).contains("TRUNCATED"));
}

#[test]
fn a_recording_of_another_protocol_version_is_refused_naming_both() {
    let s = Scratch::new("replay-version");
    let rec_path = s.path("n.mcap");
    run(&s.write("n.toml", NULL_CASE), &rec_path);
    let rec = Recording::open(&rec_path).unwrap();
    // Copy it with the run metadata claiming protocol version 0.
    let old = s.path("old.mcap");
    let mut w = Recorder::create(&old).unwrap();
    let mut meta = rec
        .metadata_named(recordings::RUN_METADATA)
        .unwrap()
        .clone();
    meta.insert("protocol_version".into(), "0".into());
    w.metadata(recordings::RUN_METADATA, meta).unwrap();
    for m in &rec.messages {
        let ch = &rec.channels[&m.channel];
        w.write_encoded(&ch.topic, &ch.schema, m.log_time, &m.data)
            .unwrap();
    }
    w.finish().unwrap();
    for args in [vec!["--node", "structure"], vec!["--rate", "0"]] {
        let mut a = vec!["replay", old.to_str().unwrap()];
        a.extend(args);
        let o = slipstream(&a);
        let err = stderr(&o);
        assert!(!o.status.success());
        assert!(
            err.contains("protocol version 0")
                && err.contains(&format!("version {}", schemas::PROTOCOL_VERSION)),
            "{err}"
        );
    }
}

/// A recorded step request that does not decode stops the node replay with the recordings'
/// own error, naming the file, the topic and the message's index among the node's messages
/// (counted from the file's start, as `Recording::decode_all` counts).
#[test]
fn node_replay_names_an_undecodable_message_by_topic_and_index() {
    let s = Scratch::new("replay-garbled");
    let rec_path = s.path("n.mcap");
    run(&s.write("n.toml", NULL_CASE), &rec_path);
    let rec = Recording::open(&rec_path).unwrap();
    let topic = "structure/step/request";
    // The third step request, garbled: a field key whose varint never ends.
    let victim = rec
        .messages
        .iter()
        .enumerate()
        .filter(|(_, m)| rec.topic(m) == topic)
        .nth(2)
        .map(|(i, _)| i)
        .unwrap();
    let expected_index = rec.messages[..victim]
        .iter()
        .filter(|m| rec.topic(m).starts_with("structure/"))
        .count();
    let bad = s.path("garbled.mcap");
    let mut w = Recorder::create(&bad).unwrap();
    w.metadata(
        recordings::RUN_METADATA,
        rec.metadata_named(recordings::RUN_METADATA)
            .unwrap()
            .clone(),
    )
    .unwrap();
    for (i, m) in rec.messages.iter().enumerate() {
        let ch = &rec.channels[&m.channel];
        let data: &[u8] = if i == victim { &[0xff; 4] } else { &m.data };
        w.write_encoded(&ch.topic, &ch.schema, m.log_time, data)
            .unwrap();
    }
    w.finish().unwrap();
    let o = slipstream(&["replay", bad.to_str().unwrap(), "--node", "structure"]);
    let err = stderr(&o);
    assert!(!o.status.success(), "{err}");
    let want = format!(
        "{}: message {expected_index} on {topic} does not decode",
        bad.display()
    );
    assert!(err.contains(&want), "expected `{want}` in:\n{err}");
}

/// Bus replay: a subscriber sees every recorded message under the replay's prefix.
#[test]
fn bus_replay_republishes_every_selected_message() {
    use zenoh::Wait;
    let s = Scratch::new("bus-replay");
    let rec_path = s.path("n.mcap");
    let rec = run(&s.write("n.toml", NULL_CASE), &rec_path);
    let port = runtime::session::free_port("127.0.0.1").unwrap();
    let ep = format!("tcp/127.0.0.1:{port}");
    let session = runtime::session::open(
        &runtime::session::Endpoints {
            connect: vec![],
            listen: vec![ep.clone()],
        },
        None,
    )
    .unwrap();
    let count = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let c = count.clone();
    let _sub = session
        .declare_subscriber("slipstream/busreplay/structure/step/reply")
        .callback(move |_| {
            c.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        })
        .wait()
        .unwrap();
    let all = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let a2 = all.clone();
    let _sub_all = session
        .declare_subscriber("slipstream/busreplay/**")
        .callback(move |_| {
            a2.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        })
        .wait()
        .unwrap();
    let free = runtime::session::free_port("127.0.0.1").unwrap();
    let o = Command::new(bin("slipstream"))
        .args([
            "replay",
            rec_path.to_str().unwrap(),
            "--rate",
            "0",
            "--topics",
            "step",
        ])
        .args([
            "--connect",
            &ep,
            "--listen",
            &format!("tcp/127.0.0.1:{free}"),
            "--run-id",
            "busreplay",
            "--wait",
            "10",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    std::thread::sleep(Duration::from_millis(300));
    let steps = rec
        .messages
        .iter()
        .filter(|m| rec.topic(m).contains("step"))
        .count();
    assert_eq!(steps, 300);
    assert_eq!(count.load(std::sync::atomic::Ordering::SeqCst), 50);
    assert_eq!(all.load(std::sync::atomic::Ordering::SeqCst), steps);
}

/// Swap the linear modal beam for the strain-based nonlinear beam under the same
/// recorded loads. Their largest difference in position is the geometric
/// foreshortening of the tip, which the linear model lacks: for a cantilever bent
/// into its static tip-load shape, Δy ≈ ½∫w′²dx = 0.6·δ²/L (δ tip deflection).
#[test]
fn swapping_the_beam_model_shows_the_nonlinear_foreshortening() {
    let s = Scratch::new("replay-swap-beam");
    let rec_path = s.path("q.mcap");
    let rec = run(&workspace().join("cases/quickstart.toml"), &rec_path);
    let (ok, v, err) = node_replay_json(
        &rec_path,
        &["--node", "structure", "--model", "strain-based"],
    );
    assert!(!ok, "bit-for-bit tolerances must flag the swap");
    assert!(err.contains("differ from the recording"), "{err}");
    assert_eq!(v["replayed_model"], "strain-based");
    let pos = v["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["channel"] == "beam_state.position")
        .unwrap();
    let max_abs = pos["max_abs_error"].as_f64().unwrap();
    let worst = pos["worst_step"].as_u64().unwrap() as usize;
    let replies = step_replies(&rec, "structure");
    let tip_z = replies[worst]
        .outputs
        .as_ref()
        .unwrap()
        .beam_state
        .as_ref()
        .unwrap()
        .position[3 * 20 + 2];
    let expected = 0.6 * tip_z * tip_z / 16.0;
    assert!(
        max_abs > 0.5 * expected && max_abs < 1.5 * expected,
        "largest position difference {max_abs} m vs foreshortening 0.6·δ²/L = {expected} m (δ = {tip_z} m)"
    );
}
