//! cargo fuzz target `trials_csv`: see `feeding_fuzz_targets::trials_csv`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| feeding_fuzz_targets::trials_csv(data));
