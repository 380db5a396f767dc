// Exact union of boxes and merged solids with CGAL's Nef polyhedra (paper 2.4), outer shells only.
//
// Every solid enters as triangles, so a distorted merged solid still has planar facets. Solids
// that lie pairwise apart enter together as one Nef polyhedron (their union needs no Boolean
// operation), and these groups are united two at a time, the two smallest first (a balanced
// merge by size, much faster than sequential +=), in two halves that two threads may make at
// once.
// The stock Nef-to-mesh converter also emits the walls of inner voids, because it visits the
// first shell of every bounded volume, marked or not. Here only marked (solid) volumes are
// visited, and only their first shell, which CGAL makes the outer boundary of the volume.

#include "obbcage/cpp/cgal.h"  // first: see there
#include "obbcage/cpp/bridge.h"
#include "obbcage/src/ffi.rs.h"

#include <CGAL/Constrained_Delaunay_triangulation_2.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Nef_polyhedron_3.h>
#include <CGAL/Projection_traits_3.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/helpers.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>

#include <algorithm>
#include <array>
#include <future>
#include <list>
#include <map>
#include <stdexcept>
#include <string>
#include <system_error>
#include <unordered_map>
#include <vector>

namespace obbcage {
namespace {

using Kernel = CGAL::Exact_predicates_exact_constructions_kernel;
using Point = Kernel::Point_3;
using Vector = Kernel::Vector_3;
using Nef = CGAL::Nef_polyhedron_3<Kernel>;
using SolidMesh = CGAL::Surface_mesh<Point>;

// The point t0 a0 + t1 a1 + t2 a2 of a frame `a` (9 doubles), exactly. Its coordinates are
// summed in exact numbers here, not as a lazy sum: the point then carries its exact value and
// the tightest interval around it, so Nef's predicates need fewer exact evaluations later.
Point framed(const double* a, double t0, double t1, double t2) {
  using Exact = Kernel::FT::ET;
  const double t[3] = {t0, t1, t2};
  std::array<Exact, 3> p;
  for (int k = 0; k < 3; ++k)
    for (int c = 0; c < 3; ++c) p[c] += Exact(a[3 * k + c]) * Exact(t[k]);
  return Point(Kernel::FT(p[0]), Kernel::FT(p[1]), Kernel::FT(p[2]));
}

// Corners computed exactly from the frame and intervals, so boxes that share an axis and an
// interval along it have exactly coplanar faces (no sliver facets between them).
std::array<Point, 8> box_corners(const double* b) {
  std::array<Point, 8> corners;
  for (int i = 0; i < 8; ++i)
    corners[i] = framed(b, (i & 1) ? b[12] : b[9], (i & 2) ? b[13] : b[10], (i & 4) ? b[14] : b[11]);
  return corners;
}

// A solid on its way into the union: its points and outward triangles (corner indices), and
// the box of its exact points (the bounds of their intervals, so it holds them).
struct Solid {
  std::vector<Point> points;
  std::vector<std::array<std::uint32_t, 3>> triangles;
  CGAL::Bbox_3 box;
};

Solid solid_of(std::vector<Point> points, std::vector<std::array<std::uint32_t, 3>> triangles) {
  Solid s{std::move(points), std::move(triangles), {}};
  for (const Point& p : s.points) s.box += p.bbox();
  return s;
}

// Solids whose boxes do not meet (touching counts as meeting) lie apart, and the union of solids
// that lie pairwise apart is the solids side by side: one Nef polyhedron made from all their
// triangles at once is that union, with no Boolean operation. The solids go into such groups
// greedily, in order, each into the first group whose solids it lies apart from.
std::vector<std::vector<std::size_t>> groups_apart(const std::vector<Solid>& solids) {
  std::vector<std::vector<std::size_t>> groups;
  for (std::size_t i = 0; i < solids.size(); ++i) {
    const auto apart = [&](const std::vector<std::size_t>& group) {
      return std::none_of(group.begin(), group.end(),
                          [&](std::size_t j) { return CGAL::do_overlap(solids[i].box, solids[j].box); });
    };
    auto group = std::find_if(groups.begin(), groups.end(), apart);
    if (group == groups.end()) group = groups.insert(groups.end(), std::vector<std::size_t>{});
    group->push_back(i);
  }
  return groups;
}

// The solids `group` of `solids` (lying pairwise apart) as one Nef polyhedron.
Nef side_by_side(const std::vector<Solid>& solids, const std::vector<std::size_t>& group) {
  SolidMesh mesh;
  for (std::size_t i : group) {
    const Solid& s = solids[i];
    const std::size_t base = mesh.number_of_vertices();
    for (const Point& p : s.points) mesh.add_vertex(p);
    for (const auto& t : s.triangles) {
      if (t[0] >= s.points.size() || t[1] >= s.points.size() || t[2] >= s.points.size())
        throw std::invalid_argument("union: polyhedron triangle index out of range");
      const auto v = [&](std::uint32_t k) { return SolidMesh::Vertex_index(static_cast<std::uint32_t>(base + k)); };
      if (mesh.add_face(v(t[0]), v(t[1]), v(t[2])) == SolidMesh::null_face())
        throw std::invalid_argument("union: polyhedron is not an oriented 2-manifold");
    }
  }
  if (!CGAL::is_closed(mesh)) throw std::invalid_argument("union: polyhedron is not closed");
  return Nef(mesh);
}

// Triangulation of one planar facet (outer cycle plus hole cycles) in its own plane.
using Projection = CGAL::Projection_traits_3<Kernel>;
using VertexBase = CGAL::Triangulation_vertex_base_with_info_2<std::size_t, Projection>;
using FaceBase = CGAL::Triangulation_face_base_with_info_2<
    int, Projection, CGAL::Constrained_triangulation_face_base_2<Projection>>;
using Tds = CGAL::Triangulation_data_structure_2<VertexBase, FaceBase>;
using Cdt = CGAL::Constrained_Delaunay_triangulation_2<
    Projection, Tds, CGAL::No_constraint_intersection_requiring_constructions_tag>;

// Gives each face its nesting depth: 0 outside the facet, odd inside, even in a hole.
void mark_nesting(Cdt& cdt) {
  for (auto f = cdt.all_faces_begin(); f != cdt.all_faces_end(); ++f) f->info() = -1;
  std::list<Cdt::Face_handle> frontier{cdt.infinite_face()};
  cdt.infinite_face()->info() = 0;
  // Breadth first within a depth, then across constraints to the next depth.
  std::list<Cdt::Face_handle> next;
  int depth = 0;
  while (!frontier.empty()) {
    while (!frontier.empty()) {
      Cdt::Face_handle f = frontier.front();
      frontier.pop_front();
      for (int i = 0; i < 3; ++i) {
        Cdt::Face_handle n = f->neighbor(i);
        if (n->info() != -1) continue;
        if (cdt.is_constrained(Cdt::Edge(f, i))) {
          next.push_back(n);
        } else {
          n->info() = depth;
          frontier.push_back(n);
        }
      }
    }
    ++depth;
    for (auto f : next)
      if (f->info() == -1) {
        f->info() = depth;
        frontier.push_back(f);
      }
    next.clear();
  }
}

// One facet of an outer shell, as its triangulation needs it, with no handle into the Nef
// polyhedron: its outward normal, the solid volume it bounds, its vertices in sorted order and
// its cycles, as indices into the shell's points.
struct ShellFacet {
  Vector normal;
  std::uint32_t volume;
  std::vector<std::uint32_t> sorted;
  std::vector<std::vector<std::uint32_t>> cycles;
};

class ShellCollector {
 public:
  ShellCollector(std::vector<ShellFacet>& facets, std::unordered_map<Nef::Vertex_const_handle, std::uint32_t>& index,
                 std::vector<Point>& points, std::uint32_t volume)
      : facets_(facets), index_(index), points_(points), volume_(volume) {}

