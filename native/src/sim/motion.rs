//! The `motion` effect: the head moves along the scene's path (`scene::motion`) while
//! the sequence is taken, so each pattern sees it at its own pose. Moving the rig by
//! the inverse pose gives the same images as moving the head, and leaves the mesh and
//! its skin untouched; patterns whose poses round to the same multiple of
//! `motion.step_mm` share one rendering ([`groups`]).

use crate::scene::Scene;
use crate::scene::motion::Pose;
use dipolar_core::sequence::PatternImage;
use glam::DVec3;
use std::collections::BTreeMap;

/// Patterns rendered at one pose.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseGroup {
    pub pose: Pose,
    /// Indices into the sequence's images, ascending.
    pub images: Vec<usize>,
    /// The largest distance, at the projector's look-at point, between this pose and
    /// the true pose of one of its patterns (at most `step_mm / 2` per axis), mm.
    pub max_error_mm: f64,
}

/// The patterns of a sequence of `images`, grouped by their rounded pose, in order of
/// the first pattern of each group.
pub fn groups(scene: &Scene, images: usize) -> Vec<PoseGroup> {
    let m = &scene.motion;
    let exposures = scene.capture.exposures.len();
    let step = m.step_mm;
    // A nod of 1 radian moves the look-at point by this many mm.
    let lever = (DVec3::from(scene.projector.look_at_mm) - DVec3::from(m.pivot_mm)).length().max(1.0);
    let mut by_key: BTreeMap<(i64, i64), (usize, PoseGroup)> = BTreeMap::new();
    for j in 0..images {
        let exact = m.pose_at(m.pattern_time_s(j, exposures));
        let key = ((exact.sway_mm / step).round() as i64, (exact.nod_rad * lever / step).round() as i64);
        let pose = Pose { sway_mm: key.0 as f64 * step, nod_rad: key.1 as f64 * step / lever };
        let error = (exact.sway_mm - pose.sway_mm).hypot((exact.nod_rad - pose.nod_rad) * lever);
        let entry = by_key
            .entry(key)
            .or_insert_with(|| (j, PoseGroup { pose, images: Vec::new(), max_error_mm: 0.0 }));
        entry.1.images.push(j);
        entry.1.max_error_mm = entry.1.max_error_mm.max(error);
    }
    let mut groups: Vec<(usize, PoseGroup)> = by_key.into_values().collect();
    groups.sort_by_key(|(first, _)| *first);
    groups.into_iter().map(|(_, g)| g).collect()
}

/// The pose ground truth is given at: the first motion reference's (the pose the fit
/// brings a capture back to, `fit::motion`), or at rest for a sequence without them.
pub fn truth_pose(scene: &Scene, images: &[PatternImage]) -> Pose {
    let m = &scene.motion;
    let exposures = scene.capture.exposures.len();
    let first: Vec<f64> = images
        .iter()
        .enumerate()
        .filter(|(_, i)| matches!(i, PatternImage::Fringe { index: 0, .. }))
        .map(|(j, _)| m.pattern_time_s(j, exposures))
        .collect();
    if first.is_empty() {
        return Pose::default();
    }
    m.pose_at(first.iter().sum::<f64>() / first.len() as f64)
}

/// The scene with its camera and projector moved by the inverse of `pose`: what they
/// see of the still head is what the fixed rig sees of the head at `pose`.
pub fn moved(scene: &Scene, pose: Pose) -> Scene {
    let pivot = DVec3::from(scene.motion.pivot_mm);
    let mut s = scene.clone();
    let place = |p: [f64; 3]| pose.invert(pivot, p.into()).to_array();
    let turn = |d: [f64; 3]| pose.invert_direction(d.into()).to_array();
    s.camera.position_mm = place(s.camera.position_mm);
    s.camera.look_at_mm = place(s.camera.look_at_mm);
    s.camera.up = turn(s.camera.up);
    s.projector.position_mm = place(s.projector.position_mm);
    s.projector.look_at_mm = place(s.projector.look_at_mm);
    s.projector.up = turn(s.projector.up);
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene;

    fn scene(sway: f64, nod: f64, step: f64) -> Scene {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/scenes/default.toml");
        let mut s = scene::load(&path).unwrap().scene;
        s.motion.sway_mm = sway;
        s.motion.nod_deg = nod;
        s.motion.step_mm = step;
        s
    }

    #[test]
    fn every_pattern_is_in_one_group_within_half_a_step() {
        let s = scene(1.0, 0.5, 0.1);
        let g = groups(&s, 82);
        let mut all: Vec<usize> = g.iter().flat_map(|g| g.images.clone()).collect();
        all.sort_unstable();
        assert_eq!(all, (0..82).collect::<Vec<_>>());
        assert!(g.iter().all(|g| g.max_error_mm <= 0.1 / 2f64.sqrt() + 1e-12), "{g:?}");
        assert!(g[0].pose.sway_mm.abs() <= 0.1 + 1e-12, "the sequence starts near rest: {:?}", g[0].pose);
        // A coarser step renders fewer poses; no motion renders one.
        assert!(groups(&scene(1.0, 0.5, 0.5), 82).len() < g.len());
        assert_eq!(groups(&scene(0.0, 0.0, 0.1), 82).len(), 1);
    }

    #[test]
    fn the_moved_rig_sees_the_still_head_as_the_fixed_rig_sees_the_moved_one() {
        let s = scene(1.0, 2.0, 0.1);
        let pose = Pose { sway_mm: 0.7, nod_rad: 0.02 };
        let pivot = DVec3::from(s.motion.pivot_mm);
        let (fixed, rig) = (s.camera.view().pinhole(), moved(&s, pose).camera.view().pinhole());
        for p in [DVec3::new(0.0, 0.0, 90.0), DVec3::new(30.0, -40.0, 60.0)] {
            let a = fixed.project(pose.apply(pivot, p)).unwrap();
            let b = rig.project(p).unwrap();
            assert!((a - b).length() < 1e-9, "{a} vs {b}");
        }
    }
}
