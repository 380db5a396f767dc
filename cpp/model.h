// What the checks share: the one reader of the bridge's flat mesh arrays, and the model surface
// as the checks see it: its triangles in CGAL's AABB tree (for distances) and in a box hierarchy
// of our own (for contact), with degenerate triangles kept apart as segments, all under exact
// predicates (Epick: filtered, exact on doubles). Used by the verification, the guards of the
// mesh improvement and the alpha wrap.
#pragma once

#include "obbcage/cpp/cgal.h"  // first: see there
#include "rust/cxx.h"

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Orthogonal_k_neighbor_search.h>
#include <CGAL/Search_traits_3.h>
#include <boost/iterator/indirect_iterator.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <memory>
#include <mutex>

#include <cmath>
#include <exception>
#include <stdexcept>
#include <thread>
#include <string>
#include <utility>
#include <vector>

namespace obbcage {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using Segment = Kernel::Segment_3;

inline Point point_at(rust::Slice<const double> xyz, std::uint32_t i) {
  return Point(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
}

// The one reader of the bridge's flat arrays (3 coordinates per vertex, 3 vertex indices per
// triangle) into any mesh: `add_vertex(point)` for each vertex in order, then `add_face(a, b, c)`
// for each triangle, its indices checked first. Throws std::invalid_argument, naming `what`, for
// an index out of range or a face that `add_face` refuses (returns false).
template <class AddVertex, class AddFace>
void read_flat_mesh(rust::Slice<const double> positions, rust::Slice<const uint32_t> triangles, const char* what,
                    AddVertex&& add_vertex, AddFace&& add_face) {
  const std::size_t n = positions.size() / 3;
  for (std::size_t i = 0; i < n; ++i) add_vertex(point_at(positions, static_cast<std::uint32_t>(i)));
  for (std::size_t t = 0; t + 2 < triangles.size(); t += 3) {
    for (int k = 0; k < 3; ++k)
      if (triangles[t + k] >= n) throw std::invalid_argument(std::string(what) + ": index out of range");
    if (!add_face(triangles[t], triangles[t + 1], triangles[t + 2]))
      throw std::invalid_argument(std::string(what) + ": not an oriented 2-manifold");
  }
}

// `box` grown by `by` on every side.
inline CGAL::Bbox_3 widened(const CGAL::Bbox_3& box, double by) {
  if (!(by > 0.0)) return box;
  return CGAL::Bbox_3(box.xmin() - by, box.ymin() - by, box.zmin() - by, box.xmax() + by, box.ymax() + by, box.zmax() + by);
}

// The plane of a triangle in doubles, for passing over what lies beyond one side of it by more
// than a margin far above the rounding error (a pass over is certain; what is not passed over
// is decided exactly by the caller).
struct Plane {
  explicit Plane(const Triangle& t) {
    const Point &a = t.vertex(0), &b = t.vertex(1), &c = t.vertex(2);
    const double u[3] = {b.x() - a.x(), b.y() - a.y(), b.z() - a.z()};
    const double v[3] = {c.x() - a.x(), c.y() - a.y(), c.z() - a.z()};
    normal = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    origin = {a.x(), a.y(), a.z()};
    // The normal's rounding error is relative to |u| |v|, not to its own length (which is small
    // for a thin triangle).
    size = std::sqrt((u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]));
    norm = std::sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]);
  }
  // The offset of `w` from the plane, in units of |normal|.
  double offset(const Point& w) const {
    return normal[0] * (w.x() - origin[0]) + normal[1] * (w.y() - origin[1]) + normal[2] * (w.z() - origin[2]);
  }
  // A bound far above the rounding error of an offset, for coordinates up to `scale` in size.
  double margin(double scale) const { return 1e-6 * size * scale; }
  // Whether box `b` may come within `by` of the plane (false: it certainly does not). `scale`:
  // the largest coordinate, in size, of what is tested against it (`largest`).
  bool may_reach(const CGAL::Bbox_3& b, double scale, double by) const {
    return may_reach_within(b, std::max(scale, largest(b)), by);
  }
  // The same, where `scale` is known to be at least the largest coordinate of `b` in size.
  bool may_reach_within(const CGAL::Bbox_3& b, double scale, double by) const {
    const auto [off, reach] = spread(b);
    return std::abs(off) <= reach + margin(scale) + by * norm;
  }
  // Whether box `b` lies certainly beyond the plane on side `side` (1: positive offsets, -1:
  // negative), as `may_reach` measures.
  bool beyond(const CGAL::Bbox_3& b, double scale, int side) const {
    const auto [off, reach] = spread(b);
    return side * off > reach + margin(std::max(scale, largest(b)));
  }
  // Whether the points `w` all lie certainly beyond one side of the plane, for coordinates up to
  // `scale` in size.
  template <std::size_t N>
  bool beyond(const std::array<const Point*, N>& w, double scale) const {
    const double bound = margin(scale);
    bool above = true, below = true;
    for (const Point* x : w) {
      const double off = offset(*x);
      above = above && off > bound;
      below = below && off < -bound;
    }
    return above || below;
  }
  // The offset of the centre of `b` from the plane and how far the box reaches either side of
  // it, in units of |normal|.
  std::pair<double, double> spread(const CGAL::Bbox_3& b) const {
    double off = 0.0, reach = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double centre = 0.5 * (b.min(k) + b.max(k)), half = 0.5 * (b.max(k) - b.min(k));
      off += normal[k] * (centre - origin[k]);
      reach += std::abs(normal[k]) * half;
    }
    return {off, reach};
  }
  // The largest coordinate of `b` in size.
  static double largest(const CGAL::Bbox_3& b) {
    return std::max({std::abs(b.xmin()), std::abs(b.ymin()), std::abs(b.zmin()), std::abs(b.xmax()), std::abs(b.ymax()),
                     std::abs(b.zmax())});
  }
  std::array<double, 3> normal{}, origin{};
  double size = 0.0, norm = 0.0;
};

