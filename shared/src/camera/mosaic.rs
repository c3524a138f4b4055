//! A colour-mosaic camera (docs/method.md section 4, "A colour-mosaic camera"): each
//! photosite records one colour through a Bayer filter array, and the other two are
//! interpolated from its neighbours. The one owner of the filter layouts and of the
//! demosaicing method, for `dipolar capture` (a Bayer camera's frames) and the
//! simulator's `bayer` effect (the same frames rendered), so a simulated mosaic costs
//! the fit exactly what a real one does.
//!
//! The method is Malvar, He and Cutler's linear interpolation ("High-quality linear
//! interpolation for demosaicing of Bayer-patterned color images", ICASSP 2004): the
//! bilinear estimate of a missing colour corrected by the Laplacian of the colour the
//! photosite did record, through four fixed 5 x 5 kernels (their Figure 2, gains
//! alpha = 1/2, beta = 5/8, gamma = 3/4). It is linear, so noise stays unbiased and the
//! HDR merge stays exact, and it needs no tuning. Borders are mirrored about the edge
//! pixel (reflect-101), which keeps every mirrored photosite's colour.
//!
//! Readings are linear fractions of full scale (`f32`: image data, not physics). A
//! photosite at or above the clipping level taints every pixel whose kernels read it:
//! those pixels read full scale (1) in every colour, so the HDR merge takes them from a
//! shorter exposure instead of trusting an interpolation of a clipped value. A
//! non-finite photosite makes the pixels around it non-finite (the merge flags them).

use alloc::vec;
use alloc::vec::Vec;

/// A Bayer filter layout, by GenICam's names (`BayerRG8`...): the colours of the first
/// row's first two photosites. The second row swaps green and the other colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cfa {
    /// `R G` / `G B`.
    Rg,
    /// `G R` / `B G`.
    Gr,
    /// `G B` / `R G`.
    Gb,
    /// `B G` / `G R`.
    Bg,
}

/// The demosaicing methods Dipolar knows (one so far), by the name files record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Demosaic {
    /// Malvar, He and Cutler 2004 (the module's documentation).
    MalvarHeCutler,
}

impl Demosaic {
    /// The name capture manifests record.
    pub fn name(self) -> &'static str {
        match self {
            Self::MalvarHeCutler => "malvar-he-cutler-2004",
        }
    }

    /// The method named `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        (name == Self::MalvarHeCutler.name()).then_some(Self::MalvarHeCutler)
    }
}

impl Cfa {
    /// Every layout.
    pub const ALL: [Cfa; 4] = [Cfa::Rg, Cfa::Gr, Cfa::Gb, Cfa::Bg];

    /// GenICam's two letters (`RG`, `GR`, `GB`, `BG`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Rg => "RG",
            Self::Gr => "GR",
            Self::Gb => "GB",
            Self::Bg => "BG",
        }
    }

    /// The layout of GenICam's two letters.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The colour (0 red, 1 green, 2 blue) of the photosite at column `x`, row `y`.
    pub fn channel_at(self, x: usize, y: usize) -> usize {
        // The red photosite's position in the 2 x 2 tile; blue is diagonal to it.
        let (rx, ry) = match self {
            Self::Rg => (0, 0),
            Self::Gr => (1, 0),
            Self::Gb => (0, 1),
            Self::Bg => (1, 1),
        };
        match ((x & 1) == rx, (y & 1) == ry) {
            (true, true) => 0,
            (false, false) => 2,
            _ => 1,
        }
    }

    /// The mosaic a camera with this filter records of `rgb` (row-major, `width` wide):
    /// each photosite keeps its own colour.
    pub fn sample(self, rgb: &[[f32; 3]], width: usize) -> Vec<f32> {
        rgb.iter()
            .enumerate()
            .map(|(i, px)| px[self.channel_at(i % width.max(1), i / width.max(1))])
            .collect()
    }
}

/// `(dx, dy, weight x 8)` of a kernel.
type Kernel = &'static [(isize, isize, f32)];

