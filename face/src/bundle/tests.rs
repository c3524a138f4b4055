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
            (format!("maps/{}.exr", m.name), exr::encode_as(2, 2, &channels, m.bundle).unwrap())
        })
        .collect();
    let maps: Vec<EmbeddedMap> = MAPS
        .iter()
        .zip(&encoded)
        .map(|(m, (file, bytes))| EmbeddedMap { name: m.name, file, sha256: "0", bytes, storage: m.bundle })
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
    let at = bytes.windows(11).position(|w| w == b"\"version\":4").unwrap() + 10;
    for (v, ok) in [(b'1', false), (b'2', true), (b'3', true), (b'5', false)] {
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

/// Other viewers see the face as its camera saw it, upright: the node's rotation takes
/// the camera's right, up and backward to +X, +Y, +Z and its translation the mesh's
/// centre to the origin, for a calibrated rig's world (the camera's own, y down) and a
/// scene's (y up, where it is no rotation at all).
#[test]
fn the_node_stands_the_face_upright_as_the_camera_saw_it() {
    use dipolar_core::camera::{Distortion, Pinhole};
    use glam::{DQuat, DVec3};
    let scene_camera = PinholeRecord::of(&Pinhole::look_at(
        [2, 2],
        40.0,
        DVec3::new(0.0, 0.0, 500.0),
        DVec3::ZERO,
        DVec3::Y,
        Distortion([0.0; 5]),
    ));
    for (record, identity) in [(camera(), false), (scene_camera, true)] {
        let pinhole = record.pinhole();
        let [right, down, forward] = [0, 1, 2].map(|k| pinhole.world_from_view_rotation.col(k));
        let centre = DVec3::new(0.1, -0.2, 0.6);
        let (q, t) = super::write::upright(&pinhole, centre);
        let (q, t) = (DQuat::from_array(q), DVec3::from_array(t));
        for (from, to) in [(right, DVec3::X), (-down, DVec3::Y), (-forward, DVec3::Z)] {
            assert!((q * from - to).length() < 1e-12, "{from} -> {} (want {to})", q * from);
        }
        assert!((q * centre + t).length() < 1e-12, "the centre goes to the origin");
        assert_eq!(q.abs_diff_eq(DQuat::IDENTITY, 1e-12), identity, "{q}");
        // What the file's node says is that transform (the test mesh is centred on 0).
        let bytes = bundle_bytes(&record, &dipolar_core::Model::Dipole);
        let gltf = gltf::Gltf::from_slice(&bytes).unwrap();
        let (translation, rotation, scale) = gltf.nodes().next().unwrap().transform().decomposed();
        let file_q = DQuat::from_array(rotation.map(f64::from));
        assert!(file_q.abs_diff_eq(q, 1e-6) || file_q.abs_diff_eq(-q, 1e-6), "{file_q} vs {q}");
        assert_eq!((translation, scale), ([0.0; 3], [1.0; 3]));
    }
}
