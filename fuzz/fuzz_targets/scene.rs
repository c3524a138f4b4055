//! Fuzz target: scene (docs/robustness.md; the body is `dipolar_fuzz::scene`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| dipolar_fuzz::scene(data));
