//! The camera record: a calibrated pinhole as files carry it (`camera.pinhole` and
//! `projector.pinhole` of `capture.json`, the rig file's pinholes, `camera` in
//! `face.glb`'s extension and in `report.json`; `docs/capture-format.md`). The model
//! itself is [`dipolar_core::camera::Pinhole`]; this is its serialised form.

use dipolar_core::camera::{Distortion, Pinhole};
use glam::{DMat3, DVec2};
use serde::{Deserialize, Serialize};

/// A pinhole's calibration. View space: x right, y down, z forward; pixel `(u, v)`
/// covers `[u, u+1) x [v, v+1)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinholeRecord {
    /// Image size, pixels.
    pub resolution: [u32; 2],
    /// Horizontal focal length, pixels.
    pub focal_px: f64,
    /// Principal point, pixels.
    pub centre_px: [f64; 2],
    /// Columns: the view's right, down and forward axes in world coordinates.
    pub world_from_view: [[f64; 3]; 3],
    /// Position, mm.
    pub position_mm: [f64; 3],
    /// Vertical focal length, pixels, where pixels are not square (capture format 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub focal_y_px: Option<f64>,
    /// Lens distortion `[k1, k2, p1, p2, k3]` (Brown-Conrady, OpenCV's order; capture
    /// format 2; none: an ideal lens).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distortion: Option<[f64; 5]>,
}

impl PinholeRecord {
    /// The model this record describes.
    pub fn pinhole(&self) -> Pinhole {
        let [a, b, c] = self.world_from_view;
        Pinhole {
            width: self.resolution[0],
            height: self.resolution[1],
            focal_px: self.focal_px,
            focal_y_px: self.focal_y_px.unwrap_or(self.focal_px),
            distortion: Distortion(self.distortion.unwrap_or_default()),
            centre_px: DVec2::from(self.centre_px),
            world_from_view_rotation: DMat3::from_cols(a.into(), b.into(), c.into()),
            position_mm: self.position_mm.into(),
        }
    }

    /// The record of `p` (the lens keys only where it has a lens).
    pub fn of(p: &Pinhole) -> Self {
        let m = p.world_from_view_rotation;
        Self {
            resolution: [p.width, p.height],
            focal_px: p.focal_px,
            centre_px: p.centre_px.to_array(),
            world_from_view: [m.x_axis.to_array(), m.y_axis.to_array(), m.z_axis.to_array()],
            position_mm: p.position_mm.to_array(),
            focal_y_px: (p.focal_y_px != p.focal_px).then_some(p.focal_y_px),
            distortion: (!p.distortion.is_none()).then_some(p.distortion.0),
        }
    }

    /// Every number of the record, for finiteness checks.
    pub fn numbers(&self) -> impl Iterator<Item = f64> + '_ {
        [self.focal_px, self.centre_px[0], self.centre_px[1]]
            .into_iter()
            .chain(self.world_from_view.iter().flatten().copied())
            .chain(self.position_mm)
            .chain(self.focal_y_px)
            .chain(self.distortion.into_iter().flatten())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn a_record_round_trips_through_the_model_and_json() {
        let mut p = Pinhole::look_at(
            [64, 48],
            30.0,
            DVec3::new(10.0, 20.0, 500.0),
            DVec3::ZERO,
            DVec3::Y,
            Distortion::NONE,
        );
        let ideal = PinholeRecord::of(&p);
        assert_eq!((ideal.focal_y_px, ideal.distortion), (None, None), "an ideal lens writes no lens keys");
        assert_eq!(ideal.pinhole(), p);
        p.focal_y_px *= 1.01;
        p.distortion = Distortion([-0.1, 0.01, 0.001, 0.0, 0.0]);
        let lensed = PinholeRecord::of(&p);
        assert_eq!(lensed.pinhole(), p);
        let text = serde_json::to_string(&lensed).unwrap();
        assert_eq!(serde_json::from_str::<PinholeRecord>(&text).unwrap(), lensed);
        assert_eq!(lensed.numbers().count(), 3 + 9 + 3 + 1 + 5);
    }
}
