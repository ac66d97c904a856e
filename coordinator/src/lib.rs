//! The coordinator: the case file, starting nodes, the master algorithm and the
//! recording of a run, and the inspection of recordings. The `slipstream` binary
//! is a thin CLI over this library.

pub mod case;
pub mod export;
pub mod identify;
pub mod info;
pub mod launch;
pub mod master;
pub mod plots;
pub mod replay;
pub mod study;

/// The commit this binary is built from (`build.rs`): short hash, `-dirty` when its sources had
/// uncommitted changes, `unknown` outside a git checkout.
pub const COMMIT: &str = env!("SLIPSTREAM_COMMIT");
