// The improvement's editing: the paper's operations of 2.5 and ours (cpp/operations.cpp), one
// round of the shrink flow (cpp/shrink.cpp), and the guarded primitives and measures they are
// written on (cpp/editor.cpp), each operation undone unless the guard accepts it.
#pragma once

#include "obbcage/cpp/guard.h"
#include "obbcage/cpp/helper.h"

#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

namespace obbcage {

class CageEditor;  // cpp/bridge.h

class Improver {
 public:
  Improver(TriMesh& mesh, OpenMesh::VPropHandleT<int> corner_of, Guard& guard, Helper& helper,
           const EditorParams& params, EditCounts& counts)
      : m_(mesh),
        corner_of_(corner_of),
        guard_(guard),
        helper_(helper),
        params_(params),
        counts_(counts),
        cap_(cap_angle(params)) {}

  // Runs one operation of the schedule.
  // The editor's calls reach the round, the volume and the count below.
  friend class obbcage::CageEditor;

  void run(ImproveStep step, const ModelSurface& model);

  // The run's cancel token for the length of an editor's call (`Checking` in editor.cpp), or
  // none; `check_interrupt` throws `Interrupted` once it is cancelled.
  const Interrupt* interrupt_ = nullptr;
  void check_interrupt() const {
    if (interrupt_ != nullptr) stop_if_requested(*interrupt_);
  }

 private:
  // ---- The paper's three operations (2.5) ------------------------------------------------

  // Cap triangles (an angle above the threshold). The paper splits the opposite edge AB at its
  // midpoint O and collapses the needles this makes; collapsing O into the apex C gives the
  // same mesh as flipping AB, so the flip is tried first, then the split with that collapse.
  // A split alone is not kept: with C near AB, one of its halves is a cap again. Each step is
  // guarded.
  void remove_caps();

  // The paper's reading of the cap step (2.5, Fig. 6): the edge AB opposite the largest angle
  // of each cap is split at its midpoint O, which links O to the apex C and to the vertex D
  // across AB and leaves the surface as it was; the halves ACO and BCO are left to the needle
  // step, which with `CapRemoval::PaperSplitNeedles` takes them as needles whatever their edge
  // ratio ("taken as two needle triangles, handled in the next step"; `halves_` keeps each O
  // with its apex). One sweep over the caps there are when the step starts, whatever `passes` says: a
  // half whose apex was off the middle is a cap again, and splitting it again would bisect
  // without end, where the paper splits each cap once. An edge is split when its turn comes only
  // if it is still opposite the largest angle of a cap beside it (two caps across one edge are
  // one split). Still guarded: the guard accepts, the shape being unchanged, unless a half is
  // degenerate (the apex exactly on AB).
  void split_caps_at_midpoints();

  // Needle triangles (shortest over longest edge below the threshold): collapse the shortest
  // edge BC (opposite the smallest angle), B into C or else C into B, never joining two corners
  // of one solid; decided as `needle_test` says (`try_collapse`). The halves of the cap splits
  // in `halves_` go first, as needles whatever their ratio.
  void collapse_needles();

  // The needle rule on face `f`: its shortest edge collapsed one way or else the other.
  bool collapse_shortest_edge_of(TriMesh::FaceHandle f);

  // High-valence vertices: at their smallest angles, flip one of the angle's two edges when the
  // flip raises the minimum angle above the angle itself. Only concave edges are flipped (the
  // flip then adds volume, so it cannot cut into the model); the guard checks the rest.
  void flip_high_valence();

  // ---- This project's additions, under the same rules and guards -------------------------

  // Edges shorter than the limit, shortest first: collapsed in whichever direction the rules
  // and the guard accept (fewer vertices where boxes crowd).
  void collapse_short_edges();

  // While the cage has more vertices than the budget: its shortest edges, shortest first, are
  // collapsed under the same rules and guards (a cage of a chosen size). Stops
  // short of the budget where the guards refuse every collapse left.
  void collapse_to_budget();

