//! What a camera records: the transport model toward a direction. A Monte Carlo table
//! with exit bands (docs/mc-table-format.md) yields, per view node, the table of the
//! radiance toward that direction ([`dipolar_core::McTable::toward`]); the simulator
//! renders each pixel with its node's table and the fit matches each pixel against
//! tables toward its node. Nodes are uniform in `cos^2` (as the bands are), derived on
//! first use and kept for the program (tables are `'static` in a [`Model`]).
//!
//! The dipole predicts no direction (its profile is the exitance's shape, and a camera
//! at any angle sees it so), nor does a table without bands: both are returned as they are.

use dipolar_core::{McTable, Model};
use std::sync::{Mutex, OnceLock};

/// View nodes of the simulator: a quarter of a band apart (`cos^2` steps of 1/32), so
/// rendering at the nearest node moves what a pixel records by a small part of what
/// the band-to-band interpolation already spans.
pub const RENDER_NODES: usize = 32;

/// View groups of the fit: the simulator's nodes (`cos^2` steps of 1/32), each fitted
/// with tables toward its centre. Near the normal what a camera records changes fast
/// with the angle (toward the exact angle, not the band's mean: `McTable::toward`), so
/// groups a band wide read our own plane0-skin1 capture's green `ld` 3 % short at 16
/// groups; 32 groups cost about 0.45 s of tables each (docs/performance.md).
pub const FIT_NODES: usize = RENDER_NODES;

/// The node of `nodes` (uniform in `cos^2`) nearest to `cos_view`.
pub fn node(cos_view: f64, nodes: usize) -> usize {
    let c = if cos_view.is_finite() { cos_view.clamp(0.0, 1.0) } else { 1.0 };
    ((c * c * nodes as f64) as usize).min(nodes - 1)
}

/// The cosine at the centre of node `node` of `nodes`.
pub fn node_cos(node: usize, nodes: usize) -> f64 {
    ((node as f64 + 0.5) / nodes as f64).sqrt()
}

/// Whether `model` can say what a camera at an angle records.
pub fn resolves_views(model: Model) -> bool {
    matches!(model, Model::MonteCarlo(t) if t.spec().views > 1)
}

/// A model's views at `nodes` nodes, resolved once: callers that ask per pixel (the
/// simulator, in parallel) keep one and take no lock per call.
#[derive(Clone, Copy)]
pub struct Views {
    model: Model,
    nodes: usize,
    /// The table with exit bands and its derived tables; `None`: the model as it is.
    family: Option<(&'static McTable, Family)>,
}

impl Views {
    /// `model`'s views at `nodes` (>= 1) nodes uniform in `cos^2`.
    pub fn new(model: Model, nodes: usize) -> Self {
        let nodes = nodes.max(1);
        let family = match model {
            Model::MonteCarlo(base) if base.spec().views > 1 => Some((base, family(base, nodes))),
            _ => None,
        };
        Self { model, nodes, family }
    }

    /// The model toward node `node`: for a Monte Carlo table with exit bands the
    /// (cached) table of what a camera there records; any other model as it is.
    pub fn at_node(&self, node: usize) -> Model {
        let Some((base, family)) = self.family else { return self.model };
        let node = node.min(self.nodes - 1);
        Model::MonteCarlo(family[node].get_or_init(|| {
            let table =
                base.toward(node_cos(node, self.nodes)).expect("a table with bands and a cosine in (0, 1]");
            Box::leak(Box::new(table))
        }))
    }

    /// The model toward the nearest node to `cos_view`.
    pub fn toward(&self, cos_view: f64) -> Model {
        self.at_node(node(cos_view, self.nodes))
    }
}

/// `model` toward node `node` of `nodes` ([`Views::at_node`]).
pub fn toward_node(model: Model, node: usize, nodes: usize) -> Model {
    Views::new(model, nodes).at_node(node)
}

/// `model` toward the nearest of `nodes` view nodes to `cos_view` ([`Views::toward`]).
pub fn toward(model: Model, cos_view: f64, nodes: usize) -> Model {
    Views::new(model, nodes).toward(cos_view)
}

type Family = &'static [OnceLock<&'static McTable>];

/// The derived tables of `base` at `nodes` nodes, made (empty) once per program.
fn family(base: &'static McTable, nodes: usize) -> Family {
    static FAMILIES: Mutex<Vec<(usize, usize, Family)>> = Mutex::new(Vec::new());
    let key = base as *const McTable as usize;
    let mut families = FAMILIES.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, _, f)) = families.iter().find(|(k, n, _)| *k == key && *n == nodes) {
        return f;
    }
    let f: Family = Box::leak((0..nodes).map(|_| OnceLock::new()).collect::<Vec<_>>().into_boxed_slice());
    families.push((key, nodes, f));
    f
}

#[cfg(test)]
mod tests {
    use super::*;
    use dipolar_core::Medium;

    #[test]
    fn nodes_cover_every_cosine_and_tables_are_made_once() {
        assert_eq!(node(1.0, 8), 7);
        assert_eq!(node(0.0, 8), 0);
        assert_eq!(node(f64::NAN, 8), 7);
        assert_eq!(node(node_cos(3, 8), 8), 3);
        let mc = Model::monte_carlo();
        assert!(resolves_views(mc) && !resolves_views(Model::Dipole));
        let (a, b) = (toward(mc, 0.995, FIT_NODES), toward(mc, 0.991, FIT_NODES));
        assert_eq!(a, b, "one node, one table");
        assert_ne!(a, mc);
        assert_eq!(toward(Model::Dipole, 0.5, FIT_NODES), Model::Dipole);
        // Skin1 red at eta 1.3: a Lambertian exit of the same exitance would read 0.4396
        // at every angle; a camera sees 0.357 in the grazing band (cos^2 < 1/8), 0.458 at
        // 48 degrees, 0.447 on the normal (the bands' mean is the exitance: core tests).
        let rd = |m: Model| Medium::from_coefficients_in(m, 0.032, 0.74, 1.3).unwrap().rd();
        let bands: Vec<f64> = (0..8).map(|n| rd(toward_node(mc, n, 8))).collect();
        let all = rd(mc);
        assert!(bands[7] > 1.01 * all && bands[0] < 0.85 * all && bands[3] > bands[7], "{bands:?} {all}");
        let (seen, all) = (
            Medium::from_coefficients_in(a, 0.032, 0.74, 1.3).unwrap(),
            Medium::from_coefficients_in(mc, 0.032, 0.74, 1.3).unwrap(),
        );
        assert!(seen.transfer_ratio(0.5) > all.transfer_ratio(0.5), "a camera sees a sharper profile");
    }
}
