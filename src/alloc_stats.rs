//! Heap accounting for the measurements that report memory (`verisph study`'s peak heap per
//! run): a counting global allocator that the `verisph` binary installs. In a program that does
//! not install it (the library's tests, a user's program), [`peak_bytes`] is `None` rather than
//! a made-up figure.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static BASE: AtomicUsize = AtomicUsize::new(0);
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
static REQUESTED: AtomicU64 = AtomicU64::new(0);
static REALLOCATIONS: AtomicU64 = AtomicU64::new(0);
static INSTALLED: AtomicBool = AtomicBool::new(false);

/// The system allocator, counting live bytes, their peak and the number of allocations.
pub struct CountingAlloc;

fn grew(by: usize) {
    let now = CURRENT.fetch_add(by, Ordering::Relaxed) + by;
    PEAK.fetch_max(now, Ordering::Relaxed);
    ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    REQUESTED.fetch_add(by as u64, Ordering::Relaxed);
    if !INSTALLED.load(Ordering::Relaxed) {
        INSTALLED.store(true, Ordering::Relaxed);
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator; the counters are only
// bookkeeping beside it.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: same contract as the caller's.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: same contract as the caller's.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) };
        CURRENT.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: same contract as the caller's.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            CURRENT.fetch_sub(layout.size(), Ordering::Relaxed);
            grew(new_size);
            REALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        p
    }
}

/// Start a new peak from the bytes live now (what earlier work left allocated, e.g. a
/// library's cached workspace, is the base that [`peak_bytes`] does not count).
pub fn reset_peak() {
    let now = CURRENT.load(Ordering::Relaxed);
    BASE.store(now, Ordering::Relaxed);
    PEAK.store(now, Ordering::Relaxed);
}

/// The peak of live heap bytes since the last [`reset_peak`], above the bytes live then;
/// `None` when the counting allocator is not installed. Bytes requested, not resident: an
/// allocation whose pages are never touched counts in full.
pub fn peak_bytes() -> Option<u64> {
    INSTALLED.load(Ordering::Relaxed).then(|| {
        PEAK.load(Ordering::Relaxed)
            .saturating_sub(BASE.load(Ordering::Relaxed)) as u64
    })
}

/// Allocations made so far, reallocations included (`None` when not installed).
pub fn allocations() -> Option<u64> {
    INSTALLED
        .load(Ordering::Relaxed)
        .then(|| ALLOCATIONS.load(Ordering::Relaxed))
}

/// Bytes requested by allocations so far, freed or not (`None` when not installed).
pub fn requested_bytes() -> Option<u64> {
    INSTALLED
        .load(Ordering::Relaxed)
        .then(|| REQUESTED.load(Ordering::Relaxed))
}

/// Of [`allocations`], the reallocations: a buffer that already existed grown (or shrunk) in
/// place or moved, e.g. a kept vector growing past its capacity (`None` when not installed).
/// The rest are fresh allocations.
pub fn reallocations() -> Option<u64> {
    INSTALLED
        .load(Ordering::Relaxed)
        .then(|| REALLOCATIONS.load(Ordering::Relaxed))
}
