//! A counting global allocator: the targets assert that decoding never allocates more than a
//! fixed multiple of its input (a length field must not be trusted before it is checked).
//!
//! Each binary that uses [`peak_during`] declares
//! `#[global_allocator] static A: shoal_fuzz::alloc::Counting = shoal_fuzz::alloc::Counting;`.
//! Counters are per thread, so parallel tests do not disturb each other.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static CURRENT: Cell<usize> = const { Cell::new(0) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

/// Wraps [`System`], tracking live bytes and their peak on the current thread.
pub struct Counting;

fn add(n: usize) {
    // `try_with`: the thread-locals may be gone while a thread shuts down.
    let _ = CURRENT.try_with(|c| {
        let now = c.get().saturating_add(n);
        c.set(now);
        let _ = PEAK.try_with(|p| {
            if now > p.get() {
                p.set(now);
            }
        });
    });
}

fn sub(n: usize) {
    let _ = CURRENT.try_with(|c| c.set(c.get().saturating_sub(n)));
}

// SAFETY: every call is forwarded to `System` unchanged; only counters are updated.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc(layout);
        if !p.is_null() {
            add(layout.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc_zeroed(layout);
        if !p.is_null() {
            add(layout.size());
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout);
        sub(layout.size());
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = System.realloc(ptr, layout, new_size);
        if !p.is_null() {
            sub(layout.size());
            add(new_size);
        }
        p
    }
}

/// Runs `f` and returns its result with the peak of bytes allocated during it (above what
/// was live when it started). Returns 0 as the peak when [`Counting`] is not installed.
pub fn peak_during<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let base = CURRENT.with(Cell::get);
    PEAK.with(|p| p.set(base));
    let out = f();
    let peak = PEAK.with(Cell::get);
    (out, peak.saturating_sub(base))
}

/// Asserts that a peak allocation stays within `per_byte * input_len + slack`.
#[track_caller]
pub fn assert_bounded(what: &str, peak: usize, input_len: usize, per_byte: usize, slack: usize) {
    let limit = input_len.saturating_mul(per_byte).saturating_add(slack);
    assert!(
        peak <= limit,
        "{what}: allocated {peak} bytes at peak for {input_len} input bytes (limit {limit})"
    );
}
