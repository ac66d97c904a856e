//! The master algorithm: join, describe, configure, step every node in lockstep
//! and record every request and reply.

use crate::case::{LoadedCase, PerturbationKind, Scheme, ROLES};
use crate::launch;
use anyhow::{anyhow, bail, Context, Result};
use recordings::Recorder;
use runtime::remote::{status, CoordinatorSession, Liveliness, RemoteNode};
use schemas::component::first_non_finite;
use schemas::keys::{self, Direction, Verb};
use schemas::v1;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use zenoh::Wait;

mod trim;

/// What `slipstream run` was asked to do.
pub struct RunOptions {
    pub out: PathBuf,
    /// Endpoint to listen on, e.g. `tcp/127.0.0.1:7447`; `None`: a free local port.
    pub listen: Option<String>,
    /// Start no node: wait for every role to join.
    pub no_spawn: bool,
    /// Run id (default: case name + a random suffix).
    pub run_id: Option<String>,
    pub progress: bool,
    /// Program that plays the roles whose case entry names no `command`
    /// (default: this executable, as `slipstream node <role>`).
    pub node_program: Option<PathBuf>,
    /// Continue a recorded run from one of its checkpoints instead of starting at t0.
    pub resume: Option<Resume>,
}

/// Where a resumed run starts: a checkpoint of a recording.
pub struct Resume {
    pub recording: PathBuf,
    /// Use the latest checkpoint at or before this step (default: the latest).
    pub from_step: Option<u64>,
}

/// What a finished run reports.
#[derive(Debug)]
pub struct RunSummary {
    pub run_id: String,
    pub steps: u64,
    pub startup: Duration,
    pub stepping: Duration,
    /// Wall time of each coupled step, s.
    pub step_times: Vec<f64>,
    pub out: PathBuf,
}

/// The latest outputs of every node: the coupling data of the run.
#[derive(Default, Clone)]
struct Coupling {
    beam: Option<v1::BeamState>,
    aero: v1::Exchange,
    propeller: v1::Exchange,
}

struct Node {
    remote: RemoteNode,
    description: v1::NodeDescription,
}

/// A run in progress.
pub struct Run<'a> {
    case: &'a LoadedCase,
    run_id: String,
    session: zenoh::Session,
    nodes: BTreeMap<&'static str, Node>,
    recorder: Recorder,
    step_timeout: Duration,
    coupling: Coupling,
    step_times: Vec<f64>,
    node_program: Option<PathBuf>,
    /// The files each role's config references, read once before any node starts.
    files: BTreeMap<&'static str, Vec<(String, Vec<u8>)>>,
    /// First step to take (0, or the checkpoint of a resumed run).
    first_step: u64,
}

fn new_run_id(name: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let mix = (nanos as u64) ^ ((std::process::id() as u64) << 32);
    let clean: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{clean}-{:08x}", (mix ^ (mix >> 29)) as u32)
}

/// Run `case` to the end, recording to `opts.out`.
pub fn run(case: &LoadedCase, opts: &RunOptions) -> Result<RunSummary> {
    // Read every referenced file first: a missing one is reported before any node starts.
    let mut files = BTreeMap::new();
    for role in ROLES
        .into_iter()
        .filter(|r| case.case.nodes.contains_key(*r))
    {
        files.insert(role, case.referenced_files(role)?);
    }
    run_with(case, files, None, opts)
}

/// Resume the run recorded in `resume.recording` from a checkpoint: the case and its files
/// come from the recording, every node is configured afresh and restored from its saved
/// state, and the coupling data are the recorded outputs of the step before the checkpoint.
pub fn resume(opts: &RunOptions) -> Result<(LoadedCase, RunSummary)> {
    let r = opts
        .resume
        .as_ref()
        .ok_or_else(|| anyhow!("resume without a recording"))?;
    // The checkpoints only (and the channels, metadata and attachments); the coupling data of
    // the step before the checkpoint are read in a second pass ([`resume_point`]): a full
    // X-HALE recording is 10–12 GB.
    let rec = recordings::Recording::open_topics(&r.recording, |t| t.ends_with("/save/reply"))?;
    crate::replay::check_protocol(&rec)?;
    let meta = rec
        .metadata_named(recordings::RUN_METADATA)
        .ok_or_else(|| anyhow!("{} has no run metadata", r.recording.display()))?;
    let case_path = PathBuf::from(
        meta.get("case_path")
            .cloned()
            .unwrap_or_else(|| "case.toml".into()),
    );
    let case = LoadedCase::parse(&case_path, meta.get("case").cloned().unwrap_or_default())
        .with_context(|| format!("the case recorded in {}", r.recording.display()))?;
    let mut files = BTreeMap::new();
    for role in ROLES
        .into_iter()
        .filter(|role| case.case.nodes.contains_key(*role))
    {
        let prefix = format!("{role}/");
        let list = rec
            .attachments
            .iter()
            .filter_map(|(name, _, data)| {
                name.strip_prefix(&prefix)
                    .map(|p| (p.to_string(), data.clone()))
            })
            .collect();
        files.insert(role, list);
    }
    let point = resume_point(&rec, &case, r.from_step)?;
    eprintln!(
        "slipstream: resuming {} from its checkpoint at step {} (t = {} s)",
        r.recording.display(),
        point.step,
        case.time(point.step)
    );
    let summary = run_with(&case, files, Some(point), opts)?;
    Ok((case, summary))
}