  // Sweeps over the edges shorter than `limit`, shortest first (in the order of the lengths at
  // the start of each sweep), each collapsed in whichever direction the rules and the guard
  // accept; until a sweep collapses nothing, `passes` sweeps are done, or the cage is down to
  // `budget` vertices (0: no budget).
  void collapse_shortest(double limit, std::size_t budget, std::uint32_t passes);

  // Far vertices, farthest first, move toward their nearest model point, by the steps of
  // `move_toward`, whichever the guard accepts first and makes no cap, never nearer than the
  // floor; failing those, the same toward the centre of their neighbours (a tighter cage).
  void tighten(const ModelSurface& model);

  // One step of `tighten` for `v`: toward its nearest model point, else toward the centre of
  // its neighbours where that brings it nearer to the model (a corner whose faces would touch
  // the model on the way to it can often still be cut). False if neither move was accepted.
  bool tighten_vertex(VH v, const ModelSurface& model, double floor);

  // Moves `v` from `p` to `target + keep (p - target)` for each keep of `move_keeps` in turn, among
  // the steps `allowed(keep, new point)` admits, and keeps the first that makes no cap and that
  // the guard accepts.
  template <typename Allowed>
  bool move_toward(VH v, const OpenMesh::Vec3d& target, Allowed allowed) {
    const OpenMesh::Vec3d p = m_.point(v);
    for (double keep : params_.move_keeps) {
      const OpenMesh::Vec3d x = target + keep * (p - target);
      if (!allowed(keep, x)) continue;
      m_.set_point(v, x);
      if (!has_cap_around(v, cap_) && guard_.accepts_move(m_, v, p)) {
        ++counts_.moves;
        return true;
      }
      m_.set_point(v, p);
      ++counts_.refused_moves;
    }
    return false;
  }

  // One edge of `v` (longest first) split at its midpoint, which leaves the surface as it was,
  // then the new vertex and `v` tightened. Kept when `v` moved (or, unless `v_must_move`, the
  // new vertex did), the new vertex could be kept at the floor or farther, no cap is left
  // and no vertex is left above the valence limit; else undone. Returns the new vertex, or an invalid
  // handle.
  VH split_and_tighten(VH v, const ModelSurface& model, bool v_must_move);

  // Flips one edge at `x` (the one whose flip leaves the largest smallest angle) so that its
  // valence drops by one, where the flip raises no other vertex above the limit, makes no cap
  // and the guard accepts it.
  bool lower_valence(VH x, double cap);

  // Vertices farther from the model than `far_gaps` floors, farthest first.
  std::vector<std::pair<double, VH>> far_vertices(const ModelSurface& model);

  // While the cage has fewer vertices than asked, the farthest vertex from the model that a
  // split helps is split and tightened (`split_and_tighten`); a vertex no split helps is passed
  // over (a cage of a chosen size, refined where it is loosest).
  void refine_to_minimum(const ModelSurface& model);

  // At the vertex budget, or at the count reached when there is none: while a split brings the
  // farthest vertex nearer to the model, it is kept, paid for by collapsing the shortest edge
  // elsewhere (away from the two vertices), so the vertices go where the cage is loosest. Stops
  // at the first farthest vertex that no split helps or no collapse pays for.
  void spend_budget_where_loosest(const ModelSurface& model);

  // ---- Ours: the shrink flow -----------------------------------------------------------------

  // The cage's volume is linear in the position of one vertex: moving `v` by `dx` changes it by
  // `volume_gradient(v) . dx`, a third of the sum of the area vectors of its faces.
  OpenMesh::Vec3d volume_gradient(VH v) const;

  // The model's distance and nearest point from where a vertex is, kept while it stays there:
  // the flow asks for them at every sweep, and most vertices have not moved since the last.
  struct Near {
    OpenMesh::Vec3d at;
    double distance = -1.0;
    Point nearest;
  };

  // `near_` for `v` where it is now: its distance to the model and its nearest model point, found
  // again only once it has moved.
  Near& near_of(VH v, const ModelSurface& model);

