//! The one bridge to C++ (CGAL): flat arrays in, flat arrays out, every call fallible.

#[cxx::bridge(namespace = "obbcage")]
pub(crate) mod bridge {
    /// A triangulated surface returned by the exact union.
    struct ShellMesh {
        /// `3 * n_vertices` coordinates, rounded from exact values once.
        positions: Vec<f64>,
        /// `3 * n_triangles` vertex indices, oriented outward.
        triangles: Vec<u32>,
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
        /// Positions in the model's probes (or its vertices) of those not strictly inside the
        /// cage.
        outside_probes: Vec<u32>,
        /// For each cage vertex, its distance to the model surface.
        vertex_distances: Vec<f64>,
    }

    /// One guarded operation of the mesh improvement; Rust decides which run, in which order
    /// (`stages::improve::schedule`), and runs the shrink flow's rounds itself
    /// (`CageEditor::shrink_round`). The first three are the paper's (2.5), the rest ours.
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
        /// Ours: the shrink flow, which Rust runs in rounds (`CageEditor::shrink_round`), each
        /// kept or not by its rules; `CageEditor::run` refuses it.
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

    /// How a collapse pass of the shrink flow's simplification places the merged vertex and
    /// which angle rule it keeps (`stages::improve::ShrinkParams::collapse_passes`).
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct CollapsePass {
        /// Whether the pass keeps the angle rule (`quality_angle_deg`), else none.
        angle_rule: bool,
        /// Placements tried per edge: 2 (the end, the midpoint) or more, the others above the
        /// midpoint at `collapse_lifts`.
        placements: u32,
    }

    /// One try of the relaxation toward the centre of a vertex's neighbours.
    #[derive(Debug, Clone, Copy, PartialEq)]
    struct RelaxTry {
        /// The fraction of the way to the centre.
        step: f64,
        /// The lift outward along the volume gradient, in units of that way.
        lift: f64,
    }

    /// The mechanism settings of a cage editor, all from Rust: C++ holds no threshold, no step
    /// size and no schedule of its own (`stages::improve` says what each is for and why).
    struct EditorParams {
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
        /// The vertex count `Refine` refines to; 0: none.
        min_vertices: u32,
        /// No vertex is moved nearer to the model than this (model units).
        tighten_gap_length: f64,
        /// Only vertices farther from the model than this many gaps are moved or refined.
        far_gaps: f64,
        /// A move toward a target keeps these fractions of the distance to it, tried in turn.
        move_keeps: Vec<f64>,
        /// Most sweeps of the shrink flow.
        shrink_sweeps: u32,
        /// The shrink flow stops when a sweep gains less than this fraction of the volume; a
        /// vertex that could gain less than this fraction of the volume per vertex is not moved.
        shrink_min_gain: f64,
        /// A slide (a move down the gradient within the plane of a face of the vertex's fan)
        /// is tried only if it removes volume at this fraction of the gradient's rate or more.
        shrink_slide_min_rate: f64,
        /// The flow's first step, a fraction of a vertex's room above the floor; where the
        /// guard accepts it, the `flow_longer_steps` are tried in turn for a longer one.
        flow_first_step: f64,
        /// The flow's longer steps, fractions of the room, longest first.
        flow_longer_steps: Vec<f64>,
        /// The relaxation's tries for a vertex, in turn until the guard accepts one.
        relax_tries: Vec<RelaxTry>,
        /// The placements of a merged vertex above the midpoint of its edge, fractions of the
        /// edge's length along the ends' outward normal (placements 2, 3, ...).
        collapse_lifts: Vec<f64>,
        /// The passes of the least-volume collapses, in turn while the cage is above its count.
        collapse_passes: Vec<CollapsePass>,
        /// No move of the shrink flow leaves a triangle of the vertex's fan with an angle under
        /// this (degrees), unless the fan already had a smaller one (then not smaller than that).
        quality_angle_deg: f64,
        /// 2: the shrink flow plans a few moves at once on a helper thread, and
        /// `shrink_round_beside` runs the other cage's steps there; 1: all on the caller's. The
        /// cage is the same either way.
        threads: u32,
    }

    /// One round of the shrink flow (`CageEditor::shrink_round`): refine, shrink, simplify
    /// back, clean.
    struct RoundParams {
        /// The vertex count the round simplifies back to.
        count: u32,
        /// The cage is refined to this many times `count` first.
        refine: f64,
        /// Only refinement splits that keep the angle rule (`split_longest_edges`).
        keep_angles: bool,
        /// Most rounds of flips, relaxation and trades for the angles at the end, each followed
        /// by the flow.
        angle_repair_rounds: u32,
        /// The flow's faces keep this distance (model units) from the model's vertices (or a
        /// point cloud's points).
        face_clearance: f64,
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

    /// What a cage editor has done so far.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
    struct EditCounts {
        splits: usize,
        collapses: usize,
        flips: usize,
        /// Vertices moved toward the model (tightening, the flow, relaxation).
        moves: usize,
        /// Operations the guard (or a rule before it) undid.
        refused_splits: usize,
        refused_collapses: usize,
        refused_flips: usize,
        refused_moves: usize,
    }

