//! Test helpers shared by the washout crates' test suites (a dev-dependency only).
#![deny(missing_docs)]

pub mod alloc {
    //! A counting global allocator for allocation-free-tick tests. Counts are kept per thread,
    //! so other tests running in parallel (and helper threads) do not disturb them.
    //!
    //! ```ignore
    //! use washout_test_support::alloc::{count_allocations, CountingAlloc};
    //! #[global_allocator]
    //! static ALLOC: CountingAlloc = CountingAlloc;
    //! let ((), n) = count_allocations(|| hot_loop());
    //! assert_eq!(n, 0);
    //! ```
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    thread_local! {
        static COUNT: Cell<u64> = const { Cell::new(0) };
    }

    fn bump() {
        // `try_with`: the thread-local may be gone while a thread shuts down.
        let _ = COUNT.try_with(|c| c.set(c.get() + 1));
    }

    /// The system allocator, counting every allocation and reallocation of the calling thread.
    pub struct CountingAlloc;

    // SAFETY: every call is forwarded unchanged to the system allocator; the counter is a
    // thread-local `Cell` that never allocates.
    unsafe impl GlobalAlloc for CountingAlloc {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            bump();
            unsafe { System.alloc(layout) }
        }
        unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
            bump();
            unsafe { System.alloc_zeroed(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            unsafe { System.dealloc(ptr, layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            bump();
            unsafe { System.realloc(ptr, layout, new_size) }
        }
    }

    /// Allocations made on this thread so far (only counted with [`CountingAlloc`] installed as
    /// the global allocator).
    pub fn allocations_on_this_thread() -> u64 {
        COUNT.try_with(Cell::get).unwrap_or(0)
    }

    /// Run `f` and count the allocations it made on this thread.
    pub fn count_allocations<R>(f: impl FnOnce() -> R) -> (R, u64) {
        let before = allocations_on_this_thread();
        let r = f();
        (r, allocations_on_this_thread() - before)
    }
}
