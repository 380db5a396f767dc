//! Verification of a cage against its model: closed, oriented 2-manifold, no self-intersection,
//! no contact with the model, model strictly inside. Exact predicates (CGAL) decide the geometry.

use crate::ffi::bridge;
use crate::mesh::Mesh;
use crate::stages::metrics::gaps::{GapParams, GapParamsError};
use crate::stages::model::ModelContext;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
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
    /// Gap sizes that cannot be measured.
    #[error(transparent)]
    BadGaps(GapParamsError),
}

/// What a cage must meet beyond the fixed checks (ours: the paper has no verification step;
/// the fixed checks, closed, oriented 2-manifold, no self-intersection, no contact, model
/// strictly inside, are what every cage this tool writes has passed).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VerifyParams {
    /// Every cage vertex must be at least this far from the model surface, in model units
    /// (for deformation methods that need room between cage and model). Default 0: strictly
    /// inside is enough.
    pub min_clearance_model_units: f64,
    /// Also measure the sampled Hausdorff distances of the cage handed out (`Metrics`): about
    /// 0.2 s on Homer (5k vertices) and 0.5 s on a 43k-vertex model, so off by default.
    pub hausdorff: bool,
    /// What makes a gap point, for the bridged gaps of `Metrics` (ours, DESIGN "Metrics").
    #[serde(default)]
    pub gaps: GapParams,
}

impl VerifyParams {
    /// Checks the clearance (a finite length >= 0) and the gap sizes.
    pub fn validate(&self) -> Result<(), VerifyError> {
        if !(self.min_clearance_model_units.is_finite() && self.min_clearance_model_units >= 0.0) {
            return Err(VerifyError::BadClearance(self.min_clearance_model_units));
        }
        self.gaps.validate().map_err(VerifyError::BadGaps)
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
    /// Where and by how much the cage fails; `None` when it passes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diagnosis: Option<Diagnosis>,
}

impl Verification {
    /// True when the cage is good: all checks passed.
    pub fn passed(&self) -> bool {
        self.failures().is_empty()
    }

    /// The smallest distance of a cage vertex to the model (infinite for a cage without one).
    pub fn nearest_vertex(&self) -> f64 {
        self.vertex_distances
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether a cage vertex is nearer to the model than the clearance asked for.
    pub fn too_near(&self) -> bool {
        self.nearest_vertex() < self.min_clearance
    }

    /// One phrase per failed check, with the amount (and, from the diagnosis, where).
    pub fn failures(&self) -> Vec<String> {
        let d = self.diagnosis.as_ref();
        let detail = |text: Option<String>| text.map(|t| format!(" ({t})")).unwrap_or_default();
        let mut f = Vec::new();
        if !self.closed {
            f.push(format!(
                "not closed{}",
                detail(d.map(|d| if d.open_edges == 0 {
                    "no triangles".to_string()
                } else {
                    format!("{} edges not shared by exactly two triangles", d.open_edges)
                }))
            ));
        }
        if !self.oriented {
            f.push(format!(
                "not consistently oriented{}",
                detail(d.filter(|d| d.misoriented_edges > 0).map(|d| format!(
                    "{} edges run the same way by both their triangles",
                    d.misoriented_edges
                )))
            ));
        }
        if !self.manifold {
            f.push(format!(
                "not 2-manifold{}",
                detail(d.and_then(|d| d.nonmanifold_vertices).map(|n| format!(
                    "{n} vertices without a single disk of triangles around them"
                )))
            ));
        }
        if self.self_intersecting_pairs > 0 {
            f.push(format!(
                "{} self-intersecting triangle pairs{}",
                self.self_intersecting_pairs,
                detail(d.and_then(|d| d.worst_self_intersection).map(|w| format!(
                    "worst: triangles {} and {}, crossing over {:.3e}",
                    w.triangles[0], w.triangles[1], w.extent
                )))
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
                "only {:.4}% of model vertices inside{}",
                100.0 * self.inside_fraction,
                detail(d.and_then(|d| d.farthest_outside.map(|far| format!(
                    "{} outside or on the cage; the farthest, vertex {}, {:.3e} from it",
                    d.outside_vertices, far.vertex, far.distance
                ))))
            ));
        }
        if !(self.cage_volume > 0.0) {
            f.push(format!("cage volume {} is not positive", self.cage_volume));
        }
        if self.too_near() {
            f.push(format!(
                "a cage vertex is {} from the model, closer than the required clearance {}",
                self.nearest_vertex(),
                self.min_clearance
            ));
        }
        f
    }
}

/// Where a failed cage fails, and by how much (ours). Only a cage that fails gets one; every
/// model vertex is tested then, not only one probe per part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnosis {
    /// Edges not shared by exactly two triangles.
    pub open_edges: usize,
    /// Edges shared by two triangles that run them the same way.
    pub misoriented_edges: usize,
    /// Vertices whose triangles do not make a single disk; `None` when the edges already fail
    /// (the fans are only defined on a closed, oriented surface).
    pub nonmanifold_vertices: Option<usize>,
    /// The self-intersecting pair whose intersection reaches farthest.
    pub worst_self_intersection: Option<TrianglePair>,
    /// Model vertices not strictly inside the cage (on it or outside).
    pub outside_vertices: usize,
    /// The model vertex farthest from the cage surface among those not strictly inside.
    pub farthest_outside: Option<VertexDistance>,
    /// The cage vertex nearest to the model surface.
    pub nearest_cage_vertex: Option<VertexDistance>,
}

/// Two triangles (indices into the cage's triangles, lowest first) and how far their
/// intersection reaches, in model units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrianglePair {
    /// The two triangle indices.
    pub triangles: [u32; 2],
    /// The largest distance between two points of the intersection (rounded construction).
    pub extent: f64,
}

