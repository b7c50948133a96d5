//! cargo fuzz target `ros_args`: see `feeding_fuzz_targets::ros_args`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| feeding_fuzz_targets::ros_args(data));
