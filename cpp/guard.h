// The exact guard of the improvement: whether a changed cage still meets no model triangle,
// does not intersect itself and holds every probe strictly inside (CGAL's exact predicates).
#pragma once

#include "obbcage/cpp/trimesh.h"

#include <CGAL/Side_of_triangle_mesh.h>

#include <memory>
#include <optional>
#include <vector>

namespace obbcage {

// Decides whether a changed cage is still good.
class Guard {
 public:
  // The probes are bucketed in a grid over x and y, and held in a bounding-box hierarchy
  // (`keeps_probes`), so that those near a region are found without looking at the others (a
  // point cloud has every point as a probe).
  Guard(const ModelSurface& model, std::vector<Point> probes);

  struct Scratch;  // below

  // A guard of the same model and probes with nothing of this one's state (no clearance, no
  // fixed connectivity, a scratch of its own), for a cage made on another thread beside the one
  // this guard judges.
  std::unique_ptr<Guard> fresh() const { return std::make_unique<Guard>(model_, probes_); }

  // A few faces by index (a change replaces the faces around one or two vertices).
  class FaceSet {
   public:
    // Adds `f`; false if it was there.
    bool insert(int f) {
      if (count(f)) return false;
      faces_.push_back(f);
      return true;
    }
    bool count(int f) const { return std::find(faces_.begin(), faces_.end(), f) != faces_.end(); }
    const std::vector<int>& faces() const { return faces_; }

   private:
    std::vector<int> faces_;
  };

  // A change to the cage before it is made: the faces it replaces (by index) with the triangles
  // it adds (by corners), and at most one vertex moved. Positions are the cage's but for it.
  // `before`: the faces it replaces as they were, where known, each with a corner that goes to
  // `to` (see `keeps_probes`).
  struct Proposal {
    explicit Proposal(const TriMesh& mesh) : m(mesh) {}
    OpenMesh::Vec3d at(VH v) const { return v == moved ? to : m.point(v); }
    Point point(VH v) const { return to_cgal(at(v)); }
    const TriMesh& m;
    FaceSet replaced;
    std::vector<std::array<VH, 3>> added;
    VH moved;
    OpenMesh::Vec3d to;
    std::vector<OpenMesh::Vec3d> gone;
    std::vector<std::array<Point, 3>> before;
  };

  // `changed`: the vertices whose incident faces are new. Faces elsewhere were good before and
  // are unchanged, so only pairs with a new face can intersect. `gone`: where vertices were
  // that the change moved or removed, so that the region the change swept is the box around
  // the new faces and these points.
  bool accepts(const TriMesh& m, const std::vector<VH>& changed, const std::vector<OpenMesh::Vec3d>& gone = {}) const;

  // A move of `v` alone, already made, from `was`: the same as `accepts(m, {v}, {was})` where the
  // cage before the move was judged good, with the faces before the move known.
  bool accepts_move(const TriMesh& m, VH v, const OpenMesh::Vec3d& was) const {
    return judge(move_of(m, v, was, m.point(v)));
  }

  // A move of `v` alone to `x`, not made: as `accepts_move` after the move. Two of these may run
  // at once, each with its own `scratch`.
  bool accepts_move_to(const TriMesh& m, VH v, const OpenMesh::Vec3d& x, Scratch& scratch) const {
    return judge(move_of(m, v, m.point(v), x), scratch);
  }

  // The change a move of `v` from `from` to `to` makes, the mesh's other vertices where they are.
  static Proposal move_of(const TriMesh& m, VH v, const OpenMesh::Vec3d& from, const OpenMesh::Vec3d& to);

  // The change a collapse makes: the faces around its two ends are replaced by those that do not
  // hold both, the from-vertex `a` becoming the to-vertex `b`, which goes to `x`.
  static Proposal collapsed(const TriMesh& m, TriMesh::HalfedgeHandle h, const OpenMesh::Vec3d& x,
                            const std::vector<OpenMesh::Vec3d>& gone);

  // The change a split of `e` at `x` makes, before it is made: the two faces beside `e` are
  // replaced by four around a vertex at `x` that the mesh does not have yet (a handle past its
  // last vertex, which nothing else names).
  static Proposal split(const TriMesh& m, TriMesh::EdgeHandle e, const OpenMesh::Vec3d& x);