/// A vertex (an index into its mesh's positions) and a distance, in model units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VertexDistance {
    /// The vertex index.
    pub vertex: u32,
    /// The distance.
    pub distance: f64,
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
    /// Every edge has exactly two incident triangles, and there is at least one triangle (a
    /// mesh without any bounds nothing; the exact checks need a surface).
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
    // Each directed edge a -> b as the key of its ends (smaller first), in the list of its
    // direction (a < b, a > b, or a loop a -> a): a closed mesh has every edge as often in both
    // lists, so the two sorted lists are equal, and an oriented one repeats no key within a
    // list. Two sorts and a linear pass, no search per edge (a binary search for each edge's
    // reverse cost more than the sort on a dense model).
    let key = |a: u32, b: u32| (u64::from(a) << 32) | u64::from(b);
    let mut forward = Vec::with_capacity(tris.len() * 3 / 2 + 1);
    let mut backward = Vec::with_capacity(tris.len() * 3 / 2 + 1);
    let mut loops = Vec::new();
    for t in tris {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            match a.cmp(&b) {
                std::cmp::Ordering::Less => forward.push(key(a, b)),
                std::cmp::Ordering::Greater => backward.push(key(b, a)),
                std::cmp::Ordering::Equal => loops.push(a),
            }
        }
    }
    forward.sort_unstable();
    backward.sort_unstable();
    loops.sort_unstable();
    let repeats = |v: &[u64]| v.windows(2).any(|w| w[0] == w[1]);
    let oriented =
        !repeats(&forward) && !repeats(&backward) && !loops.windows(2).any(|w| w[0] == w[1]);
    let closed = forward == backward;
    EdgeTopology {
        closed,
        oriented,
        repeats_vertex: degenerate,
    }
}

/// The topology of a triangle mesh (see [`Topology`]).
pub fn topology(mesh: &Mesh) -> Topology {
    let EdgeTopology {
        closed,
        oriented,
        repeats_vertex,
    } = edge_topology(mesh);
    let closed = closed && !mesh.triangles().is_empty();
    let manifold =
        oriented && closed && !repeats_vertex && nonmanifold_vertices(mesh.triangles()) == 0;
    Topology {
        closed,
        oriented,
        manifold,
    }
}

/// The vertices of a closed, oriented surface whose triangles do not make one disk around them.
fn nonmanifold_vertices(tris: &[[u32; 3]]) -> usize {
    // With an oriented closed surface, each vertex's fan is a set of cycles of "next" links;
    // it is a disk when following the links from one corner visits every corner of the vertex.
    let mut next: BTreeMap<(u32, u32), u32> = BTreeMap::new(); // (vertex, a) -> b for corner a->b opposite
    let mut corners: BTreeMap<u32, usize> = BTreeMap::new();
    for t in tris {
        for k in 0..3 {
            let (v, a, b) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
            next.insert((v, a), b);
            *corners.entry(v).or_insert(0) += 1;
        }
    }
    corners
        .iter()
        .filter(|&(&v, &count)| {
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
            steps != count
        })
        .count()
}