// The box of an item of a `BoxHierarchy`.
inline CGAL::Bbox_3 box_of(const Point& p) { return p.bbox(); }
inline CGAL::Bbox_3 box_of(const Triangle& t) { return t.bbox(); }

// A bounding-box hierarchy over points or triangles (split at the median of the items' box
// centres along the longest side of the centres' box, down to a few items a leaf), for finding
// the items near a region without looking at the others. The items are held in the
// hierarchy's own order, those of a node side by side.
template <class Item>
class BoxHierarchy {
 public:
  // What a walk does at a node: pass over it, go into its children, or stop the walk.
  enum class Step { Skip, Descend, Stop };

  // `leaf`: the most items a leaf holds (at least 1).
  // `place`, if given: where each item went (its index in `items()`), by its index in `items`.
  BoxHierarchy(const std::vector<Item>& items, std::size_t leaf, std::vector<std::uint32_t>* place = nullptr)
      : leaf_(std::max<std::size_t>(leaf, 1)) {
    if (items.empty()) return;
    // The hierarchy is made over the items' centres, side by side with their numbers.
    std::vector<Key> keys;
    keys.reserve(items.size());
    for (std::size_t i = 0; i < items.size(); ++i) {
      const CGAL::Bbox_3 b = box_of(items[i]);
      keys.push_back({{0.5 * b.xmin() + 0.5 * b.xmax(), 0.5 * b.ymin() + 0.5 * b.ymax(), 0.5 * b.zmin() + 0.5 * b.zmax()},
                      static_cast<std::uint32_t>(i)});
    }
    nodes_.push_back({});
    fill(0, 0, keys.size(), keys, items);
    items_.reserve(items.size());
    if (place) place->assign(items.size(), 0);
    for (const Key& k : keys) {
      if (place) (*place)[k.item] = static_cast<std::uint32_t>(items_.size());
      items_.push_back(items[k.item]);
    }
  }

  // The items, in the hierarchy's order.
  const std::vector<Item>& items() const { return items_; }

