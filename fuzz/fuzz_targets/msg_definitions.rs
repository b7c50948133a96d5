//! cargo fuzz target `msg_definitions`: see `feeding_fuzz_targets::msg_definitions`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| feeding_fuzz_targets::msg_definitions(data));
