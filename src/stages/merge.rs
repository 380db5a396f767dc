//! Registration and merging of adjacent OBBs (paper 2.4, Alg. 2, Fig. 5).
//!
//! Two leaf boxes whose voxels touch, with facing faces `F0`, `F1` of similar area
//! (`s0 / s1 > 0.6`) and nearly opposite normals (angle `> 2/3 pi`), are joined at the
//! mid-plane `P` through `(C0 + C1) / 2`, perpendicular to `C0 C1`: the face corners are
//! projected on `P`, their smallest-area bounding rectangle `Fb` is found, each face is
//! registered to `Fb` by the corner rotation that maximizes the sum of normal dot products, and
//! the registered corners of each face are moved onto `Fb`. Each box becomes a hexahedron whose
//! far face is unchanged and whose near face is `Fb`.
//!
//! A merge is kept only if it is safe, by conservative tests in double precision:
//! - both hexahedra are star-shaped about their centroid and lie on their own side of `P`;
//! - the merged solid covers every voxel cube the two boxes owned (so the union of all solids
//!   still covers the surface: enclosure holds by the same argument as without merging);
//! - the merged solid does not overlap a solid that neither box overlapped (separating axes on
//!   the corner hulls), so no merge fuses parts the boxes kept apart (two legs, say).
//!
//! The paper's test ("the merged object intersects neither the model nor the other OBBs") would
//! reject nearly every merge of enlarged boxes, which overlap their neighbours by design; the
//! tests above keep its purpose. That is [`MergeTest::Ours`], the default; [`MergeTest::Paper`]
//! is the paper's test, read as literally as the voxels allow (see there), for the paper
//! profile. The final exact verification still checks the cage.

use crate::obb::Obb;
use crate::stages::tree::ObbTree;
use crate::stages::voxel::triangle_meets_cube;
use crate::stages::voxel::{VoxelKind, Voxels};
use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

/// Parameters of registration and merging (paper 2.4). Both thresholds are the paper's; the
/// tests that decide whether a merge is kept are ours by default, the paper's in
/// [`MergeParams::paper`] (see [`MergeTest`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MergeParams {
    /// Merge at all. Default true; `--no-merge` turns it off.
    pub enabled: bool,
    /// Smallest ratio of the smaller facing face area to the larger (no unit). Range (0, 1].
    /// Default 0.6, the paper's.
    pub area_ratio: f64,
    /// Smallest angle between the facing faces' outward normals, in degrees. Range (90, 180].
    /// Default 120, the paper's 2/3 pi.
    pub min_angle_deg: f64,
    /// What decides whether a merged solid is kept. Default [`MergeTest::Ours`];
    /// [`MergeParams::paper`] takes [`MergeTest::Paper`].
    pub test: MergeTest,
}

/// The test a merged solid must pass to be kept (2.4). In both, a solid whose hexahedra are
/// twisted or cross the mid-plane is discarded first: it is no solid, and CGAL cannot take it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum MergeTest {
    /// Ours: the merged solid covers every voxel cube the two boxes owned, and overlaps no solid
    /// that neither box overlapped (see the module documentation).
    #[cfg_attr(
        feature = "cli",
        value(help = "Star-shaped halves, voxel cover, no new overlap [ours]")
    )]
    Ours,
    /// The paper's: "an intersection test is performed to check whether the merged object
    /// intersects the model it contains, or with the other OBBs. If so, the current OBB merging
    /// is invalid and discarded". Discarded when the solid overlaps any other current solid
    /// (not disjoint by separating axes: conservative, exact for two boxes), or when a triangle
    /// of its surface meets a feature voxel (a cube the model surface meets: a surface that
    /// meets the model is always caught, one that passes within a voxel of it too; the merge
    /// stage is given the voxels, not the model mesh). Enlarged boxes overlap their neighbours
    /// and their faces cut the model where the tree split it, so this keeps few merges.
    #[cfg_attr(
        feature = "cli",
        value(help = "Discard a merged solid that meets the model or another box [paper 2.4]")
    )]
    Paper,
}

impl Default for MergeParams {
    fn default() -> Self {
        MergeParams {
            enabled: true,
            area_ratio: 0.6,
            min_angle_deg: 120.0,
            test: MergeTest::Ours,
        }
    }
}

/// Bad merge parameters.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum MergeError {
    /// A parameter out of its range.
    #[error("invalid {name} {value}: expected a value in {range}")]
    BadParam {
        /// The parameter, as a user names it.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Its valid range.
        range: &'static str,
    },
}

impl MergeParams {
    /// The paper's registration and merging (2.4, Alg. 2): its thresholds, which are also ours,
    /// and its test ([`MergeTest::Paper`]).
    pub fn paper() -> MergeParams {
        MergeParams {
            test: MergeTest::Paper,
            ..MergeParams::default()
        }
    }

    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<(), MergeError> {
        let (r, a) = (self.area_ratio, self.min_angle_deg);
        if !(r > 0.0 && r <= 1.0) {
            return Err(MergeError::BadParam {
                name: "merge area ratio",
                value: r,
                range: "(0, 1]",
            });
        }
        if !(a > 90.0 && a <= 180.0) {
            return Err(MergeError::BadParam {
                name: "merge angle",
                value: a,
                range: "(90, 180]",
            });
        }
        Ok(())
    }
}

