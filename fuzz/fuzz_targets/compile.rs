#![no_main]
//! Fuzz target `compile`: see `fuzz_harness::compile` for what it covers.

libfuzzer_sys::fuzz_target!(|data: &[u8]| fuzz_harness::compile(data));
