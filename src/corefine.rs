//! A second union to compare ours with: CGAL's corefinement
//! (`Polygon_mesh_processing::corefine_and_compute_union`) of the same solids, on `Surface_mesh`
//! with exact constructions, in place of the Nef union of the default pipeline. Plug it in with
//! [`Backends::with_union`](crate::pipeline::Backends::with_union); `examples/backends.rs` runs
//! the catalogue through both.
//!
//! What differs from [`union::union_solids`]:
//! - the solids are the same, snapped outward alike and their points evaluated exactly in
//!   their frames, but each box face is its two triangles, and corefinement keeps every edge it
//!   cuts (it merges no coplanar faces): the shell has more vertices, which the improvement
//!   collapses;
//! - corefinement needs every union to be a 2-manifold: solids that touch only along an edge or
//!   at a corner make CGAL refuse the union, an [`UnionError::Cgal`], where the Nef union goes on;
//! - the walls of inner voids are dropped here, in Rust: a connected shell of negative volume;
//! - a shell with a triangle of zero area once rounded to double is refused
//!   ([`UnionError::BadOutput`]), since the exact checks need none;
//! - the provenance of the corners is approximated: a vertex is the corner of the first solid
//!   with a point within the snapping quantum (about 2^-24 of the coordinates) of it, else of
//!   none (a crossing); the Nef union knows it from the construction;
//! - one thread, whatever the run's `threads`.

mod ffi;

use crate::mesh::Mesh;
use crate::pipeline::{Execution, Union};
use crate::stages::merge::Shape;
use crate::stages::union::{self, Shell, UnionError};
use ffi::bridge;
use glam::DVec3;
use std::collections::HashMap;

/// CGAL's corefinement union ([`corefine_solids`]), as a [`Union`] of the pipeline.
#[derive(Debug, Clone, Copy, Default)]
pub struct CorefineUnion;

impl Union for CorefineUnion {
    fn unite(&self, solids: &[Shape], _execution: &Execution) -> Result<Shell, UnionError> {
        corefine_solids(solids)
    }

    fn name(&self) -> &str {
        "cgal-corefine"
    }
}

/// The union of `solids` by CGAL's corefinement, with the outer shell of each solid part (see
/// the module's notes for how it differs from the Nef union). The solids are checked as for
/// the Nef union before CGAL sees them.
pub fn corefine_solids(solids: &[Shape]) -> Result<Shell, UnionError> {
    if solids.is_empty() {
        return Err(UnionError::Empty);
    }
    let (framed, q) = framed_points(solids)?;
    let (mut points, mut triangles, mut sizes) = (Vec::new(), Vec::new(), Vec::new());
    for (s, p) in solids.iter().zip(&framed) {
        let t = s.triangles();
        points.extend(p.iter().flatten());
        triangles.extend(t.iter().flatten());
        sizes.extend([p.len() as u32, t.len() as u32]);
    }
    let out = bridge::corefine_union(&points, &triangles, &sizes)
        .map_err(|e| UnionError::Cgal(e.what().to_string()))?;
    let raw = Mesh::from_flat(&out.positions, &out.triangles)
        .map_err(|e| UnionError::BadOutput(e.to_string()))?;
    let degenerate = raw
        .triangles()
        .iter()
        .filter(|t| zero_area(&raw, t))
        .count();
    if degenerate > 0 {
        return Err(UnionError::BadOutput(format!(
            "{degenerate} triangles of the corefined union have no area once rounded"
        )));
    }
    let shells = outer_shells(&raw);
    let corner_of = corners_of(&shells.mesh, &framed, q);
    let (mesh, vertex_corner_of) = union::canonical_order(&shells.mesh, corner_of);
    Ok(Shell {
        mesh,
        vertex_corner_of,
        solid_volumes: shells.solid_volumes,
        voids_dropped: shells.voids_dropped,
    })
}

/// A solid's points, each as 3 axes and its 3 coordinates along them, as the bridge takes them.
type FramedPoints = Vec<[f64; 12]>;