/// The shape of a solid that goes into the union.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// An unmerged box (passed to CGAL as frame and intervals, built exactly there).
    Box(Obb),
    /// Two registered boxes merged into one closed polyhedron (Fig. 5d): the far face of each
    /// box and the shared rectangle `Fb` between them, 12 points and 20 outward triangles.
    Merged {
        /// The surface points, model units.
        points: Vec<DVec3>,
        /// Outward triangles indexing `points`.
        triangles: Vec<[u32; 3]>,
        /// The two boxes, and for each point the one in whose frame the union rebuilds it
        /// exactly (0 for the first box's far corners and for `Fb`, 1 for the second's far
        /// corners). There a coordinate that matches a face of the box (or of the other box, if
        /// the frames are the same) becomes exactly that face's: a far face then lies exactly
        /// in the plane of a neighbour's face that shares it, and a side face that runs along a
        /// box face exactly in its plane, instead of a few ulps off, which leaves sliver facets
        /// that self-intersect once rounded.
        frames: [Obb; 2],
        /// Per point, 0 or 1: the frame it is rebuilt in.
        point_frame: Vec<u8>,
    },
}

impl Shape {
    /// The same solid grown by `factor` about its centre (box) or point centroid (merged).
    pub fn scaled(&self, factor: f64) -> Shape {
        match self {
            Shape::Box(b) => Shape::Box(b.scaled(factor)),
            Shape::Merged {
                points,
                triangles,
                frames,
                point_frame,
            } => {
                let centroid = points.iter().fold(DVec3::ZERO, |s, &p| s + p) / points.len() as f64;
                let points: Vec<DVec3> = points
                    .iter()
                    .map(|&p| centroid + (p - centroid) * factor)
                    .collect();
                Shape::Merged {
                    points,
                    triangles: triangles.clone(),
                    frames: *frames,
                    point_frame: point_frame.clone(),
                }
            }
        }
    }

    /// The points of the solid's surface (a box's 8 corners in box-corner order).
    pub fn points(&self) -> Vec<DVec3> {
        match self {
            Shape::Box(b) => b.corners().to_vec(),
            Shape::Merged { points, .. } => points.clone(),
        }
    }

    /// The solid's outward triangles, indexing [`Shape::points`].
    pub fn triangles(&self) -> Vec<[u32; 3]> {
        match self {
            Shape::Box(_) => HEX_TRIANGLES.iter().map(|t| t.map(|i| i as u32)).collect(),
            Shape::Merged { triangles, .. } => triangles.clone(),
        }
    }
}

/// A solid of the union, with the tree leaves it comes from.
#[derive(Debug, Clone, PartialEq)]
pub struct Solid {
    /// Its shape.
    pub shape: Shape,
    /// Tree node ids of the leaf boxes it was made from: one, or two for a merged pair; none
    /// for a filler ([`crate::stages::handles`]).
    pub leaves: Vec<usize>,
    /// For a filler, the tree node ids of the leaf boxes of the ring whose tunnel it fills (an
    /// earlier filler in the ring is left out); empty for every other solid.
    pub fills: Vec<usize>,
}

/// The shapes of `solids`, in order: what the union takes.
pub(crate) fn shapes(solids: &[Solid]) -> Vec<Shape> {
    solids.iter().map(|s| s.shape.clone()).collect()
}

/// What registration and merging did.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MergeReport {
    /// Pairs of leaves whose voxels touch.
    pub adjacent_pairs: usize,
    /// Adjacent pairs with facing faces that pass the area and angle rules: merges tried.
    pub tried: usize,
    /// Merges kept.
    pub kept: usize,
    /// Rejected: a hexahedron would be twisted or cross the mid-plane.
    pub rejected_twisted: usize,
    /// Rejected: the merged solid would leave part of a voxel cube of the two boxes uncovered
    /// ([`MergeTest::Ours`]).
    pub rejected_uncovered: usize,
    /// Rejected: the merged solid would overlap a solid neither box overlapped
    /// ([`MergeTest::Ours`]).
    pub rejected_overlap: usize,
    /// Rejected: the merged solid's surface meets the model, as the feature voxels see it
    /// ([`MergeTest::Paper`]).
    pub rejected_model: usize,
    /// Rejected: the merged solid overlaps another current solid ([`MergeTest::Paper`]).
    pub rejected_other_obbs: usize,
    /// Not tried because one of the boxes was already merged (each box merges once).
    pub skipped_taken: usize,
}

/// Outward triangles of a hexahedron in box-corner order (corner `i` at the high side of axis
/// `k` where bit `k` of `i` is set), two per face: -x, +x, -y, +y, -z, +z. The one copy: the
/// union hands it to CGAL with the boxes.
pub(crate) const HEX_TRIANGLES: [[usize; 3]; 12] = [
    [0, 4, 6],
    [0, 6, 2],
    [1, 3, 7],
    [1, 7, 5],
    [0, 1, 5],
    [0, 5, 4],
    [2, 6, 7],
    [2, 7, 3],
    [0, 2, 3],
    [0, 3, 1],
    [4, 5, 7],
    [4, 7, 6],
];

/// Corner indices of face (`axis`, `side`), counter-clockwise seen from outside.
fn face_cycle(axis: usize, side: usize) -> [usize; 4] {
    let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
    let at = |ia: usize, ib: usize| side << axis | ia << a | ib << b;
    let ccw_for_high = [at(0, 0), at(1, 0), at(1, 1), at(0, 1)];
    if side == 1 {
        ccw_for_high
    } else {
        [
            ccw_for_high[0],
            ccw_for_high[3],
            ccw_for_high[2],
            ccw_for_high[1],
        ]
    }
}

