//! Parameter maps and the mask in false colour over the face, and the colour scale the
//! page draws beside them. A map's scale spans its 2nd to 98th percentile over fitted
//! texels (so one outlier does not flatten it); the mask shows each reason a texel was
//! not fitted in its own colour and leaves fitted skin clear.

use crate::state::Overlay;
use dipolar_face::maps::unit;
use dipolar_face::{Bundle, Reason};
use serde::Serialize;

/// Colours of the mask codes (sRGB), code 0 (fitted) unused: drawn clear.
const MASK_COLOURS: [[u8; 3]; Reason::ALL.len()] = [
    [0, 0, 0],
    [90, 90, 90],
    [230, 159, 0],
    [86, 180, 233],
    [0, 158, 115],
    [240, 228, 66],
    [0, 114, 178],
    [213, 94, 0],
    [204, 121, 167],
    [255, 0, 255],
    [120, 60, 200],
    [0, 200, 200],
];

/// Viridis at nine even stops (sRGB), low to high.
const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 81, 139],
    [44, 113, 142],
    [33, 144, 141],
    [39, 173, 129],
    [92, 200, 99],
    [170, 220, 50],
    [253, 231, 37],
];

/// What the page draws beside an overlay.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Legend {
    /// A continuous scale from `min` to `max` through `stops` (CSS colours).
    Scale {
        /// E.g. "ld (R)".
        title: String,
        /// The values' unit.
        unit: String,
        /// The value at the low end.
        min: f64,
        /// The value at the high end.
        max: f64,
        /// Colours at even steps from `min` to `max`.
        stops: Vec<String>,
    },
    /// The mask's reasons that occur on this face, with their colours and texel counts.
    Categories {
        /// "mask".
        title: String,
        /// One per code present (fitted included, drawn clear).
        items: Vec<Category>,
    },
}

/// A mask code in the legend.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Category {
    /// The code.
    pub code: u32,
    /// Its reason.
    pub reason: String,
    /// CSS colour ("transparent" for fitted texels).
    pub colour: String,
    /// Texels with this code.
    pub texels: usize,
}

fn css(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// sRGB 8-bit to linear (the canvas is drawn through an sRGB view).
fn linear(c: [u8; 3]) -> [f32; 3] {
    c.map(|v| {
        let s = f32::from(v) / 255.0;
        if s <= 0.04045 { s / 12.92 } else { ((s + 0.055) / 1.055).powf(2.4) }
    })
}

fn viridis(t: f64) -> [f32; 3] {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = (x - i as f64) as f32;
    let (a, b) = (linear(VIRIDIS[i]), linear(VIRIDIS[i + 1]));
    [0, 1, 2].map(|k| a[k] + (b[k] - a[k]) * f)
}

/// The `q` quantile (0..1) of `v`, which it sorts.
fn quantile(v: &mut [f32], q: f64) -> f64 {
    v.sort_by(f32::total_cmp);
    f64::from(v[((v.len() - 1) as f64 * q).round() as usize])
}

/// An overlay's per-texel colours (linear RGB, alpha = opacity where drawn) and legend;
/// the reason when the bundle lacks the map.
pub fn render(bundle: &Bundle, overlay: &Overlay) -> Result<(Vec<[f32; 4]>, Legend), String> {
    let values = bundle.channel(&overlay.map, &overlay.channel).ok_or_else(|| {
        format!("this face has no {} map (channel {}) to overlay", overlay.map, overlay.channel)
    })?;
    let mask = bundle.channel("mask", "Y").unwrap_or(&[]);
    let code = |i: usize| mask.get(i).map_or(1, |m| if m.is_finite() && *m >= 0.0 { *m as u32 } else { 1 });
    let alpha = overlay.opacity as f32;
    if overlay.map == "mask" {
        let mut counts = [0usize; Reason::ALL.len()];
        let colours = (0..values.len())
            .map(|i| {
                let c = code(i).min(Reason::ALL.len() as u32 - 1) as usize;
                counts[c] += 1;
                let [r, g, b] = linear(MASK_COLOURS[c]);
                if c == 0 { [0.0; 4] } else { [r, g, b, alpha] }
            })
            .collect();
        let items = (0..Reason::ALL.len())
            .filter(|&c| counts[c] > 0)
            .map(|c| Category {
                code: c as u32,
                reason: Reason::ALL[c].sentence().into(),
                colour: if c == 0 { "transparent".into() } else { css(MASK_COLOURS[c]) },
                texels: counts[c],
            })
            .collect();
        return Ok((colours, Legend::Categories { title: "mask".into(), items }));
    }
    let mut fitted: Vec<f32> =
        values.iter().enumerate().filter(|(i, v)| code(*i) == 0 && v.is_finite()).map(|(_, v)| *v).collect();
    let (min, max) = if fitted.is_empty() {
        (0.0, 1.0)
    } else {
        let lo = quantile(&mut fitted, 0.02);
        let hi = quantile(&mut fitted, 0.98);
        if hi > lo { (lo, hi) } else { (lo, lo + lo.abs().max(1e-6)) }
    };
    let colours = values
        .iter()
        .enumerate()
        .map(|(i, v)| {
            if code(i) != 0 || !v.is_finite() {
                return [0.0; 4];
            }
            let [r, g, b] = viridis((f64::from(*v) - min) / (max - min));
            [r, g, b, alpha]
        })
        .collect();
    let legend = Legend::Scale {
        title: format!("{} ({})", overlay.map, overlay.channel),
        unit: unit(&overlay.map).into(),
        min,
        max,
        stops: VIRIDIS.iter().map(|c| css(*c)).collect(),
    };
    Ok((colours, legend))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_colour_map_is_finite_and_monotone_in_green_for_every_input() {
        let mut last = -1.0;
        for k in 0..=100 {
            let c = viridis(f64::from(k) / 100.0);
            assert!(c.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)));
            assert!(c[1] >= last, "viridis' green rises");
            last = c[1];
        }
        for t in [f64::NAN, f64::INFINITY, -1e300] {
            assert!(viridis(t).iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn quantiles_ignore_nothing_they_are_given() {
        let mut v = vec![5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(quantile(&mut v, 0.0), 1.0);
        assert_eq!(quantile(&mut v, 1.0), 5.0);
        assert_eq!(quantile(&mut v, 0.5), 3.0);
    }
}