  // While it lives, a new face must also keep `clearance` from the model's vertices, or a point
  // cloud's points (without one, no contact is enough).
  class Clearance {
   public:
    Clearance(Guard& guard, double clearance) : guard_(guard), was_(guard.clearance_) { guard.clearance_ = clearance; }
    ~Clearance() { guard_.clearance_ = was_; }
    Clearance(const Clearance&) = delete;
    Clearance& operator=(const Clearance&) = delete;

   private:
    Guard& guard_;
    double was_;
  };

  // The live vertices, and the live faces by index with their corners (a face a collapse
  // deleted since has index -1); `at`, where tracked: each face's place in `faces` by index.
  struct Connectivity {
    std::vector<VH> vertices;
    std::vector<std::pair<int, std::array<VH, 3>>> faces;
    std::vector<int> at;

    explicit Connectivity(const TriMesh& m) {
      for (auto v : m.vertices()) vertices.push_back(v);
      for (auto f : m.faces()) faces.emplace_back(f.idx(), corners(m, f));
    }
  };

  // While it lives, the cage's connectivity must stay as it was when it began (its vertices may
  // move, nothing else may change): the judge scans a list of the cage's faces by corners, made
  // once, not the mesh. In the mesh's order, so its answers are the same. With
  // `follows_collapses`, the cage may also change by collapses that the guard is told of
  // (`collapsed_at`), which it follows in the list (the steps of collapses alone: needles, short
  // edges, the budget).
  class FixedConnectivity {
   public:
    FixedConnectivity(Guard& guard, const TriMesh& m, bool follows_collapses = false)
        : guard_(guard), was_(std::move(guard.fixed_)) {
      auto fixed = std::make_unique<Connectivity>(m);
      if (follows_collapses) {
        fixed->at.assign(m.n_faces(), -1);
        for (std::size_t i = 0; i < fixed->faces.size(); ++i) fixed->at[fixed->faces[i].first] = static_cast<int>(i);
      }
      guard.fixed_ = std::move(fixed);
    }
    ~FixedConnectivity() { guard_.fixed_ = std::move(was_); }
    FixedConnectivity(const FixedConnectivity&) = delete;
    FixedConnectivity& operator=(const FixedConnectivity&) = delete;

   private:
    Guard& guard_;
    std::unique_ptr<Connectivity> was_;
  };

  // Whether the guard follows the collapses (a `FixedConnectivity` that follows them lives).
  bool tracks() const { return fixed_ && !fixed_->at.empty(); }

  // A collapse was made: `around`, the faces around its two ends before it (those its proposal
  // replaced), are deleted or have their corners found again (every face a collapse deletes or
  // changes is among them).
  void collapsed_at(const TriMesh& m, const std::vector<int>& around);

  // Whether the cage after `change` is still good.
  bool judge(const Proposal& change) const { return judge(change, scratch_); }

  // The scratch of `judge(change)`.
  Scratch& scratch() const { return scratch_; }

  // As `judge(change)`, with `s` for its room and its memory of earlier refusals; it also adds
  // to `s.reach` the region it looked at (see `Scratch`).
  bool judge(const Proposal& change, Scratch& s) const;

 private:
  // A triangle of the changed cage: its corners and their points.
  struct Tri {
    std::array<VH, 3> c;
    std::array<Point, 3> p;
    CGAL::Bbox_3 box;
  };

  // The box of three points (their coordinates as they are).
  static CGAL::Bbox_3 box_of(const std::array<Point, 3>& p) {
    return CGAL::Bbox_3(std::min({p[0].x(), p[1].x(), p[2].x()}), std::min({p[0].y(), p[1].y(), p[2].y()}),
                        std::min({p[0].z(), p[1].z(), p[2].z()}), std::max({p[0].x(), p[1].x(), p[2].x()}),
                        std::max({p[0].y(), p[1].y(), p[2].y()}), std::max({p[0].z(), p[1].z(), p[2].z()}));
  }

  // Whether the cage has face `c` (by corners, in order) and `change` keeps it.
  static bool still_there(const Proposal& change, const std::array<VH, 3>& c);