  // `near_of(v)` without keeping it: what `near_` holds for `v` where it is, else found here.
  // Safe on two threads at once (the flow keeps every vertex's entry from the start of each
  // sweep, and its moves keep them).
  Near near_now(VH v, const ModelSurface& model) const;

  // The model's distance and nearest point from `x`.
  static Near near_at(const OpenMesh::Vec3d& x, const ModelSurface& model);

  // Where `w` is, or `*x` for `v` when `x` is given: the rules of a move of `v` to `*x` are
  // checked on the fan as it would be, without making the move.
  const OpenMesh::Vec3d& at(VH w, VH v, const OpenMesh::Vec3d* x) const { return x && w == v ? *x : m_.point(w); }

  // Whether every face around `v` (at `*x` if given) has its smallest angle above `bound` (or
  // at it, with `or_at`): `fan_min_angle(v) > bound.angle` (or >=), as `compare_smallest_angle`
  // decides.
  bool fan_angles_above(VH v, const AngleBound& bound, bool or_at, const OpenMesh::Vec3d* x = nullptr) const;

  // The smallest angle of the faces around `v` (radians).
  double fan_min_angle(VH v) const;

  // The (area-weighted) normals of the faces around `v` (at `*x` if given), in the order of
  // `vf_range`.
  std::vector<OpenMesh::Vec3d> fan_normals(VH v, const OpenMesh::Vec3d* x = nullptr) const;

  // Whether no face around `v` (at `*x` if given) has turned over since its fan had the normals
  // `before` (`fan_normals`, same order).
  bool none_turned(VH v, const std::vector<OpenMesh::Vec3d>& before, const OpenMesh::Vec3d* x = nullptr) const;

  // One round of the shrink flow: the cage refined to `round.refine` times `round.count`,
  // shrunk, the least-volume edges collapsed back to the count, shrunk again, then up to
  // `round.angle_repair_rounds` rounds of flips, relaxation and trades for the angles, each
  // followed by the flow. `round.keep_angles`: as `split_longest_edges`. The flow's faces keep
  // `round.face_clearance` from the model's vertices (or a cloud's points): a face that grazes
  // a model vertex passes the exact test, but a deformer's own inside test (Green coordinates)
  // would take it as on the cage. `beside`, if given, is run beside the collapses (on the
  // helper thread where there is one, and on this one after them otherwise); it must not touch
  // this cage or its guard.
  void shrink_round(const RoundParams& round, const ModelSurface& model, const std::function<void()>& beside = {});

  // Splits the longest edges at their midpoints, longest first, until the cage has `count`
  // vertices (a split leaves the surface as it was; the guard still checks it). `keep_angles`:
  // only splits whose four triangles have no angle under the rule, or under the smaller of the
  // two replaced faces' smallest angles where that was under it already.
  void split_longest_edges(std::size_t count, const ModelSurface& model, bool keep_angles = false);

  // What collapsing the from-vertex of `h` into its to-vertex, the merged vertex put at `x`,
  // does before the guard: the volume it adds (negative: removes), and whether it is allowed
  // (`collapse_allowed`) and keeps the shape (`collapse_keeps_shape`).
  std::pair<double, bool> collapse_effect(TriMesh::HalfedgeHandle h, const OpenMesh::Vec3d& x, double quality,
                                          bool valence_rule = true) const;

  // Whether the collapse of the from-vertex of `h` into its to-vertex may be tried at all: never
  // two corners of one solid, and (`valence_rule`) the valence limit holds unless an end was
  // over it already.
  bool collapse_allowed(TriMesh::HalfedgeHandle h, bool valence_rule = true) const;

