//! The boundary loops of an open model, and the triangles that fill them for the voxelization
//! (paper 2.1 and 3.7: an open model is closed before it is voxelized).
//!
//! The fill is a fan from each loop's centre: simple, and robust where a loop is not planar,
//! not convex, or passes a vertex twice (a non-manifold boundary vertex), where ear clipping or
//! a triangulation in a projection plane can fail. Its triangles may cross the model or each
//! other: they only wall the flood fill (any surface spanning a loop seals it, since a path of
//! face-adjacent cells from one side to the other passes a cell the surface meets), and no
//! check ever sees them. A flat fan cuts the bulge off a hole in a curved part; a dome over
//! each loop, continuing the slope of the surface around it (a paraboloid of three rings), was
//! tried on the horse of `tests/open.rs` and did no better on four cuts (cage volumes 12.0%
//! under the closed horse's on average, against 11.5% with the fan), so the fan stays.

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

/// The fill of `loops` (from [`boundary_loops`]), in model units: for each loop, one triangle
/// from the loop's centre (the mean of its edges' midpoints, weighted by their lengths, so a
/// densely sampled stretch does not pull it) to each of its edges; an open chain is closed by
/// its missing edge. A walk of n vertices gives n triangles.
pub fn fill(mesh: &Mesh, loops: &[BoundaryLoop]) -> Vec<[DVec3; 3]> {
    let p = |v: u32| DVec3::from_array(mesh.positions()[v as usize]);
    let mut triangles = Vec::new();
    for l in loops {
        let walk: Vec<DVec3> = l.vertices.iter().map(|&v| p(v)).collect();
        let n = walk.len();
        let edge = |i: usize| (walk[i], walk[(i + 1) % n]);
        let (mut sum, mut length) = (DVec3::ZERO, 0.0);
        for i in 0..n {
            let (a, b) = edge(i);
            let l = a.distance(b);
            sum += 0.5 * (a + b) * l;
            length += l;
        }
        let centre = if length > 0.0 { sum / length } else { walk[0] };
        triangles.extend((0..n).map(|i| {
            let (a, b) = edge(i);
            [centre, a, b]
        }));
    }
    triangles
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

    #[test]
    fn a_box_without_its_top_has_one_loop_filled_by_a_fan_from_its_centre() {
        let open = open_box();
        let loops = boundary_loops(&open);
        assert_eq!(loops.len(), 1, "{loops:?}");
        assert_eq!(loops[0].vertices.len(), 4);
        assert!(loops[0].closed);
        let fan = fill(&open, &loops);
        assert_eq!(fan.len(), 4);
        for t in &fan {
            assert!((t[0] - DVec3::new(0.5, 0.5, 1.0)).length() < 1e-12, "{t:?}");
            assert!(t.iter().all(|q| q.z == 1.0), "{t:?}");
        }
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
        assert_eq!(fill(&open, &loops).len(), 9);
    }
}