  // The checks of `judge`, in its order; each adds to `s.reach` the region it looked at.
  // The triangle of corners `c` as `change` leaves it.
  static Tri tri_of(const Proposal& change, const std::array<VH, 3>& c);

  // The faces `change` adds (`fresh`) and the region it sweeps (their boxes and the points it
  // moves or removes); false where a new face is degenerate, which is refused.
  bool new_faces(const Proposal& change, Scratch& s, std::vector<Tri>& fresh, CGAL::Bbox_3& region) const;

  // Whether a new face meets the cage face that refused the last change (a quick first try).
  bool crosses_last_refusal(const Proposal& change, const std::vector<Tri>& fresh, Scratch& s) const;

  // Whether a new face meets the model or comes nearer than the clearance to it.
  bool meets_model(const std::vector<Tri>& fresh, Scratch& s) const;

  // Whether a new face meets another new face or an old face near the region (two old faces
  // were apart before and are unchanged), by exact predicates. OpenMesh's own checks before
  // each operation keep the cage an oriented 2-manifold, and the final verification checks
  // that again.
  bool meets_cage(const Proposal& change, const std::vector<Tri>& fresh, const CGAL::Bbox_3& region, Scratch& s) const;

  // Whether every probe is still strictly inside after `change` when its faces before it are
  // not known: a model part can have left the inside only if the region swept all of it, its
  // probe included, so only the probes in the region are tested, against an anchor outside it.
  bool keeps_swept_probes(const Proposal& change, const std::vector<Tri>& fresh, const CGAL::Bbox_3& region,
                          Scratch& s) const;

  // Whether every probe is still strictly inside after `change`, its new faces `fresh`, when its
  // faces before it are known. As the change is made, each old face goes to its new place
  // within the tetrahedron it spans with `to` (the one new position its corners go to), so a
  // probe outside all these tetrahedra is never crossed and stays inside. For a probe within
  // one: the old faces and the new ones make a closed surface (they share their rim), and the
  // probe is inside the changed cage when that surface winds around it zero times (it was
  // inside before, and the changed cage does not meet itself): when a ray from it crosses the
  // surface an even number of times. The walk of the probes' hierarchy passes over the boxes
  // that lie beyond a face of each tetrahedron; unsure rays go to `all_inside`.
  bool keeps_probes(const Proposal& change, const std::vector<Tri>& fresh, Scratch& s) const;

  // Whether the vertical line through `q` certainly misses triangle `t`: `q` lies beyond an
  // edge of the triangle's shadow on the xy plane and within another's, each by more than a
  // margin far above the rounding error (in doubles; what it does not pass over is decided
  // exactly). The margin is in squared units of the coordinates' size, as the edge tests are
  // products of two differences.
  static bool beside(const Triangle& t, const Point& q);

  // Whether each of `points` is strictly inside the whole cage after `change`, by CGAL's side
  // test (false if that cage is not an oriented 2-manifold).
  static bool all_inside(const Proposal& change, const std::vector<Point>& points);

  // The whole cage after `change` as a CGAL mesh; false if it is not an oriented 2-manifold.
  static bool whole(const Proposal& change, SurfaceMesh& sm);

  // A face's plane in doubles and the largest of its coordinates in size: `faces_meet` passes
  // over a pair of faces whose points lie beyond one side of the other's plane by more than a
  // margin far above the rounding error, where the exact test would find them apart too.
  struct Flat {
    explicit Flat(const std::array<Point, 3>& p) : plane(Triangle(p[0], p[1], p[2])) {
      for (const Point& w : p) extent = std::max({extent, std::abs(w.x()), std::abs(w.y()), std::abs(w.z())});
    }
    Plane plane;
    double extent = 0.0;
  };