  // Calls `face(p, q, both)` for each face of the two fans of the collapse of `h`, each once
  // (those along the edge are in both): its corners before (`p`) and after the collapse (`q`,
  // the merged vertex at `x`), both relative to the to-vertex, and whether it held both ends
  // (it vanishes).
  template <class Face>
  void each_fan_face(TriMesh::HalfedgeHandle h, const OpenMesh::Vec3d& x, Face&& face) const {
    const VH a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
    const OpenMesh::Vec3d origin = m_.point(b);
    std::vector<int> seen;
    seen.reserve(32);
    for (VH end : {a, b}) {
      for (auto f : m_.vf_range(end)) {
        if (std::find(seen.begin(), seen.end(), f.idx()) != seen.end()) continue;
        seen.push_back(f.idx());
        const auto c = corners(m_, f);
        std::array<OpenMesh::Vec3d, 3> p, q;
        int hits = 0;
        for (int k = 0; k < 3; ++k) {
          p[k] = m_.point(c[k]) - origin;
          const bool merged = c[k] == a || c[k] == b;
          hits += merged;
          q[k] = merged ? x - origin : p[k];
        }
        face(p, q, hits == 2);
      }
    }
  }

  // The volume the collapse of `h` adds with the merged vertex at `x` (negative: removes).
  double collapse_volume(TriMesh::HalfedgeHandle h, const OpenMesh::Vec3d& x) const;

  // Whether the collapse of `h` with the merged vertex at `x` keeps the shape: no face of the
  // two fans turns over or becomes a cap, and none gets an angle under `quality` unless the
  // fans had one as small.
  //
  // The angles are compared with the rule by their cosines (`compare_smallest_angle`, the same
  // answers): the fans' smallest angle is needed only where it is under `quality`.
  bool collapse_keeps_shape(TriMesh::HalfedgeHandle h, const OpenMesh::Vec3d& x, double quality) const;

  // Where collapsing the from-vertex of `h` into its to-vertex puts the merged vertex: 0 at the
  // to-vertex, 1 at the midpoint, 2 and on at `collapse_lifts` of the edge's length above the
  // midpoint, along the ends' outward normal (a collapse that clears the model by adding
  // volume, for the flow to take back).
  OpenMesh::Vec3d collapse_point(TriMesh::HalfedgeHandle h, int where) const;

  // Collapses edges, the one that adds the least volume first, until the cage has `count`
  // vertices or the guard refuses every collapse left, in the passes of `collapse_passes` while
  // the cage is above the count (by default: at the ends and the midpoint under the angle rule
  // of `collapse_keeps_shape`; then with the merged vertex also above the midpoint; last with
  // no angle rule: the cage's count is the user's to choose). A refused collapse is tried again
  // only after the fans of its ends have changed.
  void collapse_least_volume(std::size_t count, double quality, const ModelSurface& model);

  // The placements `collapse_point` knows: the end, the midpoint and the lifts above it.
  int most_placements() const { return 2 + static_cast<int>(params_.collapse_lifts.size()); }

  // Sweeps of `shrink_plan`'s moves over the vertices, farthest from the model first, until a
  // sweep gains less than `shrink_min_gain` of the volume or `shrink_sweeps` are done. A vertex
  // that could not move is not tried again until a neighbour has moved.
  //
  // With a helper thread, the moves of the next few vertices in the sweep are planned at once,
  // the two threads sharing them, against the cage as it is; they are then made in order while
  // each plan still holds: no move made since it was planned was beside its vertex or had
  // faces (before and after) within a region its judgements looked at, none of which looked at
  // the whole cage, and its vertex is still the next in the sweep. At the first that does not
  // hold, the sweep goes on from there, planning again those of the next few whose plans no
  // longer hold (the others are kept). So the flow makes the same moves, in the same order, as
  // on one thread.
  void flow(const ModelSurface& model);

  // How many vertices the flow plans at once with a helper thread (ours: 4 gave the
  // octopus's improvement 0.97 of the time of 2, medians of 15; 6 was slower).
  static constexpr std::size_t kPlannedAtOnce = 4;

  // The box of the faces around `v` where they are and with `v` at `x`.
  CGAL::Bbox_3 fan_box(VH v, const OpenMesh::Vec3d& x) const;