/// Centre, unit outward normal and area of a (possibly non-planar) quad face.
fn face_frame(c: &[DVec3; 8], cycle: [usize; 4]) -> (DVec3, DVec3, f64) {
    let p = cycle.map(|i| c[i]);
    let centre = (p[0] + p[1] + p[2] + p[3]) / 4.0;
    let cross = (p[2] - p[0]).cross(p[3] - p[1]);
    (centre, cross.normalize_or_zero(), 0.5 * cross.length())
}

/// Checks that a hexahedron is a valid solid: its centroid is strictly inside the plane of each
/// of its 12 triangles, so it is star-shaped about the centroid and its surface is a proper
/// closed oriented sphere (no twist, no inside-out face).
pub(crate) fn hexahedron_is_valid(c: &[DVec3; 8]) -> bool {
    let centroid = c.iter().fold(DVec3::ZERO, |s, &p| s + p) / 8.0;
    let scale = c.iter().map(|p| p.distance(centroid)).fold(0.0, f64::max);
    if !(scale > 0.0) || !c.iter().all(|p| p.is_finite()) {
        return false;
    }
    HEX_TRIANGLES.iter().all(|t| {
        let n = (c[t[1]] - c[t[0]]).cross(c[t[2]] - c[t[0]]);
        // Signed distance of the centroid below the triangle's plane, relative to the size.
        n.length() > 1e-12 * scale * scale && n.dot(c[t[0]] - centroid) > 1e-9 * scale * n.length()
    })
}

/// One solid per leaf of `tree`, its enlarged box, unmerged.
pub(crate) fn unmerged(tree: &ObbTree) -> Vec<Solid> {
    tree.leaves
        .iter()
        .zip(&tree.boxes)
        .map(|(&leaf, b)| Solid {
            shape: Shape::Box(*b),
            leaves: vec![leaf],
            fills: Vec::new(),
        })
        .collect()
}

/// Registers and merges adjacent leaf boxes of `tree` (Alg. 2). Each box merges at most once;
/// the solids come out in leaf order (a merged pair at the place of its first leaf).
pub fn register_and_merge(
    tree: &ObbTree,
    voxels: &Voxels,
    params: &MergeParams,
) -> (Vec<Solid>, MergeReport) {
    let boxes = unmerged(tree);
    let mut report = MergeReport::default();
    let pairs = adjacent_leaves(tree, voxels);
    report.adjacent_pairs = pairs.len();
    if !params.enabled {
        return (boxes, report);
    }
    let corners: Vec<[DVec3; 8]> = tree.boxes.iter().map(|b| b.corners()).collect();
    // Best first: the most opposite facing normals, then the lowest leaf indices.
    let mut candidates: Vec<Candidate> = pairs
        .iter()
        .filter_map(|&(i, j)| facing_faces(i, j, &corners, params))
        .collect();
    candidates.sort_by(|a, b| {
        b.score
            .total_cmp(&a.score)
            .then((a.i, a.j).cmp(&(b.i, b.j)))
    });
    // The current shape standing for each leaf (a merged pair stands for both of its leaves).
    let mut current: Vec<Shape> = boxes.iter().map(|s| s.shape.clone()).collect();
    let mut partner: Vec<Option<usize>> = vec![None; boxes.len()];
    for Candidate {
        i,
        j,
        face_i,
        face_j,
        ..
    } in candidates
    {
        if partner[i].is_some() || partner[j].is_some() {
            report.skipped_taken += 1;
            continue;
        }
        report.tried += 1;
        let Some(merged) = register(
            (&tree.boxes[i], &corners[i]),
            (&tree.boxes[j], &corners[j]),
            face_i,
            face_j,
        ) else {
            report.rejected_twisted += 1;
            continue;
        };
        let others = || (0..current.len()).filter(|&k| k != i && k != j);
        match params.test {
            MergeTest::Ours => {
                let mut cells = tree.leaf_cells[i].clone();
                cells.extend_from_slice(&tree.leaf_cells[j]);
                if !covers(&merged, &cells, voxels) {
                    report.rejected_uncovered += 1;
                    continue;
                }
                let (old_i, old_j) = (Shape::Box(tree.boxes[i]), Shape::Box(tree.boxes[j]));
                let overlaps_new = others().any(|k| {
                    let before = !hulls_disjoint(&old_i, &current[k])
                        || !hulls_disjoint(&old_j, &current[k]);
                    !before && !hulls_disjoint(&merged, &current[k])
                });
                if overlaps_new {
                    report.rejected_overlap += 1;
                    continue;
                }
            }
            MergeTest::Paper => {
                // The cheap test first.
                if others().any(|k| !hulls_disjoint(&merged, &current[k])) {
                    report.rejected_other_obbs += 1;
                    continue;
                }
                if surface_meets_feature_voxels(&merged, voxels) {
                    report.rejected_model += 1;
                    continue;
                }
            }
        }
        current[i] = merged.clone();
        current[j] = merged;
        partner[i] = Some(j);
        partner[j] = Some(i);
        report.kept += 1;
    }
    let mut solids = Vec::with_capacity(boxes.len() - report.kept);
    for (k, shape) in current.into_iter().enumerate() {
        match partner[k] {
            None => solids.push(Solid {
                shape,
                leaves: vec![tree.leaves[k]],
                fills: Vec::new(),
            }),
            Some(p) if p > k => solids.push(Solid {
                shape,
                leaves: vec![tree.leaves[k], tree.leaves[p]],
                fills: Vec::new(),
            }),
            Some(_) => {}
        }
    }
    (solids, report)
}