 public:
  // What `judge` reuses from call to call (so one judges at a time with it), what it remembers
  // of the last refusal, and what its answers depended on: no face of the cage beyond `reach`
  // (the regions its changes swept, since the caller last emptied it) could have changed one,
  // unless `whole`: one looked at the whole cage. The remembered refusals are hints only (a
  // hint refuses only what the full test refuses), so which scratch judged what before, which
  // with two threads depends on timing, never changes an answer.
  struct Scratch {
    std::vector<unsigned> beyond;  // each vertex's sides of the region
    std::vector<Tri> nearby;       // the faces near it
    std::vector<Flat> flats;       // the planes of the new faces, then of those nearby
    const Triangle* last_contact = nullptr;                 // a model triangle, as `ModelSurface::meets`
    std::array<VH, 3> last_crossed = {VH(), VH(), VH()};  // a cage face, by corners
    CGAL::Bbox_3 reach;
    bool whole = false;
  };

 private:

  // Whether triangles `a` (points `p`) and `b` (points `q`) of the cage meet anywhere but where
  // the mesh joins them: beyond a shared vertex (an edge opposite it meets the other face), or
  // across a shared edge (the two lie in one plane on one side of it), decided exactly. `fa`,
  // `fb`: their planes, if known, to pass over faces certainly apart before the exact tests.
  static bool faces_meet(const std::array<VH, 3>& a, const std::array<Point, 3>& p, const std::array<VH, 3>& b,
                         const std::array<Point, 3>& q, const Flat* fa = nullptr, const Flat* fb = nullptr);

  // How far `p` is outside `box` (0 inside or on it): the largest gap along an axis.
  static double gap_to(const Point& p, const CGAL::Bbox_3& box) {
    double gap = 0;
    for (int k = 0; k < 3; ++k) gap = std::max({gap, box.min(k) - p[k], p[k] - box.max(k)});
    return gap;
  }

  // The grid cell of coordinate `v` along axis `k` (0: x, 1: y), clamped to the grid.
  int cell(double v, int k) const {
    const double lo = bounds_.min(k), span = bounds_.max(k) - lo;
    if (!(span > 0)) return 0;
    return std::clamp(static_cast<int>((v - lo) / span * side_), 0, side_ - 1);
  }

  enum class Parity { Even, Odd, Unsure };

  // A face near the region, with the side of its plane the segments' common end (the anchor)
  // is on.
  struct Face {
    Triangle t;
    CGAL::Bbox_3 box;
    CGAL::Orientation anchor_side;
  };

  enum class Crossing { Not, Through, Unsure };

  // Whether segment `s` crosses triangle `t`, its ends on sides `op` and `oq` of the plane of
  // `t`, by exact orientation tests: a crossing is a proper one, through the inside of the
  // triangle; a segment that touches the plane at an end, or passes through an edge or a
  // vertex, leaves it unsure.
  static Crossing crossing(const Segment& s, const Triangle& t, CGAL::Orientation op, CGAL::Orientation oq);

  // How many of `faces` (each with its triangle `t` and box `box`) segment `s` crosses, as
  // `crossing`: `far_side(f)` is the side of the plane of face `f` the segment's target is on,
  // and `misses(f)` may say that the segment certainly misses `f`.
  template <class Faces, class FarSide, class Misses>
  static Parity crossings(const Segment& s, const Faces& faces, FarSide&& far_side, Misses&& misses) {
    const CGAL::Bbox_3 box = s.bbox();
    bool odd = false;
    for (const auto& f : faces) {
      if (!CGAL::do_overlap(box, f.box) || misses(f)) continue;
      const Triangle& t = f.t;
      switch (crossing(s, t, CGAL::orientation(t[0], t[1], t[2], s.source()), far_side(f))) {
        case Crossing::Not: break;
        case Crossing::Through: odd = !odd; break;
        case Crossing::Unsure: return Parity::Unsure;
      }
    }
    return odd ? Parity::Odd : Parity::Even;
  }

  const ModelSurface& model_;
  double clearance_ = 0.0;
  std::unique_ptr<Connectivity> fixed_;  // while a `FixedConnectivity` lives
  mutable Scratch scratch_;  // for `judge(change)`
  std::vector<Point> probes_;
  CGAL::Bbox_3 bounds_;
  int side_ = 1;
  // Probes of grid cell c are probes_[start_[c]] to probes_[start_[c + 1] - 1].
  std::vector<int> start_;
  PointHierarchy hierarchy_;  // the same probes
};

}  // namespace obbcage
