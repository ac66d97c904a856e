//! Zenoh key expressions of a run. Every key starts with `slipstream/<run>/`, so
//! nodes of another run can neither answer nor hear this one.

/// Root of every key of a run.
pub fn run_root(run: &str) -> String {
    format!("slipstream/{run}")
}

/// Liveliness token a node declares while it is alive.
pub fn alive(run: &str, role: &str) -> String {
    format!("slipstream/{run}/alive/{role}")
}

/// Wildcard over the liveliness tokens of a run.
pub fn alive_any(run: &str) -> String {
    format!("slipstream/{run}/alive/*")
}

/// Queryable of one verb of a node: `describe`, `configure`, `trim`, `step`, `save`, `restore`,
/// `terminate`.
pub fn node_verb(run: &str, role: &str, verb: Verb) -> String {
    format!("slipstream/{run}/node/{role}/{}", verb.as_str())
}

/// Step requests to a node, published by the coordinator. Steps, the hot path, travel as a
/// pair of publications rather than a query: a query costs a reply plus a final message and a
/// timeout task per call (benches/coupling.rs: the coupled step 1.3–1.4 times as long).
pub fn step_request(run: &str, role: &str) -> String {
    format!("slipstream/{run}/node/{role}/step/request")
}

/// A node's step replies, published by the node, one per request, in order.
pub fn step_reply(run: &str, role: &str) -> String {
    format!("slipstream/{run}/node/{role}/step/reply")
}

/// The verbs a node answers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Verb {
    Describe,
    Configure,
    Trim,
    Step,
    Save,
    Restore,
    Terminate,
}

impl Verb {
    pub const ALL: [Verb; 7] = [
        Verb::Describe,
        Verb::Configure,
        Verb::Trim,
        Verb::Step,
        Verb::Save,
        Verb::Restore,
        Verb::Terminate,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Verb::Describe => "describe",
            Verb::Configure => "configure",
            Verb::Trim => "trim",
            Verb::Step => "step",
            Verb::Save => "save",
            Verb::Restore => "restore",
            Verb::Terminate => "terminate",
        }
    }

    pub fn parse(s: &str) -> Option<Verb> {
        Verb::ALL.into_iter().find(|v| v.as_str() == s)
    }
}

/// Recording topic of a node's requests or replies for one verb:
/// `<role>/<verb>/request|reply`. Bus replay republishes it under
/// `slipstream/<replay run>/<topic>`.
pub fn topic(role: &str, verb: Verb, dir: Direction) -> String {
    format!("{role}/{}/{}", verb.as_str(), dir.as_str())
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Direction {
    Request,
    Reply,
}

impl Direction {
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Request => "request",
            Direction::Reply => "reply",
        }
    }
}