  // The shell visit hands us the halffacets that face into the volume; their twins face out.
  void visit(Nef::Halffacet_const_handle inward) {
    Nef::Halffacet_const_handle facet = inward->twin();
    // Points go in sorted, not in circulator order: that order depends on memory layout, and a
    // rectangle's four cocircular corners triangulate differently for different orders, which
    // would make the output differ from run to run.
    std::vector<std::vector<Nef::Vertex_const_handle>> cycles;
    for (auto cycle = facet->facet_cycles_begin(); cycle != facet->facet_cycles_end(); ++cycle) {
      if (!cycle.is_shalfedge()) throw std::runtime_error("union: facet with an isolated loop");
      Nef::SHalfedge_const_handle start(cycle);
      Nef::SHalfedge_around_facet_const_circulator he(start), end(he);
      cycles.emplace_back();
      CGAL_For_all(he, end) cycles.back().push_back(he->source()->center_vertex());
    }
    std::vector<Nef::Vertex_const_handle> sorted;
    for (const auto& ring : cycles) sorted.insert(sorted.end(), ring.begin(), ring.end());
    std::sort(sorted.begin(), sorted.end(), [](Nef::Vertex_const_handle a, Nef::Vertex_const_handle b) {
      return CGAL::compare_xyz(a->point(), b->point()) == CGAL::SMALLER;
    });
    sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
    ShellFacet out{facet->plane().orthogonal_vector(), volume_, {}, {}};
    for (Nef::Vertex_const_handle v : sorted) out.sorted.push_back(vertex_index(v));
    for (const auto& ring : cycles) {
      out.cycles.emplace_back();
      for (Nef::Vertex_const_handle v : ring) out.cycles.back().push_back(index_.at(v));
    }
    facets_.push_back(std::move(out));
  }
  void visit(Nef::Vertex_const_handle) {}
  void visit(Nef::Halfedge_const_handle) {}
  void visit(Nef::SHalfedge_const_handle) {}
  void visit(Nef::SHalfloop_const_handle) {}
  void visit(Nef::SFace_const_handle) {}