/// Pairs `(i, j)`, `i < j`, of leaf indices whose voxels share a face.
fn adjacent_leaves(tree: &ObbTree, voxels: &Voxels) -> Vec<(usize, usize)> {
    let mut owner = vec![u32::MAX; voxels.kinds.len()];
    for (leaf, cells) in tree.leaf_cells.iter().enumerate() {
        for &c in cells {
            owner[c as usize] = leaf as u32;
        }
    }
    let dims = voxels.dims;
    let strides = [1usize, dims[0], dims[0] * dims[1]];
    let mut pairs = std::collections::BTreeSet::new();
    for (i, &o) in owner.iter().enumerate() {
        if o == u32::MAX {
            continue;
        }
        let cell = voxels.cell(i);
        for k in 0..3 {
            if cell[k] + 1 < dims[k] {
                let n = owner[i + strides[k]];
                if n != u32::MAX && n != o {
                    pairs.insert((o.min(n) as usize, o.max(n) as usize));
                }
            }
        }
    }
    pairs.into_iter().collect()
}

/// A face of a box: its local axis and side (0 low, 1 high).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Face {
    axis: usize,
    side: usize,
}

/// Two adjacent leaves whose facing faces pass the area and angle rules: a merge to try.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    /// How opposite the facing normals are (minus their cosine): higher is tried first.
    score: f64,
    /// The two leaves, by index into the tree's leaves, `i < j`.
    i: usize,
    j: usize,
    /// The face of each that faces the other.
    face_i: Face,
    face_j: Face,
}

/// The facing faces of leaves `i` and `j` (by their box corners): of each, the face whose
/// outward normal points most directly at the other box's centre. A candidate when the pair
/// passes the area and angle rules.
fn facing_faces(
    i: usize,
    j: usize,
    corners: &[[DVec3; 8]],
    params: &MergeParams,
) -> Option<Candidate> {
    let (a, b) = (&corners[i], &corners[j]);
    let centre = |c: &[DVec3; 8]| c.iter().fold(DVec3::ZERO, |s, &p| s + p) / 8.0;
    let towards = (centre(b) - centre(a)).normalize_or_zero();
    let faces = || (0..3).flat_map(|axis| [0, 1].map(|side| Face { axis, side }));
    let facing = |c: &[DVec3; 8], dir: DVec3| {
        faces()
            .map(|f| (f, face_frame(c, face_cycle(f.axis, f.side))))
            .max_by(|x, y| x.1 .1.dot(dir).total_cmp(&y.1 .1.dot(dir)))
            .expect("six faces")
    };
    let (fa, (_, na, sa)) = facing(a, towards);
    let (fb, (_, nb, sb)) = facing(b, -towards);
    let cos = na.dot(nb);
    let ratio = sa.min(sb) / sa.max(sb);
    (cos < params.min_angle_deg.to_radians().cos() && ratio > params.area_ratio).then_some(
        Candidate {
            score: -cos,
            i,
            j,
            face_i: fa,
            face_j: fb,
        },
    )
}

/// Builds the merged solid of two registered boxes, each given with its corners (Alg. 2,
/// steps 1-5), or `None` if either half would be invalid.
fn register(
    (box_a, a): (&Obb, &[DVec3; 8]),
    (box_b, b): (&Obb, &[DVec3; 8]),
    fa: Face,
    fb: Face,
) -> Option<Shape> {
    let cycle_a = face_cycle(fa.axis, fa.side);
    let cycle_b = face_cycle(fb.axis, fb.side);
    let (c0, n0, _) = face_frame(a, cycle_a);
    let (c1, _, _) = face_frame(b, cycle_b);
    // The mid-plane P: through the midpoint, perpendicular to C0C1, oriented from a to b.
    let mut d = (c1 - c0).normalize_or_zero();
    if d == DVec3::ZERO {
        d = n0;
    }
    if d.dot(n0) < 0.0 {
        d = -d;
    }
    let mid = 0.5 * (c0 + c1);
    let u = d.any_orthonormal_vector();
    let v = d.cross(u);
    let to_2d = |p: DVec3| {
        let q = p - mid;
        DVec2::new(q.dot(u), q.dot(v))
    };
    let projected: Vec<DVec2> = cycle_a
        .iter()
        .map(|&i| a[i])
        .chain(cycle_b.iter().map(|&i| b[i]))
        .map(to_2d)
        .collect();
    let rect = min_area_rectangle(&projected)?;
    let fb_corners: [DVec3; 4] = rect.map(|p| mid + u * p.x + v * p.y);
    // Face b's cycle is counter-clockwise about its own normal, roughly -d: reverse it so
    // both faces and Fb run counter-clockwise about d.
    let cycle_b_along_d = [cycle_b[0], cycle_b[3], cycle_b[2], cycle_b[1]];
    let ha = attach(a, cycle_a, fa, &fb_corners, d)?;
    let hb = attach(b, cycle_b_along_d, fb, &fb_corners, d)?;
    // Each half must be a valid star-shaped solid strictly on its own side of P: then the two
    // meet only in Fb and their union is a simple closed polyhedron.
    let side = |h: &[DVec3; 8], cycle: [usize; 4], sign: f64| {
        (0..8)
            .filter(|i| !cycle.contains(i))
            .all(|i| sign * (h[i] - mid).dot(d) > 0.0)
    };
    if !(side(&ha, cycle_a, -1.0)
        && side(&hb, cycle_b, 1.0)
        && hexahedron_is_valid(&ha)
        && hexahedron_is_valid(&hb))
    {
        return None;
    }
    Some(glue((box_a, &ha, cycle_a), (box_b, &hb, cycle_b)))
}