/// A checkpoint and the coupling data that go with it.
struct ResumePoint {
    step: u64,
    snapshots: BTreeMap<String, v1::StateSnapshot>,
    coupling: Coupling,
}

fn resume_point(
    rec: &recordings::Recording,
    case: &LoadedCase,
    from: Option<u64>,
) -> Result<ResumePoint> {
    let roles: Vec<&str> = ROLES
        .into_iter()
        .filter(|r| case.case.nodes.contains_key(*r))
        .collect();
    let mut per_role: BTreeMap<String, BTreeMap<u64, v1::StateSnapshot>> = BTreeMap::new();
    for role in &roles {
        let acks = rec.decode_all::<v1::Ack>(&keys::topic(role, Verb::Save, Direction::Reply))?;
        let snaps: BTreeMap<u64, v1::StateSnapshot> = acks
            .into_iter()
            .filter_map(|(_, a)| a.snapshot)
            .map(|s| (s.step, s))
            .collect();
        if snaps.is_empty() {
            bail!(
                "{} has no checkpoint of the {role} node (set [run] checkpoint_every, and use a model that can save its state)",
                rec.path.display()
            );
        }
        per_role.insert(role.to_string(), snaps);
    }
    // The latest step every role has a checkpoint of (and not after `from`).
    let first = &per_role[roles[0]];
    let step = first
        .keys()
        .rev()
        .copied()
        .filter(|k| from.is_none_or(|f| *k <= f))
        .find(|k| per_role.values().all(|m| m.contains_key(k)))
        .ok_or_else(|| match from {
            Some(f) => anyhow!(
                "{} has no checkpoint of every node at or before step {f}",
                rec.path.display()
            ),
            None => anyhow!(
                "{} has no checkpoint common to every node",
                rec.path.display()
            ),
        })?;
    let mut coupling = Coupling::default();
    if step > 0 {
        // The last reply of each role to step − 1 (a step's coupling iterations are replies
        // to the same step), read as a stream.
        let topics: BTreeMap<String, &str> = roles
            .iter()
            .map(|role| (keys::topic(role, Verb::Step, Direction::Reply), *role))
            .collect();
        let mut stream = recordings::MessageStream::open(&rec.path, |t| topics.contains_key(t))?;
        let mut last: BTreeMap<&str, v1::StepReply> = BTreeMap::new();
        while let Some(m) = stream.next_message()? {
            let Some(&role) = topics.get(stream.topic(&m)) else {
                continue;
            };
            let reply = <v1::StepReply as prost::Message>::decode(m.data.as_slice())
                .with_context(|| format!("{}: a {role} step reply", rec.path.display()))?;
            if reply.step == step - 1 {
                last.insert(role, reply);
            }
        }
        for role in &roles {
            let out = last.remove(*role).and_then(|r| r.outputs).ok_or_else(|| {
                anyhow!(
                    "{} lacks the {role} reply of step {}",
                    rec.path.display(),
                    step - 1
                )
            })?;
            match *role {
                "structure" => coupling.beam = out.beam_state,
                "aero" => coupling.aero = out,
                _ => coupling.propeller = out,
            }
        }
    }
    let snapshots = per_role
        .into_iter()
        .map(|(role, mut m)| (role, m.remove(&step).expect("checked above")))
        .collect();
    Ok(ResumePoint {
        step,
        snapshots,
        coupling,
    })
}

