//! Fuzz target: ppm_frame (docs/robustness.md; the body is `dipolar_fuzz::ppm_frame`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| dipolar_fuzz::ppm_frame(data));
