//! Decoding never allocates much more than its input: buffers whose length fields claim
//! huge arrays are rejected before anything is reserved. Measured with a counting allocator
//! (this file holds a single test so nothing else allocates concurrently).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use common::{entries, random_value, registry, rng};
use rand::Rng;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let now = LIVE.fetch_add(layout.size(), Ordering::SeqCst) + layout.size();
        PEAK.fetch_max(now, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::SeqCst);
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Peak extra live bytes while running `f`.
fn peak_during(f: impl FnOnce()) -> usize {
    let base = LIVE.load(Ordering::SeqCst);
    PEAK.store(base, Ordering::SeqCst);
    f();
    PEAK.load(Ordering::SeqCst).saturating_sub(base)
}

#[test]
fn huge_length_claims_do_not_allocate() {
    // The counter sees allocations (so a decoder trusting a length would be caught).
    let probe = peak_during(|| {
        std::hint::black_box(Vec::<u8>::with_capacity(1 << 24));
    });
    assert!(probe >= 1 << 24, "allocator probe saw {probe} B");
    let reg = registry();
    let mut rng = rng(7);
    let all = entries();
    let mut worst = 0f64;
    for round in 0..40 {
        for e in &all {
            let v = random_value(reg.types(), e.name, &mut rng, 0);
            let mut bytes = reg.encode(e.name, &v).unwrap();
            if bytes.len() > 12 {
                // Plant a huge big-endian length somewhere in the body.
                let at = rng.gen_range(8..bytes.len() - 4);
                let huge: i32 = if round % 2 == 0 {
                    i32::MAX
                } else {
                    0x00ff_ffff
                };
                bytes[at..at + 4].copy_from_slice(&huge.to_be_bytes());
            }
            let len = bytes.len();
            let generated = peak_during(|| {
                let _ = (e.decode_encode)(&bytes);
            });
            let dynamic = peak_during(|| {
                let _ = reg.decode_as(e.name, &bytes);
            });
            // Re-encoding (in decode_encode) and JSON values cost a fixed multiple of the
            // input; zero-size rows are capped by `runtime::ZERO_SIZE_ELEMENTS`.
            let bound = 400 * len + (1 << 21);
            assert!(
                generated <= bound,
                "{}: generated decode peaked at {generated} B for {len} B",
                e.name
            );
            assert!(
                dynamic <= bound,
                "{}: dynamic decode peaked at {dynamic} B for {len} B",
                e.name
            );
            worst = worst.max(generated as f64 / len as f64);
        }
    }
    assert!(worst > 0.0, "the allocator saw the decodes");
}
