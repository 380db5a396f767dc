//! The boundary loops of an open model, and the triangles that fill them for the voxelization
//! (paper 2.1 and 3.7: an open model is closed before it is voxelized).
//!
//! Each loop is filled by the triangulation of least area over its own vertices (a dynamic
//! programme over the loop's chords, as in the hole filling of Barequet and Sharir, and of
//! Liepa, without their extra criteria). It works for any loop, planar or not, convex or not,
//! passing a pinched vertex twice: any surface spanning a loop seals it for the flood fill,
//! since a path of face-adjacent cells from one side to the other passes a cell the surface
//! meets. Its triangles only wall the flood fill, and no check ever sees them.
//!
//! The least area matters where a loop is long and curved. A fan from the loop's centre, the
//! fill before this one, spans any loop too, but the centre of a long bent loop lies off the
//! surface: the shark's belly is open along its length (one loop of 540 vertices from the tail
//! to the mouth) and its fan crossed open space, the fork of the tail and the outside of the
//! body's bend, which then became inner voxels (272 against 227 now, 203 filled cells against
//! 128). For a planar simple loop the least area is the polygon's own area, reached only by a
//! triangulation inside it, never one across its concave side. On the cut horse the two fills
//! are alike (cage volumes +0.5% with the fan, +1.8% with the least area, against the closed
//! horse's). A dome over each loop, continuing the slope of the surface around it (a
//! paraboloid of three rings), did no better than a flat fill on four cuts of the horse.

use crate::mesh::Mesh;
use glam::DVec3;
use std::collections::BTreeMap;

/// One boundary loop: a walk over edges that exactly one triangle uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BoundaryLoop {
    /// The walk's vertices, indices into the mesh's positions, in order. A walk may pass a
    /// pinched (non-manifold) boundary vertex twice.
    pub vertices: Vec<u32>,
    /// The last vertex joins the first by a boundary edge. False only for an open chain, which
    /// the walk leaves where non-manifold edges give a vertex an odd number of boundary edges.
    pub closed: bool,
}

/// The boundary loops of `mesh`, over the edges that exactly one triangle uses (an edge of
/// three or more triangles is non-manifold, not boundary). Deterministic: each loop starts
/// from the smallest edge no loop has taken yet. A closed mesh, or a point cloud, has none.
pub fn boundary_loops(mesh: &Mesh) -> Vec<BoundaryLoop> {
    // The edges one triangle uses, in order; a degenerate triangle's repeated vertex makes no
    // edge.
    let edges: Vec<(u32, u32)> = mesh
        .edge_uses()
        .into_iter()
        .filter(|&((a, b), n)| a != b && n[0] + n[1] == 1)
        .map(|(e, _)| e)
        .collect();
    // Each boundary vertex's edges, by edge index (so in sorted order).
    let mut at: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for (i, &(a, b)) in edges.iter().enumerate() {
        at.entry(a).or_default().push(i);
        at.entry(b).or_default().push(i);
    }
    let mut used = vec![false; edges.len()];
    let mut loops = Vec::new();
    for first in 0..edges.len() {
        if used[first] {
            continue;
        }
        used[first] = true;
        let (start, mut here) = edges[first];
        let mut walk = vec![start, here];
        // Follow unused edges until the walk is back at its start or stuck.
        while here != start {
            let next = at[&here].iter().copied().find(|&e| !used[e]);
            let Some(e) = next else { break };
            used[e] = true;
            let (a, b) = edges[e];
            here = if a == here { b } else { a };
            walk.push(here);
        }
        let closed = here == start;
        if closed {
            walk.pop();
        }
        loops.push(BoundaryLoop {
            vertices: walk,
            closed,
        });
    }
    loops
}

