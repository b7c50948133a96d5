//! The allocator policy of a long-running node (glibc's malloc, the only libc the project
//! builds for): one heap for the whole process (unless `MALLOC_ARENA_MAX` says otherwise),
//! and freed heap memory handed back to the system every 30 s.
//!
//! Why: a node handles a 1.5 MB RGB-D frame 10-30 times a second on several threads. With
//! glibc's defaults, the first free of such a buffer raises the mmap threshold to its size,
//! so later frames come from the heaps; a buffer made on one thread (RustDDS's receiver)
//! and freed on another leaves free pages in a heap that glibc keeps resident, and every
//! new thread may get a heap of its own (up to eight per core). With one heap, every free
//! block is there for the next allocation of any thread, and `malloc_trim` (which also
//! returns free pages inside a heap, not only at its top) gives back the rest.
//!
//! Measured (bench/SOAK.md, 50 plates each way, medians of plates 2-6 against the last
//! five): with one heap the nodes start lower (detection 83 against 86 MB, arm_control
//! 16.7 against 17.8; spanet 89 against 97 with its old batching, in a 15-plate run), and
//! the graph's latency is no
//! worse (frame -> scored p50 29-31 ms against 32-47 ms with two heaps per core, three
//! runs each, `bench/perception.py --graph-only`). Growth over the soak is about the same
//! either way: arm_control +8.7 % (two heaps per core: +9.9 %), debug_image +2.7 % (+1.2 %),
//! the others under 2 %. The nodes' threads mostly wait on sockets, so the one heap's lock
//! is not contended.
//!
//! What was tried and dropped: a fixed 256 KiB mmap threshold (every frame its own
//! mapping). It kept resident memory 10-20 % lower but did not change its growth over a
//! soak, and the page faults of mapping every frame afresh doubled the perception graph's
//! latency on 2 cores (frame -> scored items p50 55 -> 110 ms, `bench/perception.py
//! --graph-only`). glibc's dynamic threshold is therefore left alone: setting
//! M_MMAP_THRESHOLD, M_TRIM_THRESHOLD, M_TOP_PAD or M_MMAP_MAX would turn it off.
//! Tried again in arm control alone (no frames there), at 128 KiB, so that RustDDS's
//! 256 KiB receive buffers would be mappings and leave no holes in the heap: over 50
//! plates its memory freed but kept grew as before (0.40 -> 1.60 MB, against 0.65 -> 1.69
//! without), and the receive buffers still referenced, now visible as mappings, grew
//! 1.16 -> 2.22 MB; RSS +6.2 % on the medians. No gain, so dropped too.
//! Also tried, without a code change: mimalloc 2.0.9 (Debian's `libmimalloc2.0`)
//! preloaded into every node for 25 plates (the first 20 beside a CI rehearsal). Every
//! node started 5-15 MB higher (arm_control 20.0 against 15.8 MB), and arm_control grew
//! about as much as with glibc by plate 21 (+0.7 against +0.65 MB), though its peaks also
//! came back down (+1.3 % on the medians at plate 25; glibc +4.1 % at plate 24). Not a
//! clear gain for the memory it costs, so not adopted.
//! The growth was not the allocator's: every reader that matched one of arm control's
//! long-running volatile writers got a set of every sequence number the writer had written
//! (RustDDS's pending GAP, `third_party/rustdds/FEEDING_PATCH.md`), so the heap's peak rose
//! with the node's uptime. With that set a range, arm_control grew +1.3 % on the medians
//! over 50 plates (bench/SOAK.md, 2026-12-21).
//!
//! This is the only `unsafe` in the workspace's own code: two calls into glibc with
//! constant arguments, which change an allocator tunable and trim free pages, and cannot
//! break memory safety.

/// The number of heaps (glibc arenas) a node uses, unless `MALLOC_ARENA_MAX` is set.
pub const ARENAS: i32 = 1;
/// How often freed heap memory is handed back.
pub const TRIM_PERIOD: std::time::Duration = std::time::Duration::from_secs(30);
/// Every this many trims, the heap's figures are logged ([`HeapStats`]), so a soak can
/// tell memory in use (a leak) from memory freed but kept (fragmentation).
pub const STATS_EVERY: u32 = 10;

