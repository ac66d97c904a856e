//! The node side of the protocol: answer the coordinator's queries with a
//! [`Component`] built by the node's [`ComponentFactory`].

use crate::session::{self, Endpoints};
use crate::ServeArgs;
use anyhow::{Context, Result};
use prost::Message;
use schemas::component::{first_non_finite, Component, ComponentError, ComponentFactory};
use schemas::keys::{self, Verb};
use schemas::v1;
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::bytes::ZBytes;
use zenoh::qos::CongestionControl;
use zenoh::query::Query;
use zenoh::sample::{Sample, SampleKind};
use zenoh::Wait;

/// Name of the machine this process runs on.
pub fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
}

/// Serve `factory` on the bus until the coordinator terminates the node or disappears.
pub fn serve(args: &ServeArgs, factory: &'static dyn ComponentFactory) -> Result<()> {
    crate::init_logging();
    let role = factory.role();
    let run = args.run.as_str();
    let endpoints = Endpoints {
        connect: args.connect.clone(),
        listen: args.listen.clone(),
    };
    let session = session::open(&endpoints, args.zenoh_config.as_deref())?;

    // Follow the coordinator's liveliness: its disappearance ends this node.
    let coordinator_gone = Arc::new(AtomicBool::new(false));
    let gone = coordinator_gone.clone();
    let _coordinator_watch = session
        .liveliness()
        .declare_subscriber(keys::alive(run, "coordinator"))
        .history(true)
        .callback(move |sample| match sample.kind() {
            SampleKind::Put => {}
            SampleKind::Delete => gone.store(true, Ordering::SeqCst),
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("watching the coordinator: {e}"))?;

    // Queries (every verb) and the step publications the receive callback does not answer
    // itself ([`QuickSteps`]) reach the main thread through one channel, in order.
    let (tx, incoming) = std::sync::mpsc::channel::<Incoming>();
    let server = Arc::new(Mutex::new(NodeServer::new(run, role, factory)));
    let quick = Arc::new(QuickSteps::default());
    let step_replies = Arc::new(
        session
            .declare_publisher(keys::step_reply(run, role))
            .congestion_control(CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring the {role} step-reply publisher: {e}"))?,
    );
    let _queryable = {
        let (tx, quick) = (tx.clone(), quick.clone());
        session
            .declare_queryable(format!("slipstream/{run}/node/{role}/*"))
            .callback(move |q| {
                quick.queued.fetch_add(1, Ordering::SeqCst);
                let _ = tx.send(Incoming::Query(q));
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("declaring the {role} queryable: {e}"))?
    };
    let _steps = {
        let (server, quick, replies) = (server.clone(), quick.clone(), step_replies.clone());
        session
            .declare_subscriber(keys::step_request(run, role))
            .callback(move |s| {
                let handed = match quick.answer(&server, s.payload()) {
                    Quick::Publish(bytes) => match replies.put(bytes).wait() {
                        Ok(()) => return,
                        Err(e) => Incoming::Failed(format!("publishing a step reply: {e}")),
                    },
                    Quick::Computed(bytes) => Incoming::Reply(bytes),
                    Quick::Hand => Incoming::Step(s),
                };
                quick.queued.fetch_add(1, Ordering::SeqCst);
                let _ = tx.send(handed);
            })
            .wait()
            .map_err(|e| anyhow::anyhow!("subscribing to the {role} step requests: {e}"))?
    };
    let _token = session
        .liveliness()
        .declare_token(keys::alive(run, role))
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the liveliness token: {e}"))?;
    tracing::info!(role, run, "node ready");

    loop {
        if coordinator_gone.load(Ordering::SeqCst) {
            anyhow::bail!("the coordinator of run {run} disappeared; stopping the {role} node");
        }
        let item = match incoming.recv_timeout(Duration::from_millis(100)) {
            Ok(item) => item,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => {
                anyhow::bail!("the {role} queryable closed")
            }
        };
        // Held until the reply is out and the item counted done, so that the callback
        // answers no later step before this one's reply.
        let mut node = server.lock().unwrap_or_else(|p| p.into_inner());
        let publish = |bytes: Vec<u8>| {
            step_replies
                .put(bytes)
                .wait()
                .map_err(|e| anyhow::anyhow!("publishing a step reply: {e}"))
        };
        let done = match item {
            Incoming::Step(sample) => {
                let (bytes, fast) = node.timed_step(&sample.payload().to_bytes());
                publish(bytes)?;
                quick.fast.store(fast, Ordering::SeqCst);
                false
            }
            Incoming::Reply(bytes) => {
                publish(bytes)?;
                false
            }
            Incoming::Failed(why) => anyhow::bail!("{why}"),
            Incoming::Query(query) => {
                // A configure may have changed `lockstep`: the next step is measured afresh.
                quick.fast.store(false, Ordering::SeqCst);
                answer_query(&mut node, &query)?
            }
        };
        quick.queued.fetch_sub(1, Ordering::SeqCst);
        if done {
            break;
        }
    }
    // Let the reply leave before the session closes.
    std::thread::sleep(Duration::from_millis(50));
    session
        .close()
        .wait()
        .map_err(|e| anyhow::anyhow!("closing the session: {e}"))
        .context("terminating")?;
    Ok(())
}

/// What reaches the node's main thread: a query (any verb), a step request publication, a
/// step reply the receive callback computed but leaves to it to publish, or that callback's
/// failure to publish one.
enum Incoming {
    Query(Query),
    Step(Sample),
    Reply(Vec<u8>),
    Failed(String),
}

/// Answer one query; whether the node should stop.
fn answer_query(node: &mut NodeServer<'_>, query: &Query) -> Result<bool> {
    let verb = query
        .key_expr()
        .as_str()
        .rsplit('/')
        .next()
        .and_then(Verb::parse);
    let Some(verb) = verb else {
        reply_err(query, &format!("unknown verb in {}", query.key_expr()));
        return Ok(false);
    };
    let payload = query
        .payload()
        .map(|p| p.to_bytes().into_owned())
        .unwrap_or_default();
    let (bytes, done) = node.handle(verb, &payload);
    query
        .reply(query.key_expr().clone(), bytes)
        .wait()
        .map_err(|e| anyhow::anyhow!("replying to {verb:?}: {e}"))?;
    Ok(done)
}

/// A step whose model took less than this may be answered in zenoh's receive callback.
const QUICK_STEP: Duration = Duration::from_millis(1);
/// The largest step reply published from zenoh's receive callback: within one batch.
const QUICK_REPLY: usize = 32 * 1024;

/// Quick steps answered in zenoh's receive callback, without handing the request to the main
/// thread and back: two thread wake-ups fewer per round trip (`cargo bench -p coordinator
/// --bench coupling`, 2026-12-22: 0.77 of the Gauss–Seidel step). Only while that is safe: the
/// callback runs on zenoh's receive task, and a reply published there waits in the transmit
/// queue until that task yields, so a full queue stalls the node (node replay's 8 steps in
/// flight, and a 2 MB reply, both did, until zenoh closed the link). Hence only while the
/// requester is in lockstep (`ConfigureRequest.lockstep`: one step in flight, one reply in the
/// queue), the last step took under [`QUICK_STEP`] (a long model step would keep the receive
/// task from the coordinator's other messages), its reply was under [`QUICK_REPLY`], and no
/// earlier request still waits for the main thread (the replies keep the requests' order).
#[derive(Default)]
struct QuickSteps {
    /// Requests handed to the main thread and not yet answered.
    queued: AtomicUsize,
    /// The last step was quick and small, and the requester is in lockstep.
    fast: AtomicBool,
}

impl QuickSteps {
    /// Answer `request` here and now if that is safe ([`Quick::Publish`]); otherwise the main
    /// thread answers it, and measures it for the next one ([`Quick::Hand`]).
    /// The payload is read only then: a handed-over megabyte request is not copied here too.
    fn answer(&self, server: &Mutex<NodeServer<'_>>, request: &ZBytes) -> Quick {
        if !self.fast.load(Ordering::SeqCst) {
            return Quick::Hand;
        }
        // The main thread holds the lock while it answers and counts its item done before it
        // lets go; with nothing queued it is idle.
        let Ok(mut node) = server.try_lock() else {
            return Quick::Hand;
        };
        if self.queued.load(Ordering::SeqCst) > 0 {
            return Quick::Hand;
        }
        let (bytes, fast) = node.timed_step(&request.to_bytes());
        self.fast.store(fast, Ordering::SeqCst);
        if bytes.len() > QUICK_REPLY {
            Quick::Computed(bytes)
        } else {
            Quick::Publish(bytes)
        }
    }
}

/// What the receive callback does with a step request.
enum Quick {
    /// Publish this reply from the callback.
    Publish(Vec<u8>),
    /// Hand this reply, computed but larger than [`QUICK_REPLY`], to the main thread to publish.
    Computed(Vec<u8>),
    /// Hand the request to the main thread.
    Hand,
}

fn reply_err(query: &Query, msg: &str) {
    if let Err(e) = query.reply_err(msg.to_string()).wait() {
        tracing::warn!("could not send an error reply: {e}");
    }
}

/// The protocol state machine of one node process.
pub struct NodeServer<'a> {
    pub run: String,
    pub role: &'static str,
    pub factory: &'a dyn ComponentFactory,
    pub component: Option<Box<dyn Component>>,
    /// The last configure request's `lockstep`: one step in flight at a time.
    pub lockstep: bool,
}

fn status_of(e: &ComponentError) -> i32 {
    match e {
        ComponentError::Discard(_) => v1::Status::Discard as i32,
        _ => v1::Status::Error as i32,
    }
}

impl<'a> NodeServer<'a> {
    /// A node of run `run` playing `role`, not configured yet.
    pub fn new(run: &str, role: &'static str, factory: &'a dyn ComponentFactory) -> Self {
        NodeServer {
            run: run.into(),
            role,
            factory,
            component: None,
            lockstep: false,
        }
    }

    /// Answer an encoded step request; also whether the next may be answered in the receive
    /// callback ([`QuickSteps`]): lockstep, this one under [`QUICK_STEP`] and [`QUICK_REPLY`].
    fn timed_step(&mut self, payload: &[u8]) -> (Vec<u8>, bool) {
        let started = Instant::now();
        let (bytes, _) = self.handle(Verb::Step, payload);
        let fast = self.lockstep && started.elapsed() < QUICK_STEP && bytes.len() <= QUICK_REPLY;
        (bytes, fast)
    }

    /// Handle one encoded request; returns the encoded reply and whether the node should stop.
    pub fn handle(&mut self, verb: Verb, payload: &[u8]) -> (Vec<u8>, bool) {
        match verb {
            Verb::Describe => (self.describe().encode_to_vec(), false),
            Verb::Configure => (self.configure(payload).encode_to_vec(), false),
            Verb::Trim => (self.step(payload, true).encode_to_vec(), false),
            Verb::Step => (self.step(payload, false).encode_to_vec(), false),
            Verb::Save => (self.save(payload).encode_to_vec(), false),
            Verb::Restore => (self.restore(payload).encode_to_vec(), false),
            Verb::Terminate => {
                let run_ok = v1::TerminateRequest::decode(payload)
                    .map_err(|e| format!("undecodable TerminateRequest: {e}"))
                    .and_then(|r| self.check_run(&r.run_id));
                match run_ok {
                    Ok(()) => (
                        v1::Ack {
                            status: v1::Status::Ok as i32,
                            message: format!("{} node terminated", self.role),
                            snapshot: None,
                        }
                        .encode_to_vec(),
                        true,
                    ),
                    Err(m) => (
                        ack(Err::<Option<v1::StateSnapshot>, _>(m)).encode_to_vec(),
                        false,
                    ),
                }
            }
        }
    }

    fn describe(&self) -> v1::NodeDescription {
        let mut d = match &self.component {
            Some(c) => c.description(),
            None => v1::NodeDescription {
                role: self.role.into(),
                version: env!("CARGO_PKG_VERSION").into(),
                ..Default::default()
            },
        };
        d.role = self.role.into();
        d.protocol_version = schemas::PROTOCOL_VERSION;
        d.models = self
            .factory
            .models()
            .iter()
            .map(|m| m.to_string())
            .collect();
        d.models.push("null".into());
        d.host = hostname();
        d.pid = std::process::id();
        d
    }

    fn check_run(&self, run_id: &str) -> Result<(), String> {
        if run_id == self.run {
            Ok(())
        } else {
            Err(format!(
                "request for run `{run_id}` reached the {} node of run `{}`",
                self.role, self.run
            ))
        }
    }

    fn configure(&mut self, payload: &[u8]) -> v1::ConfigureReply {
        let fail = |message: String| v1::ConfigureReply {
            status: v1::Status::Error as i32,
            message,
            ..Default::default()
        };
        let req = match v1::ConfigureRequest::decode(payload) {
            Ok(r) => r,
            Err(e) => return fail(format!("undecodable ConfigureRequest: {e}")),
        };
        if let Err(m) = self.check_run(&req.run_id) {
            return fail(m);
        }
        self.lockstep = req.lockstep;
        let built = if req.model == "null" {
            crate::null::NullComponent::configure(self.role, &req)
                .map(|c| Box::new(c) as Box<dyn Component>)
        } else {
            self.factory.configure(&req)
        };
        let mut component = match built {
            Ok(c) => c,
            Err(e) => return fail(format!("configuring model `{}`: {e}", req.model)),
        };
        let outputs = match component.initial_outputs() {
            Ok(o) => o,
            Err(e) => return fail(format!("initial outputs of `{}`: {e}", req.model)),
        };
        if let Some(bad) = first_non_finite(&outputs) {
            return fail(format!("initial outputs are not finite: {bad}"));
        }
        self.component = Some(component);
        v1::ConfigureReply {
            status: v1::Status::Ok as i32,
            message: String::new(),
            description: Some(self.describe()),
            outputs: Some(outputs),
        }
    }

    /// A step query, or with `trim` a trim iteration (same messages).
    fn step(&mut self, payload: &[u8], trim: bool) -> v1::StepReply {
        let started = Instant::now();
        let what = if trim { "trim iteration" } else { "step" };
        let req = match v1::StepRequest::decode(payload) {
            Ok(r) => r,
            Err(e) => {
                return v1::StepReply {
                    status: v1::Status::Error as i32,
                    message: format!("undecodable StepRequest: {e}"),
                    ..Default::default()
                }
            }
        };
        let mut reply = v1::StepReply {
            run_id: req.run_id.clone(),
            step: req.step,
            ..Default::default()
        };
        let result =
            self.check_run(&req.run_id)
                .map_err(ComponentError::Invalid)
                .and_then(|_| {
                    let c = self.component.as_mut().ok_or_else(|| {
                        ComponentError::Invalid(format!("{what} before configure"))
                    })?;
                    if let Some(bad) = req.inputs.as_ref().and_then(first_non_finite) {
                        return Err(ComponentError::Invalid(format!(
                            "non-finite input at {what} {}: {bad}",
                            req.step
                        )));
                    }
                    // A panicking model (a bug) answers ERROR naming itself and the step,
                    // rather than ending the process with a bare exit status.
                    let advanced = std::panic::catch_unwind(AssertUnwindSafe(|| {
                        if trim {
                            c.trim(&req)
                        } else {
                            c.step(&req)
                        }
                    }));
                    let out = advanced.map_err(|panic| {
                        let why = panic
                            .downcast_ref::<&str>()
                            .map(|m| m.to_string())
                            .or_else(|| panic.downcast_ref::<String>().cloned())
                            .unwrap_or_default();
                        ComponentError::Failed(format!(
                            "the {} model panicked at {what} {}: {why}",
                            self.role, req.step
                        ))
                    })??;
                    if let Some(bad) = first_non_finite(&out.outputs) {
                        return Err(ComponentError::Failed(format!(
                            "non-finite output at {what} {}: {bad}",
                            req.step
                        )));
                    }
                    Ok(out)
                });
        match result {
            Ok(out) => {
                reply.status = v1::Status::Ok as i32;
                reply.outputs = Some(out.outputs);
                reply.diagnostics = Some(v1::Diagnostics {
                    wall_time_s: started.elapsed().as_secs_f64(),
                    metrics: out.metrics.into_iter().collect(),
                    warnings: out.warnings,
                });
            }
            Err(e) => {
                reply.status = status_of(&e);
                reply.message = e.to_string();
            }
        }
        reply
    }

    fn save(&mut self, payload: &[u8]) -> v1::Ack {
        let result = v1::SaveStateRequest::decode(payload)
            .map_err(|e| format!("undecodable SaveStateRequest: {e}"))
            .and_then(|req| {
                self.check_run(&req.run_id)?;
                let c = self.component.as_ref().ok_or("save before configure")?;
                let data = c.save_state().map_err(|e| e.to_string())?;
                let d = c.description();
                Ok(v1::StateSnapshot {
                    role: self.role.into(),
                    model: d.model,
                    step: req.step,
                    data,
                })
            });
        ack(result.map(Some))
    }

    fn restore(&mut self, payload: &[u8]) -> v1::Ack {
        let result = v1::RestoreStateRequest::decode(payload)
            .map_err(|e| format!("undecodable RestoreStateRequest: {e}"))
            .and_then(|req| {
                self.check_run(&req.run_id)?;
                let snap = req.snapshot.ok_or("restore without a snapshot")?;
                let c = self.component.as_mut().ok_or("restore before configure")?;
                c.restore_state(&snap.data).map_err(|e| e.to_string())?;
                Ok(None)
            });
        ack(result)
    }
}

fn ack(result: Result<Option<v1::StateSnapshot>, impl Into<String>>) -> v1::Ack {
    match result {
        Ok(snapshot) => v1::Ack {
            status: v1::Status::Ok as i32,
            message: String::new(),
            snapshot,
        },
        Err(m) => v1::Ack {
            status: v1::Status::Error as i32,
            message: m.into(),
            snapshot: None,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::null::NullFactory;

    static STRUCTURE: NullFactory = NullFactory("structure");

    /// A null structure of the null model's `config`, configured with `lockstep`.
    fn configured(config: &str, lockstep: bool) -> Mutex<NodeServer<'static>> {
        let mut server = NodeServer::new("t", "structure", &STRUCTURE);
        let req = v1::ConfigureRequest {
            run_id: "t".into(),
            role: "structure".into(),
            model: "null".into(),
            config_toml: config.into(),
            dt: 0.001,
            steps: 10,
            lockstep,
            ..Default::default()
        };
        let (bytes, _) = server.handle(Verb::Configure, &req.encode_to_vec());
        let reply = v1::ConfigureReply::decode(bytes.as_slice()).unwrap();
        assert_eq!(reply.status, v1::Status::Ok as i32, "{}", reply.message);
        Mutex::new(server)
    }

    fn step(k: u64) -> ZBytes {
        ZBytes::from(
            v1::StepRequest {
                run_id: "t".into(),
                step: k,
                t: k as f64 * 0.001,
                dt: 0.001,
                ..Default::default()
            }
            .encode_to_vec(),
        )
    }

    fn step_of(reply: &[u8]) -> u64 {
        let r = v1::StepReply::decode(reply).unwrap();
        assert_eq!(r.status, v1::Status::Ok as i32, "{}", r.message);
        r.step
    }

    /// The main thread answers the first step; a quick, small one lets the callback answer
    /// the next, unless a request waits for the main thread (replies keep request order).
    #[test]
    fn quick_steps_are_answered_in_the_callback_only_in_order() {
        let server = configured("", true);
        let quick = QuickSteps::default();
        assert!(matches!(quick.answer(&server, &step(0)), Quick::Hand));
        let (bytes, _) = server.lock().unwrap().timed_step(&step(0).to_bytes());
        assert_eq!(step_of(&bytes), 0);
        // (A null step of 17 nodes takes microseconds, but a loaded machine may stall it.)
        quick.fast.store(true, Ordering::SeqCst);
        match quick.answer(&server, &step(1)) {
            Quick::Publish(bytes) => assert_eq!(step_of(&bytes), 1),
            _ => panic!("a quick step in lockstep is answered in the callback"),
        }
        quick.queued.fetch_add(1, Ordering::SeqCst);
        assert!(matches!(quick.answer(&server, &step(2)), Quick::Hand));
        quick.queued.fetch_sub(1, Ordering::SeqCst);
        // The main thread busy with an item (holding the server): handed over too.
        let held = server.lock().unwrap();
        assert!(matches!(quick.answer(&server, &step(2)), Quick::Hand));
        drop(held);
    }

    /// A node replay keeps several steps in flight (not lockstep): every step goes to the
    /// main thread, whose publication cannot wait on zenoh's receive task. So does the step
    /// after a slow one.
    #[test]
    fn slow_steps_and_replays_go_to_the_main_thread() {
        let (_, fast) = configured("", false)
            .lock()
            .unwrap()
            .timed_step(&step(0).to_bytes());
        assert!(!fast, "not lockstep");
        let slow = configured("step_sleep_s = 0.002", true);
        let (bytes, fast) = slow.lock().unwrap().timed_step(&step(0).to_bytes());
        assert_eq!(step_of(&bytes), 0);
        assert!(!fast, "a step of 2 ms is over the 1 ms of QUICK_STEP");
    }

    /// A reply over 32 KiB computed in the callback is left to the main thread to publish,
    /// and the next step goes to the main thread.
    #[test]
    fn large_replies_are_published_by_the_main_thread() {
        // 2000 beam nodes: positions, orientations, velocities and accelerations, > 32 KiB.
        let server = configured("nodes = 2000", true);
        let quick = QuickSteps::default();
        quick.fast.store(true, Ordering::SeqCst);
        match quick.answer(&server, &step(0)) {
            Quick::Computed(bytes) => {
                assert!(bytes.len() > QUICK_REPLY, "{} bytes", bytes.len());
                assert_eq!(step_of(&bytes), 0);
            }
            _ => panic!("a large reply is handed to the main thread"),
        }
        assert!(!quick.fast.load(Ordering::SeqCst));
        assert!(matches!(quick.answer(&server, &step(1)), Quick::Hand));
    }
}
