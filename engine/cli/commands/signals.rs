//! SIGINT and SIGTERM for the commands that stop a robot cleanly on the first signal and exit
//! at once on the second (`bumble run`, `bumble landmarks capture`).

use crate::cli::exit;
use crate::term;

/// The signals as they arrive.
pub(crate) struct Signals {
    #[cfg(unix)]
    term: Option<tokio::signal::unix::Signal>,
}

impl Signals {
    /// Listens for SIGINT and, on unix, SIGTERM (a warning when SIGTERM cannot be listened
    /// for). Call it inside a tokio runtime.
    pub(crate) fn listen() -> Self {
        #[cfg(unix)]
        let term = match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(s) => Some(s),
            Err(e) => {
                tracing::warn!("cannot listen for SIGTERM: {e}");
                None
            }
        };
        Signals {
            #[cfg(unix)]
            term,
        }
    }

    /// The next signal: 2 (SIGINT, Ctrl-C) or 15 (SIGTERM); `None` when Ctrl-C cannot be
    /// listened for.
    pub(crate) async fn next(&mut self) -> Option<u8> {
        #[cfg(unix)]
        {
            let term = &mut self.term;
            tokio::select! {
                r = tokio::signal::ctrl_c() => r.ok().map(|()| 2),
                Some(()) = async {
                    match term.as_mut() {
                        Some(s) => s.recv().await,
                        None => std::future::pending().await,
                    }
                } => Some(15),
            }
        }
        #[cfg(not(unix))]
        {
            tokio::signal::ctrl_c().await.ok().map(|()| 2)
        }
    }
}

/// The exit code after signal `which`: 143 for SIGTERM, 130 for SIGINT.
pub(crate) fn exit_code(which: u8) -> u8 {
    if which == 15 {
        exit::TERMINATED
    } else {
        exit::INTERRUPTED
    }
}

/// A second signal: the process exits at once with the signal's code.
pub(crate) fn exit_now(which: u8) -> ! {
    term::err("second signal: exiting now");
    std::process::exit(i32::from(exit_code(which)))
}