  // A move `shrink_plan` chose, not made: whether and where to, the volume it removes, the
  // model's distance and nearest point from there (for `near_`, found where the plan is made,
  // which may be the helper thread), and how many moves the rules and the guard accepted and
  // refused on the way.
  struct Plan {
    bool moved = false;
    OpenMesh::Vec3d to;
    double gain = 0.0;
    Near near;
    std::uint32_t moves = 0, refused = 0;
    // The regions its judgements looked at, and whether one looked at the whole cage (as
    // `Guard::Scratch`): a move elsewhere cannot have changed the plan.
    CGAL::Bbox_3 reach;
    bool whole = false;
  };

  // Moves `v` down the volume gradient, or else toward its nearest model point, or else down
  // the gradient within the plane of one of its faces (`slides`), by the largest step the rules
  // and the guard accept among the whole room it has above the floor (its distance to the model
  // less the floor, so that the floor holds wherever it lands), a half, a quarter and an eighth
  // of it. The eighth is tried first: where even that is refused, the longer steps are not
  // tried. The rules: no face of its fan turns over, and none gets an angle under `quality` that
  // it did not have. Plans the move without making it: each step is judged as a move from where
  // `v` is, the guard using `scratch` (so that two plans can be made at once, each with its own).
  // A vertex that could not gain `least_gain` (its room times the gradient's length) is not
  // tried.
  Plan shrink_plan(VH v, const ModelSurface& model, double floor, double quality, double least_gain,
                   Guard::Scratch& scratch);

  // A slide moves a vertex within the plane of one face of its fan, so that this face keeps
  // its plane and cannot tilt into the model, while the others tilt: the way out for a vertex
  // whose faces touch the model near their far edges, where any move down the gradient tilts
  // one of them into it.
  //
  // The unit directions down the gradient `g` within the plane of each face of a fan (`normals`,
  // as `fan_normals`), fastest first, among those that remove volume at `shrink_slide_min_rate`
  // of the gradient's rate or more.
  std::vector<OpenMesh::Vec3d> slides(const OpenMesh::Vec3d& g, const std::vector<OpenMesh::Vec3d>& normals) const;

  // Flips each edge beside a triangle with an angle under `quality` where the flip raises the
  // smallest angle of the two triangles, raises no vertex over the valence limit and the guard
  // accepts. True if any was kept.
  bool flip_for_angles(double quality);

  // For each triangle with an angle under `quality`, worst first: its shortest edge collapsed
  // (at either end, the midpoint or above it, as `collapse_point`) where that raises the smallest angle around it and the
  // guard accepts (flips at the merged vertex bring its valence back under the limit), and the
  // vertex paid back by splitting the longest edge whose halves keep
  // every angle at `quality` or above (so the count stays). True if any was kept.
  bool trade_for_angles(double quality, const ModelSurface& model);

  // Splits the longest edge whose split keeps the four new triangles' angles at `quality` or
  // above, keeps the valence limit and the floor, and the guard accepts. True if one was.
  bool split_cleanly(double quality, const ModelSurface& model);

  // Splits edge `e` at `mid` (its midpoint) if that keeps the floor and the guard accepts.
  bool split_at(TriMesh::EdgeHandle e, const OpenMesh::Vec3d& mid, const ModelSurface& model);

  // Tangential relaxation: each vertex with an angle under `quality` around it moves toward the
  // centre of its neighbours, in its tangent plane (across the volume gradient), the whole way
  // or part of it, or the same lifted outward along the gradient, where that raises the smallest
  // angle around it, keeps it at the floor or farther from the model, turns no face over and the
  // guard accepts. True if any moved.
  bool relax(const ModelSurface& model, double quality);

  // The volume the cage encloses.
  double volume() const;

  // ---- Guarded steps both use -------------------------------------------------------------

