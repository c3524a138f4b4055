//! The scene's `[motion]` table: how a seated person's head moves during the capture
//! (used when `effects.motion`). A rigid motion along a smooth path: sideways sway and
//! a nod about a pivot at the neck, each a sinusoid with its own period, sampled at the
//! sequence's timing (`frame_rate_hz`, one frame per pattern and exposure).

use anyhow::{Result, bail};
use glam::{DMat3, DVec3};
use serde::Deserialize;

#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Motion {
    /// Peak sideways (camera x) translation of the head, mm: `sway_mm sin(2 pi t / sway_period_s)`.
    #[serde(default = "sway_mm")]
    pub sway_mm: f64,
    #[serde(default = "sway_period_s")]
    pub sway_period_s: f64,
    /// Peak nod (rotation about the x axis through `pivot_mm`), degrees:
    /// `nod_deg sin(2 pi t / nod_period_s)`, a breathing-like rhythm.
    #[serde(default)]
    pub nod_deg: f64,
    #[serde(default = "nod_period_s")]
    pub nod_period_s: f64,
    /// The point the head nods about (the top of the neck), mm in the scene's frame.
    #[serde(default = "pivot_mm")]
    pub pivot_mm: [f64; 3],
    /// Frames per second of the capture: frame `f` (pattern `f / exposures`) is taken at
    /// `f / frame_rate_hz` seconds. The default's 164 frames take 16.4 s (the published
    /// sequence takes about 18 s).
    #[serde(default = "frame_rate_hz")]
    pub frame_rate_hz: f64,
    /// Poses whose sway and nod (as a displacement at the projector's look-at point)
    /// round to the same multiple of `step_mm` are rendered once: the simulator's
    /// accuracy-for-time knob (a pose is at most `step_mm / 2` from its pattern's own).
    #[serde(default = "step_mm")]
    pub step_mm: f64,
}

impl Default for Motion {
    fn default() -> Self {
        Self {
            sway_mm: sway_mm(),
            sway_period_s: sway_period_s(),
            nod_deg: 0.0,
            nod_period_s: nod_period_s(),
            pivot_mm: pivot_mm(),
            frame_rate_hz: frame_rate_hz(),
            step_mm: step_mm(),
        }
    }
}

fn sway_mm() -> f64 {
    1.0
}
fn sway_period_s() -> f64 {
    5.0
}
fn nod_period_s() -> f64 {
    4.0
}
fn pivot_mm() -> [f64; 3] {
    [0.0, -110.0, -30.0]
}
fn frame_rate_hz() -> f64 {
    10.0
}
fn step_mm() -> f64 {
    0.1
}

/// A rigid pose of the head relative to where the scene puts it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Sideways translation, mm (+x).
    pub sway_mm: f64,
    /// Rotation about the x axis through the pivot, radians (right-handed: +y toward +z).
    pub nod_rad: f64,
}

impl Motion {
    /// The head's pose at `t_s` seconds into the capture.
    pub fn pose_at(&self, t_s: f64) -> Pose {
        let wave = |period: f64| (std::f64::consts::TAU * t_s / period).sin();
        Pose {
            sway_mm: self.sway_mm * wave(self.sway_period_s),
            nod_rad: self.nod_deg.to_radians() * wave(self.nod_period_s),
        }
    }

    /// When pattern `j` is taken: the middle of its `exposures` frames, seconds.
    pub fn pattern_time_s(&self, j: usize, exposures: usize) -> f64 {
        (j as f64 * exposures as f64 + (exposures as f64 - 1.0) / 2.0) / self.frame_rate_hz
    }

