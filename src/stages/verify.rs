//! Verification of a cage against its model: closed, oriented 2-manifold, no self-intersection,
//! no contact with the model, model strictly inside. Exact predicates (CGAL) decide the geometry.

use crate::ffi::bridge;
use crate::mesh::Mesh;
use serde::Serialize;
use std::collections::BTreeMap;
use thiserror::Error;

/// An internal failure of the checks themselves (not a failed check), or a bad requirement.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum VerifyError {
    /// CGAL threw (a bug, not a failed check).
    #[error("CGAL check failed: {0}")]
    Cgal(String),
    /// A clearance that is not a finite length >= 0.
    #[error("invalid minimum clearance {0}: expected a finite length >= 0")]
    BadClearance(f64),
}

/// What a cage must meet beyond the fixed checks (ours: the paper has no verification step;
/// the fixed checks, closed, oriented 2-manifold, no self-intersection, no contact, model
/// strictly inside, are what every cage this tool writes has passed).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct VerifyParams {
    /// Every cage vertex must be at least this far from the model surface, in model units
    /// (for deformation methods that need room between cage and model). Default 0: strictly
    /// inside is enough.
    pub min_clearance_model_units: f64,
    /// Also measure the sampled Hausdorff distances of the cage handed out (`Metrics`): about
    /// 0.2 s on Homer (5k vertices) and 0.5 s on a 43k-vertex model, so off by default.
    pub hausdorff: bool,
}

impl VerifyParams {
    /// Checks the clearance: a finite length >= 0.
    pub fn validate(&self) -> Result<(), VerifyError> {
        if self.min_clearance_model_units.is_finite() && self.min_clearance_model_units >= 0.0 {
            Ok(())
        } else {
            Err(VerifyError::BadClearance(self.min_clearance_model_units))
        }
    }
}

/// The outcome of every check.
#[derive(Debug, Clone, Serialize)]
pub struct Verification {
    /// Every edge has exactly two incident triangles.
    pub closed: bool,
    /// Every edge is used once in each direction (consistent orientation).
    pub oriented: bool,
    /// Every vertex has a single disk (one fan) of triangles around it, and no triangle repeats
    /// a vertex.
    pub manifold: bool,
    /// Pairs of cage triangles that intersect other than along shared edges and vertices.
    pub self_intersecting_pairs: usize,
    /// Pairs of (cage triangle, model triangle) that meet, touching included.
    pub cage_model_pairs: usize,
    /// Fraction of model vertices strictly inside the cage.
    pub inside_fraction: f64,
    /// Cage volume (positive when oriented outward).
    pub cage_volume: f64,
    /// Distance of each cage vertex to the model surface (not serialized; see metrics).
    #[serde(skip)]
    pub vertex_distances: Vec<f64>,
    /// The clearance every cage vertex had to keep ([`VerifyParams::min_clearance_model_units`]).
    pub min_clearance: f64,
}

impl Verification {
    /// True when the cage is good: all checks passed.
    pub fn passed(&self) -> bool {
        self.failures().is_empty()
    }

    /// One phrase per failed check, with the amount.
    pub fn failures(&self) -> Vec<String> {
        let mut f = Vec::new();
        if !self.closed {
            f.push("not closed".to_string());
        }
        if !self.oriented {
            f.push("not consistently oriented".to_string());
        }
        if !self.manifold {
            f.push("not 2-manifold".to_string());
        }
        if self.self_intersecting_pairs > 0 {
            f.push(format!(
                "{} self-intersecting triangle pairs",
                self.self_intersecting_pairs
            ));
        }
        if self.cage_model_pairs > 0 {
            f.push(format!(
                "{} cage triangles meet model triangles",
                self.cage_model_pairs
            ));
        }
        if self.inside_fraction < 1.0 {
            f.push(format!(
                "only {:.4}% of model vertices inside",
                100.0 * self.inside_fraction
            ));
        }
        if !(self.cage_volume > 0.0) {
            f.push(format!("cage volume {} is not positive", self.cage_volume));
        }
        let nearest = self
            .vertex_distances
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        if nearest < self.min_clearance {
            f.push(format!(
                "a cage vertex is {nearest} from the model, closer than the required clearance {}",
                self.min_clearance
            ));
        }
        f
    }
}

/// What the edges alone tell of a triangle mesh: the first half of [`topology`], and all that
/// a volume needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct EdgeTopology {
    /// Every directed edge has its reverse as often.
    pub closed: bool,
    /// Every directed edge appears once.
    pub oriented: bool,
    /// Some triangle uses one vertex twice.
    pub repeats_vertex: bool,
}

