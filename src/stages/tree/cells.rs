//! A node's share of the voxel grid and of the mesh vertices, and what the tree asks of it: its
//! box (PCA of its points, 2.1, 3.1), its cross-section function f (2.2), and the two halves of
//! a split.

use super::SectionReading;
use crate::obb::{principal_axes, AxisBounds, Obb};
use crate::stages::voxel::{VoxelKind, Voxels};
use glam::DVec3;

/// Reusable marks over the grid, so the cross-section search allocates nothing per plane.
pub(super) struct Scratch {
    stamp: Vec<u32>,
    visited: Vec<u32>,
    token: u32,
}

impl Scratch {
    pub(super) fn new(cells: usize) -> Scratch {
        Scratch {
            stamp: vec![0; cells],
            visited: vec![0; cells],
            token: 0,
        }
    }

    fn next_token(&mut self) -> u32 {
        if self.token == u32::MAX {
            self.stamp.fill(0);
            self.visited.fill(0);
            self.token = 0;
        }
        self.token += 1;
        self.token
    }
}

/// The grid and the mesh vertices (model units) that every node indexes into.
pub(super) struct Context<'a> {
    pub(super) voxels: &'a Voxels,
    vertices: &'a [DVec3],
}

impl<'a> Context<'a> {
    pub(super) fn new(voxels: &'a Voxels, vertices: &'a [DVec3]) -> Context<'a> {
        Context { voxels, vertices }
    }

    fn center(&self, cell: u32) -> DVec3 {
        self.voxels.center(self.voxels.cell(cell as usize))
    }

    /// Box of a node: PCA axes of its points (vertices and inner-voxel centres), or the parent's
    /// axes where they give a smaller box or the variances are near equal (2.1, 3.1); extents
    /// cover every owned voxel cube and vertex.
    pub(super) fn fit(
        &self,
        cells: &[u32],
        verts: &[u32],
        parent_axes: [DVec3; 3],
        equal_variance: f64,
    ) -> Obb {
        let inner = cells
            .iter()
            .filter(|&&c| self.voxels.kinds[c as usize] == VoxelKind::Inner);
        let points = verts
            .iter()
            .map(|&v| self.vertices[v as usize])
            .chain(inner.map(|&c| self.center(c)));
        let pca = principal_axes(points.clone()).map(|p| {
            snap_to_parent(
                keep_parent_axes(p.axes, p.variances, parent_axes, equal_variance),
                parent_axes,
            )
        });
        let candidates = pca.into_iter().chain(std::iter::once(parent_axes));
        let bounded = candidates.map(|axes| {
            let mut b = AxisBounds::new(axes);
            let half = DVec3::new(
                self.voxels.half_projection(axes[0]),
                self.voxels.half_projection(axes[1]),
                self.voxels.half_projection(axes[2]),
            );
            for &c in cells {
                b.add_cube(self.center(c), half);
            }
            for &v in verts {
                b.add_point(self.vertices[v as usize]);
            }
            b.to_obb().expect("a node owns at least one voxel")
        });
        bounded
            .min_by(|a, b| a.volume().total_cmp(&b.volume()))
            .expect("the parent axes are a candidate")
            .sorted_longest_first()
    }

    /// Position of plane `j` along local axis `axis`, relative to the box centre.
    pub(super) fn sample_position(&self, obb: &Obb, axis: usize, j: usize) -> f64 {
        -0.5 * (obb.hi[axis] - obb.lo[axis]) + (j as f64 + 0.5) * self.voxels.size
    }

    fn sample_count(&self, obb: &Obb, axis: usize) -> usize {
        (((obb.hi[axis] - obb.lo[axis]) / self.voxels.size).floor() as usize).max(1)
    }

    /// The minimum cross-section function f along `axis` (2.2): for each plane at voxel spacing,
    /// the voxel count of the smallest face-connected part of the owned voxels it crosses.
    pub(super) fn sections(
        &self,
        cells: &[u32],
        obb: &Obb,
        axis: usize,
        reading: SectionReading,
        scratch: &mut Scratch,
    ) -> Vec<f64> {
        let a = obb.axes[axis];
        let n = self.sample_count(obb, axis);
        let r = self.voxels.half_projection(a);
        let s = self.voxels.size;
        let mut planes: Vec<Vec<u32>> = vec![Vec::new(); n];
        for &c in cells {
            let t = self.center(c).dot(a) - obb.lo[axis];
            let first = ((t - r) / s - 0.5).ceil().max(0.0) as usize;
            let last = ((t + r) / s - 0.5).floor();
            if last < 0.0 {
                continue;
            }
            let last = (last as usize).min(n - 1);
            for plane in planes.iter_mut().take(last + 1).skip(first) {
                plane.push(c);
            }
        }
        planes
            .iter()
            .map(|members| match reading {
                SectionReading::SmallestPart => self.smallest_part(members, scratch) as f64,
                SectionReading::Whole => members.len() as f64,
            })
            .collect()
    }

    /// Size of the smallest face-connected component of `members`.
    fn smallest_part(&self, members: &[u32], scratch: &mut Scratch) -> usize {
        if members.is_empty() {
            return 0;
        }
        let token = scratch.next_token();
        for &m in members {
            scratch.stamp[m as usize] = token;
        }
        let dims = self.voxels.dims;
        let strides = [1usize, dims[0], dims[0] * dims[1]];
        let mut smallest = usize::MAX;
        let mut queue: Vec<usize> = Vec::new();
        for &m in members {
            if scratch.visited[m as usize] == token {
                continue;
            }
            scratch.visited[m as usize] = token;
            queue.clear();
            queue.push(m as usize);
            let mut size = 0;
            while let Some(i) = queue.pop() {
                size += 1;
                let cell = self.voxels.cell(i);
                for k in 0..3 {
                    if cell[k] > 0 {
                        let nb = i - strides[k];
                        if scratch.stamp[nb] == token && scratch.visited[nb] != token {
                            scratch.visited[nb] = token;
                            queue.push(nb);
                        }
                    }
                    if cell[k] + 1 < dims[k] {
                        let nb = i + strides[k];
                        if scratch.stamp[nb] == token && scratch.visited[nb] != token {
                            scratch.visited[nb] = token;
                            queue.push(nb);
                        }
                    }
                }
            }
            smallest = smallest.min(size);
        }
        smallest
    }

    /// Coordinate of the barycentre of the node's points along local `axis`, relative to the centre.
    pub(super) fn barycentre(&self, cells: &[u32], verts: &[u32], obb: &Obb, axis: usize) -> f64 {
        let inner = cells
            .iter()
            .filter(|&&c| self.voxels.kinds[c as usize] == VoxelKind::Inner);
        let points: Vec<DVec3> = verts
            .iter()
            .map(|&v| self.vertices[v as usize])
            .chain(inner.map(|&c| self.center(c)))
            .collect();
        if points.is_empty() {
            return 0.0;
        }
        let mean = points.iter().fold(DVec3::ZERO, |s, &p| s + p) / points.len() as f64;
        obb.local(mean, axis)
    }

    fn side(&self, p: DVec3, obb: &Obb, axis: usize, position: f64) -> bool {
        obb.local(p, axis) >= position
    }

    /// For each sample plane `k` along `axis`, the number of cells whose centre lies below it
    /// (the lower side of a split there, as `partition` makes it).
    pub(super) fn below_counts(&self, cells: &[u32], obb: &Obb, axis: usize) -> Vec<usize> {
        let n = self.sample_count(obb, axis);
        let s = self.voxels.size;
        let mut first_plane_above = vec![0usize; n + 1];
        for &c in cells {
            // Plane k at (k + 0.5) s is above the centre t when k > t / s - 0.5.
            let t = self.center(c).dot(obb.axes[axis]) - obb.lo[axis];
            let k = ((t / s - 0.5).floor() + 1.0).clamp(0.0, n as f64) as usize;
            first_plane_above[k] += 1;
        }
        first_plane_above[..n]
            .iter()
            .scan(0, |sum, &x| {
                *sum += x;
                Some(*sum)
            })
            .collect()
    }

    /// True when the plane leaves cells on both sides.
    pub(super) fn splits(&self, cells: &[u32], obb: &Obb, axis: usize, position: f64) -> bool {
        let upper = cells
            .iter()
            .filter(|&&c| self.side(self.center(c), obb, axis, position))
            .count();
        upper > 0 && upper < cells.len()
    }

    /// The two halves of a split at `position` along local `axis` (relative to the centre, model
    /// units), each as (cells, vertices): lower first. A point on the plane goes up.
    #[allow(clippy::type_complexity)]
    pub(super) fn partition(
        &self,
        cells: &[u32],
        verts: &[u32],
        obb: &Obb,
        axis: usize,
        position: f64,
    ) -> ((Vec<u32>, Vec<u32>), (Vec<u32>, Vec<u32>)) {
        let (hi_c, lo_c): (Vec<u32>, Vec<u32>) = cells
            .iter()
            .partition(|&&c| self.side(self.center(c), obb, axis, position));
        let (hi_v, lo_v): (Vec<u32>, Vec<u32>) = verts
            .iter()
            .partition(|&&v| self.side(self.vertices[v as usize], obb, axis, position));
        ((lo_c, lo_v), (hi_c, hi_v))
    }
}

