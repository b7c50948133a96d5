//! SIGINT/SIGTERM to a flag. Mains check it in their loops and return, so the DDS
//! participant is dropped and peers see the node leave. A second signal exits at once.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Set when SIGINT or SIGTERM arrives.
#[derive(Clone, Debug, Default)]
pub struct ShutdownFlag(Arc<AtomicBool>);

impl ShutdownFlag {
    /// Installs the handlers. A second signal while the flag is set exits with status 130.
    pub fn install() -> std::io::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&flag))?;
            signal_hook::flag::register(sig, Arc::clone(&flag))?;
        }
        Ok(Self(flag))
    }

    /// A flag no signal sets (tests, and `run()` functions driven by hand).
    pub fn manual() -> Self {
        Self::default()
    }

    /// Whether shutdown was requested.
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    /// Requests shutdown.
    pub fn request(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
}

/// `poll.poll()` that treats an interrupted wait (a signal arrived, e.g. SIGINT) as a
/// wake-up with no events, so the caller's loop sees the shutdown flag.
pub fn poll_events(
    poll: &mut rustdds::mio1::Poll,
    events: &mut rustdds::mio1::Events,
    timeout: std::time::Duration,
) -> std::io::Result<()> {
    match poll.poll(events, Some(timeout)) {
        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {
            events.clear();
            Ok(())
        }
        other => other,
    }
}
