//! Logging for nodes: `log` records go to stderr in ROS 2's console format and, once the
//! node exists, to `/rosout` (through a bounded queue and a named thread, so a slow
//! network never blocks the caller). [`RateLimiter`] keeps a repeated error to one line
//! per period, with the count of what it held back. Libraries' lines (RustDDS) are held to
//! one per second per source the same way: a peer that floods malformed samples cannot
//! flood the log.

use std::collections::HashMap;
use std::io::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use crossbeam_channel::{bounded, Sender, TrySendError};
use ros2_client::dds::{NodeLoggingHandle, RosoutRaw};

struct Record {
    level: log::Level,
    msg: String,
    file: String,
    line: u32,
}

struct ShellLogger {
    name: Mutex<String>,
    rosout: OnceLock<Sender<Record>>,
    dropped: AtomicU64,
    /// Library target -> (last line written, lines held back since).
    libraries: Mutex<HashMap<String, (Instant, u64)>>,
}

/// How often a library's source may write a line.
const LIBRARY_PERIOD: Duration = Duration::from_secs(1);

static LOGGER: OnceLock<ShellLogger> = OnceLock::new();

impl log::Log for ShellLogger {
    fn enabled(&self, metadata: &log::Metadata) -> bool {
        metadata.level() <= log::max_level()
    }

    fn log(&self, record: &log::Record) {
        if !self.enabled(record.metadata()) {
            return;
        }
        // Libraries (RustDDS) warn about routine events (socket sizes, message sizes);
        // their lines show at error, or at everything with `--log-level debug`.
        let ours = record.target().starts_with("feeding");
        if !ours && record.level() > log::Level::Error && log::max_level() < log::LevelFilter::Debug
        {
            return;
        }
        let mut held = 0;
        if !ours {
            let Ok(mut libs) = self.libraries.lock() else {
                return;
            };
            let t = Instant::now();
            match libs.get_mut(record.target()) {
                Some((last, n)) if t.duration_since(*last) < LIBRARY_PERIOD => {
                    *n += 1;
                    return;
                }
                Some((last, n)) => {
                    held = *n;
                    *last = t;
                    *n = 0;
                }
                None => {
                    if libs.len() < 1000 {
                        libs.insert(record.target().to_owned(), (t, 0));
                    }
                }
            }
        }
        let now = feeding_msgs::builtin_interfaces::Time::now();
        let name = self.name.lock().map(|n| n.clone()).unwrap_or_default();
        let level = match record.level() {
            log::Level::Error => "ERROR",
            log::Level::Warn => "WARN",
            log::Level::Info => "INFO",
            log::Level::Debug | log::Level::Trace => "DEBUG",
        };
        let mut msg = record.args().to_string();
        if held > 0 {
            msg.push_str(&format!(
                " ({held} more from {} since the last report)",
                record.target()
            ));
        }
        // stderr is the log of last resort: if it fails there is nowhere to report it.
        let _ = writeln!(
            std::io::stderr().lock(),
            "[{level}] [{}.{:09}] [{name}]: {msg}",
            now.sec,
            now.nanosec
        );
        if let Some(tx) = self.rosout.get() {
            let rec = Record {
                level: record.level(),
                msg,
                file: record.file().unwrap_or("").to_owned(),
                line: record.line().unwrap_or(0),
            };
            if let Err(TrySendError::Full(_)) = tx.try_send(rec) {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    fn flush(&self) {}
}

/// Installs the logger (once per process) with the node's name and level.
pub fn init(node_name: &str, level: log::LevelFilter) {
    let logger = LOGGER.get_or_init(|| ShellLogger {
        name: Mutex::new(node_name.to_owned()),
        rosout: OnceLock::new(),
        dropped: AtomicU64::new(0),
        libraries: Mutex::new(HashMap::new()),
    });
    if let Ok(mut n) = logger.name.lock() {
        *n = node_name.to_owned();
    }
    // Fails only when another logger is installed already, which keeps that one.
    let _ = log::set_logger(logger);
    log::set_max_level(level);
}

/// Starts forwarding log records to `/rosout` through the node's logging handle.
pub fn attach_rosout(handle: NodeLoggingHandle, node_name: String) {
    let Some(logger) = LOGGER.get() else { return };
    let (tx, rx) = bounded::<Record>(256);
    if logger.rosout.set(tx).is_err() {
        return;
    }
    let spawned = std::thread::Builder::new()
        .name("rosout".into())
        .spawn(move || {
            for r in rx {
                let stamp = ros2_client::builtin_interfaces::Time::now();
                let level = match r.level {
                    log::Level::Error => ros2_client::log::LogLevel::Error,
                    log::Level::Warn => ros2_client::log::LogLevel::Warn,
                    log::Level::Info => ros2_client::log::LogLevel::Info,
                    _ => ros2_client::log::LogLevel::Debug,
                };
                handle.rosout_raw(stamp, level, &node_name, &r.msg, &r.file, "", r.line);
            }
        });
    if let Err(e) = spawned {
        log::error!(target: "feeding", "cannot start the rosout thread: {e}");
    }
}

/// How many log lines could not be queued for `/rosout` (they still went to stderr).
pub fn rosout_dropped() -> u64 {
    LOGGER
        .get()
        .map_or(0, |l| l.dropped.load(Ordering::Relaxed))
}

/// Lets one message per key through per period; counts the rest.
#[derive(Debug)]
pub struct RateLimiter {
    period: Duration,
    last: HashMap<String, (Instant, u64)>,
}

impl RateLimiter {
    /// One message per key per `period`.
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            last: HashMap::new(),
        }
    }

    /// Logs `msg` as a warning unless a message for `key` was logged within the period;
    /// the next one that gets through says how many were held back meanwhile.
    pub fn warn(&mut self, key: &str, msg: std::fmt::Arguments<'_>) {
        if let Some(held) = self.allow(key, Instant::now()) {
            if held > 0 {
                log::warn!(target: "feeding", "{msg} ({held} more like it since the last report)");
            } else {
                log::warn!(target: "feeding", "{msg}");
            }
        }
    }

    /// `Some(n)` when a message for `key` may be logged now (`n` were held back since the
    /// last one); `None` when it should be held back.
    pub fn allow(&mut self, key: &str, now: Instant) -> Option<u64> {
        match self.last.get_mut(key) {
            Some((t, held)) if now.duration_since(*t) < self.period => {
                *held += 1;
                None
            }
            Some((t, held)) => {
                let n = *held;
                *t = now;
                *held = 0;
                Some(n)
            }
            None => {
                self.last.insert(key.to_owned(), (now, 0));
                Some(0)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_limiter_counts_what_it_holds_back() {
        let mut r = RateLimiter::new(Duration::from_secs(1));
        let t0 = Instant::now();
        assert_eq!(r.allow("a", t0), Some(0));
        assert_eq!(r.allow("a", t0 + Duration::from_millis(10)), None);
        assert_eq!(r.allow("a", t0 + Duration::from_millis(20)), None);
        assert_eq!(r.allow("b", t0 + Duration::from_millis(20)), Some(0));
        assert_eq!(r.allow("a", t0 + Duration::from_millis(1001)), Some(2));
    }
}