/// The topology of a triangle mesh, as the verification checks it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Topology {
    /// Every edge has exactly two incident triangles.
    pub closed: bool,
    /// Every edge is used once in each direction.
    pub oriented: bool,
    /// Every vertex has a single disk of triangles around it, and no triangle repeats a vertex.
    pub manifold: bool,
}

impl Topology {
    /// Closed, oriented and manifold: a surface that bounds a solid.
    pub fn is_closed_manifold(&self) -> bool {
        self.closed && self.oriented && self.manifold
    }
}

/// The edge topology of a triangle mesh (see [`EdgeTopology`]).
pub(crate) fn edge_topology(mesh: &Mesh) -> EdgeTopology {
    let tris = mesh.triangles();
    let degenerate = tris
        .iter()
        .any(|t| t[0] == t[1] || t[1] == t[2] || t[2] == t[0]);
    // The directed edges, sorted: equal edges are neighbours, and each edge's count is the
    // length of its run (a sorted list is several times faster than a map on dense models).
    let mut directed: Vec<(u32, u32)> = tris
        .iter()
        .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
        .collect();
    directed.sort_unstable();
    let count = |e: (u32, u32)| {
        directed.partition_point(|&x| x <= e) - directed.partition_point(|&x| x < e)
    };
    let oriented = directed.windows(2).all(|w| w[0] != w[1]);
    let closed = directed
        .chunk_by(|a, b| a == b)
        .all(|run| count((run[0].1, run[0].0)) == run.len());
    EdgeTopology {
        closed,
        oriented,
        repeats_vertex: degenerate,
    }
}

/// The topology of a triangle mesh (see [`Topology`]).
pub fn topology(mesh: &Mesh) -> Topology {
    let tris = mesh.triangles();
    let EdgeTopology {
        closed,
        oriented,
        repeats_vertex: degenerate,
    } = edge_topology(mesh);
    // With an oriented closed surface, each vertex's fan is a set of cycles of "next" links;
    // it is a disk when following the links from one corner visits every corner of the vertex.
    let mut manifold = oriented && closed && !degenerate;
    if manifold {
        let mut next: BTreeMap<(u32, u32), u32> = BTreeMap::new(); // (vertex, a) -> b for corner a->b opposite
        let mut corners: BTreeMap<u32, usize> = BTreeMap::new();
        for t in tris {
            for k in 0..3 {
                let (v, a, b) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                next.insert((v, a), b);
                *corners.entry(v).or_insert(0) += 1;
            }
        }
        for (&v, &count) in &corners {
            let start = *next
                .range((v, 0)..=(v, u32::MAX))
                .next()
                .expect("vertex has a corner")
                .0;
            let mut a = start.1;
            let mut steps = 0;
            loop {
                a = next[&(v, a)];
                steps += 1;
                if a == start.1 || steps > count {
                    break;
                }
            }
            if steps != count {
                manifold = false;
                break;
            }
        }
    }
    Topology {
        closed,
        oriented,
        manifold,
    }
}

/// Probes for the inside test: one vertex per connected component of the model's triangles
/// (with no cage-model contact, a connected surface cannot cross the cage, so one probe decides
/// the whole component), and every vertex used by no triangle. Returns (probe, weight) pairs,
/// the weight being the number of vertices the probe speaks for.
pub(crate) fn probes(model: &Mesh) -> Vec<(u32, usize)> {
    let mut groups: BTreeMap<u32, usize> = BTreeMap::new();
    for root in model.vertex_components() {
        *groups.entry(root).or_insert(0) += 1;
    }
    groups.into_iter().collect()
}

/// Runs every check of `cage` against `model`, with the default requirements.
pub fn verify(cage: &Mesh, model: &Mesh) -> Result<Verification, VerifyError> {
    verify_with(cage, model, &VerifyParams::default())
}

