#![no_main]
//! Fuzz target `sweep`: see `fuzz_harness::sweep` for what it covers.

libfuzzer_sys::fuzz_target!(|data: &[u8]| fuzz_harness::sweep(data));
