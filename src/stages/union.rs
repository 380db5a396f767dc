//! Exact union of the boxes and extraction of the outer shells (paper 2.4), through CGAL.

use crate::ffi::{bridge, Interrupt};
use crate::mesh::Mesh;
use crate::obb::Obb;
use crate::stages::merge::{Shape, HEX_TRIANGLES};
use crate::stages::verify::topology;
use glam::DVec3;
use thiserror::Error;

/// Why the union failed. A bad solid is caught here, before it reaches C++ (which runs without
/// CGAL's own assertions); anything CGAL throws is internal.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum UnionError {
    /// A solid CGAL must not see (its index in the input, and why).
    #[error("solid {index} is invalid: {why}")]
    BadSolid {
        /// Index of the solid in the input.
        index: usize,
        /// What is wrong with it.
        why: String,
    },
    /// No solid at all.
    #[error("no solids to unite")]
    Empty,
    /// CGAL threw (a bug, not the input's fault).
    #[error("CGAL union failed: {0}")]
    Cgal(String),
    /// The rounded union is not a valid mesh (a bug).
    #[error("the union produced an invalid mesh: {0}")]
    BadOutput(String),
}

/// The outer surface of the union.
#[derive(Debug, Clone)]
pub struct Shell {
    /// The outer shells, triangulated, in a canonical vertex and triangle order.
    pub mesh: Mesh,
    /// For each vertex, the index (in the input slice) of a solid of which it is a corner, or
    /// `None` for a vertex where faces of different solids cross (provenance, 2.5).
    pub vertex_corner_of: Vec<Option<usize>>,
    /// Connected solid parts of the union.
    pub solid_volumes: usize,
    /// Inner voids whose walls were dropped.
    pub voids_dropped: usize,
}

/// Checks that a box is safe to hand to CGAL: finite, positive sizes, orthonormal right-handed
/// axes (a twisted or inside-out solid would break Nef without a diagnostic).
pub(crate) fn validate_box(index: usize, b: &Obb) -> Result<(), UnionError> {
    let bad = |why: String| Err(UnionError::BadSolid { index, why });
    let finite =
        b.axes.iter().all(|a| a.is_finite()) && b.lo.iter().chain(&b.hi).all(|x| x.is_finite());
    if !finite {
        return bad("a coordinate is NaN or infinite".into());
    }
    if let Some(k) = (0..3).find(|&k| !(b.hi[k] > b.lo[k])) {
        return bad(format!(
            "non-positive size {} along axis {k}",
            b.hi[k] - b.lo[k]
        ));
    }
    for (i, a) in b.axes.iter().enumerate() {
        if (a.length() - 1.0).abs() > 1e-9 {
            return bad(format!("axis {i} has length {}", a.length()));
        }
    }
    let det = b.axes[0].cross(b.axes[1]).dot(b.axes[2]);
    if (det - 1.0).abs() > 1e-9 {
        return bad(format!(
            "axes are not a right-handed orthonormal frame (det {det})"
        ));
    }
    Ok(())
}

/// Checks a merged solid before CGAL sees it: finite points, a closed oriented 2-manifold
/// surface with positive volume and no degenerate triangle. (Merging builds it from two
/// star-shaped halves separated by a plane, so it cannot self-intersect.)
pub(crate) fn validate_polyhedron(
    index: usize,
    points: &[DVec3],
    triangles: &[[u32; 3]],
) -> Result<(), UnionError> {
    let bad = |why: &str| {
        Err(UnionError::BadSolid {
            index,
            why: why.to_string(),
        })
    };
    if !points.iter().all(|p| p.is_finite()) {
        return bad("a coordinate is NaN or infinite");
    }
    let positions: Vec<[f64; 3]> = points.iter().map(|p| p.to_array()).collect();
    let Ok(mesh) = Mesh::new(positions, triangles.to_vec()) else {
        return bad("a triangle index is out of range");
    };
    if !topology(&mesh).is_closed_manifold() {
        return bad("the surface is not a closed oriented 2-manifold");
    }
    let degenerate = triangles.iter().any(|t| {
        let [a, b, c] = t.map(|i| points[i as usize]);
        (b - a).cross(c - a).length_squared() == 0.0
    });
    if degenerate || !(mesh.signed_volume() > 0.0) {
        return bad("a triangle is degenerate or the solid is inside out");
    }
    Ok(())
}

