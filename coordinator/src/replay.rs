//! Replaying recordings.
//!
//! - **Node replay** (as preCICE's ASTE replay mode or OpenFAST's module drivers):
//!   one node process, configured from the recording and fed the recorded inputs
//!   step by step; its outputs are compared with the recorded ones, channel by channel.
//! - **Bus replay** (as `ros2 bag play`): every recorded message republished on Zenoh
//!   under `slipstream/<replay run>/<topic>`, paced by simulation time.

use crate::launch;
use anyhow::{anyhow, bail, Context, Result};
use recordings::flatten::{self, Columns};
use recordings::reader::RecordedMessage;
use recordings::{MessageStream, Recording};
use runtime::remote::{status, CoordinatorSession, RemoteNode};
use schemas::keys::Verb;
use schemas::v1;
use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Refuse a recording written with another protocol version, naming both.
pub fn check_protocol(rec: &Recording) -> Result<()> {
    check_run_metadata(&rec.path, rec.metadata_named(recordings::RUN_METADATA))
}

/// [`check_protocol`] on the run's metadata record (`None`: the file has none).
fn check_run_metadata(path: &Path, meta: Option<&BTreeMap<String, String>>) -> Result<()> {
    let meta = meta.ok_or_else(|| {
        anyhow!(
            "{} has no `{}` metadata: not a slipstream run",
            path.display(),
            recordings::RUN_METADATA
        )
    })?;
    let v = meta
        .get("protocol_version")
        .map(String::as_str)
        .unwrap_or("?");
    if v != schemas::PROTOCOL_VERSION.to_string() {
        bail!(
            "{} was recorded with protocol version {v}; this slipstream speaks version {}",
            path.display(),
            schemas::PROTOCOL_VERSION
        );
    }
    Ok(())
}

/// What `slipstream replay FILE --node ROLE` was asked to do.
pub struct NodeReplayOptions {
    pub role: String,
    /// Program to start instead of the recorded role's default.
    pub command: Option<Vec<String>>,
    /// Model to configure instead of the recorded one (a swap).
    pub model: Option<String>,
    pub rtol: f64,
    pub atol: f64,
    /// Program that plays the role when no command is given (default: this executable).
    pub node_program: Option<PathBuf>,
    pub step_timeout: Option<Duration>,
    /// Show a progress bar on a terminal.
    pub progress: bool,
}