 private:
  std::uint32_t vertex_index(Nef::Vertex_const_handle v) {
    auto [it, fresh] = index_.emplace(v, static_cast<std::uint32_t>(points_.size()));
    if (fresh) points_.push_back(v->point());
    return it->second;
  }

  std::vector<ShellFacet>& facets_;
  std::unordered_map<Nef::Vertex_const_handle, std::uint32_t>& index_;
  std::vector<Point>& points_;
  std::uint32_t volume_;
};

// Triangulates `facet` (outer cycle plus hole cycles) in its own plane into `out`, outward.
void triangulate(const ShellFacet& facet, const std::vector<Point>& points, ShellMesh& out) {
  Cdt cdt{Projection(facet.normal)};
  std::unordered_map<std::uint32_t, Cdt::Vertex_handle> in_cdt;
  for (std::uint32_t i : facet.sorted) {
    Cdt::Vertex_handle cv = cdt.insert(points[i]);
    cv->info() = i;
    in_cdt.emplace(i, cv);
  }
  for (const auto& ring : facet.cycles)
    for (std::size_t i = 0; i < ring.size(); ++i)
      cdt.insert_constraint(in_cdt.at(ring[i]), in_cdt.at(ring[(i + 1) % ring.size()]));
  mark_nesting(cdt);
  for (auto f = cdt.finite_faces_begin(); f != cdt.finite_faces_end(); ++f) {
    if (f->info() % 2 != 1) continue;
    std::array<std::uint32_t, 3> t = {static_cast<std::uint32_t>(f->vertex(0)->info()),
                                      static_cast<std::uint32_t>(f->vertex(1)->info()),
                                      static_cast<std::uint32_t>(f->vertex(2)->info())};
    const Vector n = CGAL::cross_product(points[t[1]] - points[t[0]], points[t[2]] - points[t[0]]);
    if (CGAL::is_negative(n * facet.normal)) std::swap(t[1], t[2]);
    for (auto i : t) out.triangles.push_back(i);
  }
}

// Which input solid each corner point belongs to (the first one, by exact comparison).
struct LessXyz {
  bool operator()(const Point& a, const Point& b) const { return CGAL::compare_xyz(a, b) == CGAL::SMALLER; }
};
using CornerMap = std::map<Point, std::int32_t, LessXyz>;

// The union of `operands`, always of the two with the fewest vertices (a Huffman merge): the
// cost of a Boolean operation grows with the sizes of its operands, and this order keeps the
// large ones out of the early operations. It was faster than CGAL's Nef_nary_union_3, which
// unites in the order given (a binary counter), on the groups below (docs/performance.md).
Nef smallest_first_union(std::vector<Nef> operands, const Interrupt& interrupt) {
  if (operands.empty()) return Nef();
  using Sized = std::pair<std::size_t, Nef>;
  // A heap with the smallest on top. Ties go in the heap's own (deterministic) order; any order
  // gives the same point set, and the shell is put in a canonical order in Rust afterwards.
  const auto larger = [](const Sized& a, const Sized& b) { return a.first > b.first; };
  std::vector<Sized> heap;
  for (Nef& n : operands) heap.emplace_back(n.number_of_vertices(), std::move(n));
  std::make_heap(heap.begin(), heap.end(), larger);
  const auto pop = [&] {
    std::pop_heap(heap.begin(), heap.end(), larger);
    Nef n = std::move(heap.back().second);
    heap.pop_back();
    return n;
  };
  while (heap.size() > 1) {
    stop_if_requested(interrupt);
    const Nef a = pop(), b = pop();
    Nef u = a + b;
    heap.emplace_back(u.number_of_vertices(), std::move(u));
    std::push_heap(heap.begin(), heap.end(), larger);
  }
  return std::move(heap.front().second);
}

// The union of the `groups` of `solids` in two halves of about as many vertices each (the
// largest group first, each into the half with fewer so far), each half smallest first, then
// the two halves. With two threads the halves are made at once, one on a thread of its own:
// the solids' exact points are all made on this thread before it starts, each solid's its own,
// and the two halves' numbers meet only in the last union, after the helper has finished, so
// no exact number is read or worked on by one thread while another works on it, as the Lazy
// kernel, read as for a program without threads (cgal.h), needs. The same union is made with
// one thread, in the same order; `spent` receives the two halves, for the caller to free.
Nef unite_groups(const std::vector<Solid>& solids, const std::vector<std::vector<std::size_t>>& groups,
                 unsigned threads, std::vector<Nef>& spent, const Interrupt& interrupt) {
  std::vector<std::size_t> order(groups.size()), vertices(groups.size(), 0);
  for (std::size_t g = 0; g < groups.size(); ++g) {
    order[g] = g;
    for (std::size_t i : groups[g]) vertices[g] += solids[i].points.size();
  }
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return vertices[a] > vertices[b]; });
  std::array<std::vector<std::size_t>, 2> halves;
  std::array<std::size_t, 2> load = {0, 0};
  for (std::size_t g : order) {
    const int h = load[1] < load[0] ? 1 : 0;
    halves[h].push_back(g);
    load[h] += vertices[g];
  }
  const auto half = [&](int h) {
    std::vector<Nef> operands;
    for (std::size_t g : halves[h]) operands.push_back(side_by_side(solids, groups[g]));
    return smallest_first_union(std::move(operands), interrupt);
  };
  if (halves[1].empty()) return half(0);
  // Half 1 on a thread of its own, or here after half 0 (with one thread, or where no thread
  // can be had).
  std::future<Nef> later;
  try {
    later = std::async(threads >= 2 ? std::launch::async : std::launch::deferred, half, 1);
  } catch (const std::system_error&) {
    later = std::async(std::launch::deferred, half, 1);
  }
  Nef first = half(0), second = later.get();
  Nef both = first + second;
  spent.push_back(std::move(first));
  spent.push_back(std::move(second));
  return both;
}