/// The allocator's own account of the heap (glibc's `mallinfo2`, over every heap).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HeapStats {
    /// Bytes handed out and not yet freed, heaps and mappings together.
    pub in_use: usize,
    /// Bytes freed but kept by the heaps (what `malloc_trim` can give back, or the
    /// fragments it cannot).
    pub free: usize,
    /// Bytes in allocations that are their own mapping (part of `in_use`).
    pub mapped: usize,
}

impl std::fmt::Display for HeapStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mb = |b: usize| b as f64 / 1e6;
        write!(
            f,
            "heap: in use {:.2} MB (of which mapped {:.2} MB), freed but kept {:.2} MB",
            mb(self.in_use),
            mb(self.mapped),
            mb(self.free)
        )
    }
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
mod glibc {
    // From <malloc.h>.
    const M_ARENA_MAX: i32 = -8;

    /// `struct mallinfo2` of <malloc.h> (glibc 2.33 and later).
    #[repr(C)]
    #[allow(dead_code)] // read by glibc's layout, only three fields used here
    struct MallInfo2 {
        arena: usize,
        ordblks: usize,
        smblks: usize,
        hblks: usize,
        hblkhd: usize,
        usmblks: usize,
        fsmblks: usize,
        uordblks: usize,
        fordblks: usize,
        keepcost: usize,
    }

    extern "C" {
        fn mallopt(param: i32, value: i32) -> i32;
        fn malloc_trim(pad: usize) -> i32;
        fn mallinfo2() -> MallInfo2;
    }

    pub fn stats() -> super::HeapStats {
        // SAFETY: mallinfo2 returns a struct by value, summed over the arenas under their
        // locks; the layout above is glibc's.
        let m = unsafe { mallinfo2() };
        super::HeapStats {
            in_use: m.uordblks + m.hblkhd,
            free: m.fordblks,
            mapped: m.hblkhd,
        }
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

/// Whether the environment sets the heap count (`MALLOC_ARENA_MAX`, glibc's own variable,
/// which glibc has applied): an operator's explicit choice wins over the policy's.
fn arenas_set_by_env() -> bool {
    std::env::var_os("MALLOC_ARENA_MAX").is_some()
}

/// Sets the policy (call once, early in `main`). Returns whether glibc took it (or the
/// environment set the heap count itself, `MALLOC_ARENA_MAX`, which glibc has applied).
pub fn configure() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        if arenas_set_by_env() {
            return true;
        }
        glibc::configure(ARENAS)
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

/// The heap's figures now (`None` where the allocator is not glibc's).
pub fn heap_stats() -> Option<HeapStats> {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        Some(glibc::stats())
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        None
    }
}

/// Hands freed heap pages back to the system (cheap: call it every [`TRIM_PERIOD`]).
pub fn trim() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    glibc::trim();
}

/// [`configure`], then a thread `malloc-trim` that calls [`trim`] every [`TRIM_PERIOD`]
/// for the life of the process and logs [`HeapStats`] every [`STATS_EVERY`] trims.
/// Returns whether glibc took the policy.
pub fn start() -> bool {
    let configured = configure();
    if configured {
        let spawned = std::thread::Builder::new()
            .name("malloc-trim".into())
            .spawn(|| {
                for n in 1u32.. {
                    std::thread::sleep(TRIM_PERIOD);
                    trim();
                    if n % STATS_EVERY == 0 {
                        if let Some(s) = heap_stats() {
                            log::info!(target: "feeding", "{s}");
                        }
                    }
                }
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

    #[test]
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn the_heap_figures_follow_what_is_allocated_and_freed() {
        let before = super::heap_stats().expect("glibc");
        // 200 blocks of 100 kB (20 MB): below the mmap threshold, so they come from a
        // heap; the margins leave room for other tests allocating meanwhile.
        let blocks: Vec<Vec<u8>> = (0..200).map(|k| vec![k as u8; 100_000]).collect();
        let held = super::heap_stats().expect("glibc");
        assert!(
            held.in_use >= before.in_use + 15_000_000,
            "20 MB allocated, in use {} -> {}",
            before.in_use,
            held.in_use
        );
        drop(blocks);
        let after = super::heap_stats().expect("glibc");
        assert!(
            after.in_use + 15_000_000 <= held.in_use,
            "20 MB freed, in use {} -> {}",
            held.in_use,
            after.in_use
        );
        assert!(held.to_string().starts_with("heap: in use "));
    }
}
