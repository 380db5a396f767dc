//! The one bridge to C++ (CGAL): flat arrays in, flat arrays out, every call fallible.

#[cxx::bridge(namespace = "obbcage")]
pub(crate) mod bridge {
    /// A triangulated surface returned by the exact union.
    struct ShellMesh {
        /// `3 * n_vertices` coordinates, rounded from exact values once.
        positions: Vec<f64>,
        /// `3 * n_triangles` vertex indices, oriented outward.
        triangles: Vec<u32>,
        /// For each triangle, the index of the solid volume (connected solid part) it bounds.
        triangle_volume: Vec<u32>,
        /// For each vertex, the input solid (boxes first, then polyhedra) of which it is a corner,
        /// or -1 for a vertex made by the union where faces of different solids cross.
        vertex_corner_of: Vec<i32>,
        /// Number of solid (marked) volumes in the union.
        solid_volumes: usize,
        /// Number of inner voids whose walls were dropped.
        voids_dropped: usize,
    }

    /// What the exact-predicate checks found.
    struct CageCheck {
        /// Pairs of non-adjacent cage triangles that intersect.
        self_intersecting_pairs: usize,
        /// The intersecting pair whose intersection reaches farthest: its two triangle indices,
        /// lowest first (empty when there is none).
        worst_self_pair: Vec<u32>,
        /// How far that pair's intersection reaches, in model units (rounded; -1 when none).
        worst_self_extent: f64,
        /// Pairs (cage triangle, model triangle or degenerate-triangle segment) that meet.
        cage_model_pairs: usize,
        /// Positions in `probe_vertices` of the probes that are not strictly inside the cage.
        outside_probes: Vec<u32>,
        /// For each cage vertex, its distance to the model surface.
        vertex_distances: Vec<f64>,
    }