  // Visits the nodes depth first from the root: `at(box, first, last, leaf)` for a node with its
  // items' box and its items [first, last), whose answer says what to do next (a leaf's
  // Descend is a Skip).
  template <class At>
  void walk(At&& at) const {
    if (nodes_.empty()) return;
    // Each node halves its items, so a path from the root has at most 32 nodes below it for
    // fewer than 2^32 items, and the stack holds at most one sibling for each.
    std::array<std::uint32_t, 64> stack;
    std::size_t size = 0;
    stack[size++] = 0;
    while (size > 0) {
      const Node& n = nodes_[stack[--size]];
      const bool leaf = n.left == 0;
      const Step step = at(n.box, items_.data() + n.first, items_.data() + n.last, leaf);
      if (step == Step::Stop) return;
      if (step == Step::Descend && !leaf) {
        stack[size++] = n.left + 1;
        stack[size++] = n.left;
      }
    }
  }

 private:
  struct Node {
    CGAL::Bbox_3 box;
    std::uint32_t first, last;
    std::uint32_t left = 0;  // its children are nodes left and left + 1; 0 for a leaf
  };

  // An item's centre and number.
  struct Key {
    std::array<double, 3> centre;
    std::uint32_t item;
  };

  // Node `id` over the items of keys[first, last), and below it its children, each made with
  // its sibling so that the two sit side by side: split at the median along the longest side of
  // the centres' box. Returns the node's box, that of its items.
  CGAL::Bbox_3 fill(std::uint32_t id, std::size_t first, std::size_t last, std::vector<Key>& keys,
                    const std::vector<Item>& items) {
    nodes_[id].first = static_cast<std::uint32_t>(first);
    nodes_[id].last = static_cast<std::uint32_t>(last);
    CGAL::Bbox_3 box;
    if (last - first <= leaf_) {
      for (std::size_t i = first; i < last; ++i) box += box_of(items[keys[i].item]);
      nodes_[id].box = box;
      return box;
    }
    std::array<double, 3> lo = keys[first].centre, hi = lo;
    for (std::size_t i = first + 1; i < last; ++i)
      for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], keys[i].centre[k]), hi[k] = std::max(hi[k], keys[i].centre[k]);
    int axis = 0;
    for (int k = 1; k < 3; ++k)
      if (hi[k] - lo[k] > hi[axis] - lo[axis]) axis = k;
    const std::size_t mid = first + (last - first) / 2;
    std::nth_element(keys.begin() + first, keys.begin() + mid, keys.begin() + last,
                     [axis](const Key& a, const Key& b) { return a.centre[axis] < b.centre[axis]; });
    const std::uint32_t left = static_cast<std::uint32_t>(nodes_.size());
    nodes_.push_back({});
    nodes_.push_back({});
    nodes_[id].left = left;
    box = fill(left, first, mid, keys, items);
    box += fill(left + 1, mid, last, keys, items);
    nodes_[id].box = box;
    return box;
  }

  std::vector<Item> items_;
  std::size_t leaf_;
  std::vector<Node> nodes_;
};

// A hierarchy of points, 8 a leaf.
class PointHierarchy : public BoxHierarchy<Point> {
 public:
  explicit PointHierarchy(const std::vector<Point>& points) : BoxHierarchy<Point>(points, 8) {}
};

// Runs a task on a thread of its own while it lives (if asked to; else not at all), and joins
// it when it ends, also on an exception.
class Beside {
 public:
  template <class Task>
  Beside(bool run, Task&& task) {
    if (run) thread_ = std::thread(std::forward<Task>(task));
  }
  ~Beside() { join(); }
  Beside(const Beside&) = delete;
  Beside& operator=(const Beside&) = delete;
  void join() {
    if (thread_.joinable()) thread_.join();
  }

 private:
  std::thread thread_;
};

