#![no_main]
//! Fuzz target `parse`: see `fuzz_harness::parse` for what it covers.

libfuzzer_sys::fuzz_target!(|data: &[u8]| fuzz_harness::parse(data));
