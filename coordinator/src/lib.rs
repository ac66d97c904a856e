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

/// A step counter on the terminal (hidden when `show` is false; indicatif hides it too when
/// stderr is not a terminal): `{what} [=====>   ] step k/len (rate, eta)`.
pub fn step_bar(len: u64, what: String, show: bool) -> indicatif::ProgressBar {
    let bar = if show {
        indicatif::ProgressBar::new(len)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} {msg} [{bar:40}] step {pos}/{len} ({per_sec}, eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_message(what);
    bar
}