class ModelSurface {
 public:
  // The triangles are held once, in the hierarchy of `meets` (`faces_`); CGAL's tree reaches
  // them through `by_input_`, in the order of the input as before, so it is the same tree.
  // `in_parallel`: the hierarchy is built on a second thread beside CGAL's tree, which reaches
  // the input's triangles until both are built (the same values; then their copies in the
  // hierarchy); else the hierarchy first, and the input freed before CGAL's tree is built.
  ModelSurface(rust::Slice<const double> positions, rust::Slice<const uint32_t> triangles, bool in_parallel = false) {
    // Reserved, so that no growth of the vectors holds two copies of them at once.
    points_.reserve(positions.size() / 3);
    TriangleList input;
    input.reserve(triangles.size() / 3);
    read_flat_mesh(
        positions, triangles, "model", [&](const Point& p) { points_.push_back(p); },
        [&](std::uint32_t i, std::uint32_t j, std::uint32_t k) {
          const Point &a = points_[i], &b = points_[j], &c = points_[k];
          if (CGAL::collinear(a, b, c)) {
            slivers_.push_back(farthest_pair(a, b, c));
          } else {
            input.emplace_back(a, b, c);
          }
          return true;
        });
    by_input_.reserve(input.size());
    for (const Triangle& t : input) by_input_.push_back(&t);
    // Where each input triangle went in the hierarchy; `by_input_` then points there.
    std::vector<std::uint32_t> place;
    const auto point_into_hierarchy = [&] {
      for (std::size_t i = 0; i < by_input_.size(); ++i) by_input_[i] = &faces_.items()[place[i]];
    };
    const bool both = in_parallel && !input.empty();
    if (!both) {
      faces_ = TriangleHierarchy(input, kFacesLeaf, &place);
      point_into_hierarchy();
      TriangleList().swap(input);
    }
    {
      // Joined before the scope ends, also when the tree's build throws; an exception of the
      // hierarchy's build is carried over and thrown here.
      std::exception_ptr failed;
      Beside beside(both, [&] {
        try {
          faces_ = TriangleHierarchy(input, kFacesLeaf, &place);
        } catch (...) {
          failed = std::current_exception();
        }
      });
      tree_.insert(Indirect(by_input_.cbegin()), Indirect(by_input_.cend()));
      tree_.build();
      beside.join();
      if (failed) std::rethrow_exception(failed);
      if (both) {
        point_into_hierarchy();
        TriangleList().swap(input);
      }
    }
    // The distances' search tree after the input is freed, so that the two are not held at once.
    if (!by_input_.empty()) {
      tree_.accelerate_distance_queries();
      extent_ = Plane::largest(tree_.bbox());
    }
    // A point cloud (no face at all): its points are the model, in a k-d tree for the
    // distances and a box hierarchy for the clearance (`near_cloud`). Nothing can meet a point
    // but a triangle through it, and that the inside test of every point (each is its own
    // probe) already refuses.
    if (by_input_.empty() && slivers_.empty() && !points_.empty()) {
      cloud_ = std::make_unique<PointTree>(points_.begin(), points_.end());
      cloud_->build();  // now, not at the first search, which may run on two threads at once
      cloud_hierarchy_ = std::make_unique<PointHierarchy>(points_);
    }
  }

  // The model's vertices, as given (the probes of the whole-model inside test).
  const std::vector<Point>& points() const { return points_; }

  // The inside test's probes, one vertex per connected part (src/stages/verify.rs), by index.
  void set_probes(rust::Slice<const uint32_t> vertices) {
    probes_.clear();
    probes_.reserve(vertices.size());
    for (std::uint32_t v : vertices) {
      if (v >= points_.size()) throw std::invalid_argument("model: probe index out of range");
      probes_.push_back(points_[v]);
    }
  }
  const std::vector<Point>& probes() const { return probes_; }

  // Whether model triangle `u` meets `t` or comes nearer to it than `clearance`, as `meets`
  // decides for each model triangle.
  static bool meets_triangle(const Triangle& t, const Triangle& u, double clearance) {
    return Meeting(t, clearance).meets(t, u);
  }

  // Number of model triangles (and degenerate-triangle segments) that `t` meets, touching included.
  std::size_t count_meeting(const Triangle& t) const {
    std::size_t n = by_input_.empty() ? 0 : tree_.number_of_intersected_primitives(t);
    for (const Segment& s : slivers_)
      if (CGAL::do_overlap(t.bbox(), s.bbox()) && CGAL::do_intersect(t, s)) ++n;
    return n;
  }

