//! Fuzz target: profile_line (docs/robustness.md; the body is `dipolar_fuzz::profile_line`).
#![no_main]

libfuzzer_sys::fuzz_target!(init: { dipolar_fuzz::prepare_profile_line(); }, |data: &[u8]| dipolar_fuzz::profile_line(data));
