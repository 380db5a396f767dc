// Mesh improvement of the cage with OpenMesh in double precision: the paper's three operations
// of 2.5 (split caps, collapse needles, flip edges at high-valence vertices; the first two read
// our way or the paper's, as Rust asks) and this project's additions (short-edge collapses, a
// vertex budget, tightening, refinement, rebalancing), run in the order of the schedule Rust
// sends, with every threshold and step size from Rust. Every
// operation is undone unless the cage still meets no model triangle, does not intersect itself
// and holds every probe strictly inside; those checks use CGAL's exact predicates.

#include "obbcage/cpp/cgal.h"  // first: see there
#include "obbcage/cpp/bridge.h"
#include "obbcage/cpp/model.h"
#include "obbcage/src/ffi.rs.h"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <functional>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <unordered_map>
#include <unordered_set>
#include <stdexcept>
#include <thread>
#include <tuple>
#include <vector>

namespace obbcage {
namespace {

struct Traits : OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
  VertexAttributes(OpenMesh::Attributes::Status);
  EdgeAttributes(OpenMesh::Attributes::Status);
  HalfedgeAttributes(OpenMesh::Attributes::Status | OpenMesh::Attributes::PrevHalfedge);
  FaceAttributes(OpenMesh::Attributes::Status);
};
using TriMesh = OpenMesh::TriMesh_ArrayKernelT<Traits>;
using VH = TriMesh::VertexHandle;
using SurfaceMesh = CGAL::Surface_mesh<Point>;

Point to_cgal(const OpenMesh::Vec3d& p) { return Point(p[0], p[1], p[2]); }

// Angle at corner `a` of triangle (a, b, c), in radians.
double corner_angle(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c) {
  const OpenMesh::Vec3d u = b - a, v = c - a;
  return std::atan2(OpenMesh::cross(u, v).norm(), OpenMesh::dot(u, v));
}

std::array<VH, 3> corners(const TriMesh& m, TriMesh::FaceHandle f) {
  auto h = m.halfedge_handle(f);
  return {m.from_vertex_handle(h), m.to_vertex_handle(h), m.to_vertex_handle(m.next_halfedge_handle(h))};
}

double min_angle(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c) {
  return std::min({corner_angle(a, b, c), corner_angle(b, c, a), corner_angle(c, a, b)});
}

// `at(x, y, z)` for the corner x of triangle (a, b, c) with the smallest angle, the one opposite
// the shortest edge, and the other two in turn.
template <class At>
auto at_smallest_corner(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c, At&& at) {
  const double ab = (b - a).sqrnorm(), bc = (c - b).sqrnorm(), ca = (a - c).sqrnorm();
  if (bc <= ab && bc <= ca) return at(a, b, c);
  return ca <= ab ? at(b, c, a) : at(c, a, b);
}

// The smallest angle of triangle (a, b, c), in radians.
double smallest_angle(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c) {
  return at_smallest_corner(a, b, c, corner_angle);
}

// The smallest angle (radians) of the four triangles that a split of edge (a, b) of triangles
// (a, b, c) and (b, a, d) at `mid` makes.
double smallest_angle_after_split(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c,
                                  const OpenMesh::Vec3d& d, const OpenMesh::Vec3d& mid) {
  return std::min({smallest_angle(a, mid, c), smallest_angle(mid, b, c), smallest_angle(b, mid, d), smallest_angle(mid, a, d)});
}

// An angle (radians) to compare corner angles with, and its cosine.
struct AngleBound {
  explicit AngleBound(double radians) : angle(radians), cosine(std::cos(radians)) {}
  double angle, cosine;
};

// The sign of `corner_angle(a, b, c) - bound.angle` (a bound in [0, pi]; coordinates far from
// overflow when squared twice), as those doubles compare: by the cosine where that decides by
// far more than the rounding error of either (both are within a few units in the last place of
// the true angle, and a cosine moves no faster than its angle), else by `corner_angle` itself.
// The same answers, mostly without the arc tangent.
int compare_corner_angle(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c,
                         const AngleBound& bound) {
  const OpenMesh::Vec3d u = b - a, v = c - a;
  const double sine = OpenMesh::cross(u, v).norm(), dot = OpenMesh::dot(u, v);
  const double size = std::sqrt(sine * sine + dot * dot);
  if (size > 0.0) {
    const double cosine = dot / size;
    if (cosine < bound.cosine - 1e-9) return 1;
    if (cosine > bound.cosine + 1e-9) return -1;
  }
  const double angle = std::atan2(sine, dot);
  return angle > bound.angle ? 1 : angle < bound.angle ? -1 : 0;
}

// The sign of `smallest_angle(a, b, c) - bound.angle`, as `compare_corner_angle` finds it.
int compare_smallest_angle(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c,
                           const AngleBound& bound) {
  return at_smallest_corner(a, b, c, [&](const auto& x, const auto& y, const auto& z) {
    return compare_corner_angle(x, y, z, bound);
  });
}

// The classification of 2.5, the one place it is made: the operations act on it, and the
// quality Rust reports (`measure`) counts it.

// The cap angle of `params` in radians: the one conversion from Rust's degrees.
double cap_angle(const EditorParams& params) { return params.cap_angle_deg * M_PI / 180.0; }

// The shrink flow's angle rule in radians: the one conversion from Rust's degrees.
double quality_angle(const EditorParams& params) { return params.quality_angle_deg * M_PI / 180.0; }

// A triangle whose largest angle (radians) is above the cap angle is a cap.
bool is_cap(double largest_angle, double cap_angle) { return largest_angle > cap_angle; }

// The same rule for triangle (a, b, c) itself, without its largest angle: a corner angle above
// `cap`, as `compare_corner_angle` decides for each.
bool is_cap_triangle(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c,
                     const AngleBound& cap) {
  return compare_corner_angle(a, b, c, cap) > 0 || compare_corner_angle(b, c, a, cap) > 0 ||
         compare_corner_angle(c, a, b, cap) > 0;
}

// A triangle whose shortest edge is below `ratio` times its longest is a needle.
bool is_needle(double shortest, double longest, double ratio) { return shortest < ratio * longest; }

// Triangle quality of `m` by the thresholds of `params`.
MeshQuality measure(const TriMesh& m, const EditorParams& params) {
  MeshQuality q{};
  const double cap = cap_angle(params);
  double smallest = M_PI;
  for (auto f : m.faces()) {
    const auto c = corners(m, f);
    const auto &a = m.point(c[0]), &b = m.point(c[1]), &d = m.point(c[2]);
    const double angles[3] = {corner_angle(a, b, d), corner_angle(b, d, a), corner_angle(d, a, b)};
    const double lengths[3] = {(b - a).norm(), (d - b).norm(), (a - d).norm()};
    q.caps += is_cap(std::max({angles[0], angles[1], angles[2]}), cap);
    q.needles += is_needle(std::min({lengths[0], lengths[1], lengths[2]}),
                           std::max({lengths[0], lengths[1], lengths[2]}), params.needle_ratio);
    smallest = std::min({smallest, angles[0], angles[1], angles[2]});
  }
  for (auto v : m.vertices()) {
    ++q.vertices;
    q.high_valence += m.valence(v) > params.max_valence;
    q.max_valence = std::max<std::size_t>(q.max_valence, m.valence(v));
  }
  q.min_angle_deg = smallest * 180.0 / M_PI;
  return q;
}

// A second thread for independent pieces of work (the shrink flow plans the moves of a few
// vertices side by side, `Improver::flow`; the shrink makes its baseline beside the first
// collapses, `Improver::shrink`). Between jobs the helper spins for a while (the flow hands it
// one every few tens of microseconds, far less than waking a sleeping thread takes), then
// sleeps until the next. Without a helper (`Helper(false)`), or when it is not there in
// time, the caller does all the pieces itself, in order.
class Helper {
 public:
  explicit Helper(bool start) {
    if (start) thread_ = std::thread([this] { serve(); });
  }
  ~Helper() {
    if (!thread_.joinable()) return;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      quit_.store(true);
    }
    wake_.notify_one();
    thread_.join();
  }
  Helper(const Helper&) = delete;
  Helper& operator=(const Helper&) = delete;

  bool running() const { return thread_.joinable(); }

  // Runs `work(i, t)` for every i < n, `t` 0 on this thread, which takes them from the first
  // up, and 1 on the helper, which takes them from the last down, at once; returns when all are
  // done (an exception from either thread is thrown here then). Two pieces of work must not
  // write anything that another reads.
  template <class Work>
  void share(std::size_t n, const Work& work) {
    if (!running()) {
      for (std::size_t i = 0; i < n; ++i) work(i, 0);
      return;
    }
    Job job;
    job.work = &work;
    job.left.store(std::uint64_t{n} << 32);
    job.run = [](const void* w, std::size_t i) { (*static_cast<const Work*>(w))(i, 1); };
    job_ = &job;
    const std::uint64_t epoch = ++epoch_ << 2;
    slot_.store(epoch | kOpen);
    if (sleeping_.load()) {
      std::lock_guard<std::mutex> lock(mutex_);
      wake_.notify_one();
    }
    std::exception_ptr mine;
    try {
      for (std::size_t i; take(job, false, i);) work(i, 0);
    } catch (...) {
      mine = std::current_exception();
    }
    // Taken back if the helper has not come for it, or else waited for.
    std::uint64_t open = epoch | kOpen;
    if (!slot_.compare_exchange_strong(open, epoch | kClosed))
      while (slot_.load(std::memory_order_acquire) != (epoch | kDone)) pause();
    if (mine) std::rethrow_exception(mine);
    if (job.error) std::rethrow_exception(job.error);
  }

 private:
  struct Job {
    const void* work = nullptr;
    void (*run)(const void*, std::size_t) = nullptr;
    std::atomic<std::uint64_t> left{0};  // the pieces not taken yet: from the low half to the high
    std::exception_ptr error;            // the helper's
  };

  // Takes the first piece of `job` left (the last, `from_back`) into `i`; false if none is.
  static bool take(Job& job, bool from_back, std::size_t& i) {
    std::uint64_t left = job.left.load(std::memory_order_relaxed), taken;
    do {
      const std::uint32_t first = static_cast<std::uint32_t>(left), end = static_cast<std::uint32_t>(left >> 32);
      if (first == end) return false;
      i = from_back ? end - 1 : first;
      taken = from_back ? left - (std::uint64_t{1} << 32) : left + 1;
    } while (!job.left.compare_exchange_weak(left, taken, std::memory_order_relaxed));
    return true;
  }

  // The slot's two low bits: the job of the epoch above them is open to the helper, taken by
  // it, done by it, or taken back by the caller.
  static constexpr std::uint64_t kClosed = 0, kOpen = 1, kTaken = 2, kDone = 3;
  // How long the helper spins after a job before it sleeps.
  static constexpr std::chrono::microseconds kSpin{500};

  static void pause() {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#else
    std::this_thread::yield();
#endif
  }

  // The helper's loop: takes each open job once, spinning between jobs, sleeping after `kSpin`
  // without one.
  void serve() {
    std::uint64_t seen = 0;  // the last epoch looked at
    const auto fresh = [&](std::uint64_t s) { return (s & 3) == kOpen && (s >> 2) != seen; };
    auto idle_since = std::chrono::steady_clock::now();
    for (std::uint32_t spins = 0; !quit_.load(std::memory_order_relaxed); ++spins) {
      std::uint64_t s = slot_.load(std::memory_order_acquire);
      if (fresh(s)) {
        seen = s >> 2;
        const std::uint64_t epoch = s & ~std::uint64_t{3};
        if (slot_.compare_exchange_strong(s, epoch | kTaken, std::memory_order_acq_rel)) {
          try {
            for (std::size_t i; take(*job_, true, i);) job_->run(job_->work, i);
          } catch (...) {
            job_->error = std::current_exception();
          }
          slot_.store(epoch | kDone, std::memory_order_release);
        }
        idle_since = std::chrono::steady_clock::now();
        continue;
      }
      if (spins % 64 != 0 || std::chrono::steady_clock::now() - idle_since < kSpin) {
        pause();
        continue;
      }
      std::unique_lock<std::mutex> lock(mutex_);
      sleeping_.store(true);
      wake_.wait(lock, [&] { return quit_.load() || fresh(slot_.load()); });
      sleeping_.store(false);
      idle_since = std::chrono::steady_clock::now();
    }
  }

  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::atomic<bool> quit_{false};
  std::atomic<bool> sleeping_{false};
  std::atomic<std::uint64_t> slot_{kClosed};
  std::uint64_t epoch_ = 0;  // the caller's count of jobs
  Job* job_ = nullptr;       // the open job, published by `slot_`
};