// All solids in one union of the groups of solids lying apart (`groups_apart`), in two halves
// (`unite_groups`).
// Solids are numbered boxes first, then polyhedra; `corners` learns every solid's corners.
Nef unite(rust::Slice<const double> boxes, rust::Slice<const uint32_t> hex_triangles, rust::Slice<const double> points,
          rust::Slice<const uint32_t> triangles, rust::Slice<const uint32_t> sizes, unsigned threads,
          CornerMap& corners, std::vector<Nef>& spent, const Interrupt& interrupt) {
  if (hex_triangles.size() != 36 ||
      std::any_of(hex_triangles.begin(), hex_triangles.end(), [](std::uint32_t i) { return i >= 8; }))
    throw std::invalid_argument("union: expected 12 box triangles of corner indices below 8");
  if (boxes.size() % 15 != 0 || sizes.size() % 2 != 0 || boxes.size() + sizes.size() == 0)
    throw std::invalid_argument("union: expected 15 numbers per box, a (points, triangles) pair per polyhedron, and a solid");
  if (points.size() % 12 != 0) throw std::invalid_argument("union: expected 12 numbers per polyhedron point");
  std::vector<Point> exact_points;
  exact_points.reserve(points.size() / 12);
  for (std::size_t i = 0; i < points.size(); i += 12)
    exact_points.push_back(framed(&points[i], points[i + 9], points[i + 10], points[i + 11]));
  std::vector<Solid> solids;
  std::vector<std::array<std::uint32_t, 3>> hex;
  for (std::size_t t = 0; t < hex_triangles.size(); t += 3)
    hex.push_back({hex_triangles[t], hex_triangles[t + 1], hex_triangles[t + 2]});
  const std::int32_t n_boxes = static_cast<std::int32_t>(boxes.size() / 15);
  for (std::int32_t s = 0; s < n_boxes; ++s) {
    const std::array<Point, 8> c = box_corners(&boxes[15 * s]);
    for (const Point& p : c) corners.emplace(p, s);
    solids.push_back(solid_of({c.begin(), c.end()}, hex));
  }
  std::size_t point = 0, triangle = 0;
  for (std::size_t k = 0; k < sizes.size(); k += 2) {
    if (point + sizes[k] > exact_points.size() || 3 * (triangle + sizes[k + 1]) > triangles.size())
      throw std::invalid_argument("union: polyhedron sizes exceed the arrays");
    std::vector<Point> solid(exact_points.begin() + point, exact_points.begin() + point + sizes[k]);
    for (const Point& p : solid) corners.emplace(p, n_boxes + static_cast<std::int32_t>(k / 2));
    std::vector<std::array<std::uint32_t, 3>> faces;
    for (std::size_t t = triangle; t < triangle + sizes[k + 1]; ++t)
      faces.push_back({triangles[3 * t], triangles[3 * t + 1], triangles[3 * t + 2]});
    solids.push_back(solid_of(std::move(solid), std::move(faces)));
    point += sizes[k];
    triangle += sizes[k + 1];
  }
  return unite_groups(solids, groups_apart(solids), threads, spent, interrupt);
}

