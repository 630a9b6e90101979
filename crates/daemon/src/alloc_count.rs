//! A global allocator that counts, per thread, the heap allocations it makes, so that
//! the running daemon can prove (on `/stats` and in its shutdown event) that its loop
//! allocates nothing, IPC included, rather than a test claiming it for a copy of the
//! loop.
//!
//! `standstilld` installs [`CountingAllocator`] as its global allocator; it forwards
//! every call to the system allocator and adds one to a thread-local counter for each
//! allocation or reallocation. A library user that does not install it reads `None`
//! from [`thread_allocations`].
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};

thread_local! {
    // Const-initialized and without a destructor: reading or bumping it never
    // allocates, which an allocator's bookkeeping must not.
    static THREAD_ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

/// Set by the first allocation through [`CountingAllocator`].
static INSTALLED: AtomicBool = AtomicBool::new(false);

/// The system allocator, with a per-thread count of allocations.
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAllocator;

impl CountingAllocator {
    fn count() {
        // `try_with`: a thread being torn down may still free or allocate.
        let _ = THREAD_ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // A load first, so that the shared flag's cache line is only written once.
        if !INSTALLED.load(Ordering::Relaxed) {
            INSTALLED.store(true, Ordering::Relaxed);
        }
    }
}

// SAFETY: every method forwards to `System` with the caller's arguments unchanged, so
// the allocator's contract is `System`'s; the counting touches only a thread-local
// `Cell` and an atomic, neither of which allocates.
unsafe impl GlobalAlloc for CountingAllocator {
    // SAFETY: the trait's own contract; this implementation only counts and forwards.
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::count();
        // SAFETY: the caller's contract for `alloc` is passed on unchanged.
        unsafe { System.alloc(layout) }
    }

    // SAFETY: as for `alloc`.
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Self::count();
        // SAFETY: as for `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }

    // SAFETY: as for `alloc`.
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` with `layout` (every allocation here does).
        unsafe { System.dealloc(ptr, layout) }
    }

    // SAFETY: as for `alloc`.
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        Self::count();
        // SAFETY: as for `alloc` and `dealloc`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations the calling thread has made so far, or `None` when the process does
/// not count (its global allocator is not [`CountingAllocator`]).
pub fn thread_allocations() -> Option<u64> {
    let counted = THREAD_ALLOCATIONS.with(Cell::get);
    INSTALLED.load(Ordering::Relaxed).then_some(counted)
}