/// The fill of `loops` (from [`boundary_loops`]), in model units: each loop triangulated over
/// its vertices with the least total area (a walk of more than 400 vertices through 400 of
/// them, each stretch between two closed by a fan from its first vertex), an open chain closed
/// by its missing edge. A walk of n >= 3 vertices gives n - 2 triangles; a shorter one spans
/// nothing and gives none.
pub fn fill(mesh: &Mesh, loops: &[BoundaryLoop]) -> Vec<[DVec3; 3]> {
    let p = |v: u32| DVec3::from_array(mesh.positions()[v as usize]);
    let mut triangles = Vec::new();
    for l in loops {
        let walk: Vec<DVec3> = l.vertices.iter().map(|&v| p(v)).collect();
        least_area(&walk, &mut triangles);
    }
    triangles
}

/// Most vertices of a walk that [`least_area`] triangulates in one piece: the programme takes
/// `n^3 / 6` steps and `12 n^2` bytes, about 10^7 steps and 2 MB here (ours; the shark's
/// longest loop has 540 vertices).
const MAX_POLYGON: usize = 400;

/// Appends to `out` the triangulation of least total area of the closed polygon `walk`, whose
/// triangles' corners are the polygon's vertices (every chord considered, O(n^3)); ties go to
/// the first apex along the walk, so the result is deterministic. A walk of more than
/// [`MAX_POLYGON`] vertices is triangulated through [`MAX_POLYGON`] of them, evenly spaced
/// along it, and each stretch between two consecutive ones is closed by a fan from its first
/// vertex, so the triangles still span the whole walk.
fn least_area(walk: &[DVec3], out: &mut Vec<[DVec3; 3]>) {
    let n = walk.len();
    if n < 3 {
        return;
    }
    if n > MAX_POLYGON {
        let picks: Vec<usize> = (0..MAX_POLYGON).map(|i| i * n / MAX_POLYGON).collect();
        for (a, &start) in picks.iter().enumerate() {
            let end = picks.get(a + 1).copied().unwrap_or(n);
            out.extend((start + 1..end).map(|t| [walk[start], walk[t], walk[(t + 1) % n]]));
        }
        let coarse: Vec<DVec3> = picks.iter().map(|&i| walk[i]).collect();
        return least_area(&coarse, out);
    }
    let area =
        |i: usize, k: usize, j: usize| 0.5 * (walk[k] - walk[i]).cross(walk[j] - walk[i]).length();
    // best[i * n + j], i < j: the least area of the polygon i, i + 1, ..., j closed by the
    // chord from j back to i; apex[i * n + j]: the vertex k of its triangle (i, k, j).
    let mut best = vec![0.0f64; n * n];
    let mut apex = vec![0u32; n * n];
    for span in 2..n {
        for i in 0..n - span {
            let j = i + span;
            let (mut least, mut at) = (f64::INFINITY, i + 1);
            for k in i + 1..j {
                let a = best[i * n + k] + best[k * n + j] + area(i, k, j);
                if a < least {
                    (least, at) = (a, k);
                }
            }
            best[i * n + j] = least;
            apex[i * n + j] = at as u32;
        }
    }
    let mut chords = vec![(0, n - 1)];
    while let Some((i, j)) = chords.pop() {
        if j >= i + 2 {
            let k = apex[i * n + j] as usize;
            out.push([walk[i], walk[k], walk[j]]);
            chords.extend([(i, k), (k, j)]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::cuboid;

    /// The unit box without its top (the two triangles at z = 1): one loop of four vertices.
    fn open_box() -> Mesh {
        let closed = cuboid([0.0; 3], [1.0; 3]);
        let p = closed.positions();
        let kept: Vec<[u32; 3]> = closed
            .triangles()
            .iter()
            .copied()
            .filter(|t| !t.iter().all(|&v| p[v as usize][2] == 1.0))
            .collect();
        assert_eq!(kept.len(), 10);
        Mesh::new(p.to_vec(), kept).unwrap()
    }

    #[test]
    fn a_closed_box_has_no_loop() {
        assert!(boundary_loops(&cuboid([0.0; 3], [1.0; 3])).is_empty());
    }

    /// Sum of the triangles' areas, and the sum of their areas signed by the z of their normal.
    fn areas(triangles: &[[DVec3; 3]]) -> (f64, f64) {
        let n = |t: &[DVec3; 3]| 0.5 * (t[1] - t[0]).cross(t[2] - t[0]);
        (
            triangles.iter().map(|t| n(t).length()).sum(),
            triangles.iter().map(|t| n(t).z).sum(),
        )
    }

    #[test]
    fn a_box_without_its_top_has_one_loop_filled_by_two_triangles_in_its_plane() {
        let open = open_box();
        let loops = boundary_loops(&open);
        assert_eq!(loops.len(), 1, "{loops:?}");
        assert_eq!(loops[0].vertices.len(), 4);
        assert!(loops[0].closed);
        let fill = fill(&open, &loops);
        assert_eq!(fill.len(), 2);
        assert!(fill.iter().flatten().all(|q| q.z == 1.0), "{fill:?}");
        assert!((areas(&fill).0 - 1.0).abs() < 1e-12, "{fill:?}");
    }

    #[test]
    fn a_concave_loop_is_filled_inside_not_across_its_notch() {
        // A C of area 7 in the plane z = 0, open to +x: its centre (the mean of its edges'
        // midpoints) lies in the notch, so a fan from it would cover the notch as well. The
        // least-area fill is a triangulation of the C itself: area 7, no triangle folded over.
        let c = [
            [0.0, 0.0],
            [3.0, 0.0],
            [3.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [3.0, 2.0],
            [3.0, 3.0],
            [0.0, 3.0],
        ];
        let walk: Vec<DVec3> = c.iter().map(|&[x, y]| DVec3::new(x, y, 0.0)).collect();
        let mut fill = Vec::new();
        least_area(&walk, &mut fill);
        assert_eq!(fill.len(), c.len() - 2);
        let (area, signed) = areas(&fill);
        assert!((area - 7.0).abs() < 1e-12, "area {area}: {fill:?}");
        assert!(
            (signed.abs() - 7.0).abs() < 1e-12,
            "folded: {signed}: {fill:?}"
        );
    }

    #[test]
    fn a_long_loop_is_triangulated_through_a_subset_and_still_spanned() {
        // A regular polygon of 1000 vertices in the plane: over MAX_POLYGON, so it goes through
        // the coarse polygon and the fans of its stretches, which together tile it exactly.
        let n = 1000;
        let walk: Vec<DVec3> = (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                DVec3::new(a.cos(), a.sin(), 0.0)
            })
            .collect();
        let mut fill = Vec::new();
        least_area(&walk, &mut fill);
        assert_eq!(fill.len(), n - 2);
        let polygon = 0.5 * n as f64 * (std::f64::consts::TAU / n as f64).sin();
        let (area, signed) = areas(&fill);
        assert!((area - polygon).abs() < 1e-9, "area {area} of {polygon}");
        assert!(
            (signed - polygon).abs() < 1e-9,
            "folded: {signed} of {polygon}"
        );
    }

    #[test]
    fn two_holes_meeting_at_a_vertex_are_walked_whole() {
        // Two triangles of a fan around vertex 0 are missing, apart: the boundary passes 0
        // twice (a pinched, non-manifold boundary vertex).
        let positions = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 1.0, 0.0],
            [-0.5, 1.0, 0.0],
            [-1.0, 0.0, 0.0],
            [-0.5, -1.0, 0.0],
            [0.5, -1.0, 0.0],
        ];
        let ring = [[0, 1, 2], [0, 3, 4], [0, 5, 6]];
        let open = Mesh::new(positions, ring.to_vec()).unwrap();
        let loops = boundary_loops(&open);
        assert!(loops.iter().all(|l| l.closed), "{loops:?}");
        let edges: usize = loops.iter().map(|l| l.vertices.len()).sum();
        assert_eq!(edges, 9, "every boundary edge in some loop: {loops:?}");
        assert_eq!(fill(&open, &loops).len(), edges - 2 * loops.len());
    }
}