  // Whether `t` meets a model triangle (or degenerate-triangle segment), touching included, or
  // comes nearer than `clearance` to a model vertex or a point of a point cloud (0: contact
  // only). The nearness is measured in doubles (it is a margin, not a decision of contact, which
  // stays exact).
  //
  // `contact`, if given: where the model triangle found goes (for a caller that tries it first
  // next time, by `meets_triangle`).
  bool meets(const Triangle& t, double clearance = 0.0, const Triangle** contact = nullptr) const {
    if (cloud_hierarchy_ && clearance > 0.0 && near_cloud(t, clearance)) return true;
    if (!by_input_.empty()) {
      const Meeting meeting(t, clearance, extent_);
      const Triangle* found = nullptr;
      faces().walk([&](const CGAL::Bbox_3& b, const Triangle* first, const Triangle* last, bool leaf) {
        using Step = TriangleHierarchy::Step;
        if (!meeting.reaches(b)) return Step::Skip;
        if (!leaf) return Step::Descend;
        for (const Triangle* u = first; u != last; ++u)
          if (meeting.meets(t, *u)) {
            found = u;
            return Step::Stop;
          }
        return Step::Skip;
      });
      if (found) {
        if (contact) *contact = found;
        return true;
      }
    }
    const CGAL::Bbox_3 box = widened(t.bbox(), clearance);
    for (const Segment& s : slivers_)
      if (CGAL::do_overlap(box, s.bbox()) && sliver_meets(t, s, clearance)) return true;
    return false;
  }

  // What `meets` answers for a mesh (its triangles and degenerate-triangle segments), found by
  // the exact test of every one of them with none of the pre-filters of the tree walk: for the
  // tests of `meets`. The clearance is screened as `Meeting::meets` screens it, by a model
  // vertex's offset from the plane in doubles, then measured.
  bool meets_exhaustively(const Triangle& t, double clearance) const {
    const Plane plane(t);
    for (const Triangle* triangle : by_input_) {
      const Triangle& u = *triangle;
      if (CGAL::do_intersect(t, u)) return true;
      for (int k = 0; k < 3; ++k)
        if (near_vertex(t, plane, plane.offset(u.vertex(k)), u.vertex(k), clearance)) return true;
    }
    return std::any_of(slivers_.begin(), slivers_.end(),
                       [&](const Segment& s) { return sliver_meets(t, s, clearance); });
  }

  // The nearest point of the model's (non-degenerate) triangles, or of a point cloud's points;
  // `p` itself if there are neither.
  Point closest(const Point& p) const {
    if (cloud_) return nearest(p).first;
    return by_input_.empty() ? p : tree_.closest_point(p);
  }

  double distance(const Point& p) const { return closest_and_distance(p).second; }

  // Whether the model comes nearer to `p` than `r`: `distance(p) < r`, without finding the
  // nearest point. The walk stops at the first triangle (or degenerate-triangle segment) nearer
  // than `r`, and passes over a node only when its box is farther than `r` by a relative hair
  // above the rounding of the box distance, so no triangle nearer than `r` is passed over.
  bool nearer_than(const Point& p, double r) const {
    if (cloud_ || !(r > 0.0)) return distance(p) < r;
    const double r2 = r * r;
    bool found = false;
    if (!by_input_.empty()) {
      const double far = r2 * (1.0 + 1e-9);
      faces().walk([&](const CGAL::Bbox_3& b, const Triangle* first, const Triangle* last, bool leaf) {
        using Step = TriangleHierarchy::Step;
        if (squared_gap(p, b) > far) return Step::Skip;
        if (!leaf) return Step::Descend;
        for (const Triangle* u = first; u != last; ++u)
          if (CGAL::squared_distance(p, *u) < r2) {
            found = true;
            return Step::Stop;
          }
        return Step::Skip;
      });
    }
    return found || std::any_of(slivers_.begin(), slivers_.end(),
                                [&](const Segment& s) { return CGAL::squared_distance(p, s) < r2; });
  }