fn run_with(
    case: &LoadedCase,
    files: BTreeMap<&'static str, Vec<(String, Vec<u8>)>>,
    resume: Option<ResumePoint>,
    opts: &RunOptions,
) -> Result<RunSummary> {
    let started = Instant::now();
    let run_id = opts
        .run_id
        .clone()
        .unwrap_or_else(|| new_run_id(&case.case.run.name));
    if run_id.contains(['/', '*', '$', '?', '#']) {
        bail!("run id `{run_id}` may not contain / * $ ? #");
    }
    let listen = match &opts.listen {
        Some(l) => l.clone(),
        None => format!(
            "tcp/127.0.0.1:{}",
            runtime::session::free_port("127.0.0.1")?
        ),
    };
    let connect = listen
        .replace("0.0.0.0", "127.0.0.1")
        .replace("[::]", "[::1]");
    let cs = CoordinatorSession::open(&run_id, &listen)?;
    let (session, liveliness) = (cs.session.clone(), cs.liveliness.clone());
    let recorder = Recorder::create(&opts.out)?;
    eprintln!(
        "slipstream: run {run_id}, listening on {listen}, recording {}",
        opts.out.display()
    );

    let mut run = Run {
        case,
        run_id: run_id.clone(),
        session: session.clone(),
        nodes: BTreeMap::new(),
        recorder,
        step_timeout: Duration::from_secs_f64(case.case.run.step_timeout_s),
        coupling: Coupling::default(),
        step_times: Vec::new(),
        node_program: opts.node_program.clone(),
        files,
        first_step: 0,
    };
    // Start-up ends with every node configured; a trim or a restore follows it.
    let result = run
        .start(&liveliness, &connect, &listen, opts.no_spawn)
        .and_then(|()| {
            let startup = started.elapsed();
            match resume {
                Some(point) => run.restore(point)?,
                None => run.trim()?,
            }
            let t = Instant::now();
            run.step_all(opts.progress)?;
            Ok((startup, t.elapsed()))
        });
    match result {
        Ok((startup, stepping)) => {
            let t_end = run.case.case.run.t_end;
            run.terminate("run complete", t_end);
            run.summary(startup, stepping, None)?;
            let out = run.recorder.finish()?;
            let _ = session.close().wait();
            Ok(RunSummary {
                run_id,
                steps: run.step_times.len() as u64,
                startup,
                stepping,
                step_times: std::mem::take(&mut run.step_times),
                out,
            })
        }
        Err(e) => {
            // An interruption ends the nodes as a complete run does (recorded); a failure aborts.
            match e.downcast_ref::<Interrupted>() {
                Some(i) => run.terminate(&i.0, i.1),
                None => run.abort(),
            }
            let _ = run.summary(started.elapsed(), Duration::ZERO, Some(&format!("{e:#}")));
            let out = run.recorder.path().to_path_buf();
            // Finishing the recording keeps everything recorded so far readable.
            if let Err(fe) = run.recorder.finish() {
                eprintln!("slipstream: also failed to finish {}: {fe}", out.display());
            }
            let _ = session.close().wait();
            Err(e.context(format!(
                "run {run_id} failed (recording kept: {})",
                out.display()
            )))
        }
    }
}

/// "step k" or "trim iteration k", for messages.
fn what(verb: Verb, k: u64) -> String {
    match verb {
        Verb::Trim => format!("trim iteration {k}"),
        _ => format!("step {k}"),
    }
}

/// The run was stopped by SIGINT or SIGTERM (`runtime::signals`) at a step boundary.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String, pub f64);

