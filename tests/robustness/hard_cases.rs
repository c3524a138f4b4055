//! Numerics under load: one capture holding every hard case at once.

use super::*;

/// The channels of an EXR file, by name.
fn read_exr(path: &Path) -> (usize, usize, Vec<(String, Vec<f32>)>) {
    use exr::prelude::*;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .unwrap();
    let size = image.layer_data.size;
    let channels = image
        .layer_data
        .channel_data
        .list
        .into_iter()
        .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect()))
        .collect();
    (size.0, size.1, channels)
}

fn write_exr(w: usize, h: usize, channels: Vec<(String, Vec<f32>)>) -> Vec<u8> {
    use exr::prelude::*;
    let list: Vec<AnyChannel<FlatSamples>> =
        channels.into_iter().map(|(n, v)| AnyChannel::new(n.as_str(), FlatSamples::F32(v))).collect();
    let image = Image::from_channels((w, h), AnyChannels::sort(list.into()));
    let mut out = std::io::Cursor::new(Vec::new());
    image.write().to_buffered(&mut out).unwrap();
    out.into_inner()
}

#[test]
fn a_fit_over_every_hard_case_at_once_flags_pixels_and_writes_no_nan() {
    let root = scratch("hard");
    let capture = simulate(&root, "subsurface = true");
    let mut m = json(&capture.join("capture.json"));
    // Bands of columns, in every frame: zero, full scale, flat (no modulation), huge,
    // tiny, negative, extremes; NaN and infinities in one frame; the rest of the face as
    // simulated.
    let band = |column: usize, row: usize, v: f32, frame: usize| -> f32 {
        match column {
            0..=15 => 0.0,
            16..=31 => 1.0,
            32..=47 => 0.3,
            48..=55 => 1e30,
            56..=63 => 1e-30,
            64..=71 => -0.2,
            72..=79 => {
                if (row + frame).is_multiple_of(2) {
                    f32::MAX
                } else {
                    f32::MIN_POSITIVE
                }
            }
            // Non-finite readings, in one frame only (the others as simulated).
            80..=87 if frame == 9 => [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][row % 3],
            _ => v,
        }
    };
    let frames: Vec<serde_json::Value> = m["frames"]
        .as_array()
        .unwrap()
        .iter()
        .chain(m["standard_frames"].as_array().unwrap())
        .cloned()
        .collect();
    let mut sums = std::collections::BTreeMap::new();
    for (k, f) in frames.iter().enumerate() {
        let file = f["file"].as_str().unwrap();
        let path = capture.join(file);
        let (w, h, channels) = read_exr(&path);
        let channels = channels
            .into_iter()
            .map(|(name, v)| {
                let v = v.iter().enumerate().map(|(i, &x)| band(i % w, i / w, x, k)).collect();
                (name, v)
            })
            .collect();
        let bytes = write_exr(w, h, channels);
        std::fs::write(&path, &bytes).unwrap();
        sums.insert(file.to_string(), sha256(&bytes));
    }
    for list in ["frames", "standard_frames"] {
        for f in m[list].as_array_mut().unwrap() {
            f["sha256"] = sums[f["file"].as_str().unwrap()].clone().into();
        }
    }
    write_json(&capture.join("capture.json"), &m);
    let face = root.join("face");
    let run = bounded(&["fit", s(&capture), "--out", s(&face), "-q"]);
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let mut maps = 0;
    for e in std::fs::read_dir(face.join("maps")).unwrap().flatten() {
        let (w, _, channels) = read_exr(&e.path());
        for (name, v) in channels {
            let nan = v.iter().position(|x| x.is_nan());
            assert!(
                nan.is_none(),
                "{:?} channel {name}: NaN at pixel {:?}",
                e.path(),
                nan.map(|i| (i % w, i / w))
            );
        }
        maps += 1;
    }
    assert!(maps >= 10, "{maps} maps");
    // The bands are flagged, not fitted: mask code 0 is "fitted".
    let (w, _, mask) = read_exr(&face.join("maps/mask.exr"));
    let mask = &mask[0].1;
    for column in [0, 20, 40, 50, 60, 66, 75, 84] {
        let fitted = (0..mask.len() / w).filter(|r| mask[r * w + column] == 0.0).count();
        assert_eq!(fitted, 0, "column {column}: {fitted} pixels fitted from hard-case readings");
    }
    // The non-finite band says why: code 9, every row.
    assert!((0..mask.len() / w).all(|r| mask[r * w + 84] == 9.0), "non-finite readings are flagged as such");
    let report = json(&face.join("report.json"));
    // 40 of 128 columns are left as simulated.
    assert!(report["pixels"]["fitted"].as_u64().unwrap() > 400, "the rest still fits: {}", report["pixels"]);
    assert_eq!(report["pixels"]["non_finite"].as_u64(), Some(8 * 96), "{}", report["pixels"]);
    let _ = std::fs::remove_dir_all(&root);
}
