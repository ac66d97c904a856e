//! The coordinator's side of the protocol: a handle on one node of the run,
//! with liveliness tracking and explicit timeouts on every query.

use prost::Message;
use schemas::keys::{self, Verb};
use schemas::v1;
use std::collections::HashMap;
use std::process::Child;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::qos::CongestionControl;
use zenoh::query::{ConsolidationMode, QueryTarget};
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

/// Why talking to a node failed. Each variant names the node.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error("the {role} node died ({how}) while answering {verb}")]
    Died {
        role: String,
        verb: String,
        how: String,
    },
    #[error("the {role} node did not answer {verb} within its timeout of {timeout_s} s")]
    Timeout {
        role: String,
        verb: String,
        timeout_s: f64,
    },
    #[error("the {role} node answered {verb} with an error: {message}")]
    Refused {
        role: String,
        verb: String,
        message: String,
    },
    #[error("the {role} node sent an undecodable reply to {verb}: {detail}")]
    Garbled {
        role: String,
        verb: String,
        detail: String,
    },
    #[error("zenoh: {0}")]
    Zenoh(String),
}

/// Liveliness of every node of a run, fed by one liveliness subscriber.
#[derive(Clone, Default)]
pub struct Liveliness {
    state: Arc<Mutex<HashMap<String, bool>>>,
}

impl Liveliness {
    /// Watch `slipstream/<run>/alive/*` on `session`. Keep the returned guard alive.
    pub fn watch(session: &Session, run: &str) -> Result<(Self, LivelinessGuard), NodeError> {
        let me = Liveliness::default();
        let state = me.state.clone();
        let sub = session
            .liveliness()
            .declare_subscriber(keys::alive_any(run))
            .history(true)
            .callback(move |sample| {
                let role = sample
                    .key_expr()
                    .as_str()
                    .rsplit('/')
                    .next()
                    .unwrap_or_default()
                    .to_string();
                let alive = sample.kind() == SampleKind::Put;
                if let Ok(mut s) = state.lock() {
                    s.insert(role, alive);
                }
            })
            .wait()
            .map_err(|e| NodeError::Zenoh(e.to_string()))?;
        Ok((
            me,
            LivelinessGuard {
                _sub: Box::new(sub),
            },
        ))
    }

    /// `Some(true)` alive, `Some(false)` seen and gone, `None` never seen.
    pub fn status(&self, role: &str) -> Option<bool> {
        self.state.lock().ok().and_then(|s| s.get(role).copied())
    }
}

/// Keeps the liveliness subscriber declared.
pub struct LivelinessGuard {
    _sub: Box<dyn std::any::Any + Send>,
}

/// A node of the run as the coordinator sees it.
pub struct RemoteNode {
    pub role: String,
    run: String,
    session: Session,
    liveliness: Liveliness,
    /// The process, when the coordinator spawned it.
    pub child: Option<Child>,
    /// The step publications (the hot path), declared at the first step.
    steps: Option<StepChannel>,
}

/// The coordinator's end of a node's step publications: requests out, replies in.
struct StepChannel {
    requests: zenoh::pubsub::Publisher<'static>,
    replies: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
}

/// How often a pending query checks the node's liveliness and process.
const POLL: Duration = Duration::from_millis(20);

/// How long a pending query polls without blocking before it sleeps. Measured with
/// `cargo bench -p coordinator --bench coupling` on an idle 2-vCPU VM: blocking at once
/// costs a vCPU wake-up per reply, several times the round trip itself.
const SPIN: Duration = Duration::from_micros(1500);

impl RemoteNode {
    pub fn new(session: Session, liveliness: Liveliness, run: &str, role: &str) -> Self {
        RemoteNode {
            role: role.into(),
            run: run.into(),
            session,
            liveliness,
            child: None,
            steps: None,
        }
    }

