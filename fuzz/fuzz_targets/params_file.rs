//! cargo fuzz target `params_file`: see `feeding_fuzz_targets::params_file`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| feeding_fuzz_targets::params_file(data));