/// Returns the parent's axes (permuted and negated, both exact) when `axes` are the same frame up
/// to rounding, else `axes`. Frames a hair apart give box faces a hair apart, whose exact union
/// has sliver facets that self-intersect once rounded to double; one shared frame gives exactly
/// parallel faces instead.
fn snap_to_parent(axes: [DVec3; 3], parent: [DVec3; 3]) -> [DVec3; 3] {
    const COS_TOLERANCE: f64 = 1.0 - 1e-12; // about 1.4e-6 rad
    let mut snapped = axes;
    for (k, a) in axes.iter().enumerate() {
        match parent.iter().find(|p| p.dot(*a).abs() >= COS_TOLERANCE) {
            Some(p) => snapped[k] = if p.dot(*a) > 0.0 { *p } else { -*p },
            None => return axes,
        }
    }
    snapped
}

/// Replaces PCA axes that are not well defined by the parent's (3.1): all three variances equal
/// (a sphere) keeps the parent frame; two equal (a cylinder) keeps the distinct axis and takes the
/// parent axis closest to the degenerate plane for the others.
fn keep_parent_axes(axes: [DVec3; 3], var: [f64; 3], parent: [DVec3; 3], tol: f64) -> [DVec3; 3] {
    let close = |a: f64, b: f64| (a - b).abs() <= tol * a.max(b);
    let (e01, e12) = (close(var[0], var[1]), close(var[1], var[2]));
    let distinct = match (e01, e12) {
        (true, true) => return parent,
        (false, false) => return axes,
        (true, false) => axes[2],
        (false, true) => axes[0],
    };
    // The parent axis most perpendicular to the distinct one, projected into its normal plane.
    let p = parent
        .iter()
        .min_by(|a, b| a.dot(distinct).abs().total_cmp(&b.dot(distinct).abs()))
        .expect("three axes");
    let u = (*p - distinct * p.dot(distinct)).normalize();
    let w = distinct.cross(u);
    if e01 {
        [u, w, distinct]
    } else {
        [distinct, u, w]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_within_rounding_of_the_parents_becomes_the_parents() {
        let parent = [DVec3::X, DVec3::Y, DVec3::Z];
        let nearly = [DVec3::new(1e-9, -1.0, 0.0).normalize(), DVec3::X, DVec3::Z];
        assert_eq!(
            snap_to_parent(nearly, parent),
            [-DVec3::Y, DVec3::X, DVec3::Z]
        );
        let rotated = [
            DVec3::new(1e-3, 1.0, 0.0).normalize(),
            DVec3::new(1.0, -1e-3, 0.0).normalize(),
            -DVec3::Z,
        ];
        assert_eq!(
            snap_to_parent(rotated, parent),
            rotated,
            "a real rotation is kept"
        );
    }

    #[test]
    fn near_equal_variances_keep_the_parent_frame() {
        let pca = [DVec3::Y, DVec3::Z, DVec3::X];
        let parent = [DVec3::X, DVec3::Y, DVec3::Z];
        assert_eq!(
            keep_parent_axes(pca, [1.0, 0.99, 0.985], parent, 0.05),
            parent
        );
        assert_eq!(keep_parent_axes(pca, [3.0, 2.0, 1.0], parent, 0.05), pca);
        let cyl = keep_parent_axes(pca, [3.0, 1.0, 0.99], parent, 0.05);
        assert_eq!(cyl[0], DVec3::Y);
        assert!((cyl[0].cross(cyl[1]).dot(cyl[2]) - 1.0).abs() < 1e-12);
    }
}
