#![no_main]
#[global_allocator]
static A: shoal_fuzz::alloc::Counting = shoal_fuzz::alloc::Counting;
libfuzzer_sys::fuzz_target!(|data: &[u8]| shoal_fuzz::dynamic_codec::run(data));