/// One polyhedron from two hexahedra that share face `shared_a` of `ha` and face `shared_b` of
/// `hb` (the same four points): the shared face's triangles are dropped.
fn glue(
    (box_a, ha, shared_a): (&Obb, &[DVec3; 8], [usize; 4]),
    (box_b, hb, shared_b): (&Obb, &[DVec3; 8], [usize; 4]),
) -> Shape {
    let mut points: Vec<DVec3> = ha.to_vec();
    let mut index_b = [0u32; 8];
    for k in 0..8 {
        index_b[k] = match shared_b
            .contains(&k)
            .then(|| ha.iter().position(|p| *p == hb[k]))
            .flatten()
        {
            Some(i) => i as u32,
            None => {
                points.push(hb[k]);
                (points.len() - 1) as u32
            }
        };
    }
    let keep = |shared: [usize; 4]| move |t: &&[usize; 3]| !t.iter().all(|i| shared.contains(i));
    let triangles = HEX_TRIANGLES
        .iter()
        .filter(keep(shared_a))
        .map(|t| t.map(|i| i as u32))
        .chain(
            HEX_TRIANGLES
                .iter()
                .filter(keep(shared_b))
                .map(|t| t.map(|i| index_b[i])),
        )
        .collect();
    // The first 8 points are a's (with Fb), the rest b's far corners.
    let point_frame = (0..points.len()).map(|k| u8::from(k >= 8)).collect();
    Shape::Merged {
        points,
        triangles,
        frames: [*box_a, *box_b],
        point_frame,
    }
}

/// Moves the corners of face `cycle` of solid `c` onto the rectangle `fb` by the rotation that
/// best matches the side-face normals of the solid to the edge normals of `fb` (Alg. 2 step 4).
/// `cycle` and `fb` both run counter-clockwise about `d`.
fn attach(
    c: &[DVec3; 8],
    cycle: [usize; 4],
    face: Face,
    fb: &[DVec3; 4],
    d: DVec3,
) -> Option<[DVec3; 8]> {
    // Outward normal of the side face across edge (cycle[k], cycle[k+1]).
    let side_normal = |k: usize| {
        let (p, q) = (cycle[k], cycle[(k + 1) % 4]);
        let differing = (p ^ q).trailing_zeros() as usize;
        let axis = 3 - face.axis - differing;
        let side = p >> axis & 1;
        face_frame(c, face_cycle(axis, side)).1
    };
    let edge_normal = |k: usize| (fb[(k + 1) % 4] - fb[k]).cross(d).normalize_or_zero();
    let score = |j: usize| {
        (0..4)
            .map(|k| edge_normal(k).dot(side_normal((k + j) % 4)))
            .sum::<f64>()
    };
    let best = (0..4).max_by(|&x, &y| score(x).total_cmp(&score(y)).then(y.cmp(&x)))?;
    let mut out = *c;
    for k in 0..4 {
        out[cycle[(k + best) % 4]] = fb[k];
    }
    Some(out)
}

/// The smallest-area rectangle around the points, corners counter-clockwise. One of its sides
/// lies along an edge of the convex hull, so trying every pair of points as a direction finds
/// it (eight points: 28 directions).
fn min_area_rectangle(points: &[DVec2]) -> Option<[DVec2; 4]> {
    let mut best: Option<(f64, [DVec2; 4])> = None;
    for i in 0..points.len() {
        for j in i + 1..points.len() {
            let e = (points[j] - points[i]).normalize_or_zero();
            if e == DVec2::ZERO {
                continue;
            }
            let n = e.perp();
            let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
            for p in points {
                let q = DVec2::new(p.dot(e), p.dot(n));
                lo = lo.min(q);
                hi = hi.max(q);
            }
            let area = (hi.x - lo.x) * (hi.y - lo.y);
            if best.as_ref().map_or(true, |(a, _)| area < *a) {
                let at = |s: f64, t: f64| e * s + n * t;
                best = Some((
                    area,
                    [
                        at(lo.x, lo.y),
                        at(hi.x, lo.y),
                        at(hi.x, hi.y),
                        at(lo.x, hi.y),
                    ],
                ));
            }
        }
    }
    best.filter(|(a, _)| *a > 0.0).map(|(_, r)| r)
}

/// True when `solid` contains every cube: a cube is inside when its centre is inside and no
/// boundary triangle meets the cube (then the connected cube cannot cross the boundary).
fn covers(solid: &Shape, cells: &[u32], voxels: &Voxels) -> bool {
    // In grid units each cube is the unit cube; grow it so rounding errs towards "meets".
    let points: Vec<DVec3> = solid
        .points()
        .into_iter()
        .map(|p| voxels.to_grid(p))
        .collect();
    let boundary: Vec<[DVec3; 3]> = solid
        .triangles()
        .iter()
        .map(|t| t.map(|i| points[i as usize]))
        .collect();
    let (lo, hi) = points
        .iter()
        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(l, h), &p| {
            (l.min(p), h.max(p))
        });
    cells.iter().all(|&c| {
        let cell = voxels.cell(c as usize);
        let centre = DVec3::new(
            cell[0] as f64 + 0.5,
            cell[1] as f64 + 0.5,
            cell[2] as f64 + 0.5,
        );
        let inside_box = (centre - 0.5).cmpge(lo).all() && (centre + 0.5).cmple(hi).all();
        inside_box
            && winding_number(&boundary, centre) > 0.5
            && !boundary
                .iter()
                .any(|t| triangle_meets_cube(t, centre, 0.5 + 1e-6))
    })
}

