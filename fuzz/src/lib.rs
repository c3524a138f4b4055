//! The fuzz targets' bodies (docs/robustness.md): each takes untrusted bytes the way its
//! reader does. The libFuzzer binaries in `fuzz_targets/` (feature `libfuzzer`, built by
//! `cargo xtask fuzz`) only call these; without the feature this is an ordinary
//! workspace crate, so `cargo clippy` and `cargo test` check the bodies against the APIs
//! they fuzz with every build, and the tests below run each on a few inputs.

/// A face bundle's bytes, as the viewer parses them.
pub fn bundle(data: &[u8]) {
    let _ = dipolar_face::bundle::parse(data);
}

/// A share link's state, as the viewer parses it.
pub fn state(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = dipolar_web::state::State::parse(text);
    }
}

/// A scene file's text, as `dipolar scene` and `simulate` parse it.
pub fn scene(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = dipolar::fuzz::scene(text);
    }
}

/// A light rig's text, as `dipolar render --lights` parses it.
pub fn lights(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = dipolar::fuzz::lights(text);
    }
}

/// A capture manifest's bytes, as `dipolar check` validates them.
pub fn manifest(data: &[u8]) {
    let _ = dipolar::fuzz::manifest(data);
}

/// A capture frame in binary PPM (`pnm16`), as the fit decodes it.
pub fn ppm_frame(data: &[u8]) {
    let _ = dipolar::fuzz::ppm_frame(data);
}

/// Builds what [`profile_line`] needs once (its tables), before the first input.
pub fn prepare_profile_line() {
    dipolar::fuzz::prepare_profile_line();
}

/// One line of `dipolar fit-profiles` input.
pub fn profile_line(data: &[u8]) {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = dipolar::fuzz::profile_line(text);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_body_takes_empty_hostile_and_plausible_input() {
        let inputs: [&[u8]; 6] = [
            b"",
            b"\xff\xfe\x00garbage",
            b"glTF\x02\x00\x00\x00",
            b"{\"format\":\"dipolar-view/2\"}",
            b"[camera]\n",
            b"P6\n2 1\n255\n\x01\x02\x03\x04\x05\x06",
        ];
        prepare_profile_line();
        for input in inputs {
            bundle(input);
            state(input);
            scene(input);
            lights(input);
            manifest(input);
            profile_line(input);
            ppm_frame(input);
        }
    }
}