    /// Checks every key, naming it (`at` gives the file and key).
    pub fn check(&self, at: &dyn Fn(&str) -> String) -> Result<()> {
        let m = self;
        if !(m.sway_mm.is_finite() && (0.0..=50.0).contains(&m.sway_mm)) {
            bail!("{}: {}: the peak sideways sway in mm, 0 to 50", at("motion.sway_mm"), m.sway_mm);
        }
        if !(m.nod_deg.is_finite() && (0.0..=20.0).contains(&m.nod_deg)) {
            bail!("{}: {}: the peak nod in degrees, 0 to 20", at("motion.nod_deg"), m.nod_deg);
        }
        for (v, key) in [(m.sway_period_s, "motion.sway_period_s"), (m.nod_period_s, "motion.nod_period_s")] {
            if !(0.1..=1000.0).contains(&v) {
                bail!("{}: {v}: a period in seconds, 0.1 to 1000", at(key));
            }
        }
        if m.pivot_mm.iter().any(|v| !(v.is_finite() && v.abs() <= 1e6)) {
            bail!("{}: {:?}: finite, within 1e6 mm", at("motion.pivot_mm"), m.pivot_mm);
        }
        if !(0.01..=10_000.0).contains(&m.frame_rate_hz) {
            bail!("{}: {}: frames per second, 0.01 to 10000", at("motion.frame_rate_hz"), m.frame_rate_hz);
        }
        if !(0.001..=10.0).contains(&m.step_mm) {
            bail!("{}: {}: mm, 0.001 to 10", at("motion.step_mm"), m.step_mm);
        }
        Ok(())
    }
}

impl Pose {
    /// Where the pose takes a point of the head: `R (p - pivot) + pivot + sway`.
    pub fn apply(&self, pivot: DVec3, p: DVec3) -> DVec3 {
        DMat3::from_rotation_x(self.nod_rad) * (p - pivot) + pivot + DVec3::X * self.sway_mm
    }

    /// The inverse: where a point of the rig is in the head's frame. Moving the rig by
    /// this instead of the head by the pose gives the same images (the head, its skin
    /// and the mesh stay as they are).
    pub fn invert(&self, pivot: DVec3, q: DVec3) -> DVec3 {
        DMat3::from_rotation_x(-self.nod_rad) * (q - pivot - DVec3::X * self.sway_mm) + pivot
    }

    /// [`Pose::invert`] of a direction.
    pub fn invert_direction(&self, d: DVec3) -> DVec3 {
        DMat3::from_rotation_x(-self.nod_rad) * d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pose_and_its_inverse_cancel_and_the_path_starts_at_rest() {
        let m = Motion { nod_deg: 2.0, ..Motion::default() };
        assert_eq!(m.pose_at(0.0), Pose::default());
        let pivot = DVec3::from(m.pivot_mm);
        for t in [0.3, 1.7, 4.2] {
            let pose = m.pose_at(t);
            for p in [DVec3::ZERO, DVec3::new(10.0, -50.0, 80.0)] {
                assert!((pose.invert(pivot, pose.apply(pivot, p)) - p).length() < 1e-9);
            }
            // Distances are kept: a rigid motion.
            let (a, b) = (DVec3::new(1.0, 2.0, 3.0), DVec3::new(-4.0, 5.0, 60.0));
            assert!(((pose.apply(pivot, a) - pose.apply(pivot, b)).length() - (a - b).length()).abs() < 1e-9);
        }
        assert!((m.pose_at(1.25).sway_mm - 1.0).abs() < 1e-12, "the sway peaks a quarter period in");
        assert!((m.pattern_time_s(3, 2) - 0.65).abs() < 1e-12, "frames 6 and 7: the middle is 6.5 frames in");
    }

    #[test]
    fn bad_keys_are_named() {
        let at = |k: &str| k.to_string();
        for bad in [
            Motion { sway_mm: -1.0, ..Motion::default() },
            Motion { nod_deg: f64::NAN, ..Motion::default() },
            Motion { sway_period_s: 0.0, ..Motion::default() },
            Motion { frame_rate_hz: f64::INFINITY, ..Motion::default() },
            Motion { step_mm: 0.0, ..Motion::default() },
            Motion { pivot_mm: [0.0, f64::NAN, 0.0], ..Motion::default() },
        ] {
            let e = bad.check(&at).unwrap_err().to_string();
            assert!(e.starts_with("motion."), "{e}");
        }
        Motion::default().check(&at).unwrap();
    }
}