  // `closest(p)` and `distance(p)` from one search (the distance is that of the closest point,
  // or of a nearer degenerate-triangle segment).
  std::pair<Point, double> closest_and_distance(const Point& p) const {
    if (cloud_) {
      const auto [q, d2] = nearest(p);
      return {q, std::sqrt(d2)};
    }
    const Point q = closest(p);
    double d2 = by_input_.empty() ? INFINITY : CGAL::squared_distance(p, q);
    for (const Segment& s : slivers_) d2 = std::min(d2, CGAL::squared_distance(p, s));
    return {q, std::sqrt(d2)};
  }

 private:
  std::vector<Point> points_, probes_;

  // The squared distance from `p` to box `b` (0 inside it), in doubles.
  static double squared_gap(const Point& p, const CGAL::Bbox_3& b) {
    const double x[3] = {p.x(), p.y(), p.z()};
    double d2 = 0.0;
    for (int k = 0; k < 3; ++k) {
      const double gap = std::max({b.min(k) - x[k], x[k] - b.max(k), 0.0});
      d2 += gap * gap;
    }
    return d2;
  }

  // Whether model vertex `w`, at `offset` from the plane of `t` (in units of |normal|, as
  // `Plane::offset`), is nearer to `t` than a clearance above 0: the clearance is kept from the
  // model's vertices, and a vertex near the plane is measured to `t` itself.
  static bool near_vertex(const Triangle& t, const Plane& plane, double offset, const Point& w, double clearance) {
    return clearance > 0.0 && std::abs(offset) < clearance * plane.norm &&
           CGAL::squared_distance(w, t) < clearance * clearance;
  }

  // Whether degenerate-triangle segment `s` meets `t` or an end of it is nearer to `t` than
  // `clearance`.
  static bool sliver_meets(const Triangle& t, const Segment& s, double clearance) {
    if (CGAL::do_intersect(t, s)) return true;
    return clearance > 0.0 &&
           std::min(CGAL::squared_distance(s.source(), t), CGAL::squared_distance(s.target(), t)) < clearance * clearance;
  }

  using TriangleList = std::vector<Triangle>;
  // CGAL's tree reaches each triangle through a pointer, in the input's order.
  using Indirect = boost::indirect_iterator<std::vector<const Triangle*>::const_iterator>;
  using Primitive = CGAL::AABB_triangle_primitive<Kernel, Indirect>;
  using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

  // The walk of `meets` over the hierarchy of the model's triangles: the same answer as the
  // exact test of every triangle, faster. The triangle's plane is built once, and a node is
  // passed over only when its box lies beyond one side of the triangle's box, of its plane or of
  // an edge within the plane by more than a margin far above the rounding error, so no node
  // that meets the triangle is ever passed over. A model triangle reached is passed over the
  // same way when its corners lie beyond one side of the plane, or when its box lies beside the
  // triangle (beyond it along a direction across an edge of the triangle and a coordinate axis),
  // and tested exactly otherwise. With a clearance, the boxes and the plane's slab are widened
  // by it, and a model vertex nearer to the triangle than it counts as a meeting.
  struct Meeting {
    // A direction across an edge of the triangle (not of unit length), with the span of the
    // triangle along it widened by the clearance, and the sum of its components in size (for
    // the margin).
    struct Across {
      Across() = default;
      Across(const std::array<double, 3>& direction, const Triangle& t, double clearance) : axis(direction) {
        for (int c = 0; c < 3; ++c) {
          const Point& w = t.vertex(c);
          const double at = axis[0] * w.x() + axis[1] * w.y() + axis[2] * w.z();
          lo = std::min(lo, at), hi = std::max(hi, at);
        }
        const double length = std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
        lo -= clearance * length, hi += clearance * length;
        size = std::abs(axis[0]) + std::abs(axis[1]) + std::abs(axis[2]);
      }
      std::array<double, 3> axis{};
      double lo = INFINITY, hi = -INFINITY, size = 0.0;
    };

