#![no_main]
//! Fuzz target `scenario`: see `fuzz_harness::scenario` for what it covers.

libfuzzer_sys::fuzz_target!(|data: &[u8]| fuzz_harness::scenario(data));
