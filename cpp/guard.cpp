// The guard's judgements (cpp/guard.h).

#include "obbcage/cpp/cgal.h"  // first: see there
#include "obbcage/cpp/guard.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace obbcage {

Guard::Guard(const ModelSurface& model, std::vector<Point> probes) : model_(model), probes_(std::move(probes)),
             hierarchy_(probes_) {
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

auto Guard::accepts(const TriMesh& m, const std::vector<VH>& changed,
                    const std::vector<OpenMesh::Vec3d>& gone) const -> bool {
  Proposal change(m);
  for (VH v : changed)
    for (auto f : m.vf_range(v))
      if (change.replaced.insert(f.idx())) change.added.push_back(corners(m, f));
  change.gone = gone;
  return judge(change);
}

auto Guard::move_of(const TriMesh& m, VH v, const OpenMesh::Vec3d& from, const OpenMesh::Vec3d& to) -> Proposal {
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

auto Guard::collapsed(const TriMesh& m, TriMesh::HalfedgeHandle h, const OpenMesh::Vec3d& x,
                      const std::vector<OpenMesh::Vec3d>& gone) -> Proposal {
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

auto Guard::split(const TriMesh& m, TriMesh::EdgeHandle e, const OpenMesh::Vec3d& x) -> Proposal {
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

auto Guard::collapsed_at(const TriMesh& m, const std::vector<int>& around) -> void {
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

auto Guard::judge(const Proposal& change, Scratch& s) const -> bool {
  CGAL::Bbox_3 region;
  std::vector<Tri> fresh;
  if (!new_faces(change, s, fresh, region)) return false;
  if (crosses_last_refusal(change, fresh, s)) return false;
  if (meets_model(fresh, s)) return false;
  if (meets_cage(change, fresh, region, s)) return false;
  // A change that knows the faces it replaces judges the probes by them; else by the region.
  if (!change.before.empty()) return keeps_probes(change, fresh, s);
  return keeps_swept_probes(change, fresh, region, s);
}

auto Guard::tri_of(const Proposal& change, const std::array<VH, 3>& c) -> Tri {
  Tri t{c, {change.point(c[0]), change.point(c[1]), change.point(c[2])}, {}};
  t.box = box_of(t.p);
  return t;
}

auto Guard::new_faces(const Proposal& change, Scratch& s, std::vector<Tri>& fresh, CGAL::Bbox_3& region) const -> bool {
  for (const auto& p : change.gone) region += to_cgal(p).bbox();
  fresh.reserve(change.added.size());
  for (const auto& c : change.added) {
    fresh.push_back(tri_of(change, c));
    if (CGAL::collinear(fresh.back().p[0], fresh.back().p[1], fresh.back().p[2])) {
      s.reach += region;
      return false;
    }
    region += fresh.back().box;
  }
  s.reach += region;
  return true;
}

auto Guard::crosses_last_refusal(const Proposal& change, const std::vector<Tri>& fresh, Scratch& s) const -> bool {
  // The cage face that refused the last change is tried first against each new face (the
  // flow's next candidates are often refused by the same one).
  if (!still_there(change, s.last_crossed)) return false;
  const Tri g = tri_of(change, s.last_crossed);
  for (const Tri& f : fresh)
    if (CGAL::do_overlap(f.box, g.box) && faces_meet(f.c, f.p, g.c, g.p)) return true;
  return false;
}

auto Guard::meets_model(const std::vector<Tri>& fresh, Scratch& s) const -> bool {
  std::vector<Triangle> faces;
  faces.reserve(fresh.size());
  for (const Tri& f : fresh) faces.emplace_back(f.p[0], f.p[1], f.p[2]);
  // The model triangle that refused the last change first, as above.
  if (s.last_contact)
    for (const Triangle& t : faces)
      if (model_.meets_triangle(t, *s.last_contact, clearance_)) return true;
  for (const Triangle& t : faces)
    if (model_.meets(t, clearance_, &s.last_contact)) return true;
  return false;
}

auto Guard::meets_cage(const Proposal& change, const std::vector<Tri>& fresh, const CGAL::Bbox_3& region, Scratch& s) const
    -> bool {
  const TriMesh& m = change.m;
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
    Tri t = tri_of(change, c);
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
        return true;
    for (std::size_t j = 0; j < nearby.size(); ++j) {
      const Tri& g = nearby[j];
      if (CGAL::do_overlap(f.box, g.box) && faces_meet(f.c, f.p, g.c, g.p, &flats[i], &nearby_flats[j])) {
        s.last_crossed = g.c;
        return true;
      }
    }
  }
  return false;
}

auto Guard::keeps_swept_probes(const Proposal& change, const std::vector<Tri>& fresh, const CGAL::Bbox_3& region,
                               Scratch& s) const -> bool {
  const TriMesh& m = change.m;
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
      if (!change.replaced.count(f.idx())) near(tri_of(change, corners(m, f)));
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

auto Guard::still_there(const Proposal& change, const std::array<VH, 3>& c) -> bool {
  const TriMesh& m = change.m;
  for (VH v : c)
    if (!v.is_valid() || v.idx() >= static_cast<int>(m.n_vertices()) || m.status(v).deleted()) return false;
  const auto h = m.find_halfedge(c[0], c[1]);
  return h.is_valid() && !m.is_boundary(h) && m.to_vertex_handle(m.next_halfedge_handle(h)) == c[2] &&
         !change.replaced.count(m.face_handle(h).idx());
}

auto Guard::keeps_probes(const Proposal& change, const std::vector<Tri>& fresh, Scratch& s) const -> bool {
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

auto Guard::beside(const Triangle& t, const Point& q) -> bool {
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

auto Guard::all_inside(const Proposal& change, const std::vector<Point>& points) -> bool {
  if (points.empty()) return true;
  SurfaceMesh sm;
  if (!whole(change, sm)) return false;
  CGAL::Side_of_triangle_mesh<SurfaceMesh, Kernel> inside(sm);
  return std::all_of(points.begin(), points.end(), [&](const Point& p) { return inside(p) == CGAL::ON_BOUNDED_SIDE; });
}

auto Guard::whole(const Proposal& change, SurfaceMesh& sm) -> bool {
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

auto Guard::faces_meet(const std::array<VH, 3>& a, const std::array<Point, 3>& p, const std::array<VH, 3>& b,
                       const std::array<Point, 3>& q, const Flat* fa, const Flat* fb) -> bool {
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

auto Guard::crossing(const Segment& s, const Triangle& t, CGAL::Orientation op, CGAL::Orientation oq) -> Crossing {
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

}  // namespace obbcage
