//! The writer and the reader agree: what `write` puts into a bundle, `parse` gets back,
//! and what the reader refuses it refuses with a reason.

use super::write::{EmbeddedMap, Mesh, Parts, write};
use super::{BundleError, parse, parse_mesh};
use crate::camera::PinholeRecord;
use crate::exr;
use crate::maps::MAPS;

fn camera() -> PinholeRecord {
    PinholeRecord {
        resolution: [2, 2],
        focal_px: 4.0,
        centre_px: [1.0, 1.0],
        world_from_view: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        position_mm: [0.0, 0.0, -500.0],
        focal_y_px: None,
        distortion: None,
    }
}

/// A 2 x 2 face: every map of the format, each channel counting its texels from `k`.
fn bundle_bytes(camera: &PinholeRecord, model: &dipolar_core::Model) -> Vec<u8> {
    let mesh = Mesh {
        positions_m: vec![
            [-0.125, -0.125, 0.0],
            [0.125, -0.125, 0.0],
            [-0.125, 0.125, 0.0],
            [0.125, 0.125, 0.0],
        ],
        normals: vec![[0.0, 0.0, -1.0]; 4],
        uvs: vec![[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]],
        indices: vec![0, 2, 1, 1, 2, 3],
    };
    let encoded: Vec<(String, Vec<u8>)> = MAPS
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let samples: Vec<Vec<f32>> = m
                .channels
                .iter()
                .map(|_| (0..4).map(|i| if m.name == "mask" { 0.0 } else { (k + i) as f32 }).collect())
                .collect();
            let channels: Vec<(&str, &[f32])> =
                m.channels.iter().zip(&samples).map(|(c, v)| (*c, v.as_slice())).collect();
            (format!("maps/{}.exr", m.name), exr::encode(2, 2, &channels).unwrap())
        })
        .collect();
    let maps: Vec<EmbeddedMap> = MAPS
        .iter()
        .zip(&encoded)
        .map(|(m, (file, bytes))| EmbeddedMap { name: m.name, file, sha256: "0", bytes })
        .collect();
    let medians = serde_json::json!({ "ld": [1.0, 2.0, 3.0] });
    write(&Parts {
        camera,
        eta: 1.3,
        model,
        mesh: &mesh,
        base_colour_png: b"not decoded by the reader",
        maps: &maps,
        medians: &medians,
        generator: "test",
    })
    .unwrap()
}

#[test]
fn what_the_writer_writes_the_reader_reads() {
    let bytes = bundle_bytes(&camera(), &dipolar_core::Model::Dipole);
    let b = parse(&bytes).unwrap();
    assert_eq!(b.camera, camera());
    assert_eq!((b.eta, b.model.name(), b.resolution()), (1.3, "dipole", (2, 2)));
    assert_eq!(b.positions_mm[3], [125.0, 125.0, 0.0], "metres in the file, mm read");
    assert_eq!((b.normals.len(), b.uvs[1], b.indices.len()), (4, [0.75, 0.25], 6));
    for (k, m) in MAPS.iter().enumerate() {
        for c in m.channels {
            let want: Vec<f32> =
                (0..4).map(|i| if m.name == "mask" { 0.0 } else { (k + i) as f32 }).collect();
            assert_eq!(b.channel(m.name, c).unwrap(), want.as_slice(), "{} {c}", m.name);
        }
    }
    let mesh = parse_mesh(&bytes).unwrap();
    assert_eq!((mesh.positions_mm, mesh.indices), (b.positions_mm, b.indices));
    let mc = parse(&bundle_bytes(&camera(), &dipolar_core::Model::monte_carlo())).unwrap();
    assert_eq!(mc.model.name(), "mc");
}

#[test]
fn a_camera_with_a_lens_and_old_or_new_versions_are_refused_with_reasons() {
    let lensed = PinholeRecord { distortion: Some([0.1, 0.0, 0.0, 0.0, 0.0]), ..camera() };
    let e = parse(&bundle_bytes(&lensed, &dipolar_core::Model::Dipole)).unwrap_err();
    assert!(matches!(&e, BundleError::Malformed(m) if m.contains("lens")), "{e}");
    let bytes = bundle_bytes(&camera(), &dipolar_core::Model::Dipole);
    let at = bytes.windows(11).position(|w| w == b"\"version\":3").unwrap() + 10;
    for (v, ok) in [(b'1', false), (b'2', true), (b'4', false)] {
        let mut other = bytes.clone();
        other[at] = v;
        let read = parse(&other);
        assert_eq!(read.is_ok(), ok, "version {}: {:?}", v as char, read.err());
    }
    assert!(matches!(
        parse(&bytes[..bytes.len() - 3]),
        Err(BundleError::NotGlb(_) | BundleError::Malformed(_))
    ));
}