    /// A cage as flat arrays.
    struct CageMesh {
        /// `3 * n_vertices` coordinates.
        positions: Vec<f64>,
        /// `3 * n_triangles` vertex indices, oriented outward.
        triangles: Vec<u32>,
    }

    extern "Rust" {
        /// A run's cancel token as the C++ loops read it ([`Interrupt`]).
        type Interrupt;
        /// True once the run was cancelled: the C++ then throws at its next check.
        fn requested(self: &Interrupt) -> bool;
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
        /// once; the union is the same with any count. `interrupt` is checked between unions
        /// of two solids.
        fn union_solids(
            boxes: &[f64],
            hex_triangles: &[u32],
            points: &[f64],
            triangles: &[u32],
            sizes: &[u32],
            threads: u32,
            interrupt: &Interrupt,
        ) -> Result<ShellMesh>;

        /// A model's surface in CGAL's AABB tree, as the checks see it: built once per run for
        /// `cage_editor` and `check_cage`.
        type Model;

        /// The model of `positions` (3 numbers per vertex) and `triangles` (3 indices each),
        /// with the inside test's probes `probe_vertices` (indices into `positions`): it keeps
        /// its points and probes, so no later call sends them again. `in_parallel`: its two
        /// search structures built at once, on two threads (the same structures).
        fn model_surface(
            positions: &[f64],
            triangles: &[u32],
            probe_vertices: &[u32],
            in_parallel: bool,
        ) -> Result<UniquePtr<Model>>;

        /// A cage being improved: the cage in OpenMesh, its exact guard over the model, and
        /// what was done to it. Each call is one guarded operation or a measure; Rust runs the
        /// schedule, the shrink rounds and the keep rules (`stages::improve`).
        type CageEditor;

        /// A copy of an editor's cage and counts, to go back to (`CageEditor::restore`).
        type CageSnapshot;

        /// An editor of the cage of `cage_positions` and `cage_triangles` (as `union_solids`
        /// gives them), guarded against `model` and its probes. `vertex_corner_of`: per cage
        /// vertex, the solid it is a corner of (-1: none); two corners of one solid are never
        /// merged.
        fn cage_editor(
            cage_positions: &[f64],
            cage_triangles: &[u32],
            vertex_corner_of: &[i32],
            model: &Model,
            params: &EditorParams,
        ) -> Result<UniquePtr<CageEditor>>;

        /// Runs one operation (never `Shrink`: its rounds are `shrink_round`). This call and the
        /// two below check `interrupt` between sweeps and between collapses.
        fn run(self: Pin<&mut CageEditor>, step: ImproveStep, interrupt: &Interrupt) -> Result<()>;

        /// One round of the shrink flow: refine, flow, collapse back to the count, flow, then
        /// the angle repairs.
        fn shrink_round(
            self: Pin<&mut CageEditor>,
            round: &RoundParams,
            interrupt: &Interrupt,
        ) -> Result<()>;

        /// As `shrink_round`, with `steps` run on `other` beside the round's collapses (on the
        /// helper thread where there is one, else after them). `other` must be another
        /// editor, made with `fresh_copy`.
        fn shrink_round_beside(
            self: Pin<&mut CageEditor>,
            round: &RoundParams,
            other: Pin<&mut CageEditor>,
            steps: &[ImproveStep],
            interrupt: &Interrupt,
        ) -> Result<()>;

        /// An editor of a copy of this cage and its counts, with a guard of its own (same
        /// model and probes, none of this one's state) and no helper thread.
        fn fresh_copy(self: &CageEditor) -> Result<UniquePtr<CageEditor>>;

        /// The cage and counts as they are now.
        fn snapshot(self: &CageEditor) -> Result<UniquePtr<CageSnapshot>>;

        /// Back to `snapshot` (of this editor or of its `fresh_copy`).
        fn restore(self: Pin<&mut CageEditor>, snapshot: &CageSnapshot) -> Result<()>;

        /// The volume the cage encloses.
        fn volume(self: &CageEditor) -> Result<f64>;

        /// The cage's triangle quality, by the editor's thresholds.
        fn quality(self: &CageEditor) -> Result<MeshQuality>;

        /// The cage's vertex count.
        fn vertex_count(self: &CageEditor) -> Result<u32>;

        /// What was done so far.
        fn counts(self: &CageEditor) -> Result<EditCounts>;

        /// The cage as flat arrays, its vertices renumbered in order.
        fn export_mesh(self: &CageEditor) -> Result<CageMesh>;

        /// The exact checks of a cage against `model`; the inside test of `model`'s probes, or
        /// with `every_vertex` of every model vertex (`CageCheck::outside_probes` indexes
        /// those).
        fn check_cage(
            cage_positions: &[f64],
            cage_triangles: &[u32],
            model: &Model,
            every_vertex: bool,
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

/// A run's [`Cancel`](crate::Cancel) token, for the C++ loops to check between their steps
/// (`requested`); none: never cancelled. An interrupted C++ call throws, and the caller, seeing
/// the token cancelled, reports [`Error::Cancelled`](crate::Error::Cancelled).
pub(crate) struct Interrupt(pub(crate) Option<crate::Cancel>);

impl Interrupt {
    pub(crate) fn requested(&self) -> bool {
        self.0.as_ref().is_some_and(crate::Cancel::is_cancelled)
    }
}