// The first (outer) shell of every marked volume: its facets and points, with no handle into
// `solid`, so that `solid` may go while they are triangulated. Unmarked bounded volumes are the
// voids, and are skipped.
struct Shells {
  std::vector<ShellFacet> facets;
  std::vector<Point> points;
  std::size_t solid_volumes = 0, voids_dropped = 0;
};

Shells outer_shells(const Nef& solid) {
  Shells out;
  std::unordered_map<Nef::Vertex_const_handle, std::uint32_t> index;
  auto volume = solid.volumes_begin();
  ++volume;  // the unbounded outer volume comes first
  for (; volume != solid.volumes_end(); ++volume) {
    if (!volume->mark()) {
      ++out.voids_dropped;
      continue;
    }
    ShellCollector collector(out.facets, index, out.points, static_cast<std::uint32_t>(out.solid_volumes));
    solid.visit_shell_objects(Nef::SFace_const_handle(volume->shells_begin()), collector);
    ++out.solid_volumes;
  }
  return out;
}

// The shells triangulated, each point rounded and given the solid it is a corner of.
ShellMesh triangulated(const Shells& shells, const CornerMap& corners) {
  ShellMesh out;
  out.solid_volumes = shells.solid_volumes;
  out.voids_dropped = shells.voids_dropped;
  // Round from the exact value: to_double of a lazy number uses whatever interval the
  // computation history left, which differs between runs.
  out.positions.reserve(3 * shells.points.size());
  for (const Point& p : shells.points) {
    auto c = corners.find(p);
    out.vertex_corner_of.push_back(c == corners.end() ? -1 : c->second);
    const auto exact = CGAL::exact(p);
    out.positions.push_back(CGAL::to_double(exact.x()));
    out.positions.push_back(CGAL::to_double(exact.y()));
    out.positions.push_back(CGAL::to_double(exact.z()));
  }
  for (const ShellFacet& facet : shells.facets) triangulate(facet, shells.points, out);
  return out;
}

}  // namespace

ShellMesh union_solids(rust::Slice<const double> boxes, rust::Slice<const uint32_t> hex_triangles,
                       rust::Slice<const double> points, rust::Slice<const uint32_t> triangles,
                       rust::Slice<const uint32_t> sizes, uint32_t threads, const Interrupt& interrupt) {
  CornerMap corners;
  std::vector<Nef> spent;
  Shells shells;
  {
    const Nef solid = unite(boxes, hex_triangles, points, triangles, sizes, threads, corners, spent, interrupt);
    shells = outer_shells(solid);
    // A Nef polyhedron is a shared handle with no move: `spent` holds the last one once
    // `solid` goes.
    spent.push_back(solid);
  }
  // With two threads the Nef polyhedra (the union and its two halves) go on the second while
  // the shells are triangulated (a sixth of the octopus's union went into freeing them). That
  // thread only lets go of their exact numbers: a number the shells hold stays, and the other
  // thread never reads it or works out its value. With one, or where no thread can be had,
  // they go here, first.
  std::future<void> freed;
  if (threads >= 2) {
    try {
      freed = std::async(std::launch::async, [gone = std::move(spent)]() mutable { gone.clear(); });
    } catch (const std::system_error&) {
      // No thread to be had: they go here.
    }
  }
  spent.clear();
  ShellMesh out = triangulated(shells, corners);
  if (freed.valid()) freed.get();
  return out;
}

}  // namespace obbcage
