//! What lies under a canvas pixel: the ray through it meets the face's mesh (the core's
//! [`Bvh`]) at a world point, whose texture coordinates name a texel of every map.
//! The viewer aims lights at that point, drags stripes through it and reads the maps'
//! values there for the page's readout.

use dipolar_core::bvh::{Bvh, Hit};
use dipolar_core::camera::Pinhole;
use dipolar_face::maps::overlays;
use dipolar_face::{Bundle, Reason};
use glam::{DVec2, DVec3};
use serde::Serialize;
use std::collections::BTreeMap;

/// The face's mesh, ready for rays.
#[derive(Debug, Clone)]
pub struct Picker {
    bvh: Bvh,
    /// Vertex indices of each triangle, and the vertices' texture coordinates.
    triangles: Vec<[u32; 3]>,
    uvs: Vec<[f32; 2]>,
    resolution: (u32, u32),
}

/// A point of the face under the cursor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Probed {
    /// World position, mm.
    pub point_mm: [f64; 3],
    /// The texel (column, row) of the maps.
    pub texel: [u32; 2],
    /// Map name -> channel -> value there (the overlay maps the face has).
    pub values: BTreeMap<String, BTreeMap<String, f32>>,
    /// The mask's reason for this texel.
    pub reason: String,
}

impl Picker {
    /// Builds the hierarchy over the bundle's mesh (a 640 x 480 face: ~0.6 M triangles).
    pub fn new(bundle: &Bundle) -> Self {
        let positions: Vec<DVec3> =
            bundle.positions_mm.iter().map(|p| DVec3::from(p.map(f64::from))).collect();
        let triangles: Vec<[u32; 3]> = bundle.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        Self {
            bvh: Bvh::new(&positions, &triangles),
            triangles,
            uvs: bundle.uvs.clone(),
            resolution: bundle.resolution(),
        }
    }

    /// The nearest face point along the ray through canvas pixel `(x, y)` of `view`,
    /// and its texel; `None` off the face.
    pub fn pick(&self, view: &Pinhole, x_px: f64, y_px: f64) -> Option<(DVec3, [u32; 2])> {
        if !(x_px.is_finite() && y_px.is_finite()) {
            return None;
        }
        let (origin, dir) = (view.position_mm, view.ray(DVec2::new(x_px, y_px)));
        let Hit { t, triangle } = self.bvh.nearest(origin, dir, f64::INFINITY)?;
        let p = origin + dir * t;
        let w = Hit::barycentric(&self.bvh.triangle(triangle), p);
        let uv = self.triangles[triangle].iter().zip(w).fold([0.0; 2], |acc, (&i, w)| {
            let uv = self.uvs.get(i as usize).copied().unwrap_or([0.0; 2]);
            [acc[0] + w * f64::from(uv[0]), acc[1] + w * f64::from(uv[1])]
        });
        let (width, height) = self.resolution;
        let texel = |u: f64, n: u32| ((u * f64::from(n)).floor().max(0.0) as u32).min(n.saturating_sub(1));
        Some((p, [texel(uv[0], width), texel(uv[1], height)]))
    }

    /// [`Picker::pick`] with the maps' values at the texel.
    pub fn probe(&self, bundle: &Bundle, view: &Pinhole, x_px: f64, y_px: f64) -> Option<Probed> {
        let (p, texel) = self.pick(view, x_px, y_px)?;
        let i = (texel[1] * self.resolution.0 + texel[0]) as usize;
        let mut values = BTreeMap::new();
        for spec in overlays() {
            let (map, channels) = (spec.name, spec.channels);
            let at: BTreeMap<String, f32> = channels
                .iter()
                .filter_map(|c| bundle.channel(map, c).and_then(|v| v.get(i)).map(|v| ((*c).to_string(), *v)))
                .collect();
            if !at.is_empty() {
                values.insert(map.to_string(), at);
            }
        }
        let code = bundle.channel("mask", "Y").and_then(|m| m.get(i)).copied().unwrap_or(1.0);
        let reason = Reason::from_sample(code)
            .map_or_else(|| format!("unknown mask code {code}"), |r| r.sentence().to_string());
        Some(Probed { point_mm: p.to_array(), texel, values, reason })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::frame::Frame;
    use crate::overlay::{Legend, render};
    use crate::state::{Overlay, State};
    use dipolar_face::{Map, PinholeRecord};

    /// A flat 4 x 4-texel face 500 mm in front of a 4 x 4-pixel camera, each texel a
    /// quad; `ld` R counts the texels, the mask marks texel 5 grazing (code 2).
    pub(crate) fn flat_bundle() -> Bundle {
        let n = 4u32;
        let focal = 8.0;
        let camera = PinholeRecord {
            resolution: [n, n],
            focal_px: focal,
            centre_px: [2.0, 2.0],
            world_from_view: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            position_mm: [0.0, 0.0, -500.0],
            focal_y_px: None,
            distortion: None,
        };
        // Corner (i, j) of the texel grid, on the plane z = 0 (500 mm from the camera).
        let corner = |i: u32, j: u32| {
            [(i as f32 - 2.0) * 500.0 / focal as f32, (j as f32 - 2.0) * 500.0 / focal as f32, 0.0]
        };
        let mut positions_mm = Vec::new();
        let mut uvs = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                positions_mm.push(corner(i, j));
                uvs.push([i as f32 / n as f32, j as f32 / n as f32]);
            }
        }
        let k = |i: u32, j: u32| j * (n + 1) + i;
        let indices = (0..n)
            .flat_map(|j| {
                (0..n).flat_map(move |i| {
                    [k(i, j), k(i + 1, j), k(i, j + 1), k(i + 1, j), k(i + 1, j + 1), k(i, j + 1)]
                })
            })
            .collect();
        let texels = (n * n) as usize;
        let map = |channels: &[(&str, Vec<f32>)]| Map {
            channels: channels.iter().map(|(c, v)| ((*c).to_string(), v.clone())).collect(),
        };
        let count: Vec<f32> = (0..texels).map(|i| i as f32).collect();
        let mut mask = vec![0.0; texels];
        mask[5] = 2.0;
        let maps = [
            ("ld", map(&[("R", count.clone()), ("G", vec![1.0; texels]), ("B", vec![f32::NAN; texels])])),
            ("mask", map(&[("Y", mask)])),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        Bundle {
            camera,
            eta: 1.4,
            model: dipolar_core::Model::Dipole,
            maps,
            positions_mm,
            normals: Vec::new(),
            uvs,
            indices,
        }
    }

