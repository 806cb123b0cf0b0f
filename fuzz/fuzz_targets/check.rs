#![no_main]
//! Fuzz target `check`: see `fuzz_harness::check` for what it covers.

libfuzzer_sys::fuzz_target!(|data: &[u8]| fuzz_harness::check(data));
