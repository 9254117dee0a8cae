//! What every long command sets up on the terminal: the Ctrl-C flag and a progress bar.

use crate::Failure;
use indicatif::{ProgressBar, ProgressStyle};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A flag that Ctrl-C (and SIGTERM, SIGHUP: ctrlc's `termination` feature) sets, for the
/// work to stop at its next step and say so.
pub fn interrupted_flag() -> Result<Arc<AtomicBool>, Failure> {
    let interrupted = Arc::new(AtomicBool::new(false));
    let flag = interrupted.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed))
        .map_err(|e| Failure::Runtime(format!("signal handler: {e}")))?;
    Ok(interrupted)
}

/// A bar over `len` items of a kind (`"cells"`, `"runs"`, or `""`), the current item's
/// message last; hidden when the output is a JSON document on stdout.
pub fn progress_bar(len: u64, kind: &str, hidden: bool) -> ProgressBar {
    let bar = if hidden {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(len)
    };
    let kind = if kind.is_empty() {
        String::new()
    } else {
        format!(" {kind}")
    };
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{{bar:40}} {{pos}}/{{len}}{kind} [{{elapsed}}<{{eta}}] {{msg}}"
        ))
        .expect("a valid template"),
    );
    bar
}