    #[test]
    fn the_probe_finds_the_texel_under_each_pixel_of_the_capture_view() {
        let bundle = flat_bundle();
        let picker = Picker::new(&bundle);
        let frame = Frame::of(&bundle);
        let mut view = State::default().camera;
        view.zoom = 1.0;
        // The default view of a 4 x 4 canvas is the capture camera up to its centre:
        // check the canvas pixel centres land on the texel of the same index.
        let v = frame.view(&view, 4, 4);
        for (x, y) in [(0u32, 0u32), (1, 2), (3, 3), (2, 1)] {
            let got = picker.probe(&bundle, &v, f64::from(x) + 0.5, f64::from(y) + 0.5).expect("on the face");
            assert_eq!(got.texel, [x, y]);
            assert_eq!(got.values["ld"]["R"], (y * 4 + x) as f32);
            assert!(got.values["ld"]["B"].is_nan(), "values are reported as stored");
            assert_eq!(got.reason, "fitted");
        }
        assert_eq!(picker.probe(&bundle, &v, 1.5, 1.5).unwrap().reason, "grazing to the projector");
        assert!(picker.probe(&bundle, &v, -100.0, 2.0).is_none(), "off the face");
        assert!(picker.probe(&bundle, &v, f64::NAN, 2.0).is_none(), "not a pixel");
    }

    #[test]
    fn overlays_colour_fitted_texels_on_their_scale_and_leave_the_rest_clear() {
        let bundle = flat_bundle();
        let ov =
            |map: &str, channel: &str| Overlay { map: map.into(), channel: channel.into(), opacity: 0.75 };
        let (colours, legend) = render(&bundle, &ov("ld", "R")).unwrap();
        assert_eq!(colours.len(), 16);
        assert_eq!(colours[5], [0.0; 4], "masked: clear");
        assert!(colours.iter().enumerate().all(|(i, c)| i == 5 || c[3] == 0.75));
        assert!(colours[15][1] > colours[0][1], "higher values are greener");
        let Legend::Scale { min, max, unit, .. } = legend else { panic!("a scale") };
        assert!(min < 1.0 && max > 14.0, "{min} {max}");
        assert_eq!(unit, "mm");
        // Non-finite values: clear, and the scale of a constant map is not empty.
        let (colours, _) = render(&bundle, &ov("ld", "B")).unwrap();
        assert!(colours.iter().all(|c| *c == [0.0; 4]));
        let (_, legend) = render(&bundle, &ov("ld", "G")).unwrap();
        let Legend::Scale { min, max, .. } = legend else { panic!("a scale") };
        assert!(max > min);
        // The mask: one category per code present.
        let (colours, legend) = render(&bundle, &ov("mask", "Y")).unwrap();
        assert_eq!(colours[0], [0.0; 4]);
        assert_eq!(colours[5][3], 0.75);
        let Legend::Categories { items, .. } = legend else { panic!("categories") };
        assert_eq!(items.iter().map(|c| (c.code, c.texels)).collect::<Vec<_>>(), [(0, 15), (2, 1)]);
        let e = render(&bundle, &ov("sigma_a", "R")).unwrap_err();
        assert!(e.contains("no sigma_a map"), "{e}");
    }
}