    // `bound`: the largest coordinate of the model in size, which bounds every node's box (0
    // for a meeting that tests model triangles only, as `meets_triangle`).
    Meeting(const Triangle& t, double clearance, double bound = 0.0)
        : triangle(t),
          box(widened(t.bbox(), clearance)),
          plane(t),
          scale(std::max(Plane::largest(box), bound)),
          clearance(clearance) {
      for (int e = 0; e < 3; ++e) {
        const Point &p = t.vertex(e), &q = t.vertex((e + 1) % 3);
        const double d[3] = {q.x() - p.x(), q.y() - p.y(), q.z() - p.z()};
        // The normal crossed with edge `e`: across the edge within the plane.
        const auto& n = plane.normal;
        rims[e] = Across({n[1] * d[2] - n[2] * d[1], n[2] * d[0] - n[0] * d[2], n[0] * d[1] - n[1] * d[0]}, t, clearance);
      }
    }
    // The directions across an edge of the triangle of this meeting and a coordinate axis,
    // made when first asked for.
    const std::array<Across, 9>& edge_axes() const {
      if (across_made) return across;
      const Triangle& t = triangle;
      for (int e = 0; e < 3; ++e) {
        const Point &p = t.vertex(e), &q = t.vertex((e + 1) % 3);
        const double d[3] = {q.x() - p.x(), q.y() - p.y(), q.z() - p.z()};
        for (int k = 0; k < 3; ++k) {
          // Edge `e` crossed with coordinate axis `k`.
          std::array<double, 3> axis{0.0, 0.0, 0.0};
          axis[(k + 1) % 3] = d[(k + 2) % 3];
          axis[(k + 2) % 3] = -d[(k + 1) % 3];
          across[3 * e + k] = Across(axis, t, clearance);
        }
      }
      across_made = true;
      return across;
    }
    // Whether model triangle `u` meets `t` (the triangle of this meeting) or comes nearer to it
    // than the clearance.
    bool meets(const Triangle& t, const Triangle& u) const {
      if (!CGAL::do_overlap(box, u.bbox())) return false;
      // Each corner's offset from the plane of `t` (in units of |normal|), and a bound far
      // above its rounding error (as for the nodes). Corners all beyond one side by more than
      // the bound and the clearance: `u` neither meets `t` nor comes near it, with no exact test.
      std::array<double, 3> off;
      double extent = 0.0;
      for (int k = 0; k < 3; ++k) {
        const Point& w = u.vertex(k);
        off[k] = plane.offset(w);
        extent = std::max({extent, std::abs(w.x()), std::abs(w.y()), std::abs(w.z())});
      }
      for (int k = 0; k < 3; ++k) extent = std::max(extent, std::abs(plane.origin[k]));
      const double apart = plane.margin(extent) + clearance * plane.norm;
      if ((off[0] > apart && off[1] > apart && off[2] > apart) || (off[0] < -apart && off[1] < -apart && off[2] < -apart))
        return false;
      if (beside(u.bbox(), edge_axes(), std::max(scale, Plane::largest(u.bbox())))) return false;
      if (CGAL::do_intersect(t, u)) return true;
      for (int k = 0; k < 3; ++k)
        if (near_vertex(t, plane, off[k], u.vertex(k), clearance)) return true;
      return false;
    }
    // Whether box `b` lies beside the triangle of this meeting, beyond the clearance: beyond
    // its span along one of the directions `axes` by more than a margin far above the
    // rounding error (in doubles; what it does not pass over is decided exactly). Any
    // direction will do for that, so the rounding of the directions themselves does not
    // matter, only that of the offsets along them. `size`: at least the largest coordinate
    // in size of the triangle's box and of `b`.
    template <std::size_t N>
    bool beside(const CGAL::Bbox_3& b, const std::array<Across, N>& axes, double size) const {
      const double extent = 1e-6 * size;
      const double centre[3] = {0.5 * (b.xmin() + b.xmax()), 0.5 * (b.ymin() + b.ymax()), 0.5 * (b.zmin() + b.zmax())};
      const double half[3] = {0.5 * (b.xmax() - b.xmin()), 0.5 * (b.ymax() - b.ymin()), 0.5 * (b.zmax() - b.zmin())};
      for (const Across& a : axes) {
        const double at = a.axis[0] * centre[0] + a.axis[1] * centre[1] + a.axis[2] * centre[2];
        const double reach = std::abs(a.axis[0]) * half[0] + std::abs(a.axis[1]) * half[1] + std::abs(a.axis[2]) * half[2];
        const double margin = extent * a.size;
        if (at - reach > a.hi + margin || at + reach < a.lo - margin) return true;
      }
      return false;
    }
    // Whether a node's box `b` may hold a model triangle that meets the triangle of this
    // meeting or comes near it (false: certainly none does).
    bool reaches(const CGAL::Bbox_3& b) const {
      return CGAL::do_overlap(box, b) && plane.may_reach_within(b, scale, clearance) && !beside(b, rims, scale);
    }
    const Triangle& triangle;  // the triangle of this meeting (the caller's)
    CGAL::Bbox_3 box;
    Plane plane;
    double scale = 0.0;  // the largest coordinate in size of `box` and of the model (`bound`)
    double clearance = 0.0;
    std::array<Across, 3> rims;  // across an edge within the plane (for the tree's nodes)
    mutable std::array<Across, 9> across;  // across an edge and a coordinate axis (`edge_axes`)
    mutable bool across_made = false;
  };