/// How a surface fails the topology checks, edge by edge and vertex by vertex.
fn topology_defects(mesh: &Mesh) -> (usize, usize, Option<usize>) {
    let uses = mesh.edge_uses();
    let open = uses.iter().filter(|(_, u)| u[0] + u[1] != 2).count();
    let misoriented = uses
        .iter()
        .filter(|(_, u)| u[0] + u[1] == 2 && u[0] != 1)
        .count();
    let edges = edge_topology(mesh);
    let fans = (edges.closed && edges.oriented && !edges.repeats_vertex)
        .then(|| nonmanifold_vertices(mesh.triangles()));
    (open, misoriented, fans)
}

/// A probe of the inside test and its weight (see [`probes`]).
pub(crate) type Probe = (u32, usize);

/// Probes for the inside test: one vertex per connected component of the model's triangles
/// (with no cage-model contact, a connected surface cannot cross the cage, so one probe decides
/// the whole component), and every vertex used by no triangle. Returns (probe, weight) pairs,
/// the weight being the number of vertices the probe speaks for.
pub(crate) fn probes(model: &Mesh) -> Vec<Probe> {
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

/// The model's surface as the exact checks see it (its triangles in CGAL's AABB tree) and the
/// inside test's probes of it ([`probes`]), built once for the improvement and the verification
/// of a run.
pub(crate) struct ModelSurface {
    cpp: cxx::UniquePtr<bridge::Model>,
    probes: Vec<Probe>,
}

impl ModelSurface {
    /// The surface of `model`, its search structures built on two threads with `threads` 2
    /// or more (the same structures with any count).
    pub(crate) fn new(model: &Mesh, threads: u32) -> Result<Self, cxx::Exception> {
        let probes = probes(model);
        let ids: Vec<u32> = probes.iter().map(|p| p.0).collect();
        let cpp = bridge::model_surface(
            model.flat_positions(),
            model.flat_triangles(),
            &ids,
            threads >= 2,
        )?;
        Ok(Self { cpp, probes })
    }

    /// The C++ side of this surface, with its probes.
    pub(crate) fn parts(&self) -> Result<(&bridge::Model, &[Probe]), String> {
        // Never null: the bridge makes the model with `make_unique`.
        let cpp = self
            .cpp
            .as_ref()
            .ok_or_else(|| "no model surface".to_string())?;
        Ok((cpp, &self.probes))
    }
}

/// Runs every check of `cage` against `model`, with the requirements of `params`.
pub fn verify_with(
    cage: &Mesh,
    model: &Mesh,
    params: &VerifyParams,
) -> Result<Verification, VerifyError> {
    params.validate()?;
    if let Some(failed) = topology_failure(cage, params) {
        return Ok(failed);
    }
    let surface = ModelSurface::new(model, 1).map_err(cgal)?;
    exact_checks(cage, model, &surface, params)
}

/// As [`verify_with`], against the model of a run, whose surface is built once for the run.
pub(crate) fn verify_in(
    cage: &Mesh,
    model: &ModelContext,
    params: &VerifyParams,
) -> Result<Verification, VerifyError> {
    params.validate()?;
    if let Some(failed) = topology_failure(cage, params) {
        return Ok(failed);
    }
    exact_checks(cage, model.mesh, &model.surface, params)
}

/// The verification of a cage that is not a closed, oriented, manifold surface, with how it
/// fails; `None` for one that is. The geometric checks need a valid surface; the topology
/// failure already condemns it.
fn topology_failure(cage: &Mesh, params: &VerifyParams) -> Option<Verification> {
    let Topology {
        closed,
        oriented,
        manifold,
    } = topology(cage);
    if closed && oriented && manifold {
        return None;
    }
    let (open_edges, misoriented_edges, nonmanifold_vertices) = topology_defects(cage);
    Some(Verification {
        closed,
        oriented,
        manifold,
        self_intersecting_pairs: 0,
        cage_model_pairs: 0,
        inside_fraction: 0.0,
        cage_volume: cage.signed_volume(),
        vertex_distances: Vec::new(),
        min_clearance: params.min_clearance_model_units,
        diagnosis: Some(Diagnosis {
            open_edges,
            misoriented_edges,
            nonmanifold_vertices,
            worst_self_intersection: None,
            outside_vertices: 0,
            farthest_outside: None,
            nearest_cage_vertex: None,
        }),
    })
}

/// The exact checks of a closed, oriented, manifold `cage` against `model`, whose surface
/// `surface` holds.
fn exact_checks(
    cage: &Mesh,
    model: &Mesh,
    surface: &ModelSurface,
    params: &VerifyParams,
) -> Result<Verification, VerifyError> {
    let (closed, oriented, manifold) = (true, true, true);
    let cage_volume = cage.signed_volume();
    let (cp, ct) = (cage.flat_positions(), cage.flat_triangles());
    let (surface, probes) = surface.parts().map_err(VerifyError::Cgal)?;
    let check = bridge::check_cage(cp, ct, surface, false).map_err(cgal)?;
    let outside_weight: usize = check
        .outside_probes
        .iter()
        .map(|&i| probes[i as usize].1)
        .sum();
    let total = model.positions().len();
    let mut verification = Verification {
        closed,
        oriented,
        manifold,
        self_intersecting_pairs: check.self_intersecting_pairs,
        cage_model_pairs: check.cage_model_pairs,
        inside_fraction: (total - outside_weight) as f64 / total as f64,
        cage_volume,
        vertex_distances: check.vertex_distances,
        min_clearance: params.min_clearance_model_units,
        diagnosis: None,
    };
    if !verification.passed() {
        let worst_self_intersection = match check.worst_self_pair[..] {
            [a, b] => Some(TrianglePair {
                triangles: [a, b],
                extent: check.worst_self_extent,
            }),
            _ => None,
        };
        let outside: Vec<u32> = if check.cage_model_pairs == 0 {
            // No part meets the cage, so each lies wholly on its probe's side.
            let out: BTreeSet<u32> = check
                .outside_probes
                .iter()
                .map(|&i| probes[i as usize].0)
                .collect();
            (0..)
                .zip(model.vertex_components())
                .filter(|(_, root)| out.contains(root))
                .map(|(v, _)| v)
                .collect()
        } else {
            // One probe no longer decides a part that the cage cuts: test every vertex.
            bridge::check_cage(cp, ct, surface, true)
                .map_err(cgal)?
                .outside_probes
        };
        let outside_points: Vec<f64> = outside
            .iter()
            .flat_map(|&v| model.positions()[v as usize])
            .collect();
        let depths = bridge::distances_to_surface(cp, ct, &outside_points).map_err(cgal)?;
        let farthest_outside = extreme(outside.iter().copied().zip(depths), |a, b| a > b);
        let nearest_cage_vertex = extreme(
            (0..).zip(verification.vertex_distances.iter().copied()),
            |a, b| a < b,
        );
        verification.inside_fraction = (total - outside.len()) as f64 / total as f64;
        verification.diagnosis = Some(Diagnosis {
            open_edges: 0,
            misoriented_edges: 0,
            nonmanifold_vertices: Some(0),
            worst_self_intersection,
            outside_vertices: outside.len(),
            farthest_outside,
            nearest_cage_vertex,
        });
    }
    Ok(verification)
}

fn cgal(e: cxx::Exception) -> VerifyError {
    VerifyError::Cgal(e.what().to_string())
}

/// The first (vertex, distance) pair that no later one beats by `better`.
fn extreme(
    pairs: impl Iterator<Item = (u32, f64)>,
    better: impl Fn(f64, f64) -> bool,
) -> Option<VertexDistance> {
    pairs.fold(
        None,
        |best: Option<VertexDistance>, (vertex, distance)| match best {
            Some(b) if !better(distance, b.distance) => Some(b),
            _ => Some(VertexDistance { vertex, distance }),
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::cuboid;

    /// The edge topology by its definition: each directed edge counted against its reverse.
    fn edge_topology_by_counting(mesh: &Mesh) -> EdgeTopology {
        let mut count: BTreeMap<(u32, u32), usize> = BTreeMap::new();
        for t in mesh.triangles() {
            for k in 0..3 {
                *count.entry((t[k], t[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        EdgeTopology {
            closed: count
                .iter()
                .all(|(&(a, b), &n)| count.get(&(b, a)) == Some(&n)),
            oriented: count.values().all(|&n| n == 1),
            repeats_vertex: mesh
                .triangles()
                .iter()
                .any(|t| t[0] == t[1] || t[1] == t[2] || t[2] == t[0]),
        }
    }

    #[test]
    fn edge_topology_agrees_with_counting_each_edge_against_its_reverse() {
        let cube = cuboid([0.0; 3], [1.0; 3]);
        let with = |extra: &[[u32; 3]], drop: usize| {
            let mut tris = cube.triangles()[drop..].to_vec();
            tris.extend_from_slice(extra);
            Mesh::new(cube.positions().to_vec(), tris).unwrap()
        };
        let [a, b, c] = cube.triangles()[0];
        let cases = [
            ("closed cube", with(&[], 0)),
            ("a face missing", with(&[], 1)),
            ("a face turned over", with(&[[a, c, b]], 1)),
            ("a face twice", with(&[[a, b, c]], 0)),
            ("a face and its reverse", with(&[[a, b, c], [a, c, b]], 0)),
            ("a triangle repeating a vertex", with(&[[a, a, b]], 0)),
            ("two loops at one vertex", with(&[[a, a, b], [b, a, a]], 0)),
        ];
        let mut seen = std::collections::BTreeSet::new();
        for (what, mesh) in cases {
            let fast = edge_topology(&mesh);
            assert_eq!(fast, edge_topology_by_counting(&mesh), "{what}");
            seen.insert((fast.closed, fast.oriented, fast.repeats_vertex));
        }
        // The cases reach more than one answer of each check.
        assert!(seen.len() >= 4, "{seen:?}");
    }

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
        assert!(v.diagnosis.is_none());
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
        // Every model vertex is tested: the 4 corners at x = 1 are outside, 0.5 from the cage.
        let d = v.diagnosis.as_ref().expect("a failed cage is diagnosed");
        assert_eq!(d.outside_vertices, 4, "{d:?}");
        let far = d.farthest_outside.expect("some vertex is outside");
        assert!((far.distance - 0.5).abs() < 1e-12, "{far:?}");
        assert_eq!(v.inside_fraction, 0.5);
        assert!(
            v.failures().iter().any(|f| f.contains("4 outside")),
            "{:?}",
            v.failures()
        );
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
        // Without contact the one probe of the cube decides its 8 vertices; the farthest,
        // (6, 6, 6), is 5 * sqrt 3 from the cage's corner (1, 1, 1).
        let d = v.diagnosis.unwrap();
        assert_eq!(d.outside_vertices, 8);
        let far = d.farthest_outside.unwrap();
        assert!(
            (far.distance - (3.0 * 25.0f64).sqrt()).abs() < 1e-12,
            "{far:?}"
        );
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
        // The boxes' faces cross along segments of length 1 (a face of one box against a face
        // of the other, both of side 2, overlapping by 1).
        let worst = v.diagnosis.unwrap().worst_self_intersection.unwrap();
        assert!(worst.triangles[0] < worst.triangles[1]);
        assert!(
            worst.extent > 0.99 && worst.extent < 2.0 * 2f64.sqrt(),
            "{worst:?}"
        );
    }

    #[test]
    fn an_open_or_flipped_cage_fails_topology() {
        let model = cuboid([0.0; 3], [1.0; 3]);
        let cage = cuboid([-0.1; 3], [1.1; 3]);
        let open = Mesh::new(cage.positions().to_vec(), cage.triangles()[1..].to_vec()).unwrap();
        let v = verify(&open, &model).unwrap();
        assert!(!v.closed);
        // One triangle gone leaves its three edges with one triangle each.
        assert_eq!(v.diagnosis.unwrap().open_edges, 3);
        let mut tris = cage.triangles().to_vec();
        tris[0].swap(1, 2);
        let flipped = Mesh::new(cage.positions().to_vec(), tris).unwrap();
        assert!(!verify(&flipped, &model).unwrap().oriented);
    }

    /// The shipped torus model and its surface as the checks see it.
    fn torus_surface() -> (Mesh, ModelSurface) {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/tsttorusmodel.off");
        let model = crate::io::read_mesh(&path).unwrap();
        let surface = ModelSurface::new(&model, 1).unwrap();
        (model, surface)
    }

    /// Numbers in [0, 1) from a xorshift generator started at `seed` (the same each run).
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn the_floor_test_agrees_with_the_nearest_points_distance() {
        // Points around a real model's surface, from on it to far off, and a radius on either
        // side of each one's distance by a millionth to a tenth of it: the walk that stops at
        // the first triangle nearer than the radius must answer as the nearest point's distance
        // does.
        let (model, surface) = torus_surface();
        let mut unit = uniform(0x9e37_79b9_7f4a_7c15);
        let positions = model.positions();
        let mut points = Vec::new();
        for _ in 0..4000 {
            let p = positions[(unit() * positions.len() as f64) as usize];
            let off = 0.5 * unit() * unit() * unit();
            points.extend((0..3).map(|k| p[k] + off * (2.0 * unit() - 1.0)));
        }
        let distances = bridge::distances_to_surface(
            &positions.iter().flatten().copied().collect::<Vec<_>>(),
            &model
                .triangles()
                .iter()
                .flatten()
                .copied()
                .collect::<Vec<_>>(),
            &points,
        )
        .unwrap();
        let (mut nearer, mut farther) = (0, 0);
        for (i, d) in distances.iter().enumerate() {
            for factor in [1.1, 1.0 + 1e-6, 1.0 - 1e-6, 0.9] {
                let radius = d * factor;
                let answers =
                    bridge::model_nearer_both_ways(&surface.cpp, &points[3 * i..3 * i + 3], radius)
                        .unwrap();
                assert!(
                    answers[0] == 0 || answers[0] == 3,
                    "point {i} at {d}, radius {radius}: the two tests disagree ({})",
                    answers[0]
                );
                if answers[0] == 3 {
                    nearer += 1;
                } else {
                    farther += 1;
                }
            }
        }
        // Both answers come up, as the radii on either side of each distance make them.
        assert!(
            nearer > 7000 && farther > 7000,
            "{nearer} nearer, {farther} farther"
        );
    }

    #[test]
    fn the_guards_contact_test_agrees_with_an_exhaustive_one() {
        // Triangles of every size and turn around points near a real model's surface, some
        // meeting it, some just clear of it, and some on a knife edge: the tree walk with its
        // float pre-filters must answer as exact tests of every model triangle do, with and
        // without a clearance.
        let (model, surface) = torus_surface();
        let (lo, hi) = model.positions().iter().fold(
            ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
            |(lo, hi), p| {
                (
                    std::array::from_fn(|k| lo[k].min(p[k])),
                    std::array::from_fn(|k| hi[k].max(p[k])),
                )
            },
        );
        let diagonal = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
        let mut unit = uniform(0x2545_f491_4f6c_dd1d);
        let mut triangles = Vec::new();
        for _ in 0..3000 {
            let p = model.positions()[(unit() * model.positions().len() as f64) as usize];
            let size = diagonal * (0.005 + 0.3 * unit() * unit());
            let off = diagonal * 0.05 * unit() * unit();
            let centre: [f64; 3] = std::array::from_fn(|k| p[k] + off * (2.0 * unit() - 1.0));
            for _ in 0..3 {
                triangles.extend((0..3).map(|k| centre[k] + size * (2.0 * unit() - 1.0)));
            }
        }
        // Knife edges: through a model vertex, in a model face's plane half an edge along it,
        // and a face grown by half and lifted off it by a trillionth to a millionth of the
        // diagonal, either way.
        let (p, tris) = (model.positions(), model.triangles());
        let sub = |a: [f64; 3], b: [f64; 3]| -> [f64; 3] { std::array::from_fn(|k| a[k] - b[k]) };
        for t in tris.iter().step_by(3) {
            let [a, b, c] = t.map(|i| p[i as usize]);
            let (u, v) = (sub(b, a), sub(c, a));
            let n = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            let length = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            let size = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
            triangles.extend(a);
            for _ in 0..2 {
                triangles.extend((0..3).map(|k| a[k] + size * (2.0 * unit() - 1.0)));
            }
            for w in [a, b, c] {
                triangles.extend((0..3).map(|k| w[k] + 0.5 * u[k]));
            }
            let lift = diagonal * [1e-12, 1e-9, 1e-6][(unit() * 3.0) as usize];
            let side = if unit() < 0.5 { -1.0 } else { 1.0 };
            let g: [f64; 3] = std::array::from_fn(|k| (a[k] + b[k] + c[k]) / 3.0);
            for w in [a, b, c] {
                triangles.extend(
                    (0..3).map(|k| g[k] + 1.5 * (w[k] - g[k]) + side * lift * n[k] / length),
                );
            }
        }
        let (model_surface, _) = surface.parts().unwrap();
        for clearance in [0.0, 0.004 * diagonal] {
            let answers =
                bridge::model_meets_both_ways(model_surface, &triangles, clearance).unwrap();
            let meets = answers.iter().filter(|&&a| a == 3).count();
            let clear = answers.iter().filter(|&&a| a == 0).count();
            assert_eq!(
                meets + clear,
                answers.len(),
                "clearance {clearance}: the two tests disagree"
            );
            // Both answers come up often enough for the agreement to mean something.
            assert!(
                meets > 300 && clear > 300,
                "clearance {clearance}: {meets} meet, {clear} clear"
            );
        }
    }
}
