//! Fuzz target: bundle (docs/robustness.md; the body is `dipolar_fuzz::bundle`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| dipolar_fuzz::bundle(data));
