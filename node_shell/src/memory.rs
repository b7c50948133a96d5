//! The allocator policy of a long-running node (glibc's malloc, the only libc the project
//! builds for): large buffers are mapped and unmapped on their own, and freed heap memory is
//! given back to the system every 30 s.
//!
//! Why: a node handles a 1.5 MB RGB-D frame 10-30 times a second on several threads. With
//! glibc's defaults, the first free of such a buffer raises the mmap threshold to its size,
//! so later frames come from the per-thread heaps instead; those heaps keep what was freed,
//! and a node's resident memory crept up over hours (bench/SOAK.md: +8 % in spanet, +11 %
//! in arm_control over 50 plates). A fixed 256 KiB threshold keeps frames out of the heaps
//! (a frame costs an mmap and its page faults, about 0.3 ms), at most two heaps per core
//! bound the fragmentation across threads, and `malloc_trim` hands back free pages.
//!
//! This is the only `unsafe` in the workspace's own code: three calls into glibc with
//! constant arguments, which change allocator tunables and cannot break memory safety.

/// Above this, an allocation is its own mapping (bytes).
pub const MMAP_THRESHOLD: i32 = 256 * 1024;
/// How often freed heap memory is handed back.
pub const TRIM_PERIOD: std::time::Duration = std::time::Duration::from_secs(30);

#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
mod glibc {
    // From <malloc.h>.
    const M_TRIM_THRESHOLD: i32 = -1;
    const M_MMAP_THRESHOLD: i32 = -3;
    const M_ARENA_MAX: i32 = -8;

    extern "C" {
        fn mallopt(param: i32, value: i32) -> i32;
        fn malloc_trim(pad: usize) -> i32;
    }

    pub fn configure(mmap_threshold: i32, arenas: i32) -> bool {
        // SAFETY: mallopt only sets allocator tunables; any value is accepted or refused
        // (0 returned), never undefined behaviour. Setting M_MMAP_THRESHOLD also turns off
        // glibc's dynamic threshold, which is the point.
        unsafe {
            mallopt(M_MMAP_THRESHOLD, mmap_threshold) == 1
                && mallopt(M_TRIM_THRESHOLD, 2 * mmap_threshold) == 1
                && mallopt(M_ARENA_MAX, arenas) == 1
        }
    }

    pub fn trim() {
        // SAFETY: malloc_trim walks the allocator's own free lists under its locks.
        unsafe {
            malloc_trim(0);
        }
    }
}

/// Sets the policy (call once, early in `main`). Returns whether glibc took it.
pub fn configure() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        glibc::configure(MMAP_THRESHOLD, (2 * cores).min(16) as i32)
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

/// Hands freed heap pages back to the system (cheap: call it every [`TRIM_PERIOD`]).
pub fn trim() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    glibc::trim();
}

/// [`configure`], then a thread `malloc-trim` that calls [`trim`] every [`TRIM_PERIOD`]
/// for the life of the process. Returns whether glibc took the policy.
pub fn start() -> bool {
    let configured = configure();
    if configured {
        let spawned = std::thread::Builder::new()
            .name("malloc-trim".into())
            .spawn(|| loop {
                std::thread::sleep(TRIM_PERIOD);
                trim();
            });
        if let Err(e) = spawned {
            log::warn!(target: "feeding", "cannot start the malloc-trim thread: {e}");
        }
    }
    configured
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rss_kb() -> u64 {
        std::fs::read_to_string("/proc/self/status")
            .ok()
            .and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("VmRSS:"))
                    .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
            })
            .unwrap_or(0)
    }

    #[test]
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn frames_freed_on_other_threads_do_not_stay_resident() {
        assert!(configure(), "glibc refused the tunables");
        // Frames of 1.5 MB made on one thread and dropped on another, as a subscription
        // hands them to the node's loop: with the policy, freeing them gives the memory back.
        let before = rss_kb();
        for _ in 0..20 {
            let frames: Vec<Vec<u8>> = (0..16).map(|k| vec![k as u8; 1_536_000]).collect();
            std::thread::Builder::new()
                .name("drop".into())
                .spawn(move || drop(frames))
                .map(|h| h.join())
                .ok();
        }
        trim();
        let after = rss_kb();
        assert!(
            after < before + 8 * 1024,
            "RSS grew from {before} kB to {after} kB after the frames were freed"
        );
    }
}
