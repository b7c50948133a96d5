//! The allocator policy of a long-running node (glibc's malloc, the only libc the project
//! builds for): at most two heaps per core, and freed heap memory handed back to the system
//! every 30 s.
//!
//! Why: a node handles a 1.5 MB RGB-D frame 10-30 times a second on several threads. With
//! glibc's defaults, the first free of such a buffer raises the mmap threshold to its size,
//! so later frames come from the per-thread heaps; a frame made on one thread and freed on
//! another leaves free pages in a heap that glibc keeps resident, and every new thread may
//! get a heap of its own (up to eight per core). Bounding the heaps bounds that
//! fragmentation, and `malloc_trim` (which also returns free pages inside a heap, not only
//! at its top) gives them back.
//!
//! What was tried and dropped: a fixed 256 KiB mmap threshold (every frame its own
//! mapping). It kept resident memory 10-20 % lower but did not change its growth over a
//! soak, and the page faults of mapping every frame afresh doubled the perception graph's
//! latency on 2 cores (frame -> scored items p50 55 -> 110 ms, `bench/perception.py
//! --graph-only`). glibc's dynamic threshold is therefore left alone: setting
//! M_MMAP_THRESHOLD, M_TRIM_THRESHOLD, M_TOP_PAD or M_MMAP_MAX would turn it off.
//!
//! This is the only `unsafe` in the workspace's own code: two calls into glibc with
//! constant arguments, which change an allocator tunable and trim free pages, and cannot
//! break memory safety.

/// How often freed heap memory is handed back.
pub const TRIM_PERIOD: std::time::Duration = std::time::Duration::from_secs(30);

#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
mod glibc {
    // From <malloc.h>.
    const M_ARENA_MAX: i32 = -8;

    extern "C" {
        fn mallopt(param: i32, value: i32) -> i32;
        fn malloc_trim(pad: usize) -> i32;
    }

    pub fn configure(arenas: i32) -> bool {
        // SAFETY: mallopt only sets an allocator tunable; any value is accepted or refused
        // (0 returned), never undefined behaviour. M_ARENA_MAX leaves the dynamic mmap
        // threshold on.
        unsafe { mallopt(M_ARENA_MAX, arenas) == 1 }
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
        glibc::configure((2 * cores).min(16) as i32)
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
    #[test]
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn glibc_takes_the_policy() {
        // Frames made and freed on ever new threads stay flat with glibc's defaults as well
        // (tried: 40 rounds of 16 frames of 1.5 MB, with and without the policy), so there is
        // no resident-memory test here that could tell the two apart; the soak (bench/soak.py)
        // is where the policy is judged.
        assert!(super::configure(), "glibc refused M_ARENA_MAX");
        super::trim();
    }
}