  // Collapses the from-vertex of `h` into its to-vertex if that is allowed (never two corners
  // of one solid), the rules of `rules` accept it and the guard does. `NeedleTest::Guard`, ours,
  // everywhere but the paper profile's needle step: the collapse makes no cap and no new
  // high-valence vertex. The paper's readings (2.5, Fig. 7) in place of those, the merged vertex
  // C moving onto the fixed vertex B: `PaperOutside`, valid when B lies on or outside the plane
  // of every face around C that does not contain B (`only_adds_volume`), so that every new face
  // lies on or outside the old cage; `PaperNoFold`, valid when no new face turns over
  // (`keeps_orientation`); `PaperPurpose`, the guard alone.
  bool try_collapse(TriMesh::HalfedgeHandle h, NeedleTest rules = NeedleTest::Guard);

  // Collapses `v` into whichever neighbour the rules and the guard accept, nearest first.
  bool collapse_into_any(VH v);

  std::size_t live_vertices() const;

  // ---- Measures of the mesh ---------------------------------------------------------------

  // The largest angle of face `f` and the halfedge opposite it.
  std::pair<double, TriMesh::HalfedgeHandle> largest_angle(TriMesh::FaceHandle f) const;

  double largest_around(VH v) const;

  std::size_t caps_around(VH v, double cap) const;

  // Caps among the (one or two) faces on either side of halfedge `h`.
  std::size_t caps_beside(TriMesh::HalfedgeHandle h, double cap) const;

  // The valence of the vertex that collapsing the edge between `a` and `b` leaves: the edges of
  // both ends but the one between them and the two that the vanishing faces share (the
  // collapse allowed: `is_collapse_ok`).
  std::size_t merged_valence(VH a, VH b) const { return m_.valence(a) + m_.valence(b) - 4; }

  // Whether a face that `change` adds is a cap (as `is_cap_triangle` decides).
  bool adds_cap(const Guard::Proposal& change) const;

  // Whether a face around `v` (at `*x` if given) is a cap: `is_cap(largest_angle(f).first, cap)`
  // for one of them, as `is_cap_triangle` decides.
  bool has_cap_around(VH v, double cap, const OpenMesh::Vec3d* x = nullptr) const;

  // Flipping `e` helps a cap whose largest angle is `largest` when both new triangles have a
  // smaller largest angle.
  bool flip_removes_cap(TriMesh::EdgeHandle e, double largest) const;

  std::vector<TriMesh::FaceHandle> faces_snapshot() const;

  // Edge (a, b) between faces (a, b, c) and (b, a, d): concave when d lies outside the plane
  // of (a, b, c), decided exactly.
  bool concave(TriMesh::EdgeHandle e) const;

  // Collapsing the from-vertex C of `h` into its to-vertex B turns each face (C, X, Y) around C
  // that does not contain B into (B, X, Y), sweeping the tetrahedron (C, X, Y, B). That face
  // lies on or outside the old cage there when B is on or outside the plane of (C, X, Y)
  // (faces run counter-clockwise seen from outside; decided exactly, as `concave`). True when
  // this holds for every such face: the collapse only adds volume.
  bool only_adds_volume(TriMesh::HalfedgeHandle h) const;

  // Collapsing the from-vertex C of `h` into its to-vertex B turns each face (C, X, Y) around C
  // that does not contain B into (B, X, Y). True when every such face keeps its side: its
  // normal after is within 90 degrees of its normal before (the collapse folds no face over).
  bool keeps_orientation(TriMesh::HalfedgeHandle h) const;

  // The smallest angle of the two triangles that flipping `e` would make.
  double flipped_min_angle(TriMesh::EdgeHandle e) const;

  TriMesh& m_;
  OpenMesh::VPropHandleT<int> corner_of_;
  Guard& guard_;
  Helper& helper_;
  Guard::Scratch spare_;  // the guard's scratch for the flow's plans on the helper thread
  const EditorParams& params_;
  EditCounts& counts_;
  // The cap angle in radians.
  const double cap_;
  // `CapRemoval::PaperSplitNeedles`: each midpoint O a cap split made, with the cap's apex C;
  // the next needle step takes the halves beside OC as needles.
  std::vector<std::pair<VH, VH>> halves_;
  // The flow's `near_of`, by vertex index.
  std::vector<Near> near_;
};

}  // namespace obbcage
