//! Format stability: the committed sample recording still reads, replays into
//! every node bit for bit, and resumes. A change that breaks this must bump the
//! protocol version (see recordings/samples/README.md).

use prost::Message;
use recordings::Recording;
use schemas::v1;
use slipstream_tests::{slipstream, stderr, workspace, Scratch};

fn sample() -> std::path::PathBuf {
    workspace().join("recordings/samples/quickstart-v1.mcap")
}

#[test]
fn the_sample_recording_reads_with_every_channel() {
    let rec = Recording::open(&sample()).expect("the v1 sample reads");
    assert!(rec.truncated.is_none());
    let meta = rec.metadata_named(recordings::RUN_METADATA).unwrap();
    assert_eq!(
        meta["protocol_version"],
        schemas::PROTOCOL_VERSION.to_string(),
        "the protocol version changed: add a sample of the new version and keep this one as an old one"
    );
    for role in ["structure", "aero", "propeller"] {
        assert_eq!(rec.on(&format!("{role}/step/reply")).count(), 250, "{role}");
        assert_eq!(rec.on(&format!("{role}/save/reply")).count(), 2, "{role}");
    }
}

#[test]
fn the_sample_recording_replays_into_every_node_bit_for_bit() {
    for role in ["structure", "aero", "propeller"] {
        let o = slipstream(&[
            "replay",
            sample().to_str().unwrap(),
            "--node",
            role,
            "--json",
        ]);
        assert!(o.status.success(), "{role}: {}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["differing_values"], 0, "{role}");
        assert_eq!(v["steps"], 250, "{role}");
    }
}

#[test]
fn the_sample_recording_resumes_from_its_checkpoint() {
    let s = Scratch::new("sample-resume");
    let out = s.path("resumed.mcap");
    let o = slipstream(&[
        "run",
        "--resume",
        sample().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let a = Recording::open(&sample()).unwrap();
    let b = Recording::open(&out).unwrap();
    // The latest checkpoint is at step 200: steps 200..250 again, every reply bit for bit.
    // The requests too, but for what the sample's coordinator sent and nobody read: the strip
    // aero node the propeller's (empty) particle field, the thrust-only propeller the strip's
    // (empty) lattice; a node is now sent only the inputs it lists (docs/protocol.md §9.1). Per
    // topic: aero and propeller now step together, so their messages interleave differently.
    let tail = |r: &Recording, topic: &str| -> Vec<(u64, Vec<u8>)> {
        slipstream_tests::comparable_payloads(r)
            .into_iter()
            .filter(|(tp, t, _)| *t >= 2_000_000_000 && tp == topic)
            .map(|(_, t, bytes)| {
                if !topic.ends_with("/step/request") {
                    return (t, bytes);
                }
                let mut req = v1::StepRequest::decode(bytes.as_slice()).unwrap();
                if let Some(x) = req.inputs.as_mut() {
                    x.particles = None;
                    x.vorticity = None;
                }
                (t, req.encode_to_vec())
            })
            .collect()
    };
    let mut messages = 0;
    for role in ["structure", "aero", "propeller"] {
        for side in ["request", "reply"] {
            let topic = format!("{role}/step/{side}");
            let (ta, tb) = (tail(&a, &topic), tail(&b, &topic));
            assert_eq!(ta.len(), 50, "{topic}");
            assert!(ta == tb, "{topic} differs after the resume");
            messages += tb.len();
        }
    }
    assert_eq!(messages, 50 * 3 * 2);
    let resumed = b
        .decode_all::<v1::StepRequest>("propeller/step/request")
        .unwrap();
    assert!(resumed
        .iter()
        .all(|(_, r)| r.inputs.as_ref().is_some_and(|x| x.vorticity.is_none())));
}

/// The identification reads the sample's loads and displacements. (Format check only:
/// 1 s of response after the step is too short to pin the 0.36 Hz bending mode; the
/// physics of the identification is tested in identify.rs.)
#[test]
fn the_sample_recording_identifies() {
    let s = Scratch::new("sample-identify");
    let json = s.path("id.json");
    let o = slipstream(&[
        "identify",
        sample().to_str().unwrap(),
        "--pod",
        "3",
        "--order",
        "6",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let modes = v["modes"].as_array().expect("modes array");
    assert!(!modes.is_empty());
    for m in modes {
        assert!(m["frequency_hz"].as_f64().unwrap() > 0.0);
        assert!(m["damping_ratio"].is_number());
        assert!(m["shape"].is_array());
    }
}
