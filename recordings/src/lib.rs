//! The Slipstream recording format (MCAP): writing ([`writer`]), reading back
//! even after a crash ([`reader`]), and offline identification ([`sysid`]).
//!
//! Layout of a recording written by `slipstream run`:
//! - one channel per (role, verb, direction), topic `<role>/<verb>/request|reply`,
//!   message encoding `protobuf`, schema = the message's full name with the whole
//!   `FileDescriptorSet` as data (so Foxglove and the `mcap` CLI decode it);
//! - `log_time` = simulation time in ns; wall-clock time only in `Diagnostics`;
//! - metadata record [`RUN_METADATA`] with the case text, protocol version and each node's
//!   description; the files the case references as attachments.

pub mod disk;
pub mod flatten;
pub mod reader;
pub mod sysid;
pub mod writer;

pub use reader::{MessageStream, ReadError, Recording};
pub use writer::{Recorder, WriteError};

/// Name of the metadata record that describes the run.
pub const RUN_METADATA: &str = "slipstream.run";

/// Name of the metadata record written when a run ends (wall times, steps taken).
pub const RUN_SUMMARY_METADATA: &str = "slipstream.run.summary";

/// Name of the metadata record of the static trim before step 0 (iterations, convergence).
pub const TRIM_METADATA: &str = "slipstream.trim";