/// Green at a red or blue photosite.
const GREEN_AT_RB: Kernel = &[
    (0, 0, 4.0),
    (-1, 0, 2.0),
    (1, 0, 2.0),
    (0, -1, 2.0),
    (0, 1, 2.0),
    (-2, 0, -1.0),
    (2, 0, -1.0),
    (0, -2, -1.0),
    (0, 2, -1.0),
];

/// At a green photosite, the colour of its left and right neighbours.
const ALONG_ROW: Kernel = &[
    (0, 0, 5.0),
    (-1, 0, 4.0),
    (1, 0, 4.0),
    (-2, 0, -1.0),
    (2, 0, -1.0),
    (-1, -1, -1.0),
    (1, -1, -1.0),
    (-1, 1, -1.0),
    (1, 1, -1.0),
    (0, -2, 0.5),
    (0, 2, 0.5),
];

/// At a green photosite, the colour of its upper and lower neighbours.
const ALONG_COLUMN: Kernel = &[
    (0, 0, 5.0),
    (0, -1, 4.0),
    (0, 1, 4.0),
    (0, -2, -1.0),
    (0, 2, -1.0),
    (-1, -1, -1.0),
    (1, -1, -1.0),
    (-1, 1, -1.0),
    (1, 1, -1.0),
    (-2, 0, 0.5),
    (2, 0, 0.5),
];

/// Red at a blue photosite, or blue at a red one (the diagonal neighbours' colour).
const DIAGONAL: Kernel = &[
    (0, 0, 6.0),
    (-1, -1, 2.0),
    (1, -1, 2.0),
    (-1, 1, 2.0),
    (1, 1, 2.0),
    (-2, 0, -1.5),
    (2, 0, -1.5),
    (0, -2, -1.5),
    (0, 2, -1.5),
];

/// How far the kernels reach, photosites.
pub const REACH: usize = 2;

/// Index `i + d` mirrored into `0..n` about the edge pixels (reflect-101: `-1 -> 1`,
/// `n -> n - 2`), which keeps parity and so the photosite's colour. A line of one
/// pixel clamps (no mirror exists; its colours are then a best effort).
fn mirror(i: usize, d: isize, n: usize) -> usize {
    if n < 2 {
        return 0;
    }
    let period = 2 * (n - 1) as isize;
    let j = (i as isize + d).rem_euclid(period);
    (if j < n as isize { j } else { period - j }) as usize
}

/// The full-colour image of a `width x height` `mosaic` recorded through `cfa`,
/// demosaiced by [`Demosaic::MalvarHeCutler`]. Photosites at or above `clip` (when
/// given: the frame's saturation level) make every pixel within [`REACH`] read full
/// scale, 1, in every colour (above any level a reader takes as saturated, whatever the
/// frame's quantisation). A mosaic shorter than `width x height` yields what it holds of
/// whole rows.
pub fn demosaic(mosaic: &[f32], width: usize, height: usize, cfa: Cfa, clip: Option<f32>) -> Vec<[f32; 3]> {
    let height = height.min(mosaic.len() / width.max(1));
    let mut out = vec![[0f32; 3]; width * height];
    demosaic_rows(mosaic, width, height, cfa, clip, 0, &mut out);
    out
}

