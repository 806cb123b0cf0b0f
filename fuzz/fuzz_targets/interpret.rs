#![no_main]
//! Fuzz target `interpret`: see `fuzz_harness::interpret` for what it covers.

libfuzzer_sys::fuzz_target!(|data: &[u8]| fuzz_harness::interpret(data));