/// Each solid's points as corefinement gets them, after the checks of the Nef union, each as
/// its frame's 3 axes and its 3 coordinates along them: a box's corners with its intervals
/// snapped outward, a merged solid's points in their snapped frames (the same quantum for all,
/// as in [`union::union_solids`]); and the quantum.
fn framed_points(solids: &[Shape]) -> Result<(Vec<FramedPoints>, f64), UnionError> {
    let mut frames = Vec::new();
    for (i, s) in solids.iter().enumerate() {
        match s {
            Shape::Box(b) => {
                union::validate_box(i, b)?;
                frames.push(*b);
            }
            Shape::Merged {
                points,
                triangles,
                frames: two,
                point_frame,
            } => {
                union::validate_polyhedron(i, points, triangles)?;
                for b in two {
                    union::validate_box(i, b)?;
                }
                if point_frame.len() != points.len() || point_frame.iter().any(|&f| f > 1) {
                    return Err(UnionError::BadSolid {
                        index: i,
                        why: "each point needs the frame (0 or 1) it is given in".into(),
                    });
                }
                frames.extend(two);
            }
        }
    }
    let q = union::snap_quantum(frames.iter());
    let framed = solids
        .iter()
        .map(|s| match s {
            Shape::Box(b) => {
                let b = union::snap_outward(&[*b], q)[0];
                (0..8)
                    .map(|i| {
                        let mut out = [0.0; 12];
                        for k in 0..3 {
                            out[3 * k..3 * k + 3].copy_from_slice(&b.axes[k].to_array());
                            out[9 + k] = if i >> k & 1 == 1 { b.hi[k] } else { b.lo[k] };
                        }
                        out
                    })
                    .collect()
            }
            Shape::Merged {
                points,
                frames,
                point_frame,
                ..
            } => {
                let snapped = union::snap_outward(&frames[..], q);
                points
                    .iter()
                    .zip(point_frame)
                    .map(|(&p, &f)| {
                        let (own, other) = (&snapped[f as usize], &snapped[1 - f as usize]);
                        union::framed_point(p, own, other, 2.0 * q)
                    })
                    .collect()
            }
        })
        .collect();
    Ok((framed, q))
}

/// A framed point in double (the nearest doubles of its exact value but for rounding).
fn evaluated(t: &[f64; 12]) -> DVec3 {
    (0..3).fold(DVec3::ZERO, |sum, k| {
        sum + DVec3::from_slice(&t[3 * k..3 * k + 3]) * t[9 + k]
    })
}

/// Whether triangle `t` of `mesh` has no area in double.
fn zero_area(mesh: &Mesh, t: &[u32; 3]) -> bool {
    let p = mesh.positions();
    let [a, b, c] = t.map(|i| DVec3::from_array(p[i as usize]));
    (b - a).cross(c - a).length_squared() == 0.0
}

/// A union's surface without the walls of its inner voids.
struct OuterShells {
    mesh: Mesh,
    solid_volumes: usize,
    voids_dropped: usize,
}

/// The shells of `mesh` (its triangles connected through shared vertices) of positive volume;
/// those of negative volume, the walls of inner voids, are dropped with their vertices.
fn outer_shells(mesh: &Mesh) -> OuterShells {
    let (positions, triangles) = (mesh.positions(), mesh.triangles());
    let mut parent: Vec<usize> = (0..positions.len()).collect();
    fn root(parent: &mut [usize], mut v: usize) -> usize {
        while parent[v] != v {
            parent[v] = parent[parent[v]];
            v = parent[v];
        }
        v
    }
    for t in triangles {
        for k in 1..3 {
            let (a, b) = (
                root(&mut parent, t[0] as usize),
                root(&mut parent, t[k] as usize),
            );
            parent[a.max(b)] = a.min(b);
        }
    }
    // Each shell's signed volume, by the shell's smallest vertex.
    let mut volume: HashMap<usize, f64> = HashMap::new();
    for t in triangles {
        let [a, b, c] = t.map(|i| DVec3::from_array(positions[i as usize]));
        *volume.entry(root(&mut parent, t[0] as usize)).or_default() += a.dot(b.cross(c)) / 6.0;
    }
    let mut outer: Vec<usize> = volume
        .iter()
        .filter(|&(_, &v)| v > 0.0)
        .map(|(&r, _)| r)
        .collect();
    outer.sort_unstable();
    let mut new_index = vec![u32::MAX; positions.len()];
    let (mut kept_positions, mut kept_triangles) = (Vec::new(), Vec::new());
    for t in triangles {
        if outer
            .binary_search(&root(&mut parent, t[0] as usize))
            .is_err()
        {
            continue;
        }
        let t = t.map(|i| {
            if new_index[i as usize] == u32::MAX {
                new_index[i as usize] = kept_positions.len() as u32;
                kept_positions.push(positions[i as usize]);
            }
            new_index[i as usize]
        });
        kept_triangles.push(t);
    }
    OuterShells {
        mesh: Mesh::new(kept_positions, kept_triangles).expect("indices renumbered in range"),
        solid_volumes: outer.len(),
        voids_dropped: volume.len() - outer.len(),
    }
}

