//! Fuzz target: manifest (docs/robustness.md; the body is `dipolar_fuzz::manifest`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| dipolar_fuzz::manifest(data));
