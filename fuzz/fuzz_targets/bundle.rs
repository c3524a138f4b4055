//! Fuzz target: bundle (docs/robustness.md).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = dipolar_face::bundle::parse(data);
});