    /// One operation of the mesh improvement; Rust decides which run, in which order
    /// (`stages::improve::schedule`). The first three are the paper's (2.5), the rest ours.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    enum ImproveStep {
        /// Paper 2.5: remove caps (as `ImproveParams::cap_removal` says).
        RemoveCaps,
        /// Paper 2.5: collapse the shortest edge of each needle (as `needle_test` says).
        CollapseNeedles,
        /// Paper 2.5: flip edges at the small angles of high-valence vertices.
        FlipHighValence,
        /// Ours: collapse edges shorter than `short_edge_length`, shortest first.
        CollapseShortEdges,
        /// Ours: collapse the shortest edges until at most `max_vertices` vertices.
        CollapseToBudget,
        /// Ours: move far vertices toward the model.
        Tighten,
        /// Ours: split at the farthest vertices until at least `min_vertices` vertices.
        Refine,
        /// Ours: split where the cage is loosest, collapse elsewhere, at the same count.
        Rebalance,
        /// Ours: the shrink flow: every vertex in turn moved down the cage volume's gradient (or
        /// toward the model) by the largest step the guard accepts, sweep after sweep.
        Shrink,
    }

    /// How `RemoveCaps` removes a cap (`stages::improve::CapRemoval`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    enum CapRemoval {
        /// Ours: flip, else split the opposite edge and collapse, else the last resorts.
        Ours,
        /// Paper 2.5, Fig. 6: split the opposite edge at its midpoint, nothing else.
        PaperSplit,
        /// Paper 2.5, Fig. 6: that split, and the next needle step takes both halves as needles.
        PaperSplitNeedles,
    }

    /// What decides a needle collapse before the guard (`stages::improve::NeedleTest`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    enum NeedleTest {
        /// Ours: the guard, with our rules (no new cap, no new high valence).
        Guard,
        /// Paper 2.5, Fig. 7: the collapse must only add volume, then the guard.
        PaperOutside,
        /// Paper 2.5, Fig. 7: the collapse must turn no face over, then the guard.
        PaperNoFold,
        /// Paper 2.5: the guard alone, which checks what the paper's test is for.
        PaperPurpose,
    }

    /// Everything the improvement needs to know, all from Rust: C++ holds no threshold, no
    /// step size and no schedule of its own.
    struct ImproveParams {
        /// The operations to run, in order.
        schedule: Vec<ImproveStep>,
        /// A triangle with an angle above this (degrees) is a cap.
        cap_angle_deg: f64,
        /// A triangle whose shortest edge is below this fraction of its longest is a needle.
        needle_ratio: f64,
        /// Vertices with more incident edges than this get edge flips.
        max_valence: u32,
        /// Only angles below this (degrees) at high-valence vertices are flipped away.
        flip_angle_deg: f64,
        /// Sweeps over the mesh per operation.
        passes: u32,
        /// Sweeps of the needle step (each stops the step when it collapses nothing).
        needle_passes: u32,
        /// How caps are removed.
        cap_removal: CapRemoval,
        /// What decides a needle collapse before the guard.
        needle_test: NeedleTest,
        /// A cap's last resort splits its opposite edge at the foot of the apex only where the
        /// foot is farther than this fraction of the edge from both ends.
        foot_margin: f64,
        /// Edges shorter than this (model units) are collapsed by `CollapseShortEdges`.
        short_edge_length: f64,
        /// The vertex budget of `CollapseToBudget` and `Rebalance`; 0: the count reached.
        max_vertices: u32,
        /// The vertex count `Refine` refines to.
        min_vertices: u32,
        /// No vertex is moved nearer to the model than this (model units).
        tighten_gap_length: f64,
        /// Only vertices farther from the model than this many gaps are moved or refined.
        far_gaps: f64,
        /// A move toward a target keeps these fractions of the distance to it, tried in turn.
        move_keeps: Vec<f64>,
        /// The shrink flow refines the cage to this many times the vertex count it is to have
        /// before it shrinks and simplifies it back.
        shrink_refine: f64,
        /// The steps the shrink flow is measured against: run on the cage as it came, and kept
        /// instead of the flow's cage where only theirs has the count, or only theirs keeps the
        /// angle rule at up to a tenth more volume, or theirs has less volume (unless only the
        /// flow's keeps the rule at up to a tenth more). Never `Shrink` itself.
        shrink_baseline: Vec<ImproveStep>,
        /// Most sweeps of the shrink flow.
        shrink_sweeps: u32,
        /// The shrink flow stops when a sweep gains less than this fraction of the volume; a
        /// vertex that could gain less than this fraction of the volume per vertex is not moved.
        shrink_min_gain: f64,
        /// Rounds of the shrink flow after the first (refine, shrink, simplify, clean), each
        /// kept only if the cage lost volume, kept its count and lost no angle under the rule,
        /// or kept its count and mended the rule at up to a tenth more volume; a round not
        /// kept, or gaining under `shrink_round_gain`, is the last.
        shrink_rounds: u32,
        /// The later rounds refine the cage to this many times its count.
        shrink_round_refine: f64,
        /// A round that gains less than this fraction of the volume is the last.
        shrink_round_gain: f64,
        /// The shrink flow's faces keep this fraction of `tighten_gap_length` from the
        /// model's vertices (or a point cloud's points).
        shrink_face_clearance: f64,
        /// 2: the shrink flow plans a few moves at once on two threads, and the shrink makes
        /// its baseline beside the first collapses; 1: all on the caller's. The cage is the
        /// same either way.
        threads: u32,
        /// A slide (a move down the gradient within the plane of a face of the vertex's fan)
        /// is tried only if it removes volume at this fraction of the gradient's rate or more.
        shrink_slide_min_rate: f64,
        /// No move of the shrink flow leaves a triangle of the vertex's fan with an angle under
        /// this (degrees), unless the fan already had a smaller one (then not smaller than that).
        quality_angle_deg: f64,
    }

    /// Triangle quality as the paper counts it (2.5), measured by the same classification
    /// the operations use.
    struct MeshQuality {
        vertices: usize,
        /// Triangles with an angle above the cap angle.
        caps: usize,
        /// Triangles whose shortest/longest edge ratio is below the needle ratio.
        needles: usize,
        /// Vertices of valence above the maximum.
        high_valence: usize,
        max_valence: usize,
        /// Smallest angle of any triangle, in degrees.
        min_angle_deg: f64,
    }

    /// The improved cage and what was done to it.
    struct ImprovedCage {
        positions: Vec<f64>,
        triangles: Vec<u32>,
        /// Per vertex, as `ShellMesh::vertex_corner_of` (-1 for vertices the improvement made).
        vertex_corner_of: Vec<i32>,
        splits: usize,
        collapses: usize,
        flips: usize,
        /// Vertices moved toward the model (tightening).
        moves: usize,
        /// Operations the guard undid.
        refused_splits: usize,
        refused_collapses: usize,
        refused_flips: usize,
        refused_moves: usize,
        /// Later rounds of the shrink flow in the cage, and how many of those were run again
        /// with angle-keeping splits.
        later_rounds_kept: usize,
        later_rounds_rerun: usize,
        /// The cage as it came in, and as it goes out.
        before: MeshQuality,
        after: MeshQuality,
    }

    unsafe extern "C++" {
        include!("obbcage/cpp/bridge.h");

        /// Unites boxes and closed polyhedra exactly. `boxes`: 15 numbers per box (3 axes, then
        /// lo[3], then hi[3]); `hex_triangles`: the 12 outward triangles of a box (36 corner
        /// indices, corner `i` at the high side of axis `k` where bit `k` of `i` is set).
        /// Polyhedron `k` has `sizes[2k]` points (in `points`, 12 numbers
        /// each: 3 axes a0, a1, a2 and coordinates t0, t1, t2, the point being sum t_i a_i,
        /// evaluated exactly) and `sizes[2k + 1]` outward triangles (3 local indices each, in
        /// `triangles`). With `threads` 2 or more, two halves of the solids are united at
        /// once; the union is the same with any count.
        fn union_solids(
            boxes: &[f64],
            hex_triangles: &[u32],
            points: &[f64],
            triangles: &[u32],
            sizes: &[u32],
            threads: u32,
        ) -> Result<ShellMesh>;

        /// A model's surface in CGAL's AABB tree, as the checks see it: built once per run for
        /// `improve_cage` and `check_cage`.
        type Model;

        /// The model of `positions` (3 numbers per vertex) and `triangles` (3 indices each).
        fn model_surface(positions: &[f64], triangles: &[u32]) -> Result<UniquePtr<Model>>;

        /// `model_positions`: the vertices of `model`, which `probe_vertices` index.
        #[allow(clippy::too_many_arguments)]
        fn improve_cage(
            cage_positions: &[f64],
            cage_triangles: &[u32],
            vertex_corner_of: &[i32],
            model: &Model,
            model_positions: &[f64],
            probe_vertices: &[u32],
            params: &ImproveParams,
        ) -> Result<ImprovedCage>;

        /// `model_positions`: the vertices of `model`, which `probe_vertices` index.
        fn check_cage(
            cage_positions: &[f64],
            cage_triangles: &[u32],
            model: &Model,
            model_positions: &[f64],
            probe_vertices: &[u32],
        ) -> Result<CageCheck>;

        /// For the tests of the guard's model contact: for each triangle (9 numbers each), 1 if
        /// the guard's test (the tree walk with its float pre-filters) finds it meets `model` or
        /// comes nearer than `clearance` to a model vertex, plus 2 if an exact test of every
        /// model triangle, with no pre-filter, finds so. Called by the tests only.
        #[allow(dead_code)]
        fn model_meets_both_ways(
            model: &Model,
            triangles: &[f64],
            clearance: f64,
        ) -> Result<Vec<u8>>;

        /// For the tests of the floor test: for each point (3 numbers each), 1 if the walk that
        /// stops at the first model triangle nearer than `radius` finds one, plus 2 if the
        /// nearest point's distance is under `radius`. Called by the tests only.
        #[allow(dead_code)]
        fn model_nearer_both_ways(model: &Model, points: &[f64], radius: f64) -> Result<Vec<u8>>;

        /// Distance from each point (3 numbers each) to the surface's triangles.
        fn distances_to_surface(
            surface_positions: &[f64],
            surface_triangles: &[u32],
            points: &[f64],
        ) -> Result<Vec<f64>>;
    }
}

// The C++ model surface is made once from doubles (the inexact kernel: no reference counts, no
// lazy exact numbers, no thread-local state) and only read after, but for its contact
// hierarchy, made at the first contact test under a `std::call_once`; so it may be built on one
// thread and used on another, and the shrink flow already reads it from two at once.
unsafe impl Send for bridge::Model {}