/// True when a triangle of `solid`'s surface meets a feature voxel cube (one the model surface
/// meets), tested as [`covers`] tests its cubes: grown a little, so rounding errs towards
/// "meets".
fn surface_meets_feature_voxels(solid: &Shape, voxels: &Voxels) -> bool {
    let points: Vec<DVec3> = solid
        .points()
        .into_iter()
        .map(|p| voxels.to_grid(p))
        .collect();
    solid.triangles().iter().any(|t| {
        let tri = t.map(|i| points[i as usize]);
        let lo = tri[0].min(tri[1]).min(tri[2]);
        let hi = tri[0].max(tri[1]).max(tri[2]);
        let [xs, ys, zs] = voxels.cells_near(lo, hi, 1e-6);
        zs.into_iter().any(|z| {
            ys.clone().any(|y| {
                xs.clone().any(|x| {
                    voxels.kinds[voxels.index([x, y, z])] == VoxelKind::Feature
                        && triangle_meets_cube(
                            &tri,
                            DVec3::new(x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5),
                            0.5 + 1e-6,
                        )
                })
            })
        })
    })
}

/// Generalized winding number of a closed triangle surface about `p` (1 inside, 0 outside):
/// the sum of the triangles' signed solid angles (Van Oosterom and Strackee's formula) over
/// 4 pi. Also the bridged-gaps figure's inside test (`metrics::gaps`).
pub(crate) fn winding_number(triangles: &[[DVec3; 3]], p: DVec3) -> f64 {
    let total: f64 = triangles
        .iter()
        .map(|t| {
            let (a, b, c) = (t[0] - p, t[1] - p, t[2] - p);
            let (la, lb, lc) = (a.length(), b.length(), c.length());
            let num = a.dot(b.cross(c));
            let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
            2.0 * num.atan2(den)
        })
        .sum();
    total / (4.0 * std::f64::consts::PI)
}

/// Separating-axis test on the convex hulls of two solids' points: true when an axis among
/// the triangle normals of both and the cross products of their edges separates them. For two
/// boxes this is the exact test; otherwise it is conservative (it may report an overlap that is
/// not there, never the reverse).
pub(crate) fn hulls_disjoint(a: &Shape, b: &Shape) -> bool {
    let (pa, pb) = (a.points(), b.points());
    let (ta, tb) = (a.triangles(), b.triangles());
    let normals = |p: &[DVec3], t: &[[u32; 3]]| -> Vec<DVec3> {
        t.iter()
            .map(|t| {
                (p[t[1] as usize] - p[t[0] as usize]).cross(p[t[2] as usize] - p[t[0] as usize])
            })
            .collect()
    };
    let edges = |p: &[DVec3], t: &[[u32; 3]]| -> Vec<DVec3> {
        t.iter()
            .flat_map(|t| {
                [
                    p[t[1] as usize] - p[t[0] as usize],
                    p[t[2] as usize] - p[t[1] as usize],
                ]
            })
            .collect()
    };
    let separates = |axis: DVec3| {
        if axis.length_squared() < 1e-300 {
            return false;
        }
        let range = |p: &[DVec3]| {
            p.iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), q| {
                    (l.min(q.dot(axis)), h.max(q.dot(axis)))
                })
        };
        let ((la, ha), (lb, hb)) = (range(&pa), range(&pb));
        ha < lb || hb < la
    };
    if normals(&pa, &ta)
        .into_iter()
        .chain(normals(&pb, &tb))
        .any(separates)
    {
        return true;
    }
    let (ea, eb) = (edges(&pa, &ta), edges(&pb, &tb));
    ea.iter().any(|x| eb.iter().any(|y| separates(x.cross(*y))))
}

impl std::ops::AddAssign<&MergeReport> for MergeReport {
    /// Adds the report of another cluster's merge: every count summed.
    fn add_assign(&mut self, other: &MergeReport) {
        self.adjacent_pairs += other.adjacent_pairs;
        self.tried += other.tried;
        self.kept += other.kept;
        self.rejected_twisted += other.rejected_twisted;
        self.rejected_uncovered += other.rejected_uncovered;
        self.rejected_overlap += other.rejected_overlap;
        self.rejected_model += other.rejected_model;
        self.rejected_other_obbs += other.rejected_other_obbs;
        self.skipped_taken += other.skipped_taken;
    }
}