  using PointTraits = CGAL::Search_traits_3<Kernel>;
  using PointSearch = CGAL::Orthogonal_k_neighbor_search<PointTraits>;
  using PointTree = PointSearch::Tree;

  // Whether a point of the cloud lies nearer to `t` than `clearance`.
  bool near_cloud(const Triangle& t, double clearance) const {
    const CGAL::Bbox_3 box = widened(t.bbox(), clearance);
    const Plane plane(t);
    const double scale = Plane::largest(box);
    bool found = false;
    cloud_hierarchy_->walk([&](const CGAL::Bbox_3& b, const Point* first, const Point* last, bool leaf) {
      using Step = PointHierarchy::Step;
      if (!CGAL::do_overlap(box, b) || !plane.may_reach(b, scale, clearance)) return Step::Skip;
      if (!leaf) return Step::Descend;
      for (const Point* p = first; p != last; ++p) {
        if (CGAL::do_overlap(box, p->bbox()) && CGAL::squared_distance(*p, t) < clearance * clearance) {
          found = true;
          return Step::Stop;
        }
      }
      return Step::Skip;
    });
    return found;
  }

  // The cloud's point nearest to `p`, and its squared distance.
  std::pair<Point, double> nearest(const Point& p) const {
    PointSearch search(*cloud_, p, 1);
    return *search.begin();
  }

  // A degenerate triangle is the segment between its two farthest corners.
  static Segment farthest_pair(const Point& a, const Point& b, const Point& c) {
    const double ab = CGAL::squared_distance(a, b), bc = CGAL::squared_distance(b, c),
                 ca = CGAL::squared_distance(c, a);
    if (ab >= bc && ab >= ca) return Segment(a, b);
    if (bc >= ca) return Segment(b, c);
    return Segment(c, a);
  }

  using TriangleHierarchy = BoxHierarchy<Triangle>;
  static constexpr std::size_t kFacesLeaf = 4;

  // The hierarchy of `meets` and `nearer_than`, which holds the triangles.
  const TriangleHierarchy& faces() const { return faces_; }

  TriangleHierarchy faces_{{}, kFacesLeaf};
  // The triangles in the input's order (into `faces_`), for CGAL's tree (for distances).
  std::vector<const Triangle*> by_input_;
  double extent_ = 0.0;  // the largest coordinate of the triangles in size
  std::vector<Segment> slivers_;
  Tree tree_;
  std::unique_ptr<PointTree> cloud_;
  std::unique_ptr<PointHierarchy> cloud_hierarchy_;  // the same points, for `near_cloud`
};

}  // namespace obbcage