    /// Wait until the node's liveliness token appears, or fail naming it.
    pub fn wait_alive(&mut self, timeout: Duration) -> Result<(), NodeError> {
        let start = Instant::now();
        loop {
            if self.liveliness.status(&self.role) == Some(true) {
                return Ok(());
            }
            self.check_process("join")?;
            if start.elapsed() > timeout {
                return Err(NodeError::Timeout {
                    role: self.role.clone(),
                    verb: "join (liveliness token)".into(),
                    timeout_s: timeout.as_secs_f64(),
                });
            }
            std::thread::sleep(POLL);
        }
    }

    /// Fail if the spawned process has exited or the token has gone.
    fn check_process(&mut self, verb: &str) -> Result<(), NodeError> {
        if let Some(child) = self.child.as_mut() {
            if let Ok(Some(status)) = child.try_wait() {
                return Err(NodeError::Died {
                    role: self.role.clone(),
                    verb: verb.into(),
                    how: format!("process exited, {status}"),
                });
            }
        }
        if self.liveliness.status(&self.role) == Some(false) {
            return Err(NodeError::Died {
                role: self.role.clone(),
                verb: verb.into(),
                how: "its liveliness token disappeared".into(),
            });
        }
        Ok(())
    }

    /// Send `req` to the node's `verb` queryable and wait for the reply.
    pub fn call<Rep: Message + Default>(
        &mut self,
        verb: Verb,
        req: &impl Message,
        timeout: Duration,
    ) -> Result<Rep, NodeError> {
        let pending = self.send(verb, req, timeout)?;
        self.wait(pending)
    }

    /// Start a query without waiting (for the Jacobi scheme, several at once).
    pub fn send(
        &mut self,
        verb: Verb,
        req: &impl Message,
        timeout: Duration,
    ) -> Result<Pending, NodeError> {
        self.send_encoded(verb, req.encode_to_vec(), timeout)
    }

    /// [`Self::send`] with the request already encoded (the caller records the same bytes).
    pub fn send_encoded(
        &mut self,
        verb: Verb,
        req: Vec<u8>,
        timeout: Duration,
    ) -> Result<Pending, NodeError> {
        if verb == Verb::Step {
            let steps = self.step_channel(timeout)?;
            steps
                .requests
                .put(req)
                .wait()
                .map_err(|e| NodeError::Zenoh(e.to_string()))?;
            return Ok(Pending {
                verb,
                replies: Replies::Step,
                timeout,
                started: Instant::now(),
                spin: SPIN,
            });
        }
        let key = keys::node_verb(&self.run, &self.role, verb);
        let replies = self
            .session
            .get(&key)
            .payload(req)
            .target(QueryTarget::All)
            .consolidation(ConsolidationMode::None)
            .timeout(timeout)
            .wait()
            .map_err(|e| NodeError::Zenoh(e.to_string()))?;
        Ok(Pending {
            verb,
            replies: Replies::Query(replies),
            timeout,
            started: Instant::now(),
            spin: SPIN,
        })
    }

