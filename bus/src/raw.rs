//! The only place that calls liblcm: thin wrappers over the C functions, each one unsafe block.
//!
//! A `RawLcm` is a non-null `lcm_t*` that this crate destroys exactly once
//! ([`crate::lcm::Shared::shutdown`]) after every other use has stopped.

use std::ffi::{c_void, CString};
use std::os::raw::{c_char, c_int};
use std::ptr::NonNull;

use crate::channel::CChannel;
use crate::ffi;

/// The C signature liblcm calls for each delivered message.
pub(crate) type Handler = unsafe extern "C" fn(
    rbuf: *const ffi::lcm_recv_buf_t,
    channel: *const c_char,
    user: *mut c_void,
);

#[derive(Debug)]
pub(crate) struct RawLcm(NonNull<ffi::lcm_t>);

// SAFETY: every liblcm entry point we call locks the instance's internal mutexes (checked in
// lcm.c of 1.3.1: `mutex` guards subscriptions, `handle_mutex` serialises lcm_handle, the
// providers lock their queues), so the pointer may be used from any thread. Destruction is
// serialised by `Shared`.
unsafe impl Send for RawLcm {}
// SAFETY: as above; shared references only call internally synchronised functions.
unsafe impl Sync for RawLcm {}

#[derive(Debug, Clone, Copy)]
pub(crate) struct RawSub(pub(crate) NonNull<ffi::lcm_subscription_t>);

// SAFETY: a subscription pointer is only passed back to liblcm under `Shared`'s state lock.
unsafe impl Send for RawSub {}
// SAFETY: as above.
unsafe impl Sync for RawSub {}

impl RawLcm {
    /// `lcm_create`; `None` if liblcm returned NULL.
    pub(crate) fn create(url: &CString) -> Option<Self> {
        // SAFETY: `url` is a valid NUL-terminated string that outlives the call.
        let p = unsafe { ffi::lcm_create(url.as_ptr()) };
        NonNull::new(p).map(RawLcm)
    }

    pub(crate) fn publish(&self, channel: &CChannel, data: &[u8]) -> c_int {
        let Ok(len) = u32::try_from(data.len()) else {
            return -1;
        };
        // SAFETY: the instance is alive (see type docs), `channel` is NUL-terminated and `data`
        // is valid for `len` bytes; liblcm copies both before returning.
        unsafe { ffi::lcm_publish(self.0.as_ptr(), channel.as_ptr(), data.as_ptr().cast(), len) }
    }

    /// `lcm_subscribe`; `user` must stay valid until after `unsubscribe` and until no
    /// `handle_timeout` call that started before it is still running.
    pub(crate) fn subscribe(
        &self,
        regex: &CString,
        handler: Handler,
        user: *mut c_void,
    ) -> Option<RawSub> {
        // SAFETY: the instance is alive; the regex string is copied by liblcm; `user` validity
        // is the caller's obligation (documented above).
        let p = unsafe { ffi::lcm_subscribe(self.0.as_ptr(), regex.as_ptr(), Some(handler), user) };
        NonNull::new(p).map(RawSub)
    }

    /// `lcm_subscription_set_queue_capacity` (`<= 0` = unlimited).
    pub(crate) fn set_queue_capacity(&self, sub: RawSub, capacity: c_int) {
        // SAFETY: `sub` was returned by `subscribe` on this instance and not yet unsubscribed.
        unsafe {
            ffi::lcm_subscription_set_queue_capacity(sub.0.as_ptr(), capacity);
        }
    }

    pub(crate) fn unsubscribe(&self, sub: RawSub) {
        // SAFETY: `sub` belongs to this live instance and is unsubscribed exactly once (the
        // record holding it is removed from the registry first).
        unsafe {
            ffi::lcm_unsubscribe(self.0.as_ptr(), sub.0.as_ptr());
        }
    }

    /// `lcm_handle_timeout`: > 0 handled, 0 timed out, < 0 error.
    pub(crate) fn handle_timeout(&self, timeout_ms: c_int) -> c_int {
        // SAFETY: the instance is alive; our handlers never call back into lcm_handle, which
        // liblcm forbids.
        unsafe { ffi::lcm_handle_timeout(self.0.as_ptr(), timeout_ms) }
    }

    /// `lcm_destroy`. The caller guarantees no other use can happen afterwards.
    pub(crate) unsafe fn destroy(&self) {
        // SAFETY: guaranteed by the caller: last use of the pointer.
        unsafe { ffi::lcm_destroy(self.0.as_ptr()) }
    }
}
