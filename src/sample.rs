//! Random points on a mesh's surface, to make point clouds from meshes (the paper's octopus
//! cloud of Table 1, 3.3) for tests and benchmarks: the same seed gives the same points on
//! every machine.

use crate::mesh::Mesh;

/// Numbers uniform in [0, 1) from `seed`, the same on every machine: SplitMix64, then the top
/// 53 bits of each number.
pub(crate) fn uniform_numbers(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// `n` points on the triangles of `mesh`, each triangle chosen with probability proportional to
/// its area and the point uniform on it; `seed` fixes the sequence (SplitMix64). An empty
/// vector when the mesh has no triangle of positive area.
pub fn surface_points(mesh: &Mesh, n: usize, seed: u64) -> Vec<[f64; 3]> {
    let p = mesh.positions();
    let corners = |t: &[u32; 3]| t.map(|i| glam::DVec3::from_array(p[i as usize]));
    // Cumulative areas: a uniform number in [0, total) picks a triangle by bisection.
    let mut cumulative = Vec::with_capacity(mesh.triangles().len());
    let mut total = 0.0;
    for t in mesh.triangles() {
        let [a, b, c] = corners(t);
        total += 0.5 * (b - a).cross(c - a).length();
        cumulative.push(total);
    }
    if !(total > 0.0) {
        return Vec::new();
    }
    let mut uniform = uniform_numbers(seed);
    (0..n)
        .map(|_| {
            let pick = uniform() * total;
            let k = cumulative
                .partition_point(|&c| c <= pick)
                .min(cumulative.len() - 1);
            let [a, b, c] = corners(&mesh.triangles()[k]);
            // A uniform point of the triangle: fold the unit square's upper half back.
            let (mut u, mut v) = (uniform(), uniform());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            (a + u * (b - a) + v * (c - a)).to_array()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::cuboid;

    #[test]
    fn points_lie_on_the_surface_and_repeat_with_the_seed() {
        let cube = cuboid([0.0; 3], [1.0, 2.0, 3.0]);
        let points = surface_points(&cube, 1000, 7);
        assert_eq!(points.len(), 1000);
        for q in &points {
            let on_face = (0..3).any(|k| {
                let hi = [1.0, 2.0, 3.0][k];
                q[k].abs() < 1e-12 || (q[k] - hi).abs() < 1e-12
            });
            assert!(on_face, "{q:?} is on no face");
        }
        assert_eq!(points, surface_points(&cube, 1000, 7));
        assert_ne!(points, surface_points(&cube, 1000, 8));
        // The x = 0 and x = 1 faces (area 6 each of 22) get about 12/22 of the points.
        let share = points.iter().filter(|q| q[0] == 0.0 || q[0] == 1.0).count() as f64 / 1000.0;
        assert!((share - 12.0 / 22.0).abs() < 0.06, "{share}");
    }
}
