//! cargo fuzz target `cdr_messages`: see `feeding_fuzz_targets::cdr_messages`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| feeding_fuzz_targets::cdr_messages(data));
