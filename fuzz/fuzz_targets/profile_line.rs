//! Fuzz target: profile_line (docs/robustness.md).
#![no_main]

libfuzzer_sys::fuzz_target!(init: { dipolar::fuzz::prepare_profile_line(); }, |data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = dipolar::fuzz::profile_line(text);
    }
});
