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
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::Arc;
use std::time::{Duration, Instant};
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
pub fn serve(args: &ServeArgs, factory: &dyn ComponentFactory) -> Result<()> {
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

    // Queries (every verb) and step publications arrive through one channel, in order.
    // Not answered in zenoh's callback: that saves a thread wake-up (0.82 of the coupled step
    // in `cargo bench -p coordinator --bench coupling`), but the reply's publication may then
    // wait for zenoh's transmit task, which stays queued behind the receive task running the
    // callback; with several requests in one received batch (node replay keeps 8 in flight)
    // the node stalled until zenoh closed the link ("Unable to push non droppable network
    // message"), and so did a 2 MB reply.
    let (tx, incoming) = std::sync::mpsc::channel::<Incoming>();
    let tx_query = tx.clone();
    let _queryable = session
        .declare_queryable(format!("slipstream/{run}/node/{role}/*"))
        .callback(move |q| {
            let _ = tx_query.send(Incoming::Query(q));
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the {role} queryable: {e}"))?;
    let _steps = session
        .declare_subscriber(keys::step_request(run, role))
        .callback(move |s| {
            let _ = tx.send(Incoming::Step(s));
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("subscribing to the {role} step requests: {e}"))?;
    let step_replies = session
        .declare_publisher(keys::step_reply(run, role))
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the {role} step-reply publisher: {e}"))?;
    let _token = session
        .liveliness()
        .declare_token(keys::alive(run, role))
        .wait()
        .map_err(|e| anyhow::anyhow!("declaring the liveliness token: {e}"))?;
    tracing::info!(role, run, "node ready");

    let mut node = NodeServer {
        run: run.to_string(),
        role,
        factory,
        component: None,
    };
    loop {
        if coordinator_gone.load(Ordering::SeqCst) {
            anyhow::bail!("the coordinator of run {run} disappeared; stopping the {role} node");
        }
        let query = match incoming.recv_timeout(Duration::from_millis(100)) {
            Ok(Incoming::Query(q)) => q,
            Ok(Incoming::Step(sample)) => {
                let (bytes, _) = node.handle(Verb::Step, &sample.payload().to_bytes());
                step_replies
                    .put(bytes)
                    .wait()
                    .map_err(|e| anyhow::anyhow!("publishing a step reply: {e}"))?;
                continue;
            }
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => {
                anyhow::bail!("the {role} queryable closed")
            }
        };
        let verb = query
            .key_expr()
            .as_str()
            .rsplit('/')
            .next()
            .and_then(Verb::parse);
        let Some(verb) = verb else {
            reply_err(&query, &format!("unknown verb in {}", query.key_expr()));
            continue;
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

/// What reaches the node: a query (any verb) or a step request publication.
enum Incoming {
    Query(Query),
    Step(Sample),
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
}

fn status_of(e: &ComponentError) -> i32 {
    match e {
        ComponentError::Discard(_) => v1::Status::Discard as i32,
        _ => v1::Status::Error as i32,
    }
}

impl NodeServer<'_> {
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
