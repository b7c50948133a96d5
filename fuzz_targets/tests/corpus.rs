//! Replays the committed fuzz corpus (`fuzz/corpus/<target>/`) and every crash found
//! (`fuzz/regressions/<target>/`) through the fuzz targets: each must return normally,
//! and without one allocation larger than [`ALLOCATION_LIMIT`] (libFuzzer's
//! `-malloc_limit_mb` in CI, where a reserved-but-untouched gigabyte would go unnoticed).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
// The allocation-size check needs a global allocator, which is an unsafe trait.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// No single allocation may be larger while an input of at most 64 KB is replayed (the
/// `-malloc_limit_mb=512` of the fuzz runs; see fuzz/README.md for the one known
/// allocation below it that a length in a bag can still cause).
const ALLOCATION_LIMIT: usize = 512 << 20;

/// The system allocator, remembering the largest single request.
struct Largest;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Largest {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Largest = Largest;

fn files(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out: Vec<PathBuf> = entries
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    out.sort();
    out
}

/// One replay at a time, so a large allocation is blamed on the right input.
static REPLAY: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn replay(kind: &str) -> usize {
    let _one_at_a_time = REPLAY.lock().unwrap_or_else(|e| e.into_inner());
    LARGEST.store(0, Ordering::Relaxed);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz")
        .join(kind);
    let mut total = 0;
    for (name, target) in feeding_fuzz_targets::TARGETS {
        for path in files(&root.join(name)) {
            let bytes = fs::read(&path).unwrap();
            assert!(
                bytes.len() <= 64 * 1024,
                "{} is over 64 KB: minimise the corpus",
                path.display()
            );
            let run = std::panic::catch_unwind(|| target(&bytes));
            assert!(run.is_ok(), "{name} panicked on {}", path.display());
            let largest = LARGEST.swap(0, Ordering::Relaxed);
            assert!(
                largest <= ALLOCATION_LIMIT,
                "{name}: an allocation of {largest} bytes replaying {} (or an input before it)",
                path.display()
            );
            total += 1;
        }
    }
    total
}

#[test]
fn corpus_inputs_return_normally() {
    let n = replay("corpus");
    // Every target has a committed corpus.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus");
    for (name, _) in feeding_fuzz_targets::TARGETS {
        assert!(
            !files(&root.join(name)).is_empty(),
            "no corpus for fuzz target {name}"
        );
    }
    assert!(n > 0);
}

#[test]
fn regression_inputs_return_normally() {
    replay("regressions");
}

#[test]
fn every_target_has_a_cargo_fuzz_binary() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fuzz/fuzz_targets");
    for (name, _) in feeding_fuzz_targets::TARGETS {
        let src = fs::read_to_string(dir.join(format!("{name}.rs"))).unwrap();
        assert!(src.contains(&format!("feeding_fuzz_targets::{name}(")));
    }
}