/// [`demosaic`] of the rows from `first_row` that `out` holds (`out.len() / width`
/// rows), reading whatever rows of the whole `mosaic` they need: for callers that
/// share the work out by bands of rows.
pub fn demosaic_rows(
    mosaic: &[f32],
    width: usize,
    height: usize,
    cfa: Cfa,
    clip: Option<f32>,
    first_row: usize,
    out: &mut [[f32; 3]],
) {
    if width == 0 || height == 0 {
        return;
    }
    let at = |x: usize, y: usize, (dx, dy, _): (isize, isize, f32)| {
        mosaic[mirror(y, dy, height) * width + mirror(x, dx, width)]
    };
    let apply =
        |x: usize, y: usize, kernel: Kernel| kernel.iter().map(|&k| k.2 * at(x, y, k)).sum::<f32>() * 0.125;
    // Rows holding a clipped photosite, over the rows the kernels read (mirrored ones
    // included): most rows have none, and their pixels skip the 5 x 5 look.
    let rows_read = first_row.saturating_sub(REACH)..(first_row + out.len() / width + REACH).min(height);
    let clipped_rows: Vec<bool> = match clip {
        Some(clip) => {
            rows_read.clone().map(|y| mosaic[y * width..(y + 1) * width].iter().any(|&v| v >= clip)).collect()
        }
        None => Vec::new(),
    };
    let near_clipped = |y: usize| {
        (-(REACH as isize)..=REACH as isize)
            .any(|dy| clipped_rows.get(mirror(y, dy, height).wrapping_sub(rows_read.start)) == Some(&true))
    };
    for (r, row) in out.chunks_exact_mut(width).enumerate() {
        let y = first_row + r;
        if y >= height {
            break;
        }
        let check = clip.filter(|_| near_clipped(y));
        for (x, px) in row.iter_mut().enumerate() {
            let own = cfa.channel_at(x, y);
            px[own] = mosaic[y * width + x];
            if own == 1 {
                px[cfa.channel_at(x + 1, y)] = apply(x, y, ALONG_ROW);
                px[cfa.channel_at(x, y + 1)] = apply(x, y, ALONG_COLUMN);
            } else {
                px[1] = apply(x, y, GREEN_AT_RB);
                px[2 - own] = apply(x, y, DIAGONAL);
            }
            if let Some(clip) = check {
                let tainted = (-(REACH as isize)..=REACH as isize)
                    .any(|dy| (-(REACH as isize)..=REACH as isize).any(|dx| at(x, y, (dx, dy, 0.0)) >= clip));
                if tainted {
                    *px = [1.0; 3];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn image(width: usize, height: usize, f: impl Fn(f32, f32) -> [f32; 3]) -> Vec<[f32; 3]> {
        (0..width * height).map(|i| f((i % width) as f32, (i / width) as f32)).collect()
    }

    #[test]
    fn layouts_follow_genicam_names() {
        for cfa in Cfa::ALL {
            let first_two: String =
                (0..2).map(|x| ["R", "G", "B"][cfa.channel_at(x, 0)]).collect::<Vec<_>>().concat();
            assert_eq!(first_two, cfa.name());
            assert_eq!(Cfa::from_name(cfa.name()), Some(cfa));
            // Each 2 x 2 tile: one red, two greens, one blue.
            let mut counts = [0; 3];
            for (x, y) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                counts[cfa.channel_at(x + 6, y + 4)] += 1;
            }
            assert_eq!(counts, [1, 2, 1]);
        }
        assert_eq!(Demosaic::from_name("malvar-he-cutler-2004"), Some(Demosaic::MalvarHeCutler));
        assert_eq!(Cfa::from_name("RGB"), None);
    }

    #[test]
    fn every_kernel_passes_a_constant_unchanged() {
        for kernel in [GREEN_AT_RB, ALONG_ROW, ALONG_COLUMN, DIAGONAL] {
            assert_eq!(kernel.iter().map(|k| k.2).sum::<f32>(), 8.0);
            // Symmetric: no shift of a stripe's phase.
            for &(dx, dy, w) in kernel {
                assert!(kernel.contains(&(-dx, -dy, w)));
            }
        }
    }

    #[test]
    fn mirroring_keeps_each_photosites_colour() {
        for n in [2usize, 3, 4, 7] {
            for i in 0..n {
                for d in -2..=2isize {
                    let j = mirror(i, d, n);
                    assert!(j < n);
                    assert_eq!((i as isize + d).rem_euclid(2), j as isize % 2, "n {n} i {i} d {d}");
                }
            }
        }
    }

    #[test]
    fn clipped_photosites_taint_their_neighbourhood_only() {
        let (w, h) = (12, 10);
        let mut mosaic = vec![0.3f32; w * h];
        mosaic[5 * w + 6] = 1.0;
        let out = demosaic(&mosaic, w, h, Cfa::Rg, Some(0.999));
        for y in 0..h {
            for x in 0..w {
                let near = x.abs_diff(6) <= REACH && y.abs_diff(5) <= REACH;
                let expected = if near { [1.0; 3] } else { [0.3; 3] };
                let got = out[y * w + x];
                assert!(got.iter().zip(expected).all(|(g, e)| (g - e).abs() < 1e-6), "{x} {y}: {got:?}");
            }
        }
        // Without a clipping level the same mosaic stays linear (a simulator without saturation).
        let linear = demosaic(&mosaic, w, h, Cfa::Rg, None);
        assert!(linear.iter().flatten().any(|&v| v > 0.3 && v < 1.0));
    }

    #[test]
    fn a_non_finite_photosite_stays_local() {
        let (w, h) = (9, 9);
        let mut mosaic = vec![0.5f32; w * h];
        mosaic[4 * w + 4] = f32::NAN;
        let out = demosaic(&mosaic, w, h, Cfa::Gb, Some(0.999));
        for y in 0..h {
            for x in 0..w {
                let finite = out[y * w + x].iter().all(|v| v.is_finite());
                let far = x.abs_diff(4) > REACH || y.abs_diff(4) > REACH;
                if far {
                    assert!(finite, "{x} {y}");
                }
            }
        }
        assert!(!out[4 * w + 4].iter().all(|v| v.is_finite()), "the pixel itself is not made up");
    }

    #[test]
    fn bands_of_rows_demosaic_as_the_whole() {
        let (w, h) = (11, 13);
        let rgb = image(w, h, |x, y| [(x * 0.37).sin().abs(), (y * 0.21).cos().abs(), 0.1 * x + 0.05 * y]);
        let mosaic = Cfa::Bg.sample(&rgb, w);
        let whole = demosaic(&mosaic, w, h, Cfa::Bg, Some(0.999));
        let mut banded = vec![[0f32; 3]; w * h];
        for (b, band) in banded.chunks_mut(4 * w).enumerate() {
            demosaic_rows(&mosaic, w, h, Cfa::Bg, Some(0.999), 4 * b, band);
        }
        assert_eq!(whole, banded);
    }

    proptest! {
        /// Grey and colour ramps (the colour differences linear) come back exactly away
        /// from the borders, whatever the layout: the kernels' Laplacian correction is
        /// exact for them, and a constant is exact everywhere.
        #[test]
        fn smooth_colour_comes_back(
            base in prop::array::uniform3(0.0f32..1.0),
            slope_x in prop::array::uniform3(-0.02f32..0.02),
            slope_y in prop::array::uniform3(-0.02f32..0.02),
            layout in 0usize..4,
        ) {
            let (w, h) = (14, 12);
            let cfa = Cfa::ALL[layout];
            let rgb = image(w, h, |x, y| [0, 1, 2].map(|c| base[c] + slope_x[c] * x + slope_y[c] * y));
            let out = demosaic(&cfa.sample(&rgb, w), w, h, cfa, None);
            for y in REACH..h - REACH {
                for x in REACH..w - REACH {
                    for c in 0..3 {
                        let (got, want) = (out[y * w + x][c], rgb[y * w + x][c]);
                        prop_assert!((got - want).abs() < 1e-5, "{:?} ({x}, {y}) {c}: {got} vs {want}", cfa);
                    }
                }
            }
            let flat = demosaic(&cfa.sample(&image(w, h, |_, _| base), w), w, h, cfa, None);
            for px in &flat {
                for c in 0..3 {
                    prop_assert!((px[c] - base[c]).abs() < 1e-5);
                }
            }
        }

        /// Any finite readings give finite colours, bounded by the kernels' absolute
        /// gains (at most 2x the largest reading), and the photosite's own colour is
        /// its reading: nothing is invented where it was measured.
        #[test]
        fn any_finite_mosaic_gives_bounded_colours(
            readings in prop::collection::vec(0.0f32..1.0, 5 * 7),
            layout in 0usize..4,
        ) {
            let (w, h) = (7, 5);
            let cfa = Cfa::ALL[layout];
            let out = demosaic(&readings, w, h, cfa, None);
            for (i, px) in out.iter().enumerate() {
                prop_assert!(px.iter().all(|v| v.is_finite() && v.abs() <= 2.0));
                prop_assert_eq!(px[cfa.channel_at(i % w, i / w)], readings[i]);
            }
        }
    }
}