impl Run<'_> {
    fn roles(&self) -> Vec<&'static str> {
        ROLES
            .into_iter()
            .filter(|r| self.case.case.nodes.contains_key(*r))
            .collect()
    }

    /// The closing metadata record: wall times and the outcome.
    fn summary(
        &mut self,
        startup: Duration,
        stepping: Duration,
        error: Option<&str>,
    ) -> Result<()> {
        let mut m = BTreeMap::new();
        m.insert("steps_taken".into(), self.step_times.len().to_string());
        m.insert(
            "startup_wall_s".into(),
            format!("{}", startup.as_secs_f64()),
        );
        m.insert(
            "stepping_wall_s".into(),
            format!("{}", stepping.as_secs_f64()),
        );
        m.insert("outcome".into(), error.unwrap_or("complete").to_string());
        self.recorder
            .metadata(recordings::RUN_SUMMARY_METADATA, m)
            .map_err(Into::into)
    }

    /// Spawn or wait for every node, describe, check, configure.
    fn start(
        &mut self,
        liveliness: &Liveliness,
        connect: &str,
        listen: &str,
        no_spawn: bool,
    ) -> Result<()> {
        let join_timeout = Duration::from_secs_f64(self.case.case.run.join_timeout_s);
        let mut pending = Vec::new();
        for role in self.roles() {
            let spec = &self.case.case.nodes[role];
            let mut remote =
                RemoteNode::new(self.session.clone(), liveliness.clone(), &self.run_id, role);
            if no_spawn || spec.remote {
                eprintln!(
                    "slipstream: waiting for the {role} node: {}",
                    launch::remote_hint(role, &self.run_id, listen)
                );
            } else {
                let cmd = launch::node_command(
                    role,
                    spec.command.as_deref(),
                    self.node_program.as_deref(),
                )?;
                remote.child = Some(launch::spawn(role, &cmd, &self.run_id, connect)?);
            }
            pending.push((role, remote));
        }
        for (role, mut remote) in pending {
            let joined = remote.wait_alive(join_timeout);
            self.nodes.insert(
                role,
                Node {
                    remote,
                    description: v1::NodeDescription::default(),
                },
            );
            joined?;
        }
        self.describe_all()?;
        self.configure_all()
    }

    fn record<M: prost::Message + prost::Name>(
        &mut self,
        role: &str,
        verb: Verb,
        dir: Direction,
        t: f64,
        msg: &M,
    ) -> Result<()> {
        self.recorder
            .write(&keys::topic(role, verb, dir), t, msg)
            .map_err(Into::into)
    }

    /// The node whose step (and trim) reply may open the recording's next chunk
    /// (`recordings::writer`): the propeller's, whose particles the next step's aero request
    /// repeats, and which follows the aero reply whose lattice the propeller's request of the
    /// same step repeats, so that a chunk from one propeller reply to the next holds both
    /// repeats with their first copies. Before the structure's reply a chunk would part the
    /// propeller's reply from the aero request after it: on 100 steps of u13-6000.aero-gyro
    /// (2026-12-25) 320.6 MB against 194.2 MB. Without a propeller, the aero node's reply;
    /// without either, the structure's.
    fn chunk_role(&self) -> &'static str {
        ["propeller", "aero"]
            .into_iter()
            .find(|r| self.nodes.contains_key(*r))
            .unwrap_or("structure")
    }

    /// [`Self::record`] of bytes as they crossed the bus, of message type `M`.
    fn record_bytes<M: prost::Name>(
        &mut self,
        role: &str,
        verb: Verb,
        dir: Direction,
        t: f64,
        bytes: &[u8],
    ) -> Result<()> {
        self.recorder
            .write_bytes::<M>(&keys::topic(role, verb, dir), t, bytes)
            .map_err(Into::into)
    }

    fn node(&mut self, role: &str) -> Result<&mut Node> {
        self.nodes
            .get_mut(role)
            .ok_or_else(|| anyhow!("no {role} node in this run"))
    }

    fn describe_all(&mut self) -> Result<()> {
        let t0 = self.case.case.run.t0;
        let timeout = Duration::from_secs_f64(self.case.case.run.configure_timeout_s);
        for role in self.roles() {
            let req = v1::DescribeRequest {
                run_id: self.run_id.clone(),
            };
            self.record(role, Verb::Describe, Direction::Request, t0, &req)?;
            let d: v1::NodeDescription =
                self.node(role)?
                    .remote
                    .call(Verb::Describe, &req, timeout)?;
            self.record(role, Verb::Describe, Direction::Reply, t0, &d)?;
            let model = &self.case.case.nodes[role].model;
            if d.protocol_version != schemas::PROTOCOL_VERSION {
                bail!(
                    "the {role} node speaks protocol version {}, this coordinator speaks {}: \
                     use node and coordinator programs of the same release",
                    d.protocol_version,
                    schemas::PROTOCOL_VERSION
                );
            }
            if d.role != role {
                bail!(
                    "the program started as the {role} node says it is a {} node",
                    d.role
                );
            }
            if !d.models.iter().any(|m| m == model) {
                bail!(
                    "the {role} node has no model `{model}` (asked for in [nodes.{role}]); it offers: {}",
                    d.models.join(", ")
                );
            }
        }
        Ok(())
    }

    fn configure_all(&mut self) -> Result<()> {
        let env = &self.case.case.environment;
        let run = &self.case.case.run;
        let timeout = Duration::from_secs_f64(run.configure_timeout_s);
        let mut initial = v1::Exchange::default();
        let mut order = vec!["structure"];
        order.extend(self.roles().into_iter().filter(|r| *r != "structure"));
        for role in order {
            let spec = &self.case.case.nodes[role];
            let files = self.files[role]
                .iter()
                .map(|(path, content)| v1::CaseFile {
                    path: path.clone(),
                    content: content.clone(),
                })
                .collect();
            let req = v1::ConfigureRequest {
                run_id: self.run_id.clone(),
                role: role.into(),
                model: spec.model.clone(),
                config_toml: toml::to_string(&spec.config)?,
                files,
                t0: run.t0,
                dt: run.dt,
                steps: self.case.steps(),
                gravity: env.gravity.to_vec(),
                freestream: env.freestream.to_vec(),
                air_density: env.air_density,
                initial_inputs: (role != "structure").then(|| initial.clone()),
                lockstep: true,
            };
            self.record(role, Verb::Configure, Direction::Request, run.t0, &req)?;
            let reply: v1::ConfigureReply =
                self.node(role)?
                    .remote
                    .call(Verb::Configure, &req, timeout)?;
            self.record(role, Verb::Configure, Direction::Reply, run.t0, &reply)?;
            if status(reply.status) != v1::Status::Ok {
                bail!(
                    "the {role} node refused its configuration: {}",
                    reply.message
                );
            }
            let outputs = reply.outputs.unwrap_or_default();
            if let Some(bad) = first_non_finite(&outputs) {
                bail!("the {role} node's initial outputs are not finite: {bad}");
            }
            if role == "structure" {
                if outputs.beam_state.is_none() {
                    bail!("the structure node's initial outputs have no beam_state");
                }
                initial.beam_state = outputs.beam_state.clone();
            }
            self.node(role)?.description = reply.description.unwrap_or_default();
            self.coupling_init(role, outputs);
        }
        self.check_interfaces()?;
        self.write_run_metadata()
    }

    fn coupling_init(&mut self, role: &str, outputs: v1::Exchange) {
        let c = &mut self.coupling;
        match role {
            "structure" => c.beam = outputs.beam_state,
            "aero" => c.aero = outputs,
            _ => c.propeller = outputs,
        }
    }

    /// Every input a node reads that another node writes must have the same shape on both sides.
    fn check_interfaces(&self) -> Result<()> {
        for (reader, node) in &self.nodes {
            for input in &node.description.inputs {
                if input.shape.is_empty() {
                    continue;
                }
                for (writer, other) in &self.nodes {
                    if writer == reader {
                        continue;
                    }
                    let Some(out) = other
                        .description
                        .outputs
                        .iter()
                        .find(|o| o.name == input.name)
                    else {
                        continue;
                    };
                    // The first dimension is the mesh size (nodes, hubs, ...); the rest describe
                    // the entry (e.g. 3 components) and may be stated differently by each side.
                    if !out.shape.is_empty() && out.shape[0] != input.shape[0] {
                        bail!(
                            "interface mismatch: the {reader} node ({}) reads {} with shape {:?}, \
                             but the {writer} node ({}) writes it with shape {:?}",
                            node.description.model,
                            input.name,
                            input.shape,
                            other.description.model,
                            out.shape
                        );
                    }
                    if !out.unit.is_empty() && !input.unit.is_empty() && out.unit != input.unit {
                        bail!(
                            "interface mismatch: the {reader} node reads {} in {}, the {writer} node writes it in {}",
                            input.name,
                            input.unit,
                            out.unit
                        );
                    }
                }
            }
        }
        Ok(())
    }

    fn write_run_metadata(&mut self) -> Result<()> {
        let mut meta = BTreeMap::new();
        meta.insert("run_id".into(), self.run_id.clone());
        meta.insert("case".into(), self.case.text.clone());
        meta.insert("case_path".into(), self.case.path.display().to_string());
        meta.insert(
            "protocol_version".into(),
            schemas::PROTOCOL_VERSION.to_string(),
        );
        meta.insert(
            "coordinator_version".into(),
            env!("CARGO_PKG_VERSION").into(),
        );
        meta.insert("coordinator_commit".into(), crate::COMMIT.into());
        meta.insert("coordinator_host".into(), runtime::serve::hostname());
        meta.insert(
            "scheme".into(),
            self.case.case.run.scheme.name().to_string(),
        );
        meta.insert("dt".into(), format!("{:e}", self.case.case.run.dt));
        meta.insert("t0".into(), format!("{:e}", self.case.case.run.t0));
        meta.insert("steps".into(), self.case.steps().to_string());
        for (role, node) in &self.nodes {
            let d = &node.description;
            meta.insert(format!("node.{role}.model"), d.model.clone());
            meta.insert(format!("node.{role}.version"), d.version.clone());
            meta.insert(format!("node.{role}.host"), d.host.clone());
            meta.insert(
                format!("node.{role}.description"),
                describe_json(d).to_string(),
            );
        }
        self.recorder.metadata(recordings::RUN_METADATA, meta)?;
        let case_name = self
            .case
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "case.toml".into());
        self.recorder
            .attach(&case_name, "application/toml", self.case.text.as_bytes())?;
        for (role, files) in &self.files {
            for (path, data) in files {
                self.recorder.attach(
                    &format!("{role}/{path}"),
                    "application/octet-stream",
                    data,
                )?;
            }
        }
        self.recorder.flush()?;
        Ok(())
    }

    /// Restore every node from a checkpoint and take up the coupling data of that step.
    fn restore(&mut self, point: ResumePoint) -> Result<()> {
        let t = self.case.time(point.step);
        let timeout = Duration::from_secs_f64(self.case.case.run.configure_timeout_s);
        for role in self.roles() {
            let snapshot = point.snapshots.get(role).cloned();
            let req = v1::RestoreStateRequest {
                run_id: self.run_id.clone(),
                snapshot,
            };
            self.record(role, Verb::Restore, Direction::Request, t, &req)?;
            let ack: v1::Ack = self.node(role)?.remote.call(Verb::Restore, &req, timeout)?;
            self.record(role, Verb::Restore, Direction::Reply, t, &ack)?;
            if status(ack.status) != v1::Status::Ok {
                bail!(
                    "the {role} node could not restore its state of step {}: {}",
                    point.step,
                    ack.message
                );
            }
        }
        if point.step > 0 {
            self.coupling = point.coupling;
        }
        self.first_step = point.step;
        Ok(())
    }

    /// Take every step from t0 to t_end.
    fn step_all(&mut self, progress: bool) -> Result<()> {
        let steps = self.case.steps();
        let bar = crate::step_bar(steps, self.case.case.run.name.clone(), progress);
        let every = self.case.case.run.checkpoint_every;
        bar.set_position(self.first_step);
        for k in self.first_step..steps {
            if let Some(sig) = runtime::signals::received() {
                bar.finish_and_clear();
                return Err(Interrupted(format!(
                    "interrupted by {sig} before step {k} (t = {} s): the recording ends with step {}",
                    self.case.case.run.t0 + k as f64 * self.case.case.run.dt,
                    k as i64 - 1
                ), self.case.case.run.t0 + k as f64 * self.case.case.run.dt)
                .into());
            }
            let t = Instant::now();
            match self.case.case.run.scheme {
                Scheme::GaussSeidel => self.step_gauss_seidel(k)?,
                Scheme::Jacobi => self.step_jacobi(k)?,
            }
            if every > 0 && (k + 1) % every == 0 {
                self.checkpoint(k + 1)?;
            }
            self.step_times.push(t.elapsed().as_secs_f64());
            bar.inc(1);
        }
        bar.finish_and_clear();
        Ok(())
    }

    fn request(&self, k: u64, inputs: v1::Exchange) -> v1::StepRequest {
        v1::StepRequest {
            run_id: self.run_id.clone(),
            step: k,
            t: self.case.time(k),
            dt: self.case.case.run.dt,
            iteration: 0,
            inputs: Some(inputs),
        }
    }

    /// Whether `role`'s node lists `input` among the inputs of its description: a node is sent
    /// only what it reads (a thrust-only propeller no lattice and wake, strip theory no particles).
    fn reads(&self, role: &str, input: &str) -> bool {
        self.nodes
            .get(role)
            .is_some_and(|n| n.description.inputs.iter().any(|v| v.name == input))
    }

    /// `value` if `role` reads `input`, else nothing.
    fn if_read<T: Clone>(&self, role: &str, input: &str, value: &Option<T>) -> Option<T> {
        if self.reads(role, input) {
            value.clone()
        } else {
            None
        }
    }

    fn aero_inputs(&self) -> v1::Exchange {
        let c = &self.coupling;
        v1::Exchange {
            beam_state: self.if_read("aero", "beam_state", &c.beam),
            particles: self.if_read("aero", "particles", &c.propeller.particles),
            ..Default::default()
        }
    }

    fn propeller_inputs(&self) -> v1::Exchange {
        let c = &self.coupling;
        v1::Exchange {
            beam_state: self.if_read("propeller", "beam_state", &c.beam),
            vorticity: self.if_read("propeller", "vorticity", &c.aero.vorticity),
            ..Default::default()
        }
    }

    /// Loads on the structure at step k: every node's loads plus the case's perturbations at t_k
    /// (nothing if the structure does not read `loads`).
    fn structure_inputs(&self, k: u64) -> v1::Exchange {
        if !self.reads("structure", "loads") {
            return v1::Exchange::default();
        }
        let t = self.case.time(k);
        let mut loads: Vec<v1::NodalLoads> = self
            .coupling
            .aero
            .loads
            .iter()
            .chain(&self.coupling.propeller.loads)
            .cloned()
            .collect();
        for kind in [PerturbationKind::Dead, PerturbationKind::Follower] {
            let active: Vec<_> = self
                .case
                .case
                .perturbation
                .iter()
                .filter(|p| p.kind == kind && p.active(t))
                .collect();
            if active.is_empty() {
                continue;
            }
            let (frame, load_kind) = match kind {
                PerturbationKind::Dead => (v1::Frame::Body, v1::LoadKind::Dead),
                PerturbationKind::Follower => (v1::Frame::NodeLocal, v1::LoadKind::Follower),
            };
            loads.push(v1::NodalLoads {
                source: "perturbation".into(),
                frame: frame as i32,
                kind: load_kind as i32,
                node: active.iter().map(|p| p.node).collect(),
                force: active.iter().flat_map(|p| p.force).collect(),
                moment: active.iter().flat_map(|p| p.moment).collect(),
            });
        }
        v1::Exchange {
            loads,
            ..Default::default()
        }
    }

    /// Send a step or trim query to `role`, wait, record both sides and check the reply.
    fn call_node(
        &mut self,
        role: &'static str,
        verb: Verb,
        req: v1::StepRequest,
    ) -> Result<v1::Exchange> {
        let mut outs = self.call_nodes(verb, vec![(role, req)])?;
        Ok(outs.pop().expect("one reply per request"))
    }

    /// Send every request, then wait for the replies in the same order, record both sides and
    /// check each reply. The recording has the requests in that order, then the replies: the
    /// same file whichever node answers first. Every wait but the last sleeps at once
    /// (`Pending::without_spin`): the nodes still working need the cores.
    fn call_nodes(
        &mut self,
        verb: Verb,
        requests: Vec<(&'static str, v1::StepRequest)>,
    ) -> Result<Vec<v1::Exchange>> {
        let timeout = self.step_timeout;
        let context = |req: &v1::StepRequest| format!("{} (t = {} s)", what(verb, req.step), req.t);
        let mut pending = Vec::with_capacity(requests.len());
        for (role, req) in requests {
            let bytes = prost::Message::encode_to_vec(&req);
            let p = self
                .node(role)?
                .remote
                .send_encoded(verb, bytes.clone(), timeout)
                .with_context(|| context(&req))?;
            // Recorded while the node works (it is in the recording even if no reply comes).
            self.record_bytes::<v1::StepRequest>(role, verb, Direction::Request, req.t, &bytes)?;
            pending.push((role, req, p));
        }
        let last = pending.len().saturating_sub(1);
        let mut outs = Vec::with_capacity(pending.len());
        for (i, (role, req, p)) in pending.into_iter().enumerate() {
            let p = if i < last { p.without_spin() } else { p };
            let reply = self
                .node(role)?
                .remote
                .wait_with_bytes(p)
                .with_context(|| context(&req))?;
            outs.push(self.accept(role, verb, &req, reply)?);
        }
        Ok(outs)
    }

    /// Record a step (or trim) reply as it arrived and check it: status, run, step, finite
    /// numbers.
    fn accept(
        &mut self,
        role: &'static str,
        verb: Verb,
        req: &v1::StepRequest,
        (reply, bytes): (v1::StepReply, Vec<u8>),
    ) -> Result<v1::Exchange> {
        if role == self.chunk_role() {
            self.recorder.chunk_point()?;
        }
        self.record_bytes::<v1::StepReply>(role, verb, Direction::Reply, req.t, &bytes)?;
        let k = req.step;
        // Only for messages: not built on the hot path.
        let at = || what(verb, k);
        match status(reply.status) {
            v1::Status::Ok => {}
            v1::Status::Discard => bail!(
                "the {role} node discarded {} (t = {} s) and the {} scheme cannot retry it: {}",
                at(),
                req.t,
                self.case.case.run.scheme.name(),
                reply.message
            ),
            _ => bail!(
                "the {role} node failed at {} (t = {} s): {}",
                at(),
                req.t,
                reply.message
            ),
        }
        if reply.run_id != self.run_id || reply.step != k {
            bail!(
                "the {role} node answered {} of run {} with {} of run {}",
                at(),
                self.run_id,
                what(verb, reply.step),
                reply.run_id
            );
        }
        let outputs = reply.outputs.unwrap_or_default();
        if let Some(bad) = first_non_finite(&outputs) {
            bail!(
                "refused non-finite output of the {role} node at {} (t = {} s) on channel {}: {bad}",
                at(),
                req.t,
                keys::topic(role, verb, Direction::Reply)
            );
        }
        Ok(outputs)
    }

    /// Aero, propeller, structure (docs/protocol.md §9.2). The order is one of dependencies: a
    /// propeller that does not read `vorticity` (thrust only) needs nothing from this step's aero
    /// step, so the two run at once — the same requests, the same replies, one wait fewer.
    fn step_gauss_seidel(&mut self, k: u64) -> Result<()> {
        let mut phase = Vec::new();
        if self.nodes.contains_key("aero") {
            phase.push(("aero", self.request(k, self.aero_inputs())));
        }
        if self.nodes.contains_key("propeller") {
            if self.reads("propeller", "vorticity") {
                self.step_at_once(k, std::mem::take(&mut phase))?;
            }
            phase.push(("propeller", self.request(k, self.propeller_inputs())));
        }
        self.step_at_once(k, phase)?;
        let req = self.request(k, self.structure_inputs(k));
        self.step_at_once(k, vec![("structure", req)])
    }

    /// Every node at once, each from the previous step's outputs.
    fn step_jacobi(&mut self, k: u64) -> Result<()> {
        let mut requests = Vec::new();
        for role in self.roles() {
            let inputs = match role {
                "aero" => self.aero_inputs(),
                "propeller" => self.propeller_inputs(),
                _ => self.structure_inputs(k),
            };
            requests.push((role, self.request(k, inputs)));
        }
        self.step_at_once(k, requests)
    }

    /// Step the `requests`' nodes at once ([`Self::call_nodes`]) and keep their outputs.
    fn step_at_once(
        &mut self,
        k: u64,
        requests: Vec<(&'static str, v1::StepRequest)>,
    ) -> Result<()> {
        let roles: Vec<&'static str> = requests.iter().map(|(role, _)| *role).collect();
        let outs = self.call_nodes(Verb::Step, requests)?;
        for (role, out) in roles.into_iter().zip(outs) {
            self.keep(k, role, out)?;
        }
        Ok(())
    }

    /// A node's step-k outputs become the coupling data.
    fn keep(&mut self, k: u64, role: &str, out: v1::Exchange) -> Result<()> {
        match role {
            "aero" => self.coupling.aero = out,
            "propeller" => self.coupling.propeller = out,
            _ => {
                self.coupling.beam = Some(out.beam_state.ok_or_else(|| {
                    anyhow!("the structure node's reply to step {k} has no beam_state")
                })?)
            }
        }
        Ok(())
    }

    /// Save every node that can into the recording: the run can resume at step `k`.
    fn checkpoint(&mut self, k: u64) -> Result<()> {
        let t = self.case.time(k);
        let timeout = self.step_timeout;
        for role in self.roles() {
            let can = self.nodes[role]
                .description
                .capabilities
                .as_ref()
                .is_some_and(|c| c.can_save_state);
            if !can {
                continue;
            }
            let req = v1::SaveStateRequest {
                run_id: self.run_id.clone(),
                step: k,
            };
            self.record(role, Verb::Save, Direction::Request, t, &req)?;
            let ack: v1::Ack = self.node(role)?.remote.call(Verb::Save, &req, timeout)?;
            self.record(role, Verb::Save, Direction::Reply, t, &ack)?;
            if status(ack.status) != v1::Status::Ok {
                bail!(
                    "the {role} node could not save its state at step {k}: {}",
                    ack.message
                );
            }
        }
        self.recorder.flush()?;
        Ok(())
    }

    /// Tell every node the run is over and let the processes exit.
    /// End every node, recording the exchange at simulation time `t`.
    fn terminate(&mut self, reason: &str, t: f64) {
        let req = v1::TerminateRequest {
            run_id: self.run_id.clone(),
            reason: reason.into(),
        };
        for role in self.roles() {
            let _ = self.record(role, Verb::Terminate, Direction::Request, t, &req);
            if let Some(node) = self.nodes.get_mut(role) {
                match node
                    .remote
                    .call::<v1::Ack>(Verb::Terminate, &req, Duration::from_secs(2))
                {
                    Ok(ack) => {
                        let _ = self.record(role, Verb::Terminate, Direction::Reply, t, &ack);
                    }
                    Err(e) => eprintln!("slipstream: terminating the {role} node: {e}"),
                }
            }
        }
        for node in self.nodes.values_mut() {
            node.remote.reap(Duration::from_secs(2));
        }
    }

    /// After a failure: end the nodes quickly, without waiting on a dead one.
    fn abort(&mut self) {
        let req = v1::TerminateRequest {
            run_id: self.run_id.clone(),
            reason: "the run failed".into(),
        };
        let mut pending = Vec::new();
        for (role, node) in self.nodes.iter_mut() {
            if let Ok(p) = node
                .remote
                .send(Verb::Terminate, &req, Duration::from_millis(300))
            {
                pending.push((*role, p));
            }
        }
        for (role, p) in pending {
            if let Some(node) = self.nodes.get_mut(role) {
                let _ = node.remote.wait::<v1::Ack>(p);
            }
        }
        for node in self.nodes.values_mut() {
            node.remote.reap(Duration::from_millis(300));
        }
    }
}

/// A node description as JSON, for the metadata record and `slipstream info`.
pub fn describe_json(d: &v1::NodeDescription) -> serde_json::Value {
    let var = |v: &v1::Variable| {
        serde_json::json!({
            "name": v.name,
            "shape": v.shape,
            "frame": v1::Frame::try_from(v.frame).map(|f| f.as_str_name()).unwrap_or("?"),
            "unit": v.unit,
            "description": v.description,
        })
    };
    let caps = d.capabilities.unwrap_or_default();
    serde_json::json!({
        "role": d.role,
        "model": d.model,
        "version": d.version,
        "protocol_version": d.protocol_version,
        "host": d.host,
        "pid": d.pid,
        "capabilities": {
            "can_save_state": caps.can_save_state,
            "variable_step": caps.variable_step,
            "deterministic": caps.deterministic,
        },
        "inputs": d.inputs.iter().map(var).collect::<Vec<_>>(),
        "outputs": d.outputs.iter().map(var).collect::<Vec<_>>(),
    })
}