/// Differences on one channel (a numeric field of the outputs).
#[derive(Debug, Clone, serde::Serialize)]
pub struct ChannelDiff {
    pub channel: String,
    pub values: u64,
    /// Values that are not bit-identical.
    pub differing: u64,
    pub max_abs_error: f64,
    pub max_rel_error: f64,
    /// Step of the largest absolute error (−1 for the configure outputs).
    pub worst_step: i64,
    /// Whether |Δ| > atol + rtol·|recorded| somewhere.
    pub exceeded: bool,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct NodeReplayReport {
    pub recording: String,
    pub role: String,
    pub recorded_model: String,
    pub replayed_model: String,
    pub steps: u64,
    /// Values that are not bit-identical, over every channel and step.
    pub differing_values: u64,
    pub rtol: f64,
    pub atol: f64,
    pub passed: bool,
    pub channels: Vec<ChannelDiff>,
    /// Wall time of the replay's steps and of the original coupled run's steps, s.
    pub replay_wall_s: f64,
    pub original_wall_s: Option<f64>,
}

/// Channel of a column: the name without its trailing `[i]`.
fn channel_of(name: &str) -> &str {
    match name.rfind('[') {
        Some(i) if name.ends_with(']') => &name[..i],
        _ => name,
    }
}

struct Comparer {
    rtol: f64,
    atol: f64,
    channels: BTreeMap<String, ChannelDiff>,
    order: Vec<String>,
}

impl Comparer {
    fn compare(&mut self, step: i64, recorded: &Columns, replayed: &Columns) -> Result<()> {
        if recorded.len() != replayed.len() {
            let rec_ch: BTreeMap<&str, usize> = count_channels(recorded);
            let rep_ch: BTreeMap<&str, usize> = count_channels(replayed);
            for (ch, n) in &rec_ch {
                match rep_ch.get(ch) {
                    None => bail!("the replayed node does not output `{ch}` (recorded with {n} values) at step {step}"),
                    Some(m) if m != n => bail!("`{ch}` has {m} values from the replayed node but {n} in the recording (step {step})"),
                    _ => {}
                }
            }
            let extra: Vec<&&str> = rep_ch
                .keys()
                .filter(|c| !rec_ch.contains_key(**c))
                .collect();
            bail!("the replayed node outputs variables the recording does not have: {extra:?} (step {step})");
        }
        for ((name_a, a), (name_b, b)) in recorded.iter().zip(replayed) {
            if name_a != name_b {
                bail!("output `{name_b}` of the replayed node stands where the recording has `{name_a}` (step {step})");
            }
            let ch = channel_of(name_a);
            if !self.channels.contains_key(ch) {
                self.order.push(ch.to_string());
            }
            let d = self
                .channels
                .entry(ch.to_string())
                .or_insert_with(|| ChannelDiff {
                    channel: ch.to_string(),
                    values: 0,
                    differing: 0,
                    max_abs_error: 0.0,
                    max_rel_error: 0.0,
                    worst_step: step,
                    exceeded: false,
                });
            d.values += 1;
            if a.to_bits() != b.to_bits() {
                d.differing += 1;
                let abs = (a - b).abs();
                let rel = abs / a.abs().max(f64::MIN_POSITIVE);
                if abs > d.max_abs_error || abs.is_nan() {
                    d.max_abs_error = abs;
                    d.worst_step = step;
                }
                d.max_rel_error = d.max_rel_error.max(rel);
                // Negated so that a NaN difference counts as exceeding the tolerance.
                #[allow(clippy::neg_cmp_op_on_partial_ord)]
                if !(abs <= self.atol + self.rtol * a.abs()) {
                    d.exceeded = true;
                }
            }
        }
        Ok(())
    }
}

fn count_channels(c: &Columns) -> BTreeMap<&str, usize> {
    let mut m = BTreeMap::new();
    for (name, _) in c {
        *m.entry(channel_of(name)).or_insert(0) += 1;
    }
    m
}

fn exchange_columns(ex: Option<&v1::Exchange>) -> Columns {
    let mut c = Columns::new();
    if let Some(e) = ex {
        flatten::exchange("", e, &mut c);
    }
    c
}

/// Decode the `index`-th kept message of the stream, on `topic`, as `M`.
fn decode<M: prost::Message + Default>(
    path: &Path,
    topic: &str,
    index: usize,
    m: &RecordedMessage,
) -> Result<M> {
    M::decode(m.data.as_slice()).map_err(|e| {
        recordings::ReadError::Decode {
            path: path.into(),
            index,
            topic: topic.into(),
            schema: std::any::type_name::<M>().into(),
            detail: e.to_string(),
        }
        .into()
    })
}

/// What a node replay starts from: the recorded configure request and reply of the node (its
/// first messages), and the node's next message, read past them to reach the run's metadata
/// (written once every node is configured).
struct Start {
    request: v1::ConfigureRequest,
    reply: v1::ConfigureReply,
    next: Option<RecordedMessage>,
}

fn read_configure(stream: &mut MessageStream, role: &str) -> Result<Start> {
    let (mut req, mut rep) = (None, None);
    while req.is_none() || rep.is_none() {
        let Some(m) = stream.next_message()? else {
            break;
        };
        let index = stream.messages_read() - 1;
        let topic = stream.topic(&m).to_string();
        match topic.strip_prefix(role).unwrap_or("") {
            "/configure/request" => req = Some(decode(stream.path(), &topic, index, &m)?),
            "/configure/reply" => rep = Some(decode(stream.path(), &topic, index, &m)?),
            "/trim/request" | "/step/request" => bail!(
                "{}: the {role} node's {topic} comes before its configure request and reply",
                stream.path().display()
            ),
            _ => {}
        }
    }
    let (Some(request), Some(reply)) = (req, rep) else {
        bail!(
            "{} has no {role} node (no {role}/configure request and reply)",
            stream.path().display()
        );
    };
    let next = match stream.metadata_named(recordings::RUN_METADATA) {
        Some(_) => None,
        None => stream.next_message()?,
    };
    Ok(Start {
        request,
        reply,
        next,
    })
}

fn replay_run_id(prefix: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!(
        "{prefix}-{:08x}",
        nanos ^ std::process::id().rotate_left(16)
    )
}

/// Drive one node with the recorded inputs and compare its outputs. The recording is read as
/// the replay goes (a full X-HALE recording is 10–12 GB): memory holds a few steps.
pub fn node_replay(file: &Path, opts: &NodeReplayOptions) -> Result<NodeReplayReport> {
    let role = opts.role.as_str();
    if !crate::case::ROLES.contains(&role) {
        bail!("unknown role `{role}`: the roles are structure, aero and propeller");
    }
    // The node's own messages only: the other nodes' are most of a big recording.
    let prefix = format!("{role}/");
    let mut stream = MessageStream::open(file, |t| t.starts_with(prefix.as_str()))?;
    let Start {
        request: mut creq,
        reply: crep,
        next,
    } = read_configure(&mut stream, role)?;
    check_run_metadata(file, stream.metadata_named(recordings::RUN_METADATA))?;
    let recorded_model = creq.model.clone();
    if let Some(m) = &opts.model {
        creq.model = m.clone();
    }

    let run_id = replay_run_id("replay");
    let listen = format!(
        "tcp/127.0.0.1:{}",
        runtime::session::free_port("127.0.0.1")?
    );
    let cs = CoordinatorSession::open(&run_id, &listen)?;
    let mut node = cs.node(&run_id, role);
    let cmd = launch::node_command(role, opts.command.as_deref(), opts.node_program.as_deref())?;
    node.child = Some(launch::spawn(role, &cmd, &run_id, &listen)?);
    let result = drive(&mut node, &run_id, (creq, &crep), next, &mut stream, opts);
    let _ = node.call::<v1::Ack>(
        Verb::Terminate,
        &v1::TerminateRequest {
            run_id: run_id.clone(),
            reason: "replay complete".into(),
        },
        Duration::from_secs(2),
    );
    node.reap(Duration::from_secs(2));
    let _ = cs.session.close().wait();
    let Driven {
        cmp,
        model: replayed_model,
        steps,
        wall_s,
    } = result?;
    if let Some(t) = stream.truncated() {
        eprintln!(
            "slipstream: {} is cut short ({}); replayed the {steps} complete steps",
            file.display(),
            t.reason
        );
    }
    let channels: Vec<ChannelDiff> = cmp
        .order
        .iter()
        .filter_map(|c| cmp.channels.get(c).cloned())
        .collect();
    let differing_values = channels.iter().map(|c| c.differing).sum();
    let passed = !channels.iter().any(|c| c.exceeded);
    let original_wall_s = stream
        .metadata_named(recordings::RUN_SUMMARY_METADATA)
        .and_then(|m| m.get("stepping_wall_s"))
        .and_then(|v| v.parse().ok());
    Ok(NodeReplayReport {
        recording: file.display().to_string(),
        role: role.into(),
        recorded_model,
        replayed_model,
        steps,
        differing_values,
        rtol: opts.rtol,
        atol: opts.atol,
        passed,
        channels,
        replay_wall_s: wall_s,
        original_wall_s,
    })
}

/// What [`drive`] leaves: the comparison, the replayed model, the steps replayed and their
/// wall time.
struct Driven {
    cmp: Comparer,
    model: String,
    steps: u64,
    wall_s: f64,
}

/// A step sent to the replayed node: its number, time, recorded reply and the request.
type InFlight = (u64, f64, v1::StepReply, runtime::remote::Pending);

fn drive(
    node: &mut RemoteNode,
    run_id: &str,
    (mut creq, crep): (v1::ConfigureRequest, &v1::ConfigureReply),
    mut first: Option<RecordedMessage>,
    stream: &mut MessageStream,
    opts: &NodeReplayOptions,
) -> Result<Driven> {
    let role = opts.role.clone();
    node.wait_alive(Duration::from_secs(30))?;
    let timeout = opts.step_timeout.unwrap_or(Duration::from_secs(60));
    let d: v1::NodeDescription = node.call(
        Verb::Describe,
        &v1::DescribeRequest {
            run_id: run_id.into(),
        },
        timeout,
    )?;
    if d.protocol_version != schemas::PROTOCOL_VERSION {
        bail!(
            "the replayed {role} node speaks protocol version {}, the recording and this slipstream {}",
            d.protocol_version,
            schemas::PROTOCOL_VERSION
        );
    }
    if !d.models.contains(&creq.model) {
        bail!(
            "the replayed {role} node has no model `{}`; it offers: {}",
            creq.model,
            d.models.join(", ")
        );
    }
    creq.run_id = run_id.into();
    // Several steps go out before their replies come back.
    creq.lockstep = false;
    let reply: v1::ConfigureReply = node.call(Verb::Configure, &creq, timeout)?;
    if status(reply.status) != v1::Status::Ok {
        bail!(
            "the replayed {role} node refused the recorded configuration: {}",
            reply.message
        );
    }
    check_interface(&role, crep.description.as_ref(), reply.description.as_ref())?;
    let mut cmp = Comparer {
        rtol: opts.rtol,
        atol: opts.atol,
        channels: BTreeMap::new(),
        order: Vec::new(),
    };
    cmp.compare(
        -1,
        &exchange_columns(crep.outputs.as_ref()),
        &exchange_columns(reply.outputs.as_ref()),
    )?;
    let started = Instant::now();
    // Requests and replies are paired in recorded order: a request without its reply (a run
    // cut short) is not replayed.
    let (mut trim_req, mut trim_rep) = (VecDeque::new(), VecDeque::new());
    let (mut step_req, mut step_rep) = (VecDeque::new(), VecDeque::new());
    // The recorded inputs do not depend on the replayed outputs, so several steps can be
    // in flight at once: the node answers its queries in order.
    const IN_FLIGHT: usize = 8;
    let mut in_flight: VecDeque<InFlight> = VecDeque::new();
    let mut steps = 0u64;
    // `first` is the last message the stream returned.
    let first_index = stream.messages_read().saturating_sub(1);
    let recorded_steps = stream
        .metadata_named(recordings::RUN_METADATA)
        .and_then(|m| m.get("steps"))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    let bar = crate::step_bar(recorded_steps, format!("replaying {role}"), opts.progress);
    while let Some((index, m)) = match first.take() {
        Some(m) => Some((first_index, m)),
        None => stream
            .next_message()?
            .map(|m| (stream.messages_read() - 1, m)),
    } {
        let topic = stream.topic(&m).to_string();
        let path = stream.path();
        match topic.strip_prefix(role.as_str()).unwrap_or("") {
            "/trim/request" => {
                trim_req.push_back(decode::<v1::StepRequest>(path, &topic, index, &m)?)
            }
            "/trim/reply" => trim_rep.push_back(decode::<v1::StepReply>(path, &topic, index, &m)?),
            "/step/request" => {
                step_req.push_back(decode::<v1::StepRequest>(path, &topic, index, &m)?)
            }
            "/step/reply" => step_rep.push_back(decode::<v1::StepReply>(path, &topic, index, &m)?),
            _ => continue,
        }
        // The trim iterations before step 0 set the state step 0 starts from (compared as
        // step −1, like the configure reply).
        while !trim_req.is_empty() && !trim_rep.is_empty() {
            let (mut req, recorded): (v1::StepRequest, v1::StepReply) =
                (trim_req.pop_front().unwrap(), trim_rep.pop_front().unwrap());
            req.run_id = run_id.into();
            let got: v1::StepReply = node
                .call(Verb::Trim, &req, timeout)
                .with_context(|| format!("replaying trim iteration {}", req.step))?;
            if status(got.status) != v1::Status::Ok {
                bail!(
                    "the replayed {role} node failed at trim iteration {}: {}",
                    req.step,
                    got.message
                );
            }
            cmp.compare(
                -1,
                &exchange_columns(recorded.outputs.as_ref()),
                &exchange_columns(got.outputs.as_ref()),
            )?;
        }
        while !step_req.is_empty() && !step_rep.is_empty() {
            let (mut req, recorded): (v1::StepRequest, v1::StepReply) =
                (step_req.pop_front().unwrap(), step_rep.pop_front().unwrap());
            req.run_id = run_id.into();
            let p = node
                .send(Verb::Step, &req, timeout)
                .with_context(|| format!("replaying step {} (t = {} s)", req.step, req.t))?;
            in_flight.push_back((req.step, req.t, recorded, p));
            steps += 1;
            if in_flight.len() >= IN_FLIGHT {
                finish_step(node, &mut cmp, &role, in_flight.pop_front().unwrap())?;
                bar.inc(1);
            }
        }
    }
    while let Some(next) = in_flight.pop_front() {
        finish_step(node, &mut cmp, &role, next)?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    let model = reply
        .description
        .map(|d| d.model)
        .unwrap_or_else(|| creq.model.clone());
    Ok(Driven {
        cmp,
        model,
        steps,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// Wait for a replayed step's reply and compare it with the recorded one.
fn finish_step(
    node: &mut RemoteNode,
    cmp: &mut Comparer,
    role: &str,
    (k, t, recorded, p): InFlight,
) -> Result<()> {
    let got: v1::StepReply = node
        .wait(p)
        .with_context(|| format!("replaying step {k} (t = {t} s)"))?;
    if status(got.status) != v1::Status::Ok {
        bail!(
            "the replayed {role} node failed at step {k}: {}",
            got.message
        );
    }
    cmp.compare(
        k as i64,
        &exchange_columns(recorded.outputs.as_ref()),
        &exchange_columns(got.outputs.as_ref()),
    )
}

/// The replayed node must find its inputs in the recorded requests and write the recorded
/// outputs, with the recorded mesh sizes. Inputs go one way, outputs the other: the coordinator
/// sends a node only what its description lists, so an input the recorded node did not list
/// is not in the recording (a replayed node may read fewer: an older strip model listed the
/// particles it ignores), and every recorded output must come back to be compared.
fn check_interface(
    role: &str,
    recorded: Option<&v1::NodeDescription>,
    replayed: Option<&v1::NodeDescription>,
) -> Result<()> {
    let (Some(a), Some(b)) = (recorded, replayed) else {
        return Ok(());
    };
    for (kind, needed, needed_by, offered, offered_by) in [
        ("input", &b.inputs, "replayed", &a.inputs, "recorded"),
        ("output", &a.outputs, "recorded", &b.outputs, "replayed"),
    ] {
        for v in needed {
            match offered.iter().find(|o| o.name == v.name) {
                None => bail!(
                    "interface mismatch: the {needed_by} {role} node has {kind} `{}` (shape {:?}); the {offered_by} node has none",
                    v.name,
                    v.shape
                ),
                Some(o) if !v.shape.is_empty() && !o.shape.is_empty() && v.shape[0] != o.shape[0] => bail!(
                    "interface mismatch: {kind} `{}` has shape {:?} at the {needed_by} {role} node but {:?} at the {offered_by} one",
                    v.name,
                    v.shape,
                    o.shape
                ),
                _ => {}
            }
        }
    }
    Ok(())
}

/// The comparison as a table.
pub fn print_report(r: &NodeReplayReport) {
    println!(
        "node replay of {} ({} recorded as `{}`, replayed as `{}`): {} steps",
        r.recording, r.role, r.recorded_model, r.replayed_model, r.steps
    );
    println!(
        "{:<40} {:>9} {:>9} {:>14} {:>14} {:>8}",
        "channel", "values", "differ", "max abs error", "max rel error", "worst at"
    );
    for c in &r.channels {
        let worst = if c.differing == 0 {
            "-".to_string()
        } else if c.worst_step < 0 {
            "init".to_string()
        } else {
            c.worst_step.to_string()
        };
        println!(
            "{:<40} {:>9} {:>9} {:>14.6e} {:>14.6e} {:>8}{}",
            c.channel,
            c.values,
            c.differing,
            c.max_abs_error,
            c.max_rel_error,
            worst,
            if c.exceeded { "  EXCEEDS" } else { "" }
        );
    }
    println!(
        "{} differing values; tolerances rtol = {:e}, atol = {:e}: {}",
        r.differing_values,
        r.rtol,
        r.atol,
        if r.passed { "within" } else { "EXCEEDED" }
    );
    match r.original_wall_s {
        Some(o) => {
            let ratio = o / r.replay_wall_s.max(1e-9);
            let (f, word) = if ratio >= 1.0 {
                (ratio, "faster")
            } else {
                (1.0 / ratio, "slower")
            };
            println!(
                "replay stepping {:.3} s vs the original coupled run {:.3} s ({f:.1}× {word})",
                r.replay_wall_s, o
            )
        }
        None => println!("replay stepping {:.3} s", r.replay_wall_s),
    }
}

/// What `slipstream replay FILE` (bus replay) was asked to do.
pub struct BusReplayOptions {
    /// Simulation seconds per wall second; 0 = as fast as possible.
    pub rate: f64,
    pub looping: bool,
    /// Regular expression over topics.
    pub topics: Option<String>,
    pub start: Option<f64>,
    pub end: Option<f64>,
    pub step_by_step: bool,
    pub listen: String,
    pub connect: Vec<String>,
    /// Replay run id (default: a fresh one).
    pub run_id: Option<String>,
    /// Wait up to this long for a subscriber to match before publishing.
    pub wait_for_subscriber: Option<Duration>,
}

#[derive(Debug, Clone)]
pub struct BusReplaySummary {
    pub run_id: String,
    pub messages: u64,
    pub bytes: u64,
    pub wall_s: f64,
}

/// Republish the recorded messages on Zenoh under `slipstream/<replay run>/<topic>`.
///
/// The recording is streamed: a first pass without the messages finds its channels, metadata
/// and where a cut file stops; each pass of the replay then reads the messages as it
/// publishes them.
pub fn bus_replay(file: &Path, opts: &BusReplayOptions) -> Result<BusReplaySummary> {
    let rec = {
        let mut head = MessageStream::open(file, |_| false)?;
        while head.next_message()?.is_some() {}
        head.into_recording(Vec::new())
    };
    check_protocol(&rec)?;
    if !(opts.rate >= 0.0 && opts.rate.is_finite()) {
        bail!(
            "--rate must be 0 (as fast as possible) or a positive factor, not {}",
            opts.rate
        );
    }
    let filter = opts
        .topics
        .as_deref()
        .map(regex::Regex::new)
        .transpose()
        .context("--topics is not a valid regular expression")?;
    let run_id = opts
        .run_id
        .clone()
        .unwrap_or_else(|| replay_run_id("replay"));
    let session = runtime::session::open(
        &runtime::session::Endpoints {
            connect: opts.connect.clone(),
            listen: vec![opts.listen.clone()],
        },
        None,
    )?;
    let mut publishers = BTreeMap::new();
    for (id, ch) in &rec.channels {
        if filter.as_ref().is_some_and(|f| !f.is_match(&ch.topic)) {
            continue;
        }
        let key = format!("slipstream/{run_id}/{}", ch.topic);
        let p = session
            .declare_publisher(key.clone())
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .encoding(zenoh::bytes::Encoding::APPLICATION_PROTOBUF.with_schema(ch.schema.clone()))
            .wait()
            .map_err(|e| anyhow!("declaring publisher {key}: {e}"))?;
        publishers.insert(*id, p);
    }
    eprintln!(
        "slipstream: replaying {} under slipstream/{run_id}/ on {}",
        file.display(),
        opts.listen
    );
    if let Some(t) = &rec.truncated {
        eprintln!(
            "slipstream: the recording is cut short: replaying its complete messages; then: {}",
            t.reason
        );
    }
    if let Some(limit) = opts.wait_for_subscriber {
        let deadline = Instant::now() + limit;
        let matched = || {
            publishers.values().any(|p| {
                p.matching_status()
                    .wait()
                    .map(|m| m.matching())
                    .unwrap_or(false)
            })
        };
        while !matched() {
            if Instant::now() > deadline {
                bail!(
                    "no subscriber matched the replayed topics within {} s",
                    limit.as_secs_f64()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    let in_window = |t: f64| opts.start.is_none_or(|s| t >= s) && opts.end.is_none_or(|e| t <= e);
    let started = Instant::now();
    let (mut messages, mut bytes) = (0u64, 0u64);
    let stdin = std::io::stdin();
    loop {
        let pass_start = Instant::now();
        let mut t_first: Option<f64> = None;
        let mut last_time: Option<u64> = None;
        let mut stream =
            MessageStream::open(file, |t| filter.as_ref().is_none_or(|f| f.is_match(t)))?;
        while let Some(m) = stream.next_message()? {
            let Some(p) = publishers.get(&m.channel) else {
                continue;
            };
            let t = m.log_time as f64 * 1e-9;
            if !in_window(t) {
                continue;
            }
            let t0 = *t_first.get_or_insert(t);
            if opts.step_by_step && last_time != Some(m.log_time) {
                eprint!("t = {t:.6} s — Enter for the next step ");
                let mut line = String::new();
                if stdin.read_line(&mut line)? == 0 {
                    break;
                }
            } else if opts.rate > 0.0 {
                let due = pass_start + Duration::from_secs_f64((t - t0) / opts.rate);
                let now = Instant::now();
                if due > now {
                    std::thread::sleep(due - now);
                }
            }
            last_time = Some(m.log_time);
            bytes += m.data.len() as u64;
            p.put(m.data)
                .wait()
                .map_err(|e| anyhow!("publishing: {e}"))?;
            messages += 1;
        }
        if !opts.looping || messages == 0 {
            break;
        }
    }
    // Let the last samples leave before the session closes.
    std::thread::sleep(Duration::from_millis(100));
    let wall_s = started.elapsed().as_secs_f64();
    let _ = session.close().wait();
    Ok(BusReplaySummary {
        run_id,
        messages,
        bytes,
        wall_s,
    })
}