// Decides whether a changed cage is still good.
class Guard {
 public:
  // The probes are bucketed in a grid over x and y, and held in a bounding-box hierarchy
  // (`keeps_probes`), so that those near a region are found without looking at the others (a
  // point cloud has every point as a probe).
  Guard(const ModelSurface& model, std::vector<Point> probes)
      : model_(model), probes_(std::move(probes)), hierarchy_(probes_) {
    for (const Point& p : probes_) bounds_ += p.bbox();
    side_ = std::clamp(static_cast<int>(std::sqrt(probes_.size() / 16.0)), 1, 512);
    std::vector<std::pair<int, Point>> keyed;
    keyed.reserve(probes_.size());
    for (const Point& p : probes_) keyed.emplace_back(cell(p.x(), 0) + side_ * cell(p.y(), 1), p);
    std::stable_sort(keyed.begin(), keyed.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    start_.assign(side_ * side_ + 1, 0);
    for (const auto& [c, p] : keyed) ++start_[c + 1];
    for (std::size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
    for (std::size_t i = 0; i < keyed.size(); ++i) probes_[i] = keyed[i].second;
  }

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
  bool accepts(const TriMesh& m, const std::vector<VH>& changed, const std::vector<OpenMesh::Vec3d>& gone = {}) const {
    Proposal change(m);
    for (VH v : changed)
      for (auto f : m.vf_range(v))
        if (change.replaced.insert(f.idx())) change.added.push_back(corners(m, f));
    change.gone = gone;
    return judge(change);
  }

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
  static Proposal move_of(const TriMesh& m, VH v, const OpenMesh::Vec3d& from, const OpenMesh::Vec3d& to) {
    Proposal change(m);
    change.gone = {from};
    change.moved = v;
    change.to = to;
    for (auto f : m.vf_range(v)) {
      const auto c = corners(m, f);
      change.replaced.insert(f.idx());
      change.added.push_back(c);
      std::array<Point, 3> old;
      for (int k = 0; k < 3; ++k) old[k] = to_cgal(c[k] == v ? from : m.point(c[k]));
      change.before.push_back(old);
    }
    return change;
  }

  // The change a collapse makes: the faces around its two ends are replaced by those that do not
  // hold both, the from-vertex `a` becoming the to-vertex `b`, which goes to `x`.
  static Proposal collapsed(const TriMesh& m, TriMesh::HalfedgeHandle h, const OpenMesh::Vec3d& x,
                            const std::vector<OpenMesh::Vec3d>& gone) {
    const VH a = m.from_vertex_handle(h), b = m.to_vertex_handle(h);
    Proposal change(m);
    change.moved = b;
    change.to = x;
    change.gone = gone;
    for (VH end : {a, b}) {
      for (auto f : m.vf_range(end)) {
        if (!change.replaced.insert(f.idx())) continue;
        auto c = corners(m, f);
        change.before.push_back({to_cgal(m.point(c[0])), to_cgal(m.point(c[1])), to_cgal(m.point(c[2]))});
        const bool has_a = c[0] == a || c[1] == a || c[2] == a, has_b = c[0] == b || c[1] == b || c[2] == b;
        if (has_a && has_b) continue;  // the two faces along the edge vanish
        for (VH& v : c)
          if (v == a) v = b;
        change.added.push_back(c);
      }
    }
    return change;
  }

  // The change a split of `e` at `x` makes, before it is made: the two faces beside `e` are
  // replaced by four around a vertex at `x` that the mesh does not have yet (a handle past its
  // last vertex, which nothing else names).
  static Proposal split(const TriMesh& m, TriMesh::EdgeHandle e, const OpenMesh::Vec3d& x) {
    Proposal change(m);
    change.moved = VH(static_cast<int>(m.n_vertices()));
    change.to = x;
    for (int side = 0; side < 2; ++side) {
      const auto h = m.halfedge_handle(e, side);
      if (m.is_boundary(h)) continue;
      const VH a = m.from_vertex_handle(h), b = m.to_vertex_handle(h), c = m.to_vertex_handle(m.next_halfedge_handle(h));
      change.replaced.insert(m.face_handle(h).idx());
      change.added.push_back({a, change.moved, c});
      change.added.push_back({change.moved, b, c});
    }
    return change;
  }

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
  void collapsed_at(const TriMesh& m, const std::vector<int>& around) {
    if (!tracks()) return;
    for (int f : around) {
      auto& [index, c] = fixed_->faces[fixed_->at[f]];
      const TriMesh::FaceHandle face(f);
      if (m.status(face).deleted()) {
        index = -1;
      } else {
        c = corners(m, face);
      }
    }
  }

  // Whether the cage after `change` is still good.
  bool judge(const Proposal& change) const { return judge(change, scratch_); }

  // The scratch of `judge(change)`.
  Scratch& scratch() const { return scratch_; }

  // As `judge(change)`, with `s` for its room and its memory of earlier refusals; it also adds
  // to `s.reach` the region it looked at (see `Scratch`).
  bool judge(const Proposal& change, Scratch& s) const {
    const TriMesh& m = change.m;
    const auto tri = [&](const std::array<VH, 3>& c) {
      Tri t{c, {change.point(c[0]), change.point(c[1]), change.point(c[2])}, {}};
      t.box = box_of(t.p);
      return t;
    };
    CGAL::Bbox_3 region;
    for (const auto& p : change.gone) region += to_cgal(p).bbox();
    std::vector<Tri> fresh;
    fresh.reserve(change.added.size());
    for (const auto& c : change.added) {
      fresh.push_back(tri(c));
      if (CGAL::collinear(fresh.back().p[0], fresh.back().p[1], fresh.back().p[2])) {
        s.reach += region;
        return false;
      }
      region += fresh.back().box;
    }
    s.reach += region;
    // The cage face and the model triangle that refused the last change are tried first
    // against each new face (the flow's next candidates are often refused by the same ones).
    if (still_there(change, s.last_crossed)) {
      const Tri g = tri(s.last_crossed);
      for (const Tri& f : fresh)
        if (CGAL::do_overlap(f.box, g.box) && faces_meet(f.c, f.p, g.c, g.p)) return false;
    }
    std::vector<Triangle> faces;
    faces.reserve(fresh.size());
    for (const Tri& f : fresh) faces.emplace_back(f.p[0], f.p[1], f.p[2]);
    if (s.last_contact)
      for (const Triangle& t : faces)
        if (model_.meets_triangle(t, *s.last_contact, clearance_)) return false;
    for (const Triangle& t : faces)
      if (model_.meets(t, clearance_, &s.last_contact)) return false;
    // Self-intersection: pairs of a new face and a face near the region (a face beyond the
    // region cannot meet a new face; two old faces were apart before and are unchanged), by
    // exact predicates. OpenMesh's own checks before each operation keep the cage an oriented
    // 2-manifold, and the final verification checks that again.
    // A face's box misses the region when its three corners lie beyond one side of it: each
    // vertex's sides are found once, as six bits.
    std::vector<unsigned>& beyond = s.beyond;
    beyond.assign(m.n_vertices(), 0);
    const auto sides = [&](VH v) {
      const auto p = change.at(v);
      unsigned bits = 0;
      for (int k = 0; k < 3; ++k) bits |= (p[k] < region.min(k) ? 1u : 0u) << (2 * k) | (p[k] > region.max(k) ? 2u : 0u) << (2 * k);
      beyond[v.idx()] = bits;
    };
    std::vector<Tri>& nearby = s.nearby;
    nearby.clear();
    const auto scan = [&](int f, const std::array<VH, 3>& c) {
      if ((beyond[c[0].idx()] & beyond[c[1].idx()] & beyond[c[2].idx()]) || change.replaced.count(f)) return;
      Tri t = tri(c);
      if (CGAL::do_overlap(t.box, region)) nearby.push_back(std::move(t));
    };
    if (fixed_) {
      for (VH v : fixed_->vertices) sides(v);
      for (const auto& [f, c] : fixed_->faces)
        if (f >= 0) scan(f, c);
    } else {
      for (auto v : m.vertices()) sides(v);
      for (auto f : m.faces()) scan(f.idx(), corners(m, f));
    }
    std::vector<Flat>& flats = s.flats;
    flats.clear();
    for (const Tri& t : fresh) flats.emplace_back(t.p);
    for (const Tri& t : nearby) flats.emplace_back(t.p);
    const Flat* nearby_flats = flats.data() + fresh.size();
    for (std::size_t i = 0; i < fresh.size(); ++i) {
      const Tri& f = fresh[i];
      for (std::size_t j = i + 1; j < fresh.size(); ++j)
        if (CGAL::do_overlap(f.box, fresh[j].box) && faces_meet(f.c, f.p, fresh[j].c, fresh[j].p, &flats[i], &flats[j]))
          return false;
      for (std::size_t j = 0; j < nearby.size(); ++j) {
        const Tri& g = nearby[j];
        if (CGAL::do_overlap(f.box, g.box) && faces_meet(f.c, f.p, g.c, g.p, &flats[i], &nearby_flats[j])) {
          s.last_crossed = g.c;
          return false;
        }
      }
    }
    if (!change.before.empty()) return keeps_probes(change, fresh, s);
    // The surface moved only within the region; the model meets no face, so a model part can
    // have left the inside only if the region swept all of it, its probe included. Collect the
    // probes in the region, and the probe nearest to the region outside it among the grid cells
    // the region meets (the anchor).
    std::vector<Point> swept;
    const Point* anchor = nullptr;
    double anchor_gap = INFINITY;
    if (!probes_.empty() && CGAL::do_overlap(region, bounds_)) {
      const int x0 = cell(region.xmin(), 0), x1 = cell(region.xmax(), 0);
      const int y0 = cell(region.ymin(), 1), y1 = cell(region.ymax(), 1);
      for (int y = y0; y <= y1; ++y) {
        for (int x = x0; x <= x1; ++x) {
          const int c = x + side_ * y;
          for (int i = start_[c]; i < start_[c + 1]; ++i) {
            const Point& p = probes_[i];
            if (CGAL::do_overlap(p.bbox(), region)) {
              swept.push_back(p);
            } else if (const double gap = gap_to(p, region); gap < anchor_gap) {
              anchor = &p, anchor_gap = gap;
            }
          }
        }
      }
    }
    if (swept.empty()) return true;
    // The anchor kept its side, so it is strictly inside still: a swept probe is inside too
    // when the segment between them crosses the cage an even number of times. Only faces near
    // the region and the anchor can meet such a segment. Probes whose segment meets an edge, a
    // vertex or a face's plane in a way that leaves the count unsure go to the whole-cage test.
    std::vector<Point> unsure;
    if (anchor) {
      const CGAL::Bbox_3 reach = region + anchor->bbox();
      s.reach += reach;
      std::vector<Face> faces;
      const auto near = [&](const Tri& t) {
        if (CGAL::do_overlap(t.box, reach))
          faces.push_back({Triangle(t.p[0], t.p[1], t.p[2]), t.box, CGAL::orientation(t.p[0], t.p[1], t.p[2], *anchor)});
      };
      for (const Tri& t : fresh) near(t);
      for (auto f : m.faces())
        if (!change.replaced.count(f.idx())) near(tri(corners(m, f)));
      for (const Point& q : swept) {
        const auto anchor_side = [](const Face& f) { return f.anchor_side; };
        switch (crossings(Segment(q, *anchor), faces, anchor_side, [](const Face&) { return false; })) {
          case Parity::Even: break;
          case Parity::Odd: return false;
          case Parity::Unsure: unsure.push_back(q); break;
        }
      }
    } else {
      unsure = swept;
    }
    s.whole |= !unsure.empty();
    return all_inside(change, unsure);
  }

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
  static bool still_there(const Proposal& change, const std::array<VH, 3>& c) {
    const TriMesh& m = change.m;
    for (VH v : c)
      if (!v.is_valid() || v.idx() >= static_cast<int>(m.n_vertices()) || m.status(v).deleted()) return false;
    const auto h = m.find_halfedge(c[0], c[1]);
    return h.is_valid() && !m.is_boundary(h) && m.to_vertex_handle(m.next_halfedge_handle(h)) == c[2] &&
           !change.replaced.count(m.face_handle(h).idx());
  }

  // Whether every probe is still strictly inside after `change`, its new faces `fresh`, when its
  // faces before it are known. As the change is made, each old face goes to its new place
  // within the tetrahedron it spans with `to` (the one new position its corners go to), so a
  // probe outside all these tetrahedra is never crossed and stays inside. For a probe within
  // one: the old faces and the new ones make a closed surface (they share their rim), and the
  // probe is inside the changed cage when that surface winds around it zero times (it was
  // inside before, and the changed cage does not meet itself): when a ray from it crosses the
  // surface an even number of times. The walk of the probes' hierarchy passes over the boxes
  // that lie beyond a face of each tetrahedron; unsure rays go to `all_inside`.
  bool keeps_probes(const Proposal& change, const std::vector<Tri>& fresh, Scratch& s) const {
    struct Piece {
      Triangle t;
      CGAL::Bbox_3 box;
      Plane plane;
      double scale;
    };
    std::vector<Piece> surface;
    const auto add = [&](const Point& a, const Point& b, const Point& c) {
      const Triangle t(a, b, c);
      surface.push_back({t, t.bbox(), Plane(t), Plane::largest(t.bbox())});
    };
    for (const Tri& t : fresh) add(t.p[0], t.p[1], t.p[2]);
    for (const auto& p : change.before) add(p[0], p[1], p[2]);
    // A tetrahedron: its box, its faces' planes and, for each, the side its fourth corner is on
    // (0 where the four corners are too near one plane to tell: that plane passes over nothing).
    struct Swept {
      CGAL::Bbox_3 box;
      std::array<Plane, 4> planes;
      std::array<int, 4> inside;
      double scale;
    };
    const Point to = to_cgal(change.to);
    std::vector<Swept> swept;
    CGAL::Bbox_3 box;
    for (const auto& p : change.before) {
      const std::array<Point, 4> c = {p[0], p[1], p[2], to};
      const CGAL::Bbox_3 b = c[0].bbox() + c[1].bbox() + c[2].bbox() + c[3].bbox();
      const double scale = Plane::largest(b);
      Swept t{b, {Plane(Triangle(c[1], c[2], c[3])), Plane(Triangle(c[0], c[2], c[3])), Plane(Triangle(c[0], c[1], c[3])),
                  Plane(Triangle(c[0], c[1], c[2]))},
              {}, scale};
      for (int k = 0; k < 4; ++k) {
        const double off = t.planes[k].offset(c[k]);
        const double margin = t.planes[k].margin(scale);
        t.inside[k] = off > margin ? 1 : off < -margin ? -1 : 0;
      }
      swept.push_back(t);
      box += b;
    }
    // Whether box `b` certainly misses every tetrahedron.
    const auto missed = [&](const CGAL::Bbox_3& b) {
      return std::none_of(swept.begin(), swept.end(), [&](const Swept& t) {
        if (!CGAL::do_overlap(t.box, b)) return false;
        for (int k = 0; k < 4; ++k)
          if (t.inside[k] != 0 && t.planes[k].beyond(b, t.scale, -t.inside[k])) return false;
        return true;
      });
    };
    // The rays: straight up from the probe past the surface's box, or else straight down.
    const double past = std::max({1.0, box.zmax() - box.zmin(), std::abs(box.zmin()), std::abs(box.zmax())});
    const auto parity = [&](const Point& q) {
      for (const double end : {box.zmax() + past, box.zmin() - past}) {
        const Segment s(q, Point(q.x(), q.y(), end));
        const Parity p = crossings(
            s, surface, [&](const Piece& f) { return CGAL::orientation(f.t[0], f.t[1], f.t[2], s.target()); },
            [&](const Piece& f) { return beside(f.t, q); });
        if (p != Parity::Unsure) return p;
      }
      return Parity::Unsure;
    };
    std::vector<Point> unsure;
    bool out = false;
    using Step = PointHierarchy::Step;
    hierarchy_.walk([&](const CGAL::Bbox_3& b, const Point* first, const Point* last, bool leaf) {
      if (!CGAL::do_overlap(b, box) || missed(b)) return Step::Skip;
      // All the probes of a box that the surface does not reach have one answer.
      const bool reached = std::any_of(surface.begin(), surface.end(), [&](const Piece& f) {
        return CGAL::do_overlap(f.box, b) && f.plane.may_reach(b, f.scale, 0.0);
      });
      if (reached && !leaf) return Step::Descend;
      for (const Point* q = first; q != (reached ? last : first + 1); ++q) {
        if (reached && missed(q->bbox())) continue;
        switch (parity(*q)) {
          case Parity::Even: break;
          case Parity::Odd: out = true; return Step::Stop;
          case Parity::Unsure: unsure.push_back(*q); break;
        }
      }
      return Step::Skip;
    });
    s.whole |= !out && !unsure.empty();
    return !out && all_inside(change, unsure);
  }

  // Whether the vertical line through `q` certainly misses triangle `t`: `q` lies beyond an
  // edge of the triangle's shadow on the xy plane and within another's, each by more than a
  // margin far above the rounding error (in doubles; what it does not pass over is decided
  // exactly). The margin is in squared units of the coordinates' size, as the edge tests are
  // products of two differences.
  static bool beside(const Triangle& t, const Point& q) {
    double scale = std::max(std::abs(q.x()), std::abs(q.y()));
    for (int k = 0; k < 3; ++k) scale = std::max({scale, std::abs(t[k].x()), std::abs(t[k].y())});
    const double margin = 1e-9 * scale * scale;
    bool left = false, right = false;
    for (int k = 0; k < 3; ++k) {
      const Point &a = t[k], &b = t[(k + 1) % 3];
      const double side = (b.x() - a.x()) * (q.y() - a.y()) - (b.y() - a.y()) * (q.x() - a.x());
      left |= side > margin;
      right |= side < -margin;
    }
    return left && right;
  }

  // Whether each of `points` is strictly inside the whole cage after `change`, by CGAL's side
  // test (false if that cage is not an oriented 2-manifold).
  static bool all_inside(const Proposal& change, const std::vector<Point>& points) {
    if (points.empty()) return true;
    SurfaceMesh sm;
    if (!whole(change, sm)) return false;
    CGAL::Side_of_triangle_mesh<SurfaceMesh, Kernel> inside(sm);
    return std::all_of(points.begin(), points.end(), [&](const Point& p) { return inside(p) == CGAL::ON_BOUNDED_SIDE; });
  }

  // The whole cage after `change` as a CGAL mesh; false if it is not an oriented 2-manifold.
  static bool whole(const Proposal& change, SurfaceMesh& sm) {
    const TriMesh& m = change.m;
    std::vector<SurfaceMesh::Vertex_index> index(m.n_vertices());
    for (auto v : m.vertices()) index[v.idx()] = sm.add_vertex(change.point(v));
    // A vertex the change adds (`split`).
    if (change.moved.idx() >= static_cast<int>(m.n_vertices())) {
      index.resize(change.moved.idx() + 1);
      index[change.moved.idx()] = sm.add_vertex(change.point(change.moved));
    }
    const auto add = [&](const std::array<VH, 3>& c) {
      return sm.add_face(index[c[0].idx()], index[c[1].idx()], index[c[2].idx()]) != SurfaceMesh::null_face();
    };
    for (auto f : m.faces())
      if (!change.replaced.count(f.idx()) && !add(corners(m, f))) return false;
    return std::all_of(change.added.begin(), change.added.end(), add);
  }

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
                         const std::array<Point, 3>& q, const Flat* fa = nullptr, const Flat* fb = nullptr) {
    int shared = 0, ia = -1, ib = -1;  // with one shared vertex: its place in each
    std::array<bool, 3> in_b{false, false, false};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (a[i] == b[j]) ++shared, ia = i, ib = j, in_b[i] = true;
    const bool flats = fa && fb;
    const double scale = flats ? std::max(fa->extent, fb->extent) : 0.0;
    if (shared == 0) {
      if (flats && (fa->plane.beyond<3>({&q[0], &q[1], &q[2]}, scale) || fb->plane.beyond<3>({&p[0], &p[1], &p[2]}, scale)))
        return false;
      return CGAL::do_intersect(Triangle(p[0], p[1], p[2]), Triangle(q[0], q[1], q[2]));
    }
    if (shared == 1) {
      const Point &f1 = p[(ia + 1) % 3], &f2 = p[(ia + 2) % 3], &g1 = q[(ib + 1) % 3], &g2 = q[(ib + 2) % 3];
      // An edge with both ends beyond one side of the other face's plane does not meet it.
      const bool f_apart = flats && fb->plane.beyond<2>({&f1, &f2}, scale);
      const bool g_apart = flats && fa->plane.beyond<2>({&g1, &g2}, scale);
      return (!f_apart && CGAL::do_intersect(Segment(f1, f2), Triangle(q[0], q[1], q[2]))) ||
             (!g_apart && CGAL::do_intersect(Segment(g1, g2), Triangle(p[0], p[1], p[2])));
    }
    if (shared == 3) return true;
    // One shared edge (s, t); c and d the corners off it.
    int ic = 0;
    while (in_b[ic]) ++ic;
    const Point &s = p[(ic + 1) % 3], &t = p[(ic + 2) % 3], &c = p[ic];
    Point d = q[0];
    for (int j = 0; j < 3; ++j)
      if (b[j] != a[(ic + 1) % 3] && b[j] != a[(ic + 2) % 3]) d = q[j];
    if (flats && fa->plane.beyond<1>({&d}, scale)) return false;  // off the plane of `a`
    if (CGAL::orientation(s, t, c, d) != CGAL::COPLANAR) return false;
    return CGAL::coplanar_orientation(s, t, c, d) != CGAL::NEGATIVE;
  }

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
  static Crossing crossing(const Segment& s, const Triangle& t, CGAL::Orientation op, CGAL::Orientation oq) {
    if (op == CGAL::COPLANAR || oq == CGAL::COPLANAR) return CGAL::do_intersect(s, t) ? Crossing::Unsure : Crossing::Not;
    if (op == oq) return Crossing::Not;  // both ends on one side of the plane
    const Point &p = s.source(), &q = s.target(), &a = t.vertex(0), &b = t.vertex(1), &c = t.vertex(2);
    const auto e0 = CGAL::orientation(p, q, a, b), e1 = CGAL::orientation(p, q, b, c), e2 = CGAL::orientation(p, q, c, a);
    const bool all_positive = e0 == CGAL::POSITIVE && e1 == CGAL::POSITIVE && e2 == CGAL::POSITIVE;
    const bool all_negative = e0 == CGAL::NEGATIVE && e1 == CGAL::NEGATIVE && e2 == CGAL::NEGATIVE;
    if (all_positive || all_negative) return Crossing::Through;
    if ((e0 != CGAL::NEGATIVE && e1 != CGAL::NEGATIVE && e2 != CGAL::NEGATIVE) ||
        (e0 != CGAL::POSITIVE && e1 != CGAL::POSITIVE && e2 != CGAL::POSITIVE))
      return Crossing::Unsure;  // through an edge or a vertex
    return Crossing::Not;
  }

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

  void run(ImproveStep step, const ModelSurface& model) {
    switch (step) {
      case ImproveStep::RemoveCaps:
        switch (params_.cap_removal) {
          case CapRemoval::Ours: return remove_caps();
          case CapRemoval::PaperSplit:
          case CapRemoval::PaperSplitNeedles: return split_caps_at_midpoints();
        }
        throw std::invalid_argument("improve: unknown cap removal");
      case ImproveStep::CollapseNeedles: return collapse_needles();
      case ImproveStep::FlipHighValence: return flip_high_valence();
      case ImproveStep::CollapseShortEdges: return collapse_short_edges();
      case ImproveStep::CollapseToBudget: return collapse_to_budget();
      case ImproveStep::Tighten: return tighten(model);
      case ImproveStep::Refine: return refine_to_minimum(model);
      case ImproveStep::Rebalance: return spend_budget_where_loosest(model);
      case ImproveStep::Shrink: throw std::invalid_argument("improve: the shrink flow runs in rounds, from Rust");
    }
    throw std::invalid_argument("improve: unknown step");
  }

 private:
  // ---- The paper's three operations (2.5) ------------------------------------------------

  // Cap triangles (an angle above the threshold). The paper splits the opposite edge AB at its
  // midpoint O and collapses the needles this makes; collapsing O into the apex C gives the
  // same mesh as flipping AB, so the flip is tried first, then the split with that collapse.
  // A split alone is not kept: with C near AB, one of its halves is a cap again. Each step is
  // guarded.
  void remove_caps() {
    const double cap = cap_;
    for (std::uint32_t pass = 0; pass < params_.passes; ++pass) {
      bool any = false;
      for (auto f : faces_snapshot()) {
        if (m_.status(f).deleted()) continue;
        const auto [largest, opposite] = largest_angle(f);
        if (!is_cap(largest, cap)) continue;
        const VH apex = m_.to_vertex_handle(m_.next_halfedge_handle(opposite));
        const auto e = m_.edge_handle(opposite);
        if (m_.is_flip_ok(e) && flip_removes_cap(e, largest)) {
          const TriMesh backup = m_;
          m_.flip(e);
          if (guard_.accepts(m_, {m_.from_vertex_handle(opposite), m_.to_vertex_handle(opposite)})) {
            ++counts_.flips;
            any = true;
            continue;
          }
          m_ = backup;
          ++counts_.refused_flips;
        }
        const TriMesh backup = m_;
        const OpenMesh::Vec3d mid = 0.5 * (m_.point(m_.from_vertex_handle(opposite)) + m_.point(m_.to_vertex_handle(opposite)));
        const VH v = m_.add_vertex(mid);
        m_.property(corner_of_, v) = -1;
        m_.split_edge(e, v);
        if (!guard_.accepts(m_, {v})) {
          m_ = backup;
          ++counts_.refused_splits;
          continue;
        }
        const auto h = m_.find_halfedge(v, apex);
        if (h.is_valid() && m_.is_collapse_ok(h)) {
          m_.collapse(h);
          if (guard_.accepts(m_, {apex}) && !has_cap_around(apex, cap)) {
            ++counts_.splits;
            ++counts_.collapses;
            any = true;
            continue;
          }
        }
        m_ = backup;
        ++counts_.refused_splits;
        // Last resorts: merge the apex into an end of the opposite edge; or split that edge at
        // the foot of the apex's perpendicular, which leaves right angles there and no cap,
        // and merge the apex into the foot (a move by the cap's small height) if allowed.
        if (try_collapse(m_.find_halfedge(apex, m_.from_vertex_handle(opposite))) ||
            try_collapse(m_.find_halfedge(apex, m_.to_vertex_handle(opposite))) || collapse_into_any(apex)) {
          any = true;
          continue;
        }
        const OpenMesh::Vec3d a = m_.point(m_.from_vertex_handle(opposite)), b = m_.point(m_.to_vertex_handle(opposite));
        const double t = OpenMesh::dot(m_.point(apex) - a, b - a) / OpenMesh::dot(b - a, b - a);
        if (!(t > params_.foot_margin && t < 1.0 - params_.foot_margin)) continue;
        const std::size_t caps_before = caps_beside(opposite, cap);
        const VH foot = m_.add_vertex(a + t * (b - a));
        m_.property(corner_of_, foot) = -1;
        m_.split_edge(m_.edge_handle(opposite), foot);
        // Kept when it removes a cap, or at least moves the worst angle down (the cap left on
        // the far side is then taken in the next pass).
        const std::size_t caps_after = caps_around(foot, cap);
        if ((caps_after < caps_before || (caps_after == caps_before && largest_around(foot) < largest)) &&
            guard_.accepts(m_, {foot})) {
          ++counts_.splits;
          any = true;
          try_collapse(m_.find_halfedge(apex, foot));
        } else {
          m_ = backup;
          ++counts_.refused_splits;
        }
      }
      if (!any) break;
    }
  }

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
  void split_caps_at_midpoints() {
    const double cap = cap_;
    std::vector<std::pair<VH, VH>> opposite_edges;
    for (auto f : m_.faces()) {
      const auto [largest, opposite] = largest_angle(f);
      if (is_cap(largest, cap))
        opposite_edges.emplace_back(m_.from_vertex_handle(opposite), m_.to_vertex_handle(opposite));
    }
    for (const auto& [a, b] : opposite_edges) {
      const auto h = m_.find_halfedge(a, b);
      if (!h.is_valid()) continue;
      std::vector<VH> apexes;
      for (auto g : {h, m_.opposite_halfedge_handle(h)}) {
        if (m_.is_boundary(g)) continue;
        const auto [largest, opposite] = largest_angle(m_.face_handle(g));
        if (is_cap(largest, cap) && m_.edge_handle(opposite) == m_.edge_handle(h))
          apexes.push_back(m_.to_vertex_handle(m_.next_halfedge_handle(g)));
      }
      if (apexes.empty()) continue;
      const TriMesh backup = m_;
      const VH o = m_.add_vertex(0.5 * (m_.point(a) + m_.point(b)));
      m_.property(corner_of_, o) = -1;
      m_.split_edge(m_.edge_handle(h), o);
      if (guard_.accepts(m_, {o})) {
        ++counts_.splits;
        if (params_.cap_removal == CapRemoval::PaperSplitNeedles)
          for (VH c : apexes) halves_.emplace_back(o, c);
      } else {
        m_ = backup;
        ++counts_.refused_splits;
      }
    }
  }

  // Needle triangles (shortest over longest edge below the threshold): collapse the shortest
  // edge BC (opposite the smallest angle), B into C or else C into B, never joining two corners
  // of one solid; decided as `needle_test` says (`try_collapse`). The halves of the cap splits
  // in `halves_` go first, as needles whatever their ratio.
  void collapse_needles() {
    const Guard::FixedConnectivity listed(guard_, m_, true);  // only collapses below
    for (const auto& [o, c] : halves_) {
      const auto h = m_.find_halfedge(o, c);
      if (m_.status(o).deleted() || m_.status(c).deleted() || !h.is_valid()) continue;
      // The two faces beside OC are the halves ACO and BCO; the first collapse may take both.
      const TriMesh::FaceHandle halves[2] = {m_.face_handle(h), m_.face_handle(m_.opposite_halfedge_handle(h))};
      for (auto f : halves)
        if (f.is_valid() && !m_.status(f).deleted()) collapse_shortest_edge_of(f);
    }
    halves_.clear();
    for (std::uint32_t pass = 0; pass < params_.needle_passes; ++pass) {
      bool any = false;
      for (auto f : faces_snapshot()) {
        if (m_.status(f).deleted()) continue;
        auto h = m_.halfedge_handle(f);
        TriMesh::HalfedgeHandle shortest = h;
        double lo = INFINITY, hi = 0.0;
        for (int k = 0; k < 3; ++k, h = m_.next_halfedge_handle(h)) {
          const double len = m_.calc_edge_length(h);
          if (len < lo) lo = len, shortest = h;
          hi = std::max(hi, len);
        }
        if (!is_needle(lo, hi, params_.needle_ratio)) continue;
        if (try_collapse(shortest, params_.needle_test) ||
            try_collapse(m_.opposite_halfedge_handle(shortest), params_.needle_test))
          any = true;
      }
      if (!any) break;
    }
  }

  // The needle rule on face `f`: its shortest edge collapsed one way or else the other.
  bool collapse_shortest_edge_of(TriMesh::FaceHandle f) {
    auto h = m_.halfedge_handle(f);
    TriMesh::HalfedgeHandle shortest = h;
    double lo = INFINITY;
    for (int k = 0; k < 3; ++k, h = m_.next_halfedge_handle(h)) {
      const double len = m_.calc_edge_length(h);
      if (len < lo) lo = len, shortest = h;
    }
    return try_collapse(shortest, params_.needle_test) ||
           try_collapse(m_.opposite_halfedge_handle(shortest), params_.needle_test);
  }

  // High-valence vertices: at their smallest angles, flip one of the angle's two edges when the
  // flip raises the minimum angle above the angle itself. Only concave edges are flipped (the
  // flip then adds volume, so it cannot cut into the model); the guard checks the rest.
  void flip_high_valence() {
    const double small = params_.flip_angle_deg * M_PI / 180.0;
    for (std::uint32_t pass = 0; pass < params_.passes; ++pass) {
      bool any = false;
      for (auto v : m_.vertices()) {
        if (m_.status(v).deleted() || m_.valence(v) <= params_.max_valence) continue;
        // (angle at v, its two outgoing halfedges), smallest first.
        std::vector<std::tuple<double, TriMesh::HalfedgeHandle, TriMesh::HalfedgeHandle>> angles;
        for (auto h : m_.voh_range(v)) {
          if (m_.is_boundary(h)) continue;
          const auto next = m_.next_halfedge_handle(h);
          const VH a = m_.to_vertex_handle(h), b = m_.to_vertex_handle(next);
          angles.emplace_back(corner_angle(m_.point(v), m_.point(a), m_.point(b)), h,
                              m_.opposite_halfedge_handle(m_.next_halfedge_handle(next)));
        }
        std::sort(angles.begin(), angles.end(), [](const auto& x, const auto& y) { return std::get<0>(x) < std::get<0>(y); });
        for (const auto& [angle, e1, e2] : angles) {
          if (angle >= small || m_.valence(v) <= params_.max_valence) break;
          if (m_.status(m_.edge_handle(e1)).deleted() || m_.status(m_.edge_handle(e2)).deleted()) continue;
          double best = -1.0;
          TriMesh::EdgeHandle choice;
          for (auto h : {e1, e2}) {
            const auto e = m_.edge_handle(h);
            const double alpha = flipped_min_angle(e);
            if (m_.is_flip_ok(e) && concave(e) && alpha > best) best = alpha, choice = e;
          }
          if (!(best > angle)) continue;
          m_.flip(choice);
          const auto h = m_.halfedge_handle(choice, 0);
          if (guard_.accepts(m_, {m_.from_vertex_handle(h), m_.to_vertex_handle(h)})) {
            ++counts_.flips;
            any = true;
          } else {
            m_.flip(choice);  // the other diagonal of the same quad: back as it was
            ++counts_.refused_flips;
          }
        }
      }
      if (!any) break;
    }
  }

  // ---- This project's additions, under the same rules and guards -------------------------

  // Edges shorter than the limit, shortest first: collapsed in whichever direction the rules
  // and the guard accept (fewer vertices where boxes crowd).
  void collapse_short_edges() {
    collapse_shortest(params_.short_edge_length, 0, params_.passes);
  }

  // While the cage has more vertices than the budget: its shortest edges, shortest first, are
  // collapsed under the same rules and guards (a cage of a chosen size). Stops
  // short of the budget where the guards refuse every collapse left.
  void collapse_to_budget() {
    collapse_shortest(std::numeric_limits<double>::infinity(), params_.max_vertices,
                        std::numeric_limits<std::uint32_t>::max());
  }

  // Sweeps over the edges shorter than `limit`, shortest first (in the order of the lengths at
  // the start of each sweep), each collapsed in whichever direction the rules and the guard
  // accept; until a sweep collapses nothing, `passes` sweeps are done, or the cage is down to
  // `budget` vertices (0: no budget).
  void collapse_shortest(double limit, std::size_t budget, std::uint32_t passes) {
    const Guard::FixedConnectivity listed(guard_, m_, true);  // only collapses below
    for (std::uint32_t pass = 0; pass < passes; ++pass) {
      std::vector<std::pair<double, TriMesh::HalfedgeHandle>> edges;
      for (auto e : m_.edges()) {
        const double len = m_.calc_edge_length(e);
        if (len < limit) edges.emplace_back(len, m_.halfedge_handle(e, 0));
      }
      std::sort(edges.begin(), edges.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
      bool any = false;
      for (const auto& [_, h] : edges) {
        if (budget > 0 && live_vertices() <= budget) return;
        if (m_.status(m_.edge_handle(h)).deleted()) continue;
        if (try_collapse(h) || try_collapse(m_.opposite_halfedge_handle(h))) any = true;
      }
      if (!any) break;
    }
  }

  // Far vertices, farthest first, move toward their nearest model point, by the steps of
  // `move_toward`, whichever the guard accepts first and makes no cap, never nearer than the
  // floor; failing those, the same toward the centre of their neighbours (a tighter cage).
  void tighten(const ModelSurface& model) {
    const double floor = params_.tighten_gap_length;
    for (std::uint32_t pass = 0; pass < params_.passes; ++pass) {
      bool any = false;
      for (const auto& [_, v] : far_vertices(model)) any |= tighten_vertex(v, model, floor);
      if (!any) break;
    }
  }

  // One step of `tighten` for `v`: toward its nearest model point, else toward the centre of
  // its neighbours where that brings it nearer to the model (a corner whose faces would touch
  // the model on the way to it can often still be cut). False if neither move was accepted.
  bool tighten_vertex(VH v, const ModelSurface& model, double floor) {
    const Point c = near_of(v, model).nearest;
    const OpenMesh::Vec3d nearest(c.x(), c.y(), c.z());
    const double d = (m_.point(v) - nearest).norm();
    // Toward the nearest model point the distance left is `keep * d`.
    if (move_toward(v, nearest, [&](double keep, const OpenMesh::Vec3d&) { return keep * d >= floor; })) return true;
    OpenMesh::Vec3d centre(0, 0, 0);
    int n = 0;
    for (VH w : m_.vv_range(v)) centre += m_.point(w), ++n;
    centre /= n;
    return move_toward(v, centre, [&](double, const OpenMesh::Vec3d& x) {
      const double dx = model.distance(to_cgal(x));
      return dx < d && dx >= floor;
    });
  }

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
  VH split_and_tighten(VH v, const ModelSurface& model, bool v_must_move) {
    const double floor = params_.tighten_gap_length;
    const double cap = cap_;
    std::vector<std::pair<double, TriMesh::EdgeHandle>> edges;
    for (auto h : m_.voh_range(v)) edges.emplace_back(m_.calc_edge_length(h), m_.edge_handle(h));
    std::sort(edges.begin(), edges.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    for (const auto& [_, e] : edges) {
      auto h = m_.halfedge_handle(e, 0);
      // The split adds an edge at the two vertices opposite the edge: one that goes above the
      // valence limit must come back under it by a flip.
      const VH c = m_.to_vertex_handle(m_.next_halfedge_handle(h));
      const VH d = m_.to_vertex_handle(m_.next_halfedge_handle(m_.opposite_halfedge_handle(h)));
      const TriMesh backup = m_;
      const EditCounts counted = counts_;
      const OpenMesh::Vec3d ends[2] = {m_.point(m_.from_vertex_handle(h)), m_.point(m_.to_vertex_handle(h))};
      const VH w = m_.add_vertex(0.5 * (ends[0] + ends[1]));
      m_.property(corner_of_, w) = -1;
      m_.split_edge(e, w);
      // A midpoint rounded off the edge leaves a sliver between the cage before and after the
      // split, which the later moves' checks take as their start: so such a split is judged
      // first (one on the edge leaves the surface as it was).
      const bool on_edge = CGAL::collinear(to_cgal(ends[0]), to_cgal(m_.point(w)), to_cgal(ends[1]));
      // The midpoint of an edge that runs near the model starts near it: it goes out to the
      // tightening's floor first.
      const Point near = near_of(w, model).nearest;
      const OpenMesh::Vec3d out = m_.point(w) - OpenMesh::Vec3d(near.x(), near.y(), near.z());
      const bool split_ok = on_edge || guard_.accepts(m_, {w});
      bool clear = split_ok && out.norm() >= floor;
      if (split_ok && !clear && out.norm() > 0.0) {
        const OpenMesh::Vec3d mid = m_.point(w);
        m_.set_point(w, mid + (floor / out.norm() - 1.0) * out);
        clear = !has_cap_around(w, cap) && guard_.accepts_move(m_, w, mid);
      }
      if (!clear) {
        m_ = backup;
        counts_ = counted;
        ++counts_.refused_splits;
        continue;
      }
      const bool moved_w = tighten_vertex(w, model, floor);
      const bool moved_v = tighten_vertex(v, model, floor);
      const auto valence_ok = [&](VH x) { return m_.valence(x) <= params_.max_valence || lower_valence(x, cap); };
      if ((moved_v || (moved_w && !v_must_move)) && !has_cap_around(w, cap) && valence_ok(c) && valence_ok(d)) {
        ++counts_.splits;
        return w;
      }
      m_ = backup;
      counts_ = counted;
      ++counts_.refused_splits;
    }
    return VH();
  }

  // Flips one edge at `x` (the one whose flip leaves the largest smallest angle) so that its
  // valence drops by one, where the flip raises no other vertex above the limit, makes no cap
  // and the guard accepts it.
  bool lower_valence(VH x, double cap) {
    std::vector<std::pair<double, TriMesh::EdgeHandle>> options;
    for (auto h : m_.voh_range(x)) {
      const auto e = m_.edge_handle(h);
      if (!m_.is_flip_ok(e)) continue;
      const VH a = m_.to_vertex_handle(m_.next_halfedge_handle(h));
      const VH b = m_.to_vertex_handle(m_.next_halfedge_handle(m_.opposite_halfedge_handle(h)));
      if (m_.valence(a) >= params_.max_valence || m_.valence(b) >= params_.max_valence) continue;
      options.emplace_back(flipped_min_angle(e), e);
    }
    std::sort(options.begin(), options.end(), [](const auto& p, const auto& q) { return p.first > q.first; });
    for (const auto& [_, e] : options) {
      m_.flip(e);
      const auto h = m_.halfedge_handle(e, 0);
      const VH a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
      if (!has_cap_around(a, cap) && !has_cap_around(b, cap) && guard_.accepts(m_, {a, b})) {
        ++counts_.flips;
        return true;
      }
      m_.flip(e);
      ++counts_.refused_flips;
    }
    return false;
  }

  // Vertices farther from the model than `far_gaps` floors, farthest first.
  std::vector<std::pair<double, VH>> far_vertices(const ModelSurface& model) {
    std::vector<std::pair<double, VH>> far;
    for (auto v : m_.vertices()) {
      const double d = near_of(v, model).distance;
      if (d > params_.far_gaps * params_.tighten_gap_length) far.emplace_back(d, v);
    }
    std::stable_sort(far.begin(), far.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    return far;
  }

  // While the cage has fewer vertices than asked, the farthest vertex from the model that a
  // split helps is split and tightened (`split_and_tighten`); a vertex no split helps is passed
  // over (a cage of a chosen size, refined where it is loosest).
  void refine_to_minimum(const ModelSurface& model) {
    const std::size_t target = params_.min_vertices;
    std::unordered_set<int> passed_over;
    while (live_vertices() < target) {
      bool refined = false;
      for (const auto& [_, v] : far_vertices(model)) {
        if (passed_over.count(v.idx())) continue;
        if (split_and_tighten(v, model, false).is_valid()) {
          refined = true;
          break;
        }
        passed_over.insert(v.idx());
      }
      if (!refined) break;
    }
  }

  // At the vertex budget, or at the count reached when there is none: while a split brings the
  // farthest vertex nearer to the model, it is kept, paid for by collapsing the shortest edge
  // elsewhere (away from the two vertices), so the vertices go where the cage is loosest. Stops
  // at the first farthest vertex that no split helps or no collapse pays for.
  void spend_budget_where_loosest(const ModelSurface& model) {
    const std::size_t budget = params_.max_vertices ? params_.max_vertices : live_vertices();
    if (live_vertices() < budget) return;
    for (std::size_t round = 0, rounds = live_vertices(); round < rounds; ++round) {
      const auto far = far_vertices(model);
      if (far.empty()) return;
      const VH v = far.front().second;
      const TriMesh backup = m_;
      const EditCounts counted = counts_;
      const VH w = split_and_tighten(v, model, true);
      if (!w.is_valid()) return;
      std::vector<std::pair<double, TriMesh::HalfedgeHandle>> edges;
      for (auto e : m_.edges()) {
        const auto h = m_.halfedge_handle(e, 0);
        const VH a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
        if (a == v || a == w || b == v || b == w) continue;
        edges.emplace_back(m_.calc_edge_length(e), h);
      }
      std::sort(edges.begin(), edges.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
      bool paid = false;
      for (const auto& [_, h] : edges)
        if ((paid = try_collapse(h) || try_collapse(m_.opposite_halfedge_handle(h)))) break;
      if (!paid) {
        m_ = backup;
        counts_ = counted;
        return;
      }
    }
  }

  // ---- Ours: the shrink flow -----------------------------------------------------------------

  // The cage's volume is linear in the position of one vertex: moving `v` by `dx` changes it by
  // `volume_gradient(v) . dx`, a third of the sum of the area vectors of its faces.
  OpenMesh::Vec3d volume_gradient(VH v) const {
    const OpenMesh::Vec3d p = m_.point(v);
    OpenMesh::Vec3d g(0, 0, 0);
    for (auto h : m_.voh_range(v)) {
      if (m_.is_boundary(h)) continue;
      const VH b = m_.to_vertex_handle(h), c = m_.to_vertex_handle(m_.next_halfedge_handle(h));
      g += OpenMesh::cross(m_.point(b) - p, m_.point(c) - p);
    }
    return g / 6.0;
  }

  // The model's distance and nearest point from where a vertex is, kept while it stays there:
  // the flow asks for them at every sweep, and most vertices have not moved since the last.
  struct Near {
    OpenMesh::Vec3d at;
    double distance = -1.0;
    Point nearest;
  };

  // `near_` for `v` where it is now: its distance to the model and its nearest model point, found
  // again only once it has moved.
  Near& near_of(VH v, const ModelSurface& model) {
    if (near_.size() < m_.n_vertices()) near_.resize(m_.n_vertices());
    Near& n = near_[v.idx()];
    if (n.distance < 0.0 || n.at != m_.point(v)) n = near_at(m_.point(v), model);
    return n;
  }

  // `near_of(v)` without keeping it: what `near_` holds for `v` where it is, else found here.
  // Safe on two threads at once (the flow keeps every vertex's entry from the start of each
  // sweep, and its moves keep them).
  Near near_now(VH v, const ModelSurface& model) const {
    if (v.idx() < static_cast<int>(near_.size())) {
      const Near& n = near_[v.idx()];
      if (n.distance >= 0.0 && n.at == m_.point(v)) return n;
    }
    return near_at(m_.point(v), model);
  }

  // The model's distance and nearest point from `x`.
  static Near near_at(const OpenMesh::Vec3d& x, const ModelSurface& model) {
    Near n;
    n.at = x;
    std::tie(n.nearest, n.distance) = model.closest_and_distance(to_cgal(x));
    return n;
  }

  // Where `w` is, or `*x` for `v` when `x` is given: the rules of a move of `v` to `*x` are
  // checked on the fan as it would be, without making the move.
  const OpenMesh::Vec3d& at(VH w, VH v, const OpenMesh::Vec3d* x) const { return x && w == v ? *x : m_.point(w); }

  // Whether every face around `v` (at `*x` if given) has its smallest angle above `bound` (or
  // at it, with `or_at`): `fan_min_angle(v) > bound.angle` (or >=), as `compare_smallest_angle`
  // decides.
  bool fan_angles_above(VH v, const AngleBound& bound, bool or_at, const OpenMesh::Vec3d* x = nullptr) const {
    for (auto f : m_.vf_range(v)) {
      const auto c = corners(m_, f);
      const int sign = compare_smallest_angle(at(c[0], v, x), at(c[1], v, x), at(c[2], v, x), bound);
      if (sign < 0 || (sign == 0 && !or_at)) return false;
    }
    return true;
  }

  // The smallest angle of the faces around `v` (radians).
  double fan_min_angle(VH v) const {
    double worst = M_PI;
    for (auto f : m_.vf_range(v)) {
      const auto c = corners(m_, f);
      worst = std::min(worst, smallest_angle(m_.point(c[0]), m_.point(c[1]), m_.point(c[2])));
    }
    return worst;
  }

  // The (area-weighted) normals of the faces around `v` (at `*x` if given), in the order of
  // `vf_range`.
  std::vector<OpenMesh::Vec3d> fan_normals(VH v, const OpenMesh::Vec3d* x = nullptr) const {
    std::vector<OpenMesh::Vec3d> normals;
    for (auto f : m_.vf_range(v)) {
      const auto c = corners(m_, f);
      const OpenMesh::Vec3d &p = at(c[0], v, x), &q = at(c[1], v, x), &r = at(c[2], v, x);
      normals.push_back(OpenMesh::cross(q - p, r - p));
    }
    return normals;
  }

  // Whether no face around `v` (at `*x` if given) has turned over since its fan had the normals
  // `before` (`fan_normals`, same order).
  bool none_turned(VH v, const std::vector<OpenMesh::Vec3d>& before, const OpenMesh::Vec3d* x = nullptr) const {
    const std::vector<OpenMesh::Vec3d> now = fan_normals(v, x);
    for (std::size_t i = 0; i < before.size(); ++i)
      if (!(OpenMesh::dot(before[i], now[i]) > 0.0)) return false;
    return true;
  }

  // One round of the shrink flow: the cage refined to `round.refine` times `round.count`,
  // shrunk, the least-volume edges collapsed back to the count, shrunk again, then up to
  // `round.angle_repair_rounds` rounds of flips, relaxation and trades for the angles, each
  // followed by the flow. `round.keep_angles`: as `split_longest_edges`. The flow's faces keep
  // `round.face_clearance` from the model's vertices (or a cloud's points): a face that grazes
  // a model vertex passes the exact test, but a deformer's own inside test (Green coordinates)
  // would take it as on the cage. `beside`, if given, is run beside the collapses (on the
  // helper thread where there is one, and on this one after them otherwise); it must not touch
  // this cage or its guard.
  void shrink_round(const RoundParams& round, const ModelSurface& model, const std::function<void()>& beside = {}) {
    const Guard::Clearance clear(guard_, round.face_clearance);
    const std::size_t count = round.count;
    const double quality = quality_angle(params_);
    split_longest_edges(static_cast<std::size_t>(round.refine * count), model, round.keep_angles);
    flow(model);
    if (beside) {
      helper_.share(2, [&](std::size_t k, int) {
        if (k == 0) {
          collapse_least_volume(count, quality, model);
        } else {
          beside();
        }
      });
    } else {
      collapse_least_volume(count, quality, model);
    }
    flow(model);
    for (std::uint32_t repair = 0; repair < round.angle_repair_rounds; ++repair) {
      const bool any = flip_for_angles(quality) | relax(model, quality) | trade_for_angles(quality, model);
      if (!any) break;
      flow(model);
    }
  }

  // Splits the longest edges at their midpoints, longest first, until the cage has `count`
  // vertices (a split leaves the surface as it was; the guard still checks it). `keep_angles`:
  // only splits whose four triangles have no angle under the rule, or under the smaller of the
  // two replaced faces' smallest angles where that was under it already.
  void split_longest_edges(std::size_t count, const ModelSurface& model, bool keep_angles = false) {
    while (live_vertices() < count) {
      std::vector<std::pair<double, TriMesh::EdgeHandle>> edges;
      for (auto e : m_.edges()) edges.emplace_back(m_.calc_edge_length(e), e);
      std::stable_sort(edges.begin(), edges.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
      bool any = false;
      // At most a third of the edges per round, so that the longest are split first.
      const std::size_t round = std::max<std::size_t>(1, edges.size() / 3);
      for (std::size_t i = 0; i < round && live_vertices() < count; ++i) {
        const auto e = edges[i].second;
        const auto h = m_.halfedge_handle(e, 0);
        // The split adds an edge at the two vertices across the edge.
        const VH c = m_.to_vertex_handle(m_.next_halfedge_handle(h));
        const VH d = m_.to_vertex_handle(m_.next_halfedge_handle(m_.opposite_halfedge_handle(h)));
        if (m_.valence(c) >= params_.max_valence || m_.valence(d) >= params_.max_valence) continue;
        const OpenMesh::Vec3d pa = m_.point(m_.from_vertex_handle(h)), pb = m_.point(m_.to_vertex_handle(h));
        const OpenMesh::Vec3d mid = 0.5 * (pa + pb);
        if (keep_angles) {
          const OpenMesh::Vec3d pc = m_.point(c), pd = m_.point(d);
          const double was = std::min({quality_angle(params_), smallest_angle(pa, pb, pc), smallest_angle(pb, pa, pd)});
          if (smallest_angle_after_split(pa, pb, pc, pd, mid) < was) continue;
        }
        any |= split_at(e, mid, model);
      }
      if (!any) return;
    }
  }

  // What collapsing the from-vertex of `h` into its to-vertex, the merged vertex put at `x`,
  // does before the guard: the volume it adds (negative: removes), and whether it is allowed
  // (`collapse_allowed`) and keeps the shape (`collapse_keeps_shape`).
  std::pair<double, bool> collapse_effect(TriMesh::HalfedgeHandle h, const OpenMesh::Vec3d& x, double quality,
                                          bool valence_rule = true) const {
    if (!collapse_allowed(h, valence_rule)) return {0.0, false};
    return {collapse_volume(h, x), collapse_keeps_shape(h, x, quality)};
  }

  // Whether the collapse of the from-vertex of `h` into its to-vertex may be tried at all: never
  // two corners of one solid, and (`valence_rule`) the valence limit holds unless an end was
  // over it already.
  bool collapse_allowed(TriMesh::HalfedgeHandle h, bool valence_rule = true) const {
    const VH a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
    const int ca = m_.property(corner_of_, a), cb = m_.property(corner_of_, b);
    if (ca >= 0 && ca == cb) return false;
    return !valence_rule ||
           merged_valence(a, b) <= std::max<std::size_t>({params_.max_valence, m_.valence(a), m_.valence(b)});
  }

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
  double collapse_volume(TriMesh::HalfedgeHandle h, const OpenMesh::Vec3d& x) const {
    double change = 0.0;
    each_fan_face(h, x, [&](const auto& p, const auto& q, bool) {
      change += (OpenMesh::dot(q[0], OpenMesh::cross(q[1], q[2])) - OpenMesh::dot(p[0], OpenMesh::cross(p[1], p[2]))) / 6.0;
    });
    return change;
  }

  // Whether the collapse of `h` with the merged vertex at `x` keeps the shape: no face of the
  // two fans turns over or becomes a cap, and none gets an angle under `quality` unless the
  // fans had one as small.
  //
  // The angles are compared with the rule by their cosines (`compare_smallest_angle`, the same
  // answers): the fans' smallest angle is needed only where it is under `quality`.
  bool collapse_keeps_shape(TriMesh::HalfedgeHandle h, const OpenMesh::Vec3d& x, double quality) const {
    const AngleBound rule(quality), cap(cap_);
    double before = quality;  // the smaller of the rule and the fans' smallest angle
    bool upright = true, capped = false;
    // The faces that stay, after the collapse.
    using Corners = std::array<OpenMesh::Vec3d, 3>;
    std::vector<Corners> stay;
    stay.reserve(16);
    each_fan_face(h, x, [&](const Corners& p, const Corners& q, bool both) {
      if (compare_smallest_angle(p[0], p[1], p[2], rule) < 0) before = std::min(before, smallest_angle(p[0], p[1], p[2]));
      if (both || capped || !upright) return;  // the two faces along the edge vanish
      capped = is_cap_triangle(q[0], q[1], q[2], cap);
      upright = OpenMesh::dot(OpenMesh::cross(p[1] - p[0], p[2] - p[0]), OpenMesh::cross(q[1] - q[0], q[2] - q[0])) > 0.0;
      stay.push_back(q);
    });
    if (capped || !upright) return false;
    const AngleBound floor(before);
    const auto above = [&](const Corners& q) { return compare_smallest_angle(q[0], q[1], q[2], floor) >= 0; };
    return std::all_of(stay.begin(), stay.end(), above);
  }

  // Where collapsing the from-vertex of `h` into its to-vertex puts the merged vertex: 0 at the
  // to-vertex, 1 at the midpoint, 2 and on at `collapse_lifts` of the edge's length above the
  // midpoint, along the ends' outward normal (a collapse that clears the model by adding
  // volume, for the flow to take back).
  OpenMesh::Vec3d collapse_point(TriMesh::HalfedgeHandle h, int where) const {
    if (where > 1 && static_cast<std::size_t>(where - 2) >= params_.collapse_lifts.size())
      throw std::invalid_argument("improve: a collapse placement past collapse_lifts");
    const VH a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
    if (where == 0) return m_.point(b);
    const OpenMesh::Vec3d mid = 0.5 * (m_.point(a) + m_.point(b));
    if (where == 1) return mid;
    const OpenMesh::Vec3d n = volume_gradient(a) + volume_gradient(b);
    if (!(n.norm() > 0.0)) return mid;
    return mid + params_.collapse_lifts[where - 2] * (m_.point(b) - m_.point(a)).norm() * n / n.norm();
  }

  // Collapses edges, the one that adds the least volume first, until the cage has `count`
  // vertices or the guard refuses every collapse left, in the passes of `collapse_passes` while
  // the cage is above the count (by default: at the ends and the midpoint under the angle rule
  // of `collapse_keeps_shape`; then with the merged vertex also above the midpoint; last with
  // no angle rule: the cage's count is the user's to choose). A refused collapse is tried again
  // only after the fans of its ends have changed.
  void collapse_least_volume(std::size_t count, double quality, const ModelSurface& model) {
    const int placements = most_placements();
    for (const CollapsePass& pass : params_.collapse_passes) {
      const double rule = pass.angle_rule ? quality : 0.0;
      const int most_places = static_cast<int>(pass.placements);
      if (most_places < 1 || most_places > placements)
        throw std::invalid_argument("improve: a collapse pass with placements past collapse_lifts");
      std::vector<std::uint32_t> stamp(m_.n_vertices(), 0);
      // What is known of each collapse, by halfedge and placement: found for the halfedge's
      // ends as they were then (`a`, `b`, with their stamps), so found again when those change.
      // No collapse adds a halfedge, and one from a to b is the only one. Its volume change is
      // found for every collapse allowed (`collapse_allowed`), the rest only when it is tried
      // (most never are), each -1 until then: `shape`, whether it keeps the shape
      // (`collapse_keeps_shape`), and `clear`, whether the merged vertex keeps the floor (1 from
      // the start at an end, where = 0).
      struct Known {
        int a = -1, b = -1;
        std::uint32_t stamp_a, stamp_b;
        double change;
        bool allowed, refused;
        int shape, clear;
      };
      std::vector<Known> known(placements * m_.n_halfedges());
      const auto at = [&](TriMesh::HalfedgeHandle h, int where) -> Known& { return known[placements * h.idx() + where]; };
      const auto stale = [&](const Known& k, TriMesh::HalfedgeHandle h) {
        const VH a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
        return k.a != a.idx() || k.b != b.idx() || k.stamp_a != stamp[a.idx()] || k.stamp_b != stamp[b.idx()];
      };
      struct Option {
        double change;
        TriMesh::HalfedgeHandle h;
        int where;  // as `collapse_point`
      };
      // The options in the order they are tried: by the volume they add, then by halfedge and
      // placement.
      const auto before = [](const Option& p, const Option& q) {
        return p.change != q.change ? p.change < q.change : p.h.idx() != q.h.idx() ? p.h.idx() < q.h.idx() : p.where < q.where;
      };
      // Appends to `into` the collapses along `h` that may be tried (the midpoint and the points
      // above it once per edge), each found again where what is known of it is stale.
      const auto offer = [&](TriMesh::HalfedgeHandle h, std::vector<Option>& into) {
        const VH a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
        const int places = h.idx() % 2 == 1 ? 1 : most_places;
        for (int where = 0; where < places; ++where) {
          Known& k = at(h, where);
          if (stale(k, h)) {
            const bool allowed = collapse_allowed(h);
            const double change = allowed ? collapse_volume(h, collapse_point(h, where)) : 0.0;
            k = {a.idx(), b.idx(), stamp[a.idx()], stamp[b.idx()], change, allowed, false, -1, where == 0 ? 1 : -1};
          }
          if (k.allowed && !k.refused && k.shape != 0 && k.clear != 0) into.push_back({k.change, h, where});
        }
      };
      // Every collapse that may be tried, kept in order: after each collapse, those it made
      // stale (along the halfedges at the merged vertex and its neighbours, whose stamps it
      // moves) and those found out since are dropped, and the first are offered again.
      std::vector<Option> options, fresh;
      for (auto h : m_.halfedges()) offer(h, options);
      std::sort(options.begin(), options.end(), before);
      std::vector<std::uint32_t> offered(m_.n_halfedges(), 0);
      std::uint32_t round = 0;
      while (live_vertices() > count) {
        VH merged;
        for (const Option& o : options) {
          if (!m_.is_collapse_ok(o.h)) continue;
          const VH a = m_.from_vertex_handle(o.h), b = m_.to_vertex_handle(o.h);
          const OpenMesh::Vec3d x = collapse_point(o.h, o.where);
          Known& k = at(o.h, o.where);
          if (k.shape < 0) k.shape = collapse_keeps_shape(o.h, x, rule);
          if (k.shape && k.clear < 0) k.clear = !model.nearer_than(to_cgal(x), params_.tighten_gap_length);
          if (!k.shape || !k.clear) continue;
          if (guard_.judge(Guard::collapsed(m_, o.h, x, {m_.point(a), m_.point(b)}))) {
            m_.collapse(o.h);
            m_.set_point(b, x);
            ++counts_.collapses;
            merged = b;
            break;
          }
          ++counts_.refused_collapses;
          k.refused = true;
        }
        if (!merged.is_valid()) break;
        std::vector<VH> touched = {merged};
        for (VH w : m_.vv_range(merged)) touched.push_back(w);
        for (VH w : touched) ++stamp[w.idx()];
        options.erase(std::remove_if(options.begin(), options.end(),
                                     [&](const Option& o) {
                                       if (m_.status(m_.edge_handle(o.h)).deleted()) return true;
                                       const Known& k = at(o.h, o.where);
                                       return stale(k, o.h) || k.refused || k.shape == 0 || k.clear == 0;
                                     }),
                      options.end());
        ++round;
        fresh.clear();
        for (VH w : touched)
          for (auto h : m_.voh_range(w))
            for (auto g : {h, m_.opposite_halfedge_handle(h)})
              if (offered[g.idx()] != round) {
                offered[g.idx()] = round;
                offer(g, fresh);
              }
        std::sort(fresh.begin(), fresh.end(), before);
        const std::size_t kept = options.size();
        options.insert(options.end(), fresh.begin(), fresh.end());
        std::inplace_merge(options.begin(), options.begin() + kept, options.end(), before);
      }
      if (live_vertices() <= count) return;
    }
  }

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
  void flow(const ModelSurface& model) {
    const Guard::FixedConnectivity fixed(guard_, m_);  // the flow only moves vertices
    const double floor = params_.tighten_gap_length;
    const double quality = quality_angle(params_);
    std::vector<char> stuck(m_.n_vertices(), 0);
    const double vertices = static_cast<double>(live_vertices());  // the flow keeps the count
    double cage_volume = volume();
    for (std::uint32_t sweep = 0; sweep < params_.shrink_sweeps; ++sweep) {
      // The least gain worth a try this sweep (`shrink_plan`): under it at every vertex, the
      // sweep would gain under `shrink_min_gain` of the volume.
      const double least_gain = params_.shrink_min_gain * cage_volume / vertices;
      std::vector<std::pair<double, VH>> order;
      for (auto v : m_.vertices()) order.emplace_back(near_of(v, model).distance, v);
      std::stable_sort(order.begin(), order.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
      const auto next_after = [&](std::size_t i) {
        while (i < order.size() && stuck[order[i].second.idx()]) ++i;
        return i;
      };
      double gained = 0.0;
      // Makes the move `plan` of `v`, if any, and marks who may move next.
      const auto make = [&](VH v, const Plan& plan) {
        counts_.moves += plan.moves;
        counts_.refused_moves += plan.refused;
        if (plan.moved) {
          m_.set_point(v, plan.to);
          near_[v.idx()] = plan.near;
        }
        if (plan.gain > 0.0) {
          gained += plan.gain;
          for (VH w : m_.vv_range(v)) stuck[w.idx()] = 0;
        } else {
          stuck[v.idx()] = 1;
        }
      };
      // The vertices next in the sweep (positions in `order`), planned at once, made in order
      // while each plan still holds; the sweep goes on after the last made. A plan not made
      // yet is kept (`ahead`, with the count of moves made in the sweep when it was made; `log`,
      // those moves with their fans' boxes), and used when its turn comes if it still holds.
      std::vector<std::optional<std::pair<Plan, std::size_t>>> ahead(order.size());
      std::vector<std::pair<VH, CGAL::Bbox_3>> log;
      // Whether the plan at `at` still holds: no move made since it was planned was beside its
      // vertex or had faces within a region its judgements looked at.
      const auto holds = [&](std::size_t at) {
        const auto& [plan, since] = *ahead[at];
        const VH v = order[at].second;
        return std::none_of(log.begin() + since, log.end(), [&](const auto& m) {
          return plan.whole || CGAL::do_overlap(m.second, plan.reach) || m_.find_halfedge(m.first, v).is_valid();
        });
      };
      std::vector<std::size_t> next, wanted;
      for (std::size_t i = next_after(0); i < order.size();) {
        next = {i};
        while (next.size() < (helper_.running() ? kPlannedAtOnce : 1) && next_after(next.back() + 1) < order.size())
          next.push_back(next_after(next.back() + 1));
        wanted.clear();
        for (std::size_t at : next)
          if (!ahead[at] || !holds(at)) wanted.push_back(at);
        helper_.share(wanted.size(), [&](std::size_t k, int thread) {
          const std::size_t at = wanted[k];
          ahead[at].emplace(shrink_plan(order[at].second, model, floor, quality, least_gain,
                                        thread == 0 ? guard_.scratch() : spare_),
                            log.size());
        });
        std::size_t last = i;
        for (std::size_t k = 0; k < next.size(); ++k) {
          const std::size_t at = next[k];
          // Still the next in the sweep (a move lets its neighbours move again), and not changed
          // by a move made since it was planned (the first was planned on the cage as it is).
          if (k > 0 && (next_after(last + 1) != at || !holds(at))) break;
          const VH v = order[at].second;
          const Plan plan = std::move(ahead[at]->first);
          ahead[at].reset();
          if (plan.moved) log.emplace_back(v, fan_box(v, plan.to));
          make(v, plan);
          last = at;
        }
        i = next_after(last + 1);
      }
      cage_volume = volume();
      if (gained <= params_.shrink_min_gain * cage_volume) break;
    }
  }

  // How many vertices the flow plans at once with a helper thread (ours: 4 gave the
  // octopus's improvement 0.97 of the time of 2, medians of 15; 6 was slower).
  static constexpr std::size_t kPlannedAtOnce = 4;

  // The box of the faces around `v` where they are and with `v` at `x`.
  CGAL::Bbox_3 fan_box(VH v, const OpenMesh::Vec3d& x) const {
    CGAL::Bbox_3 box = to_cgal(x).bbox() + to_cgal(m_.point(v)).bbox();
    for (VH w : m_.vv_range(v)) box += to_cgal(m_.point(w)).bbox();
    return box;
  }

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
                   Guard::Scratch& scratch) {
    Plan plan;
    scratch.reach = CGAL::Bbox_3();
    scratch.whole = false;
    // The plan, with what its judgements looked at.
    const auto planned = [&] {
      plan.reach = scratch.reach;
      plan.whole = scratch.whole;
      return plan;
    };
    const OpenMesh::Vec3d p = m_.point(v);
    const Point nearest = near_now(v, model).nearest;
    const OpenMesh::Vec3d toward = OpenMesh::Vec3d(nearest.x(), nearest.y(), nearest.z()) - p;
    const double room = toward.norm() - floor;
    const OpenMesh::Vec3d g = volume_gradient(v);
    const double slope = g.norm();
    // No step gains more than the room times the gradient's length.
    if (!(room > 0.0) || !(slope > 0.0) || !(room * slope >= least_gain)) return planned();
    const AngleBound fan_quality(std::min(quality, fan_min_angle(v)));
    const std::vector<OpenMesh::Vec3d> normals = fan_normals(v);
    // Whether the rules and the guard accept a move of `v` to `x`.
    const auto accepted = [&](const OpenMesh::Vec3d& x) {
      if (none_turned(v, normals, &x) && fan_angles_above(v, fan_quality, true, &x) && !has_cap_around(v, cap_, &x) &&
          guard_.accepts_move_to(m_, v, x, scratch)) {
        ++plan.moves;
        return true;
      }
      ++plan.refused;
      return false;
    };
    std::vector<OpenMesh::Vec3d> ways = {-g / slope, toward / toward.norm()};
    const std::vector<OpenMesh::Vec3d> along = slides(g, normals);
    ways.insert(ways.end(), along.begin(), along.end());
    for (const OpenMesh::Vec3d& u : ways) {
      if (!(OpenMesh::dot(g, u) < 0.0) || !accepted(p + room * params_.flow_first_step * u)) continue;
      double step = room * params_.flow_first_step;
      for (const double fraction : params_.flow_longer_steps) {
        const double longer = room * fraction;
        if (accepted(p + longer * u)) {
          step = longer;
          break;
        }
      }
      plan.moved = true;
      plan.to = p + step * u;
      plan.gain = -OpenMesh::dot(g, step * u);
      plan.near = near_at(plan.to, model);
      return planned();
    }
    return planned();
  }

  // A slide moves a vertex within the plane of one face of its fan, so that this face keeps
  // its plane and cannot tilt into the model, while the others tilt: the way out for a vertex
  // whose faces touch the model near their far edges, where any move down the gradient tilts
  // one of them into it.
  //
  // The unit directions down the gradient `g` within the plane of each face of a fan (`normals`,
  // as `fan_normals`), fastest first, among those that remove volume at `shrink_slide_min_rate`
  // of the gradient's rate or more.
  std::vector<OpenMesh::Vec3d> slides(const OpenMesh::Vec3d& g, const std::vector<OpenMesh::Vec3d>& normals) const {
    std::vector<std::pair<double, OpenMesh::Vec3d>> rated;
    for (const OpenMesh::Vec3d& n : normals) {
      if (!(n.norm() > 0.0)) continue;
      const OpenMesh::Vec3d k = n / n.norm();
      const OpenMesh::Vec3d d = -g + OpenMesh::dot(g, k) * k;
      if (!(d.norm() > 0.0)) continue;
      const double rate = d.norm() / g.norm();  // -g . (d / |d|) / |g|
      if (rate > params_.shrink_slide_min_rate) rated.emplace_back(rate, d / d.norm());
    }
    std::stable_sort(rated.begin(), rated.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    std::vector<OpenMesh::Vec3d> out;
    for (const auto& r : rated) out.push_back(r.second);
    return out;
  }

  // Flips each edge beside a triangle with an angle under `quality` where the flip raises the
  // smallest angle of the two triangles, raises no vertex over the valence limit and the guard
  // accepts. True if any was kept.
  bool flip_for_angles(double quality) {
    bool any = false;
    for (auto e : m_.edges()) {
      if (m_.status(e).deleted() || !m_.is_flip_ok(e)) continue;
      const auto h = m_.halfedge_handle(e, 0), o = m_.halfedge_handle(e, 1);
      const VH a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
      const VH c = m_.to_vertex_handle(m_.next_halfedge_handle(h)), d = m_.to_vertex_handle(m_.next_halfedge_handle(o));
      const double now = std::min(smallest_angle(m_.point(a), m_.point(b), m_.point(c)),
                                  smallest_angle(m_.point(b), m_.point(a), m_.point(d)));
      if (now >= quality) continue;
      if (m_.valence(c) >= params_.max_valence || m_.valence(d) >= params_.max_valence) continue;
      const double flipped = std::min(smallest_angle(m_.point(c), m_.point(d), m_.point(b)),
                                      smallest_angle(m_.point(d), m_.point(c), m_.point(a)));
      if (!(flipped > now)) continue;
      m_.flip(e);
      if (!has_cap_around(c, cap_) && !has_cap_around(d, cap_) && guard_.accepts(m_, {c, d})) {
        ++counts_.flips;
        any = true;
      } else {
        m_.flip(e);
        ++counts_.refused_flips;
      }
    }
    return any;
  }

  // For each triangle with an angle under `quality`, worst first: its shortest edge collapsed
  // (at either end, the midpoint or above it, as `collapse_point`) where that raises the smallest angle around it and the
  // guard accepts (flips at the merged vertex bring its valence back under the limit), and the
  // vertex paid back by splitting the longest edge whose halves keep
  // every angle at `quality` or above (so the count stays). True if any was kept.
  bool trade_for_angles(double quality, const ModelSurface& model) {
    std::vector<std::pair<double, TriMesh::FaceHandle>> bad;
    for (auto f : m_.faces()) {
      const auto c = corners(m_, f);
      const double a = smallest_angle(m_.point(c[0]), m_.point(c[1]), m_.point(c[2]));
      if (a < quality) bad.emplace_back(a, f);
    }
    std::stable_sort(bad.begin(), bad.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    bool any = false;
    for (const auto& [angle, f] : bad) {
      if (m_.status(f).deleted()) continue;
      // The shortest edge of f.
      auto h = m_.halfedge_handle(f), shortest = h;
      for (int k = 0; k < 3; ++k, h = m_.next_halfedge_handle(h))
        if (m_.calc_edge_length(h) < m_.calc_edge_length(shortest)) shortest = h;
      const TriMesh backup = m_;
      const EditCounts counted = counts_;
      bool collapsed = false;
      for (auto g : {shortest, m_.opposite_halfedge_handle(shortest)}) {
        for (int where = 0; where < most_placements() && !collapsed; ++where) {
          if (!m_.is_collapse_ok(g)) continue;
          const OpenMesh::Vec3d x = collapse_point(g, where);
          const auto [change, ok] = collapse_effect(g, x, 0.0, false);
          if (!ok || (where > 0 && model.nearer_than(to_cgal(x), params_.tighten_gap_length))) continue;
          const VH a = m_.from_vertex_handle(g), b = m_.to_vertex_handle(g);
          const OpenMesh::Vec3d was_a = m_.point(a), was_b = m_.point(b);
          const TriMesh before = m_;
          m_.collapse(g);
          m_.set_point(b, x);
          bool kept = fan_min_angle(b) > angle && guard_.accepts(m_, {b}, {was_a, was_b});
          // The merged vertex takes both ends' edges: flips bring it back under the limit.
          while (kept && m_.valence(b) > params_.max_valence) kept = lower_valence(b, cap_);
          if (kept && fan_min_angle(b) > angle) {
            ++counts_.collapses;
            collapsed = true;
          } else {
            m_ = before;
            ++counts_.refused_collapses;
          }
        }
        if (collapsed) break;
      }
      if (!collapsed) continue;
      if (split_cleanly(quality, model)) {
        any = true;
      } else {
        m_ = backup;
        counts_ = counted;
      }
    }
    return any;
  }

  // Splits the longest edge whose split keeps the four new triangles' angles at `quality` or
  // above, keeps the valence limit and the floor, and the guard accepts. True if one was.
  bool split_cleanly(double quality, const ModelSurface& model) {
    std::vector<std::pair<double, TriMesh::EdgeHandle>> edges;
    for (auto e : m_.edges()) edges.emplace_back(m_.calc_edge_length(e), e);
    std::stable_sort(edges.begin(), edges.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    for (const auto& [_, e] : edges) {
      const auto h = m_.halfedge_handle(e, 0);
      const VH a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
      const VH c = m_.to_vertex_handle(m_.next_halfedge_handle(h));
      const VH d = m_.to_vertex_handle(m_.next_halfedge_handle(m_.opposite_halfedge_handle(h)));
      if (m_.valence(c) >= params_.max_valence || m_.valence(d) >= params_.max_valence) continue;
      const OpenMesh::Vec3d pa = m_.point(a), pb = m_.point(b), pc = m_.point(c), pd = m_.point(d);
      const OpenMesh::Vec3d mid = 0.5 * (pa + pb);
      if (smallest_angle_after_split(pa, pb, pc, pd, mid) < quality) continue;
      if (split_at(e, mid, model)) return true;
    }
    return false;
  }

  // Splits edge `e` at `mid` (its midpoint) if that keeps the floor and the guard accepts.
  bool split_at(TriMesh::EdgeHandle e, const OpenMesh::Vec3d& mid, const ModelSurface& model) {
    if (model.nearer_than(to_cgal(mid), params_.tighten_gap_length)) return false;
    // Judged before it is made, so a refusal costs no copy of the cage.
    if (!guard_.judge(Guard::split(m_, e, mid))) {
      ++counts_.refused_splits;
      return false;
    }
    const VH w = m_.add_vertex(mid);
    m_.property(corner_of_, w) = -1;
    m_.split_edge(e, w);
    ++counts_.splits;
    return true;
  }

  // Tangential relaxation: each vertex with an angle under `quality` around it moves toward the
  // centre of its neighbours, in its tangent plane (across the volume gradient), the whole way
  // or part of it, or the same lifted outward along the gradient, where that raises the smallest
  // angle around it, keeps it at the floor or farther from the model, turns no face over and the
  // guard accepts. True if any moved.
  bool relax(const ModelSurface& model, double quality) {
    const double floor = params_.tighten_gap_length;
    bool any = false;
    for (auto v : m_.vertices()) {
      const double before = fan_min_angle(v);
      if (before >= quality) continue;
      const AngleBound above(before);
      const OpenMesh::Vec3d p = m_.point(v), g = volume_gradient(v);
      if (!(g.norm() > 0.0)) continue;
      const OpenMesh::Vec3d n = g / g.norm();
      OpenMesh::Vec3d centre(0, 0, 0);
      int k = 0;
      for (VH w : m_.vv_range(v)) centre += m_.point(w), ++k;
      OpenMesh::Vec3d d = centre / k - p;
      d -= OpenMesh::dot(d, n) * n;
      const std::vector<OpenMesh::Vec3d> normals = fan_normals(v);
      // (step toward the centre, lift outward along the gradient), both in units of the whole
      // way, from `relax_tries`: a vertex whose faces would cut the model on the way may still
      // go part of it, or go a little outward.
      for (const auto& [step, lift] : params_.relax_tries) {
        const OpenMesh::Vec3d x = p + step * d + lift * d.norm() * n;
        if (model.nearer_than(to_cgal(x), floor)) continue;
        m_.set_point(v, x);
        if (none_turned(v, normals) && fan_angles_above(v, above, false) && !has_cap_around(v, cap_) &&
            guard_.accepts_move(m_, v, p)) {
          ++counts_.moves;
          any = true;
          break;
        }
        m_.set_point(v, p);
        ++counts_.refused_moves;
      }
    }
    return any;
  }

  // The volume the cage encloses.
  double volume() const {
    double six = 0.0;
    for (auto f : m_.faces()) {
      const auto c = corners(m_, f);
      six += OpenMesh::dot(m_.point(c[0]), OpenMesh::cross(m_.point(c[1]), m_.point(c[2])));
    }
    return six / 6.0;
  }

  // ---- Guarded steps both use -------------------------------------------------------------

  // Collapses the from-vertex of `h` into its to-vertex if that is allowed (never two corners
  // of one solid), the rules of `rules` accept it and the guard does. `NeedleTest::Guard`, ours,
  // everywhere but the paper profile's needle step: the collapse makes no cap and no new
  // high-valence vertex. The paper's readings (2.5, Fig. 7) in place of those, the merged vertex
  // C moving onto the fixed vertex B: `PaperOutside`, valid when B lies on or outside the plane
  // of every face around C that does not contain B (`only_adds_volume`), so that every new face
  // lies on or outside the old cage; `PaperNoFold`, valid when no new face turns over
  // (`keeps_orientation`); `PaperPurpose`, the guard alone.
  bool try_collapse(TriMesh::HalfedgeHandle h, NeedleTest rules = NeedleTest::Guard) {
    if (!h.is_valid() || !m_.is_collapse_ok(h)) return false;
    const VH from = m_.from_vertex_handle(h), kept = m_.to_vertex_handle(h);
    const int ca = m_.property(corner_of_, from), cb = m_.property(corner_of_, kept);
    if (ca >= 0 && ca == cb) return false;
    const bool paper = rules != NeedleTest::Guard;
    if ((rules == NeedleTest::PaperOutside && !only_adds_volume(h)) ||
        (rules == NeedleTest::PaperNoFold && !keeps_orientation(h))) {
      ++counts_.refused_collapses;
      return false;
    }
    const std::size_t valence_limit = std::max<std::size_t>({params_.max_valence, m_.valence(from), m_.valence(kept)});
    // Judged before it is made.
    const Guard::Proposal change = Guard::collapsed(m_, h, m_.point(kept), {m_.point(from)});
    const bool rules_accept = paper || (merged_valence(from, kept) <= valence_limit && !adds_cap(change));
    if (rules_accept && guard_.judge(change)) {
      m_.collapse(h);
      guard_.collapsed_at(m_, change.replaced.faces());
      ++counts_.collapses;
      return true;
    }
    ++counts_.refused_collapses;
    return false;
  }

  // Collapses `v` into whichever neighbour the rules and the guard accept, nearest first.
  bool collapse_into_any(VH v) {
    std::vector<std::pair<double, VH>> neighbours;
    for (VH n : m_.vv_range(v)) neighbours.emplace_back((m_.point(n) - m_.point(v)).sqrnorm(), n);
    std::sort(neighbours.begin(), neighbours.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (const auto& [_, n] : neighbours)
      if (try_collapse(m_.find_halfedge(v, n))) return true;
    return false;
  }

  std::size_t live_vertices() const {
    std::size_t n = 0;
    for (auto v : m_.vertices()) n += !m_.status(v).deleted();
    return n;
  }

  // ---- Measures of the mesh ---------------------------------------------------------------

  // The largest angle of face `f` and the halfedge opposite it.
  std::pair<double, TriMesh::HalfedgeHandle> largest_angle(TriMesh::FaceHandle f) const {
    auto h = m_.halfedge_handle(f);
    std::pair<double, TriMesh::HalfedgeHandle> best{-1.0, h};
    for (int k = 0; k < 3; ++k, h = m_.next_halfedge_handle(h)) {
      const VH apex = m_.to_vertex_handle(m_.next_halfedge_handle(h));
      const double angle = corner_angle(m_.point(apex), m_.point(m_.from_vertex_handle(h)), m_.point(m_.to_vertex_handle(h)));
      if (angle > best.first) best = {angle, h};
    }
    return best;
  }

  double largest_around(VH v) const {
    double worst = 0.0;
    for (auto f : m_.vf_range(v)) worst = std::max(worst, largest_angle(f).first);
    return worst;
  }

  std::size_t caps_around(VH v, double cap) const {
    std::size_t n = 0;
    for (auto f : m_.vf_range(v)) n += is_cap(largest_angle(f).first, cap);
    return n;
  }

  // Caps among the (one or two) faces on either side of halfedge `h`.
  std::size_t caps_beside(TriMesh::HalfedgeHandle h, double cap) const {
    std::size_t n = 0;
    for (auto g : {h, m_.opposite_halfedge_handle(h)})
      if (!m_.is_boundary(g)) n += is_cap(largest_angle(m_.face_handle(g)).first, cap);
    return n;
  }

  // The valence of the vertex that collapsing the edge between `a` and `b` leaves: the edges of
  // both ends but the one between them and the two that the vanishing faces share (the
  // collapse allowed: `is_collapse_ok`).
  std::size_t merged_valence(VH a, VH b) const { return m_.valence(a) + m_.valence(b) - 4; }

  // Whether a face that `change` adds is a cap (as `is_cap_triangle` decides).
  bool adds_cap(const Guard::Proposal& change) const {
    const AngleBound cap(cap_);
    for (const auto& c : change.added)
      if (is_cap_triangle(change.at(c[0]), change.at(c[1]), change.at(c[2]), cap)) return true;
    return false;
  }

  // Whether a face around `v` (at `*x` if given) is a cap: `is_cap(largest_angle(f).first, cap)`
  // for one of them, as `is_cap_triangle` decides.
  bool has_cap_around(VH v, double cap, const OpenMesh::Vec3d* x = nullptr) const {
    const AngleBound bound(cap);
    for (auto f : m_.vf_range(v)) {
      const auto c = corners(m_, f);
      if (is_cap_triangle(at(c[0], v, x), at(c[1], v, x), at(c[2], v, x), bound)) return true;
    }
    return false;
  }

  // Flipping `e` helps a cap whose largest angle is `largest` when both new triangles have a
  // smaller largest angle.
  bool flip_removes_cap(TriMesh::EdgeHandle e, double largest) const {
    const auto h = m_.halfedge_handle(e, 0), o = m_.halfedge_handle(e, 1);
    const auto& a = m_.point(m_.from_vertex_handle(h));
    const auto& b = m_.point(m_.to_vertex_handle(h));
    const auto& c = m_.point(m_.to_vertex_handle(m_.next_halfedge_handle(h)));
    const auto& d = m_.point(m_.to_vertex_handle(m_.next_halfedge_handle(o)));
    const auto max_angle = [](const auto& x, const auto& y, const auto& z) {
      return std::max({corner_angle(x, y, z), corner_angle(y, z, x), corner_angle(z, x, y)});
    };
    return std::max(max_angle(c, d, b), max_angle(d, c, a)) < largest;
  }

  std::vector<TriMesh::FaceHandle> faces_snapshot() const {
    std::vector<TriMesh::FaceHandle> faces;
    for (auto f : m_.faces()) faces.push_back(f);
    return faces;
  }

  // Edge (a, b) between faces (a, b, c) and (b, a, d): concave when d lies outside the plane
  // of (a, b, c), decided exactly.
  bool concave(TriMesh::EdgeHandle e) const {
    const auto h = m_.halfedge_handle(e, 0), o = m_.halfedge_handle(e, 1);
    const Point a = to_cgal(m_.point(m_.from_vertex_handle(h))), b = to_cgal(m_.point(m_.to_vertex_handle(h)));
    const Point c = to_cgal(m_.point(m_.to_vertex_handle(m_.next_halfedge_handle(h))));
    const Point d = to_cgal(m_.point(m_.to_vertex_handle(m_.next_halfedge_handle(o))));
    return CGAL::orientation(a, b, c, d) == CGAL::POSITIVE;
  }

  // Collapsing the from-vertex C of `h` into its to-vertex B turns each face (C, X, Y) around C
  // that does not contain B into (B, X, Y), sweeping the tetrahedron (C, X, Y, B). That face
  // lies on or outside the old cage there when B is on or outside the plane of (C, X, Y)
  // (faces run counter-clockwise seen from outside; decided exactly, as `concave`). True when
  // this holds for every such face: the collapse only adds volume.
  bool only_adds_volume(TriMesh::HalfedgeHandle h) const {
    const VH c = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
    const Point fixed = to_cgal(m_.point(b));
    for (auto f : m_.vf_range(c)) {
      const auto k = corners(m_, f);
      if (k[0] == b || k[1] == b || k[2] == b) continue;
      if (CGAL::orientation(to_cgal(m_.point(k[0])), to_cgal(m_.point(k[1])), to_cgal(m_.point(k[2])), fixed) ==
          CGAL::NEGATIVE)
        return false;
    }
    return true;
  }

  // Collapsing the from-vertex C of `h` into its to-vertex B turns each face (C, X, Y) around C
  // that does not contain B into (B, X, Y). True when every such face keeps its side: its
  // normal after is within 90 degrees of its normal before (the collapse folds no face over).
  bool keeps_orientation(TriMesh::HalfedgeHandle h) const {
    const VH c = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
    const OpenMesh::Vec3d& to = m_.point(b);
    for (auto f : m_.vf_range(c)) {
      const auto k = corners(m_, f);
      if (k[0] == b || k[1] == b || k[2] == b) continue;
      std::array<OpenMesh::Vec3d, 3> p = {m_.point(k[0]), m_.point(k[1]), m_.point(k[2])};
      const OpenMesh::Vec3d before = OpenMesh::cross(p[1] - p[0], p[2] - p[0]);
      for (int i = 0; i < 3; ++i)
        if (k[i] == c) p[i] = to;
      if (!(OpenMesh::dot(before, OpenMesh::cross(p[1] - p[0], p[2] - p[0])) > 0.0)) return false;
    }
    return true;
  }

  // The smallest angle of the two triangles that flipping `e` would make.
  double flipped_min_angle(TriMesh::EdgeHandle e) const {
    const auto h = m_.halfedge_handle(e, 0), o = m_.halfedge_handle(e, 1);
    const auto& a = m_.point(m_.from_vertex_handle(h));
    const auto& b = m_.point(m_.to_vertex_handle(h));
    const auto& c = m_.point(m_.to_vertex_handle(m_.next_halfedge_handle(h)));
    const auto& d = m_.point(m_.to_vertex_handle(m_.next_halfedge_handle(o)));
    return std::min(min_angle(c, d, b), min_angle(d, c, a));
  }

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

}  // namespace

// ---- The editor over the bridge ----------------------------------------------------------

// An editor's cage with what belongs to it: the guard, the helper thread, the counts, and the
// operations working on them.
struct CageEditor::State {
  State(TriMesh cage, OpenMesh::VPropHandleT<int> corner_of_, const ModelSurface& model_,
        std::unique_ptr<Guard> guard_, const EditorParams& params_, EditCounts counts_)
      : mesh(std::move(cage)),
        corner_of(corner_of_),
        model(model_),
        guard(std::move(guard_)),
        params(params_),
        counts(counts_),
        helper(params.threads > 1),
        improver(mesh, corner_of, *guard, helper, params, counts) {}

  TriMesh mesh;
  OpenMesh::VPropHandleT<int> corner_of;
  const ModelSurface& model;
  std::unique_ptr<Guard> guard;
  const EditorParams params;
  EditCounts counts;
  Helper helper;
  Improver improver;
};

struct CageSnapshot::State {
  TriMesh mesh;
  EditCounts counts;
};

CageEditor::CageEditor(std::unique_ptr<State> state) : state_(std::move(state)) {}
CageEditor::~CageEditor() = default;
CageSnapshot::CageSnapshot(std::unique_ptr<State> state) : state_(std::move(state)) {}
CageSnapshot::~CageSnapshot() = default;

void CageEditor::run(ImproveStep step) {
  if (step == ImproveStep::CollapseToBudget && state_->params.max_vertices == 0)
    throw std::invalid_argument("improve: a budget step without a budget");
  if (step == ImproveStep::Refine && state_->params.min_vertices == 0)
    throw std::invalid_argument("improve: a refinement step without a vertex count");
  state_->improver.run(step, state_->model);
}

void CageEditor::shrink_round(const RoundParams& round) { state_->improver.shrink_round(round, state_->model); }

void CageEditor::shrink_round_beside(const RoundParams& round, CageEditor& other, rust::Slice<const ImproveStep> steps) {
  if (&other == this) throw std::invalid_argument("improve: a cage beside itself");
  for (ImproveStep step : steps) {
    if (step == ImproveStep::Shrink) throw std::invalid_argument("improve: the shrink flow beside itself");
    if (step == ImproveStep::Refine && other.state_->params.min_vertices == 0)
      throw std::invalid_argument("improve: a refinement step without a vertex count");
  }
  State& o = *other.state_;
  state_->improver.shrink_round(round, state_->model, [&] {
    for (ImproveStep step : steps) o.improver.run(step, o.model);
  });
}

std::unique_ptr<CageEditor> CageEditor::fresh_copy() const {
  const State& s = *state_;
  EditorParams params = s.params;
  params.threads = 1;
  return std::make_unique<CageEditor>(
      std::make_unique<State>(s.mesh, s.corner_of, s.model, s.guard->fresh(), params, s.counts));
}

std::unique_ptr<CageSnapshot> CageEditor::snapshot() const {
  return std::make_unique<CageSnapshot>(std::make_unique<CageSnapshot::State>(CageSnapshot::State{state_->mesh, state_->counts}));
}

void CageEditor::restore(const CageSnapshot& snapshot) {
  state_->mesh = snapshot.state().mesh;
  state_->counts = snapshot.state().counts;
}

double CageEditor::volume() const { return state_->improver.volume(); }

MeshQuality CageEditor::quality() const { return measure(state_->mesh, state_->params); }

uint32_t CageEditor::vertex_count() const { return static_cast<uint32_t>(state_->improver.live_vertices()); }

EditCounts CageEditor::counts() const { return state_->counts; }

CageMesh CageEditor::export_mesh() const {
  TriMesh mesh = state_->mesh;
  mesh.garbage_collection();
  CageMesh out;
  for (auto v : mesh.vertices()) {
    const auto& p = mesh.point(v);
    for (int k = 0; k < 3; ++k) out.positions.push_back(p[k]);
  }
  for (auto f : mesh.faces())
    for (VH v : corners(mesh, f)) out.triangles.push_back(static_cast<std::uint32_t>(v.idx()));
  return out;
}

std::unique_ptr<CageEditor> cage_editor(rust::Slice<const double> cage_positions,
                                        rust::Slice<const uint32_t> cage_triangles,
                                        rust::Slice<const int32_t> vertex_corner_of, const Model& surface,
                                        rust::Slice<const double> model_positions,
                                        rust::Slice<const uint32_t> probe_vertices, const EditorParams& params) {
  if (vertex_corner_of.size() != cage_positions.size() / 3)
    throw std::invalid_argument("improve: one corner id per cage vertex expected");
  TriMesh mesh;
  OpenMesh::VPropHandleT<int> corner_of;
  mesh.add_property(corner_of);
  std::vector<VH> vh;
  read_flat_mesh(
      cage_positions, cage_triangles, "improve: cage",
      [&](const Point& p) {
        vh.push_back(mesh.add_vertex(OpenMesh::Vec3d(p.x(), p.y(), p.z())));
        mesh.property(corner_of, vh.back()) = vertex_corner_of[vh.size() - 1];
      },
      [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) { return mesh.add_face(vh[a], vh[b], vh[c]).is_valid(); });

  const ModelSurface& model = surface.surface();
  std::vector<Point> probes;
  for (std::uint32_t v : probe_vertices) {
    if (v >= model_positions.size() / 3) throw std::invalid_argument("improve: probe index out of range");
    probes.push_back(point_at(model_positions, v));
  }
  auto guard = std::make_unique<Guard>(model, std::move(probes));
  return std::make_unique<CageEditor>(
      std::make_unique<CageEditor::State>(std::move(mesh), corner_of, model, std::move(guard), params, EditCounts{}));
}

}  // namespace obbcage