/// Runs every check of `cage` against `model`, with the requirements of `params`.
pub fn verify_with(
    cage: &Mesh,
    model: &Mesh,
    params: &VerifyParams,
) -> Result<Verification, VerifyError> {
    params.validate()?;
    let Topology {
        closed,
        oriented,
        manifold,
    } = topology(cage);
    let cage_volume = cage.signed_volume();
    if !(closed && oriented && manifold) {
        // The geometric checks need a valid surface; the topology failure already condemns it.
        return Ok(Verification {
            closed,
            oriented,
            manifold,
            self_intersecting_pairs: 0,
            cage_model_pairs: 0,
            inside_fraction: 0.0,
            cage_volume,
            vertex_distances: Vec::new(),
            min_clearance: params.min_clearance_model_units,
        });
    }
    let (cp, ct) = (cage.flat_positions(), cage.flat_triangles());
    let (mp, mt) = (model.flat_positions(), model.flat_triangles());
    let probes = probes(model);
    let probe_ids: Vec<u32> = probes.iter().map(|p| p.0).collect();
    let check = bridge::check_cage(&cp, &ct, &mp, &mt, &probe_ids)
        .map_err(|e| VerifyError::Cgal(e.what().to_string()))?;
    let outside_weight: usize = check
        .outside_probes
        .iter()
        .map(|&i| probes[i as usize].1)
        .sum();
    let total = model.positions().len();
    Ok(Verification {
        closed,
        oriented,
        manifold,
        self_intersecting_pairs: check.self_intersecting_pairs,
        cage_model_pairs: check.cage_model_pairs,
        inside_fraction: (total - outside_weight) as f64 / total as f64,
        cage_volume,
        vertex_distances: check.vertex_distances,
        min_clearance: params.min_clearance_model_units,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::cuboid;

    #[test]
    fn a_cage_too_close_to_the_model_fails_a_clearance() {
        let model = cuboid([0.0; 3], [1.0; 3]);
        let cage = cuboid([-0.1; 3], [1.1; 3]);
        // Every cage corner is sqrt(3) * 0.1 from the model's nearest corner.
        let gap = 3f64.sqrt() * 0.1;
        let loose = VerifyParams {
            min_clearance_model_units: 0.9 * gap,
            ..Default::default()
        };
        assert!(verify_with(&cage, &model, &loose).unwrap().passed());
        let strict = VerifyParams {
            min_clearance_model_units: 1.1 * gap,
            ..Default::default()
        };
        let v = verify_with(&cage, &model, &strict).unwrap();
        assert!(!v.passed());
        assert!(v.failures()[0].contains("clearance"), "{:?}", v.failures());
        let bad = VerifyParams {
            min_clearance_model_units: f64::NAN,
            ..Default::default()
        };
        assert!(verify_with(&cage, &model, &bad).is_err());
    }

    #[test]
    fn a_box_around_a_box_passes() {
        let model = cuboid([0.0; 3], [1.0; 3]);
        let cage = cuboid([-0.1; 3], [1.1; 3]);
        let v = verify(&cage, &model).unwrap();
        assert!(v.passed(), "{:?}", v.failures());
        assert!(v
            .vertex_distances
            .iter()
            .all(|&d| (d - 0.1 * 3f64.sqrt()).abs() < 1e-12));
    }

    #[test]
    fn a_cage_that_cuts_the_model_fails() {
        let model = cuboid([0.0; 3], [1.0; 3]);
        let cage = cuboid([-0.1; 3], [0.5, 1.1, 1.1]);
        let v = verify(&cage, &model).unwrap();
        assert!(v.cage_model_pairs > 0);
        assert!(!v.passed());
    }

    #[test]
    fn a_touching_cage_fails() {
        let model = cuboid([0.0; 3], [1.0; 3]);
        let cage = cuboid([0.0, -0.1, -0.1], [1.1; 3]);
        let v = verify(&cage, &model).unwrap();
        assert!(v.cage_model_pairs > 0, "touching counts as meeting");
    }

    #[test]
    fn a_model_outside_the_cage_fails() {
        let model = cuboid([5.0; 3], [6.0; 3]);
        let cage = cuboid([0.0; 3], [1.0; 3]);
        let v = verify(&cage, &model).unwrap();
        assert_eq!(v.cage_model_pairs, 0);
        assert_eq!(v.inside_fraction, 0.0);
        assert!(!v.passed());
    }

    #[test]
    fn two_interpenetrating_boxes_self_intersect() {
        let a = cuboid([0.0; 3], [2.0; 3]);
        let b = cuboid([1.0; 3], [3.0; 3]);
        let n = a.positions().len() as u32;
        let positions = [a.positions(), b.positions()].concat();
        let triangles = a
            .triangles()
            .iter()
            .copied()
            .chain(b.triangles().iter().map(|t| t.map(|i| i + n)))
            .collect();
        let cage = Mesh::new(positions, triangles).unwrap();
        let model = cuboid([1.4; 3], [1.6; 3]);
        let v = verify(&cage, &model).unwrap();
        assert!(v.self_intersecting_pairs > 0);
    }

    #[test]
    fn an_open_or_flipped_cage_fails_topology() {
        let model = cuboid([0.0; 3], [1.0; 3]);
        let cage = cuboid([-0.1; 3], [1.1; 3]);
        let open = Mesh::new(cage.positions().to_vec(), cage.triangles()[1..].to_vec()).unwrap();
        assert!(!verify(&open, &model).unwrap().closed);
        let mut tris = cage.triangles().to_vec();
        tris[0].swap(1, 2);
        let flipped = Mesh::new(cage.positions().to_vec(), tris).unwrap();
        assert!(!verify(&flipped, &model).unwrap().oriented);
    }
}