/// Per vertex of `mesh`, the first solid with a point within `q` of it along every axis, if
/// any (`q`, the snapping quantum, is far above rounding and far below any feature).
fn corners_of(mesh: &Mesh, framed: &[FramedPoints], q: f64) -> Vec<Option<usize>> {
    let cell = |p: DVec3| (p / q).floor().as_i64vec3().to_array();
    let mut in_cell: HashMap<[i64; 3], Vec<(DVec3, usize)>> = HashMap::new();
    for (s, points) in framed.iter().enumerate() {
        for t in points {
            let p = evaluated(t);
            in_cell.entry(cell(p)).or_default().push((p, s));
        }
    }
    mesh.positions()
        .iter()
        .map(|&p| {
            let (p, [x, y, z]) = (DVec3::from_array(p), cell(DVec3::from_array(p)));
            let near = (x - 1..=x + 1).flat_map(|i| {
                (y - 1..=y + 1).flat_map(move |j| (z - 1..=z + 1).map(move |k| [i, j, k]))
            });
            near.filter_map(|c| in_cell.get(&c))
                .flatten()
                .filter(|(r, _)| (*r - p).abs().max_element() <= q)
                .map(|&(_, s)| s)
                .min()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::aabb;

    fn boxes(b: &[crate::obb::Obb]) -> Vec<Shape> {
        b.iter().map(|&b| Shape::Box(b)).collect()
    }

    #[test]
    fn two_overlapping_boxes_unite_to_a_closed_shell_of_the_exact_volume() {
        // 2x1x1 and 1x2x1 overlapping in a unit cube: volume 2 + 2 - 1 = 3, as the Nef union.
        let solids = boxes(&[
            aabb([0.0; 3], [2.0, 1.0, 1.0]),
            aabb([0.0; 3], [1.0, 2.0, 1.0]),
        ]);
        let s = corefine_solids(&solids).unwrap();
        assert_eq!((s.solid_volumes, s.voids_dropped), (1, 0));
        assert!(crate::stages::verify::topology(&s.mesh).is_closed_manifold());
        let v = s.mesh.signed_volume();
        assert!((v - 3.0).abs() < 1e-12, "volume {v}");
        let nef = union::union_solids(&solids, 1).unwrap();
        assert!((v - nef.mesh.signed_volume()).abs() < 1e-12);
        // The outer corners are the boxes' own; the two corners of the notch are box 0's and
        // box 1's, and the crossing edges' ends none.
        let p = s.mesh.positions();
        let at = |q: [f64; 3]| s.vertex_corner_of[p.iter().position(|&x| x == q).unwrap()];
        assert_eq!(at([2.0, 0.0, 0.0]), Some(0));
        assert_eq!(at([0.0, 2.0, 1.0]), Some(1));
        assert_eq!(
            at([0.0, 0.0, 0.0]),
            Some(0),
            "both boxes' corner: the first"
        );
    }

    #[test]
    fn a_hollow_union_loses_its_inner_void_and_apart_solids_stay_apart() {
        // Six slabs around the cube [1,2]^3, and a unit cube far off.
        let mut solids = boxes(&[
            aabb([0.0, 0.0, 0.0], [1.0, 3.0, 3.0]),
            aabb([2.0, 0.0, 0.0], [3.0, 3.0, 3.0]),
            aabb([0.0, 0.0, 0.0], [3.0, 1.0, 3.0]),
            aabb([0.0, 2.0, 0.0], [3.0, 3.0, 3.0]),
            aabb([0.0, 0.0, 0.0], [3.0, 3.0, 1.0]),
            aabb([0.0, 0.0, 2.0], [3.0, 3.0, 3.0]),
        ]);
        solids.extend(boxes(&[aabb([10.0; 3], [11.0; 3])]));
        let s = corefine_solids(&solids).unwrap();
        assert_eq!((s.solid_volumes, s.voids_dropped), (2, 1));
        let v = s.mesh.signed_volume();
        assert!((v - 28.0).abs() < 1e-12, "volume {v}");
        assert!(crate::stages::verify::topology(&s.mesh).is_closed_manifold());
    }

    #[test]
    fn bad_solids_are_refused_before_cgal() {
        let mut b = aabb([0.0; 3], [1.0; 3]);
        b.hi[1] = f64::NAN;
        assert!(matches!(
            corefine_solids(&boxes(&[b])),
            Err(UnionError::BadSolid { index: 0, .. })
        ));
        assert_eq!(corefine_solids(&[]).unwrap_err(), UnionError::Empty);
    }
}