/// Rounds every interval outward to a multiple of a power of two `q`, about 2^-24 of the
/// largest coordinate. Box faces that nearly coincide (they do: neighbours fitted to the same
/// voxel layer differ by a few ulps) then coincide exactly, and CGAL merges them, instead of
/// leaving sliver facets a few ulps wide that self-intersect once rounded to double. Faces that
/// still differ do so by at least `q`, far above rounding. Rounding outward only grows a box.
pub(crate) fn snap_outward(boxes: &[Obb], q: f64) -> Vec<Obb> {
    boxes
        .iter()
        .map(|b| Obb {
            axes: b.axes,
            lo: b.lo.map(|x| (x / q).floor() * q),
            hi: b.hi.map(|x| (x / q).ceil() * q),
        })
        .collect()
}

/// The quantum of [`snap_outward`] for a set of boxes: the power of two about 2^-24 of their
/// largest interval end.
pub(crate) fn snap_quantum<'a>(boxes: impl Iterator<Item = &'a Obb>) -> f64 {
    let largest = boxes
        .flat_map(|b| b.lo.iter().chain(&b.hi))
        .fold(f64::MIN_POSITIVE, |m, x| m.max(x.abs()));
    2f64.powi(largest.log2().ceil() as i32 - 24)
}

/// A point of a merged solid as the bridge takes it: the axes of `own` (9 numbers) and the
/// point's coordinates along them (3), which CGAL evaluates exactly. A coordinate within `tol`
/// of a face of `own` (or of `other`, when the two share their axes) is set to that face's, so
/// that the point lies exactly in the face's plane, as the corners of unmerged boxes do.
pub(crate) fn framed_point(p: DVec3, own: &Obb, other: &Obb, tol: f64) -> [f64; 12] {
    let same_axes = own.axes == other.axes;
    let mut out = [0.0; 12];
    for k in 0..3 {
        out[3 * k..3 * k + 3].copy_from_slice(&own.axes[k].to_array());
        let mut planes = vec![own.lo[k], own.hi[k]];
        if same_axes {
            planes.extend([other.lo[k], other.hi[k]]);
        }
        let t = p.dot(own.axes[k]);
        out[9 + k] = planes
            .into_iter()
            .filter(|x| (x - t).abs() <= tol)
            .min_by(|x, y| (x - t).abs().total_cmp(&(y - t).abs()))
            .unwrap_or(t);
    }
    out
}

/// 15 numbers per box, as the bridge takes them: 3 axes, then lo[3], then hi[3].
fn frames(boxes: &[Obb]) -> Vec<f64> {
    boxes
        .iter()
        .flat_map(|b| {
            b.axes
                .iter()
                .flat_map(|a| a.to_array())
                .chain(b.lo)
                .chain(b.hi)
        })
        .collect()
}

/// Unites boxes exactly (see [`union_solids`]); for the tests.
#[cfg(test)]
pub(crate) fn union_boxes(boxes: &[Obb]) -> Result<Shell, UnionError> {
    let solids: Vec<Shape> = boxes.iter().map(|&b| Shape::Box(b)).collect();
    union_solids(&solids, 1)
}

/// Unites the solids exactly and returns the outer shell of every solid part, triangulated.
/// Box intervals are first rounded outward slightly (see `snap_outward`); the points of merged
/// solids, after `validate_polyhedron`, go in the frames of their boxes (see `framed_point`).
/// With `threads` 2 or more, two halves of the solids are united at once, then the halves: the
/// same union in the same order as with 1, so the same shell, byte for byte.
pub fn union_solids(solids: &[Shape], threads: u32) -> Result<Shell, UnionError> {
    union_checked(solids, threads, &Interrupt(None))
}

