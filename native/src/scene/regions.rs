//! Skin presets placed on the face (Tariq et al. 2006, Table 2): lips, forehead and
//! cheeks (female) or stubble (male), with smooth transitions, over the subject's
//! face-wide mean elsewhere.
//!
//! Regions are defined in the built-in head's frame normalised by its half-axes
//! (`head::HEAD_HALF_AXES_MM`): `n = (x / 75, y / 110, z / 95)`, face toward +z. Other
//! meshes are mapped into that frame by their bounding box before the lookup.

use dipolar_core::presets::{Preset, preset};
use glam::DVec3;

/// Whose Table 2 estimates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Subject {
    Female,
    Male,
}

/// A region and how much of a point belongs to it, in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weight {
    pub region: &'static str,
    pub weight: f64,
}

/// The centre of each region in the normalised head frame.
pub const CENTRES: [(&str, [f64; 3]); 4] = [
    ("lips", [0.0, -0.51, 0.9]),
    ("forehead", [0.0, 0.62, 0.9]),
    ("cheek", [0.58, -0.12, 0.9]),
    ("stubble", [0.0, -0.80, 0.9]),
];

fn bump(d2: f64) -> f64 {
    // A smooth bump: 1 at the centre, 0.5 at d = 1 (normalised), 0 beyond d = 2.
    let d = d2.sqrt();
    if d >= 2.0 { 0.0 } else { 0.5 * (1.0 + (std::f64::consts::PI * d / 2.0).cos()) }
}

/// Membership of a point (normalised head frame) in each region of `subject`; the rest
/// (1 - sum, at least 0) belongs to the subject's mean.
pub fn weights(subject: Subject, n: DVec3) -> Vec<Weight> {
    let front = ((n.z - 0.3) / 0.3).clamp(0.0, 1.0);
    let e = |cx: f64, cy: f64, rx: f64, ry: f64| ((n.x - cx) / rx).powi(2) + ((n.y - cy) / ry).powi(2);
    let lips = bump(e(0.0, -0.51, 0.30, 0.075)) * front;
    let forehead = bump(e(0.0, 0.62, 0.45, 0.12)) * front;
    let cheeks = (bump(e(0.58, -0.12, 0.17, 0.15)) + bump(e(-0.58, -0.12, 0.17, 0.15))).min(1.0) * front;
    let mut w =
        vec![Weight { region: "lips", weight: lips }, Weight { region: "forehead", weight: forehead }];
    // Table 2 has a cheek for the female subject and stubble for the male one.
    if subject == Subject::Female {
        w.push(Weight { region: "cheek", weight: cheeks });
    } else {
        // Jaw and chin below the lips, and the upper lip above them.
        let chin = bump(e(0.0, -0.80, 0.45, 0.12)) * front;
        let upper_lip = bump(e(0.0, -0.40, 0.22, 0.035)) * front;
        w.push(Weight { region: "stubble", weight: (chin + upper_lip).min(1.0) * (1.0 - lips) });
    }
    let total: f64 = w.iter().map(|r| r.weight).sum();
    if total > 1.0 {
        w.iter_mut().for_each(|r| r.weight /= total);
    }
    w
}

fn region_preset(subject: Subject, region: &str) -> &'static Preset {
    let who = match subject {
        Subject::Female => "female",
        Subject::Male => "male",
    };
    // The female preset has no stubble: weights() never gives it one.
    preset(&format!("{who}-{region}")).expect("every region has a Table 2 preset")
}

/// `(sigma_a, sigma_s_prime)` per channel at a point: coefficients blended by the
/// region weights over the subject's mean.
pub fn coefficients(subject: Subject, n: DVec3) -> ([f64; 3], [f64; 3]) {
    let w = weights(subject, n);
    let rest = (1.0 - w.iter().map(|r| r.weight).sum::<f64>()).max(0.0);
    let mean = region_preset(subject, "mean");
    let mut sa = mean.sigma_a.map(|v| v * rest);
    let mut ss = mean.sigma_s_prime.map(|v| v * rest);
    for r in &w {
        let p = region_preset(subject, r.region);
        for c in 0..3 {
            sa[c] += r.weight * p.sigma_a[c];
            ss[c] += r.weight * p.sigma_s_prime[c];
        }
    }
    (sa, ss)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x_mm: f64, y_mm: f64) -> DVec3 {
        DVec3::new(x_mm / 75.0, y_mm / 110.0, 0.9)
    }

    #[test]
    fn region_centres_carry_the_table_2_values() {
        for (subject, who) in [(Subject::Female, "female"), (Subject::Male, "male")] {
            let own = |r: &str| r != if subject == Subject::Female { "stubble" } else { "cheek" };
            for (region, centre) in CENTRES.into_iter().filter(|(r, _)| own(r)) {
                let (sa, ss) = coefficients(subject, DVec3::from(centre));
                let p = preset(&format!("{who}-{region}")).unwrap();
                for c in 0..3 {
                    assert!(
                        (sa[c] - p.sigma_a[c]).abs() < 1e-9 * p.sigma_a[c] + 1e-12,
                        "{who} {region} sigma_a[{c}]"
                    );
                    assert!((ss[c] - p.sigma_s_prime[c]).abs() < 1e-9 * p.sigma_s_prime[c] + 1e-12);
                }
            }
        }
        // The back of the head is the mean.
        let (sa, _) = coefficients(Subject::Female, DVec3::new(0.0, 0.0, -1.0));
        assert_eq!(sa, preset("female-mean").unwrap().sigma_a);
    }

    #[test]
    fn transitions_are_smooth_and_weights_bounded() {
        for subject in [Subject::Female, Subject::Male] {
            let mut prev = coefficients(subject, at(0.0, -120.0)).0;
            for step in 1..=400 {
                let y = -120.0 + step as f64 * 0.6;
                let (sa, _) = coefficients(subject, at(0.0, y));
                for c in 0..3 {
                    // No jumps: a 0.6 mm step changes a coefficient by little.
                    assert!((sa[c] - prev[c]).abs() < 0.05, "{subject:?} at y {y}: {prev:?} -> {sa:?}");
                }
                prev = sa;
                let w = weights(subject, at(0.0, y));
                assert!(w.iter().map(|r| r.weight).sum::<f64>() <= 1.0 + 1e-12);
                assert!(w.iter().all(|r| (0.0..=1.0).contains(&r.weight)));
            }
        }
    }
}
