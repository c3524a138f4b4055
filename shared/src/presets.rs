//! Named coefficient sets from `docs/reference-values.md` (per mm, RGB), for scenes,
//! demos and the renderer's `constant` mode.

/// A named set of per-channel coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preset {
    /// Stable name, lower case with dashes.
    pub name: &'static str,
    /// Where the numbers come from.
    pub source: &'static str,
    /// Absorption per channel (R, G, B), 1/mm.
    pub sigma_a: [f64; 3],
    /// Reduced scattering per channel (R, G, B), 1/mm.
    pub sigma_s_prime: [f64; 3],
}

const JENSEN: &str = "Jensen et al. 2001, measured";
const TARIQ: &str = "Tariq et al. 2006, Table 2";

/// Every preset.
#[rustfmt::skip]
pub const PRESETS: &[Preset] = &[
    Preset { name: "apple", source: JENSEN, sigma_a: [0.0030, 0.0034, 0.046], sigma_s_prime: [2.29, 2.39, 1.97] },
    Preset { name: "ketchup", source: JENSEN, sigma_a: [0.061, 0.97, 1.45], sigma_s_prime: [0.18, 0.07, 0.03] },
    Preset { name: "marble", source: JENSEN, sigma_a: [0.0021, 0.0041, 0.0071], sigma_s_prime: [2.19, 2.62, 3.00] },
    Preset { name: "potato", source: JENSEN, sigma_a: [0.0024, 0.0090, 0.12], sigma_s_prime: [0.68, 0.70, 0.55] },
    Preset { name: "skimmilk", source: JENSEN, sigma_a: [0.0014, 0.0025, 0.0142], sigma_s_prime: [0.70, 1.22, 1.90] },
    Preset { name: "skin1", source: JENSEN, sigma_a: [0.032, 0.17, 0.48], sigma_s_prime: [0.74, 0.88, 1.01] },
    Preset { name: "skin2", source: JENSEN, sigma_a: [0.013, 0.070, 0.145], sigma_s_prime: [1.09, 1.59, 1.79] },
    Preset { name: "wholemilk", source: JENSEN, sigma_a: [0.0011, 0.0024, 0.014], sigma_s_prime: [2.55, 3.21, 3.77] },
    Preset { name: "female-lips", source: TARIQ, sigma_a: [0.0657, 0.2505, 0.2835], sigma_s_prime: [1.102, 0.9084, 0.7982] },
    Preset { name: "female-forehead", source: TARIQ, sigma_a: [0.0836, 0.1774, 0.2554], sigma_s_prime: [1.3079, 1.5042, 1.1741] },
    Preset { name: "female-cheek", source: TARIQ, sigma_a: [0.0525, 0.1653, 0.2216], sigma_s_prime: [1.2814, 1.5000, 1.1248] },
    Preset { name: "female-mean", source: TARIQ, sigma_a: [0.075, 0.156, 0.2254], sigma_s_prime: [1.3881, 1.5017, 1.0969] },
    Preset { name: "male-lips", source: TARIQ, sigma_a: [0.3227, 0.6631, 0.6833], sigma_s_prime: [0.7819, 0.6710, 0.5209] },
    Preset { name: "male-forehead", source: TARIQ, sigma_a: [0.4761, 0.3163, 0.442], sigma_s_prime: [1.1415, 1.2267, 0.8851] },
    Preset { name: "male-stubble", source: TARIQ, sigma_a: [0.4056, 0.6024, 0.6707], sigma_s_prime: [0.9237, 0.8621, 0.6648] },
    Preset { name: "male-mean", source: TARIQ, sigma_a: [0.2047, 0.3595, 0.4691], sigma_s_prime: [1.1602, 1.1586, 0.8373] },
];

/// The preset called `name`, if any.
pub fn preset(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_every_preset_is_a_medium() {
        for (i, p) in PRESETS.iter().enumerate() {
            assert!(PRESETS[..i].iter().all(|q| q.name != p.name), "{} twice", p.name);
            for c in 0..3 {
                assert!(crate::Medium::from_coefficients(p.sigma_a[c], p.sigma_s_prime[c], 1.3).is_ok());
            }
        }
        assert_eq!(preset("skin1").unwrap().sigma_a[0], 0.032);
        assert!(preset("nope").is_none());
    }
}