/// [`union_solids`], checking `interrupt` between the unions of two solids: once it is
/// cancelled the union ends with an error.
pub(crate) fn union_checked(
    solids: &[Shape],
    threads: u32,
    interrupt: &Interrupt,
) -> Result<Shell, UnionError> {
    if solids.is_empty() {
        return Err(UnionError::Empty);
    }
    let mut boxes = Vec::new();
    let (mut triangles, mut sizes, mut merged) = (Vec::new(), Vec::new(), Vec::new());
    // CGAL numbers the solids boxes first, then polyhedra.
    let (mut box_ids, mut polyhedron_ids) = (Vec::new(), Vec::new());
    for (i, s) in solids.iter().enumerate() {
        match s {
            Shape::Box(b) => {
                validate_box(i, b)?;
                boxes.push(*b);
                box_ids.push(i);
            }
            Shape::Merged {
                points: p,
                triangles: t,
                frames,
                point_frame,
            } => {
                validate_polyhedron(i, p, t)?;
                for b in frames {
                    validate_box(i, b)?;
                }
                if point_frame.len() != p.len() || point_frame.iter().any(|&f| f > 1) {
                    return Err(UnionError::BadSolid {
                        index: i,
                        why: "each point needs the frame (0 or 1) it is given in".into(),
                    });
                }
                merged.push((p, frames, point_frame));
                triangles.extend(t.iter().flatten());
                sizes.extend([p.len() as u32, t.len() as u32]);
                polyhedron_ids.push(i);
            }
        }
    }
    // One quantum for all boxes, so that a merged solid's far face snaps into the same plane
    // as a neighbouring box's face.
    let q = snap_quantum(boxes.iter().chain(merged.iter().flat_map(|m| m.1)));
    let mut points = Vec::new();
    for (p, frames, point_frame) in &merged {
        let snapped = snap_outward(&frames[..], q);
        for (&point, &f) in p.iter().zip(point_frame.iter()) {
            let (own, other) = (&snapped[f as usize], &snapped[1 - f as usize]);
            points.extend(framed_point(point, own, other, 2.0 * q));
        }
    }
    let hex_triangles: Vec<u32> = HEX_TRIANGLES.iter().flatten().map(|&i| i as u32).collect();
    let out = bridge::union_solids(
        &frames(&snap_outward(&boxes, q)),
        &hex_triangles,
        &points,
        &triangles,
        &sizes,
        threads,
        interrupt,
    )
    .map_err(|e| UnionError::Cgal(e.what().to_string()))?;
    let raw = Mesh::from_flat(&out.positions, &out.triangles)
        .map_err(|e| UnionError::BadOutput(e.to_string()))?;
    let cgal_ids: Vec<usize> = box_ids.into_iter().chain(polyhedron_ids).collect();
    let corner_of = out
        .vertex_corner_of
        .iter()
        .map(|&c| usize::try_from(c).ok().map(|c| cgal_ids[c]))
        .collect();
    let (mesh, vertex_corner_of) = canonical_order(&raw, corner_of);
    Ok(Shell {
        mesh,
        vertex_corner_of,
        solid_volumes: out.solid_volumes,
        voids_dropped: out.voids_dropped,
    })
}

