//! Fuzz target: lights (docs/robustness.md; the body is `dipolar_fuzz::lights`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| dipolar_fuzz::lights(data));
