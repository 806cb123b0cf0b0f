//! A counting global allocator for the tests that check that generated code does not allocate.
//! It counts the allocations of the calling thread only, since the tests of a binary run in
//! parallel. Include it with `mod alloc_count;` in a test binary; it installs itself as that
//! binary's global allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The number of allocations this thread has made so far.
pub fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}