impl Solid {
    /// This solid with the tree ids of its leaves shifted to a forest's (see
    /// [`crate::stages::tree::NodeShift`]).
    pub(crate) fn shifted(&self, by: &crate::stages::tree::NodeShift) -> Solid {
        Solid {
            shape: self.shape.clone(),
            leaves: self.leaves.iter().map(|&l| by.id(l)).collect(),
            fills: self.fills.iter().map(|&l| by.id(l)).collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::voxel::{voxelize, VoxelParams, VoxelSize};
    use crate::testshapes::{aabb, boxes};

    #[test]
    fn face_cycles_run_counter_clockwise_seen_from_outside() {
        let c = aabb([0.0; 3], [1.0; 3]).corners();
        for axis in 0..3 {
            for side in 0..2 {
                let (centre, n, area) = face_frame(&c, face_cycle(axis, side));
                let expected = if side == 1 {
                    DVec3::AXES[axis]
                } else {
                    -DVec3::AXES[axis]
                };
                assert!(
                    n.distance(expected) < 1e-12,
                    "face ({axis}, {side}) normal {n}"
                );
                assert!((area - 1.0).abs() < 1e-12);
                assert!((centre - DVec3::splat(0.5)).dot(expected) > 0.49);
            }
        }
    }

    #[test]
    fn a_box_is_a_valid_hexahedron_and_a_twisted_one_is_not() {
        let c = aabb([0.0; 3], [1.0, 2.0, 3.0]).corners();
        assert!(hexahedron_is_valid(&c));
        let mut twisted = c;
        twisted.swap(6, 7);
        assert!(!hexahedron_is_valid(&twisted));
        let mut flat = c;
        for p in flat.iter_mut() {
            p.z = 0.0;
        }
        assert!(!hexahedron_is_valid(&flat));
    }

    #[test]
    fn the_min_area_rectangle_of_a_rotated_square_is_the_square() {
        let r = std::f64::consts::FRAC_PI_6;
        let (e, n) = (DVec2::new(r.cos(), r.sin()), DVec2::new(-r.sin(), r.cos()));
        let pts: Vec<DVec2> = [(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (0.0, 1.0)]
            .iter()
            .map(|&(s, t)| e * s + n * t)
            .collect();
        let rect = min_area_rectangle(&pts).unwrap();
        let area = (rect[1] - rect[0]).length() * (rect[3] - rect[0]).length();
        assert!((area - 2.0).abs() < 1e-9, "area {area}");
        let ccw = (rect[1] - rect[0]).perp_dot(rect[2] - rect[1]);
        assert!(ccw > 0.0);
    }

    #[test]
    fn disjoint_and_overlapping_boxes_are_told_apart() {
        let a = Shape::Box(aabb([0.0; 3], [1.0; 3]));
        assert!(hulls_disjoint(
            &a,
            &Shape::Box(aabb([1.5, 0.0, 0.0], [2.0, 1.0, 1.0]))
        ));
        assert!(!hulls_disjoint(
            &a,
            &Shape::Box(aabb([0.5, 0.5, 0.5], [2.0, 2.0, 2.0]))
        ));
    }

    /// Voxelizes `model` and makes a tree by hand: one leaf per part, owning the solid voxels
    /// whose centres the (tight) part holds, its box the part grown by 1.1.
    fn merge_parts(model: &crate::mesh::Mesh, parts: &[Obb]) -> (ObbTree, Vec<Solid>, MergeReport) {
        merge_parts_with(model, parts, None, &MergeParams::default())
    }

    /// As [`merge_parts`], with `params`, and with the leaf boxes `boxes` where given.
    fn merge_parts_with(
        model: &crate::mesh::Mesh,
        parts: &[Obb],
        boxes: Option<Vec<Obb>>,
        params: &MergeParams,
    ) -> (ObbTree, Vec<Solid>, MergeReport) {
        let voxels = voxelize(
            model,
            &VoxelParams {
                size: VoxelSize::Resolution(32),
                ..Default::default()
            },
        )
        .unwrap();
        let mut leaf_cells = vec![Vec::new(); parts.len()];
        for c in voxels.solid_cells() {
            let p = voxels.center(voxels.cell(c as usize));
            let owner = parts
                .iter()
                .position(|b| (0..3).all(|k| b.local(p, k).abs() <= 0.5 * (b.hi[k] - b.lo[k])));
            leaf_cells[owner.expect("every voxel centre is in a part")].push(c);
        }
        // Tight boxes around the owned cubes, as the tree makes them.
        let tight = || -> Vec<Obb> {
            parts
                .iter()
                .zip(&leaf_cells)
                .map(|(b, cells)| {
                    let mut bounds = crate::obb::AxisBounds::new(b.axes);
                    let half = DVec3::new(
                        voxels.half_projection(b.axes[0]),
                        voxels.half_projection(b.axes[1]),
                        voxels.half_projection(b.axes[2]),
                    );
                    cells.iter().for_each(|&c| {
                        bounds.add_cube(voxels.center(voxels.cell(c as usize)), half)
                    });
                    bounds.to_obb().unwrap().scaled(1.1)
                })
                .collect()
        };
        let tree = ObbTree {
            nodes: Vec::new(),
            leaves: (0..parts.len()).collect(),
            boxes: boxes.unwrap_or_else(tight),
            leaf_vertices: vec![Vec::new(); parts.len()],
            leaf_cells,
        };
        let (solids, report) = register_and_merge(&tree, &voxels, params);
        (tree, solids, report)
    }

    #[test]
    fn the_paper_profile_takes_the_papers_test() {
        assert_eq!(MergeParams::paper().test, MergeTest::Paper);
        assert_eq!(MergeParams::default().test, MergeTest::Ours);
        assert_eq!(serde_json::to_value(MergeTest::Paper).unwrap(), "paper");
    }

    /// A bar of three parts along x, each owning a third.
    fn bar_of_three() -> (crate::mesh::Mesh, [Obb; 3]) {
        let model = boxes(&[([0.0, 0.0, 0.0], [9.0, 1.0, 1.0])]);
        let parts = [
            aabb([-1.0, -1.0, -1.0], [3.0, 2.0, 2.0]),
            aabb([3.0, -1.0, -1.0], [6.0, 2.0, 2.0]),
            aabb([6.0, -1.0, -1.0], [10.0, 2.0, 2.0]),
        ];
        (model, parts)
    }

    #[test]
    fn a_merge_that_overlaps_a_third_box_is_kept_by_ours_and_discarded_by_the_papers_test() {
        // The grown boxes overlap their neighbours: merging two of them overlaps the third,
        // which the middle box overlapped already.
        let (model, parts) = bar_of_three();
        let (_, _, ours) = merge_parts_with(&model, &parts, None, &MergeParams::default());
        assert_eq!(ours.kept, 1, "{ours:?}");
        let (_, solids, paper) = merge_parts_with(&model, &parts, None, &MergeParams::paper());
        assert_eq!(paper.tried, 2, "{paper:?}");
        assert_eq!(paper.kept, 0, "{paper:?}");
        assert_eq!(paper.rejected_other_obbs, 2, "{paper:?}");
        assert_eq!(solids.len(), 3);
    }

    /// Two hand-made boxes around a bar along x, a gap between them at x = 3, and the parts
    /// that own its voxels; with `plate`, the model also has a plate across the bar at x = 1
    /// that sticks out of the boxes' sides (y from -0.5 to 1.5, the boxes reach -0.2 and 1.2).
    fn bar_in_two_boxes(plate: bool) -> (crate::mesh::Mesh, [Obb; 2], Vec<Obb>) {
        let mut parts = vec![([0.0, 0.0, 0.0], [6.0, 1.0, 1.0])];
        if plate {
            parts.push(([1.0, -0.5, 0.0], [1.2, 1.5, 1.0]));
        }
        let model = boxes(&parts);
        let owners = [
            aabb([-1.0, -1.0, -1.0], [3.0, 2.0, 2.0]),
            aabb([3.0, -1.0, -1.0], [7.0, 2.0, 2.0]),
        ];
        let leaf_boxes = vec![
            aabb([-0.3, -0.2, -0.2], [2.95, 1.2, 1.2]),
            aabb([3.05, -0.2, -0.2], [6.3, 1.2, 1.2]),
        ];
        (model, owners, leaf_boxes)
    }

    #[test]
    fn a_merge_whose_surface_cuts_the_model_is_discarded_by_the_papers_test() {
        let (model, owners, leaf_boxes) = bar_in_two_boxes(false);
        let (_, solids, clear) =
            merge_parts_with(&model, &owners, Some(leaf_boxes), &MergeParams::paper());
        assert_eq!(clear.kept, 1, "{clear:?}");
        assert!(matches!(solids[0].shape, Shape::Merged { .. }));

        let (model, owners, leaf_boxes) = bar_in_two_boxes(true);
        let (_, solids, cut) = merge_parts_with(
            &model,
            &owners,
            Some(leaf_boxes.clone()),
            &MergeParams::paper(),
        );
        assert_eq!(cut.tried, 1, "{cut:?}");
        assert_eq!(cut.kept, 0, "{cut:?}");
        assert_eq!(cut.rejected_model, 1, "{cut:?}");
        assert_eq!(solids.len(), 2);
        // Ours discards it too, for leaving the plate's voxels uncovered.
        let (_, _, ours) =
            merge_parts_with(&model, &owners, Some(leaf_boxes), &MergeParams::default());
        assert_eq!(ours.rejected_uncovered, 1, "{ours:?}");
    }

    #[test]
    fn two_collinear_touching_boxes_merge_into_one_solid() {
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [3.0, 1.0, 1.0]),
            ([3.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
        ]);
        let parts = [
            aabb([-1.0, -1.0, -1.0], [3.0, 2.0, 2.0]),
            aabb([3.0, -1.0, -1.0], [7.0, 2.0, 2.0]),
        ];
        let (tree, solids, report) = merge_parts(&model, &parts);
        assert_eq!(report.tried, 1, "{report:?}");
        assert_eq!(report.kept, 1, "{report:?}");
        assert_eq!(solids.len(), 1);
        assert!(matches!(solids[0].shape, Shape::Merged { .. }));
        assert_eq!(solids[0].leaves, tree.leaves);
        // The merged solid unites to a valid closed shell that still holds the bar.
        let shell = crate::stages::union::union_solids(&[solids[0].shape.clone()], 1).unwrap();
        let v = crate::stages::verify::verify(&shell.mesh, &model).unwrap();
        assert!(v.passed(), "{:?}", v.failures());
    }

    #[test]
    fn two_boxes_at_right_angles_do_not_merge() {
        // An L: a foot along x and an upright along y.
        let model = boxes(&[
            ([0.0, 0.0, 0.0], [6.0, 1.0, 1.0]),
            ([0.0, 1.0, 0.0], [1.0, 6.0, 1.0]),
        ]);
        let parts = [
            aabb([-1.0, -1.0, -1.0], [7.0, 1.5, 2.0]),
            aabb([-1.0, 1.5, -1.0], [2.0, 7.0, 2.0]),
        ];
        let (_, solids, report) = merge_parts(&model, &parts);
        assert_eq!(report.adjacent_pairs, 1);
        assert_eq!(report.kept, 0, "{report:?}");
        assert!(solids.iter().all(|s| matches!(s.shape, Shape::Box(_))));
    }
}
