//! Fuzz target: profile_line (docs/robustness.md).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = dipolar::fuzz::profile_line(text);
    }
});