/// Renumbers vertices in lexicographic order of their coordinates and sorts the triangles (each
/// rotated to start at its smallest index, orientation kept), so that the output does not
/// depend on the order in which CGAL walks its structures: same input, same bytes.
/// `vertex_data` (per vertex) is permuted along.
pub(crate) fn canonical_order<V: Copy>(mesh: &Mesh, vertex_data: Vec<V>) -> (Mesh, Vec<V>) {
    let (positions, triangles) = (mesh.positions(), mesh.triangles());
    let mut order: Vec<u32> = (0..positions.len() as u32).collect();
    order.sort_by(|&a, &b| {
        let (p, q) = (positions[a as usize], positions[b as usize]);
        p[0].total_cmp(&q[0])
            .then(p[1].total_cmp(&q[1]))
            .then(p[2].total_cmp(&q[2]))
    });
    let mut rank = vec![0u32; positions.len()];
    for (new, &old) in order.iter().enumerate() {
        rank[old as usize] = new as u32;
    }
    let mut faces: Vec<[u32; 3]> = triangles
        .iter()
        .map(|t| {
            let t = t.map(|i| rank[i as usize]);
            let k = (0..3).min_by_key(|&k| t[k]).expect("three corners");
            [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
        })
        .collect();
    faces.sort();
    let positions = order.iter().map(|&i| positions[i as usize]).collect();
    let vertex_data = order.iter().map(|&i| vertex_data[i as usize]).collect();
    let mesh = Mesh::new(positions, faces).expect("a permutation of a valid mesh is valid");
    (mesh, vertex_data)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::aabb;

    #[test]
    fn a_merged_point_near_a_box_face_goes_exactly_into_its_plane() {
        let own = aabb([0.0; 3], [1.0, 2.0, 3.0]);
        let other = aabb([1.0, -0.5, 0.0], [4.0, 2.5, 3.0]);
        let tol = 1e-9;
        // Within tol of own.hi[1] and of other.lo[0]; z far from every face.
        let p = DVec3::new(1.0 + 4e-10, 2.0 - 3e-10, 1.25);
        let t = framed_point(p, &own, &other, tol);
        assert_eq!(&t[9..], &[1.0, 2.0, 1.25]);
        // Frames that differ: only own's faces count.
        let turned = Obb {
            axes: [DVec3::Y, -DVec3::X, DVec3::Z],
            ..other
        };
        let t = framed_point(DVec3::new(0.5, 2.5 + 1e-10, 1.0), &own, &turned, tol);
        assert_eq!(t[9], 0.5);
        assert_eq!(t[10], 2.5 + 1e-10);
        // Beyond tol nothing moves.
        let far = DVec3::new(1.0 + 1e-8, 0.5, 0.5);
        assert_eq!(framed_point(far, &own, &other, tol)[9], 1.0 + 1e-8);
    }

    #[test]
    fn two_overlapping_boxes_unite_to_the_exact_volume() {
        // 2x1x1 and 1x2x1 overlapping in a unit cube: volume 2 + 2 - 1 = 3.
        let s = union_boxes(&[
            aabb([0.0; 3], [2.0, 1.0, 1.0]),
            aabb([0.0; 3], [1.0, 2.0, 1.0]),
        ])
        .unwrap();
        assert_eq!(s.solid_volumes, 1);
        assert!(
            (s.mesh.signed_volume() - 3.0).abs() < 1e-12,
            "volume {}",
            s.mesh.signed_volume()
        );
    }

    #[test]
    fn two_threads_unite_to_the_same_shell_as_one() {
        // Ten bars turned about z, all through the origin (each meets every other, so each is
        // a group of its own and both halves get some), and a hollow cube far off: two solid
        // parts and a void.
        let mut solids: Vec<Shape> = (0..10)
            .map(|k| {
                let a = k as f64 * 0.314;
                let t = 0.2 + 0.01 * k as f64;
                Shape::Box(Obb {
                    axes: [
                        DVec3::new(a.cos(), a.sin(), 0.0),
                        DVec3::new(-a.sin(), a.cos(), 0.0),
                        DVec3::Z,
                    ],
                    lo: [-1.0, -0.2, -t],
                    hi: [1.0 + 0.1 * k as f64, 0.2, t],
                })
            })
            .collect();
        for (axis, side) in [(0, 0.0), (0, 2.0), (1, 0.0), (1, 2.0), (2, 0.0), (2, 2.0)] {
            let (mut lo, mut hi) = ([10.0; 3], [13.0; 3]);
            lo[axis] += side;
            hi[axis] = lo[axis] + 1.0;
            solids.push(Shape::Box(aabb(lo, hi)));
        }
        let one = union_solids(&solids, 1).unwrap();
        let two = union_solids(&solids, 2).unwrap();
        assert_eq!((one.solid_volumes, one.voids_dropped), (2, 1));
        assert!(
            one.mesh.positions().len() > 40,
            "the bars cross: {}",
            one.mesh.positions().len()
        );
        assert_eq!(one.mesh.positions(), two.mesh.positions());
        assert_eq!(one.mesh.triangles(), two.mesh.triangles());
        assert_eq!(one.vertex_corner_of, two.vertex_corner_of);
        assert_eq!((two.solid_volumes, two.voids_dropped), (2, 1));
    }

    #[test]
    fn a_hollow_solid_loses_its_inner_void() {
        // Six slabs around the cube [1,2]^3 leave a closed cavity inside [0,3]^3.
        let slabs = [
            aabb([0.0, 0.0, 0.0], [1.0, 3.0, 3.0]),
            aabb([2.0, 0.0, 0.0], [3.0, 3.0, 3.0]),
            aabb([0.0, 0.0, 0.0], [3.0, 1.0, 3.0]),
            aabb([0.0, 2.0, 0.0], [3.0, 3.0, 3.0]),
            aabb([0.0, 0.0, 0.0], [3.0, 3.0, 1.0]),
            aabb([0.0, 0.0, 2.0], [3.0, 3.0, 3.0]),
        ];
        let s = union_boxes(&slabs).unwrap();
        assert_eq!(s.voids_dropped, 1);
        // Only the outer walls: volume 27 (not 26, which keeping the void walls would give).
        assert!(
            (s.mesh.signed_volume() - 27.0).abs() < 1e-12,
            "volume {}",
            s.mesh.signed_volume()
        );
        assert_eq!(s.mesh.positions().len(), 8, "the cavity's corners are gone");
    }

    #[test]
    fn a_face_with_a_hole_is_triangulated_around_it() {
        // A small box standing on a big one: the big top face has a square hole.
        let s = union_boxes(&[
            aabb([0.0; 3], [4.0, 4.0, 1.0]),
            aabb([1.0, 1.0, 0.5], [2.0, 2.0, 3.0]),
        ])
        .unwrap();
        assert!(
            (s.mesh.signed_volume() - (16.0 + 2.0)).abs() < 1e-12,
            "volume {}",
            s.mesh.signed_volume()
        );
    }

    #[test]
    fn corners_know_their_solid_and_crossings_know_none() {
        let s = union_boxes(&[
            aabb([0.0; 3], [2.0, 1.0, 1.0]),
            aabb([1.0, 0.5, 0.0], [3.0, 3.0, 1.0]),
        ])
        .unwrap();
        let p = s.mesh.positions();
        for (v, c) in s.vertex_corner_of.iter().enumerate() {
            let expected = match p[v] {
                [x, y, _]
                    if x <= 2.0 && y <= 1.0 && (x == 0.0 || x == 2.0) && (y == 0.0 || y == 1.0) =>
                {
                    Some(0)
                }
                [x, y, _] if (x == 1.0 || x == 3.0) && (y == 0.5 || y == 3.0) => Some(1),
                _ => None,
            };
            assert_eq!(*c, expected, "vertex {v} at {:?}", p[v]);
        }
        assert!(
            s.vertex_corner_of.iter().any(|c| c.is_none()),
            "the faces cross somewhere"
        );
    }

    #[test]
    fn disjoint_boxes_are_separate_volumes() {
        let s = union_boxes(&[aabb([0.0; 3], [1.0; 3]), aabb([2.0; 3], [3.0; 3])]).unwrap();
        assert_eq!(s.solid_volumes, 2);
        assert_eq!(s.mesh.triangles().len(), 24);
    }

    #[test]
    fn solids_apart_and_touching_unite_alike() {
        // A row of four unit cubes, each touching the next by a face, in the order 0, 2, 1, 3
        // (so the first two lie apart and go into the union side by side), and a fifth cube
        // apart from all: the row is one 4 x 1 x 1 box, the fifth a second volume.
        let cube = |x: f64, y: f64| aabb([x, y, 0.0], [x + 1.0, y + 1.0, 1.0]);
        let s = union_boxes(&[
            cube(0.0, 0.0),
            cube(2.0, 0.0),
            cube(1.0, 0.0),
            cube(3.0, 0.0),
            cube(0.0, 3.0),
        ])
        .unwrap();
        assert_eq!(s.solid_volumes, 2);
        assert_eq!(
            s.mesh.positions().len(),
            16,
            "two boxes' corners, nothing between"
        );
        assert!(
            (s.mesh.signed_volume() - 5.0).abs() < 1e-12,
            "volume {}",
            s.mesh.signed_volume()
        );
        // Cubes touching at one corner only are not apart: the union shares that corner.
        let s = union_boxes(&[cube(0.0, 0.0), aabb([1.0; 3], [2.0; 3])]).unwrap();
        assert_eq!(s.mesh.positions().len(), 15);
    }

    #[test]
    fn bad_solids_are_refused_before_cgal() {
        let mut b = aabb([0.0; 3], [1.0; 3]);
        b.hi[1] = f64::NAN;
        assert!(matches!(
            union_boxes(&[b]),
            Err(UnionError::BadSolid { index: 0, .. })
        ));
        let mut b = aabb([0.0; 3], [1.0; 3]);
        b.hi[2] = b.lo[2];
        assert!(matches!(
            union_boxes(&[b]),
            Err(UnionError::BadSolid { .. })
        ));
        let mut b = aabb([0.0; 3], [1.0; 3]);
        b.axes[2] = -b.axes[2];
        assert!(matches!(
            union_boxes(&[b]),
            Err(UnionError::BadSolid { .. })
        ));
    }
}