    /// The step publications, declared on first use: the reply subscriber before the first
    /// request, and the request publisher only once it reaches the node's subscriber (else a
    /// publication would be dropped unheard), waiting for that at most `timeout`.
    fn step_channel(&mut self, timeout: Duration) -> Result<&StepChannel, NodeError> {
        if self.steps.is_none() {
            let zerr = |e: zenoh::Error| NodeError::Zenoh(e.to_string());
            let replies = self
                .session
                .declare_subscriber(keys::step_reply(&self.run, &self.role))
                .wait()
                .map_err(zerr)?;
            let requests = self
                .session
                .declare_publisher(keys::step_request(&self.run, &self.role))
                .congestion_control(CongestionControl::Block)
                .express(true)
                .wait()
                .map_err(zerr)?;
            let start = Instant::now();
            while !requests.matching_status().wait().map_err(zerr)?.matching() {
                self.check_process("step")?;
                if start.elapsed() > timeout {
                    return Err(NodeError::Refused {
                        role: self.role.clone(),
                        verb: "step".into(),
                        message: format!(
                            "nothing subscribes to {} (is the node's step subscriber declared?)",
                            keys::step_request(&self.run, &self.role)
                        ),
                    });
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            self.steps = Some(StepChannel { requests, replies });
        }
        Ok(self.steps.as_ref().expect("declared above"))
    }

    /// Wait for a step request's reply, checking the node between `POLL` slices.
    fn wait_step<Rep: Message + Default>(
        &mut self,
        pending: Pending,
    ) -> Result<(Rep, Vec<u8>), NodeError> {
        let spin_until = Instant::now() + pending.spin;
        loop {
            let replies = &self.steps.as_ref().expect("a step was sent").replies;
            match next_reply(replies, spin_until) {
                Ok(Some(sample)) => return self.decode_keep("step", &sample.payload().to_bytes()),
                Ok(None) => {
                    self.check_process("step")?;
                    if pending.started.elapsed() >= pending.timeout {
                        return Err(NodeError::Timeout {
                            role: self.role.clone(),
                            verb: "step".into(),
                            timeout_s: pending.timeout.as_secs_f64(),
                        });
                    }
                }
                Err(e) => return Err(NodeError::Zenoh(format!("step replies: {e}"))),
            }
        }
    }

    /// A reply's payload as `Rep` with the payload's bytes, or `Garbled` naming the node and
    /// the verb.
    fn decode_keep<Rep: Message + Default>(
        &self,
        verb: &str,
        bytes: &[u8],
    ) -> Result<(Rep, Vec<u8>), NodeError> {
        Rep::decode(bytes)
            .map(|r| (r, bytes.to_vec()))
            .map_err(|e| NodeError::Garbled {
                role: self.role.clone(),
                verb: verb.into(),
                detail: e.to_string(),
            })
    }

    /// Wait for a started query's reply.
    pub fn wait<Rep: Message + Default>(&mut self, pending: Pending) -> Result<Rep, NodeError> {
        self.wait_with_bytes(pending).map(|(r, _)| r)
    }

    /// [`Self::wait`], with the reply's bytes as they arrived (what a recording should keep:
    /// re-encoding the decoded message would drop fields this build does not know).
    pub fn wait_with_bytes<Rep: Message + Default>(
        &mut self,
        pending: Pending,
    ) -> Result<(Rep, Vec<u8>), NodeError> {
        let replies = match &pending.replies {
            Replies::Step => return self.wait_step(pending),
            Replies::Query(r) => r,
        };
        let verb_name = pending.verb.as_str();
        let spin_until = Instant::now() + pending.spin;
        loop {
            match next_reply(replies, spin_until) {
                Ok(Some(reply)) => {
                    return match reply.into_result() {
                        Ok(sample) => self.decode_keep(verb_name, &sample.payload().to_bytes()),
                        // Zenoh answers a query that ran out of time with an error reply.
                        Err(_) if pending.started.elapsed() + POLL >= pending.timeout => {
                            self.check_process(verb_name)?;
                            Err(NodeError::Timeout {
                                role: self.role.clone(),
                                verb: verb_name.into(),
                                timeout_s: pending.timeout.as_secs_f64(),
                            })
                        }
                        Err(err) => Err(NodeError::Refused {
                            role: self.role.clone(),
                            verb: verb_name.into(),
                            message: String::from_utf8_lossy(&err.payload().to_bytes())
                                .into_owned(),
                        }),
                    };
                }
                Ok(None) => {
                    self.check_process(verb_name)?;
                }
                Err(_) => {
                    // The reply channel closed with no reply: zenoh's timeout, or no queryable.
                    self.check_process(verb_name)?;
                    if pending.started.elapsed() + POLL < pending.timeout {
                        return Err(NodeError::Refused {
                            role: self.role.clone(),
                            verb: verb_name.into(),
                            message: format!(
                                "nothing answers {} (is the node's queryable declared?)",
                                keys::node_verb(&self.run, &self.role, pending.verb)
                            ),
                        });
                    }
                    return Err(NodeError::Timeout {
                        role: self.role.clone(),
                        verb: verb_name.into(),
                        timeout_s: pending.timeout.as_secs_f64(),
                    });
                }
            }
        }
    }

    /// Kill the spawned process, if any (after a failure).
    pub fn kill(&mut self) {
        if let Some(child) = self.child.as_mut() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    /// Wait for a spawned process to exit by itself, then kill it.
    pub fn reap(&mut self, grace: Duration) {
        if let Some(child) = self.child.as_mut() {
            let start = Instant::now();
            while start.elapsed() < grace {
                if let Ok(Some(_)) = child.try_wait() {
                    return;
                }
                std::thread::sleep(POLL);
            }
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The next item of a reply channel: polled without blocking until `spin_until` (on virtual
/// machines an idle vCPU halts, and waking it for the reply costs more than a quick node takes
/// to answer, see `SPIN`), after that waited for at most `POLL` (`Ok(None)`: nothing yet).
fn next_reply<T>(
    replies: &zenoh::handlers::FifoChannelHandler<T>,
    spin_until: Instant,
) -> zenoh::Result<Option<T>> {
    while Instant::now() < spin_until {
        match replies.try_recv() {
            Ok(None) => std::hint::spin_loop(),
            r => return r,
        }
    }
    replies.recv_timeout(POLL)
}

/// A request in flight.
pub struct Pending {
    verb: Verb,
    replies: Replies,
    timeout: Duration,
    started: Instant,
    /// How long the wait polls before it sleeps ([`SPIN`] unless [`Pending::without_spin`]).
    spin: Duration,
}

impl Pending {
    /// Wait for this reply asleep from the start: while other nodes also work on a request of
    /// the coordinator's, a polling coordinator takes a vCPU they need. Measured with
    /// `cargo bench -p coordinator --bench coupling` (2 vCPUs, three null nodes): Jacobi 306 and
    /// 329 µs per step against 346 and 393 polling, Gauss–Seidel with aero and propeller at
    /// once 409 and 377 against 427 and 517; with one request in flight polling wins (436 and
    /// 496 against 533 and 479).
    pub fn without_spin(mut self) -> Self {
        self.spin = Duration::ZERO;
        self
    }
}

/// Where a request's reply comes from.
enum Replies {
    Query(zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>),
    /// The node's step-reply subscriber (one reply per request, in order).
    Step,
}

/// Reply status as an enum (unknown values read as ERROR).
pub fn status(code: i32) -> v1::Status {
    v1::Status::try_from(code).unwrap_or(v1::Status::Error)
}

/// The coordinator's end of a run (also a node replay's): a session listening on
/// `listen`, the coordinator's liveliness token, and the watch over the nodes'.
pub struct CoordinatorSession {
    pub session: Session,
    pub liveliness: Liveliness,
    _token: zenoh::liveliness::LivelinessToken,
    _guard: LivelinessGuard,
}

impl CoordinatorSession {
    pub fn open(run: &str, listen: &str) -> Result<Self, NodeError> {
        let session = crate::session::open(
            &crate::session::Endpoints {
                connect: vec![],
                listen: vec![listen.to_string()],
            },
            None,
        )
        .map_err(|e| NodeError::Zenoh(format!("listening on {listen}: {e:#}")))?;
        let token = session
            .liveliness()
            .declare_token(keys::alive(run, "coordinator"))
            .wait()
            .map_err(|e| NodeError::Zenoh(format!("declaring the coordinator token: {e}")))?;
        let (liveliness, guard) = Liveliness::watch(&session, run)?;
        Ok(CoordinatorSession {
            session,
            liveliness,
            _token: token,
            _guard: guard,
        })
    }

    /// A handle on the node playing `role`.
    pub fn node(&self, run: &str, role: &str) -> RemoteNode {
        RemoteNode::new(self.session.clone(), self.liveliness.clone(), run, role)
    }
}
