//! cargo fuzz target `mcap_bag`: see `feeding_fuzz_targets::mcap_bag`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| feeding_fuzz_targets::mcap_bag(data));
