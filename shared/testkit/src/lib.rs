//! Test support shared by the workspace's crates.
//!
//! [`building`] is a `BuildingInfo` of `zones` identical zones named like the 5-zone office's
//! (`SPACE1-1`, …), for tests and benchmarks that need a building but no simulator.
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

/// `SPACE1-1` … `SPACE<zones>-1`, the 5-zone office's zone names.
pub fn zone_names(zones: usize) -> Vec<String> {
    (1..=zones).map(|i| format!("SPACE{i}-1")).collect()
}

/// A building of `zones` identical zones (100 m², 250 m³, 10 people), the default setpoint
/// bounds, 15-minute steps, a one-day episode from 1 January 1991; `backend` names its origin.
pub fn building(backend: &str, zones: usize) -> mb2c_msgs::BuildingInfo {
    mb2c_msgs::BuildingInfo {
        stamp: mb2c_msgs::Stamp::default(),
        backend: backend.into(),
        building: "test".into(),
        weather: "test".into(),
        zones: zone_names(zones)
            .into_iter()
            .map(|name| mb2c_msgs::ZoneInfo { name, floor_area_m2: 100.0, volume_m3: 250.0, design_occupants: 10.0 })
            .collect(),
        bounds: mb2c_msgs::SetpointBounds::default(),
        step_seconds: 900,
        episode_steps: 96,
        start_year: 1991,
        start_month: 1,
        start_day: 1,
    }
}
