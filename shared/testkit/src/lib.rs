//! Test support shared by the workspace's crates.
//!
//! [`CountingAllocator`] counts every allocation and reallocation of the process, so a test can
//! show that a hot path allocates nothing. Install it in its own test binary (it is global):
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: mb2c_testkit::CountingAllocator = mb2c_testkit::CountingAllocator;
//! let before = mb2c_testkit::allocations();
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

/// The system allocator, counting allocations and reallocations.
pub struct CountingAllocator;

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations and reallocations so far in this process (meaningful only with the allocator installed).
pub fn allocations() -> usize {
    ALLOCATIONS.load(Ordering::SeqCst)
}
