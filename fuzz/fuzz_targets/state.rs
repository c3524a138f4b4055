//! Fuzz target: state (docs/robustness.md; the body is `dipolar_fuzz::state`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| dipolar_fuzz::state(data));
