// The paper's three operations of 2.5 (split caps, collapse needles, flip edges at high-valence
// vertices; the first two read our way or the paper's, as Rust asks) and this project's
// additions (short-edge collapses, a vertex budget, tightening, refinement, rebalancing), each
// step guarded (cpp/editor.h).

#include "obbcage/cpp/cgal.h"  // first: see there
#include "obbcage/cpp/editor.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace obbcage {

auto Improver::run(ImproveStep step, const ModelSurface& model) -> void {
  check_interrupt();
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

auto Improver::remove_caps() -> void {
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

auto Improver::split_caps_at_midpoints() -> void {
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

auto Improver::collapse_needles() -> void {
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

auto Improver::collapse_shortest_edge_of(TriMesh::FaceHandle f) -> bool {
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

auto Improver::flip_high_valence() -> void {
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

auto Improver::collapse_short_edges() -> void {
  collapse_shortest(params_.short_edge_length, 0, params_.passes);
}

auto Improver::collapse_to_budget() -> void {
  collapse_shortest(std::numeric_limits<double>::infinity(), params_.max_vertices,
                      std::numeric_limits<std::uint32_t>::max());
}

auto Improver::collapse_shortest(double limit, std::size_t budget, std::uint32_t passes) -> void {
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

auto Improver::tighten(const ModelSurface& model) -> void {
  const double floor = params_.tighten_gap_length;
  for (std::uint32_t pass = 0; pass < params_.passes; ++pass) {
    bool any = false;
    for (const auto& [_, v] : far_vertices(model)) any |= tighten_vertex(v, model, floor);
    if (!any) break;
  }
}

auto Improver::tighten_vertex(VH v, const ModelSurface& model, double floor) -> bool {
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

auto Improver::split_and_tighten(VH v, const ModelSurface& model, bool v_must_move) -> VH {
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

auto Improver::lower_valence(VH x, double cap) -> bool {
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

auto Improver::far_vertices(const ModelSurface& model) -> std::vector<std::pair<double, VH>> {
  std::vector<std::pair<double, VH>> far;
  for (auto v : m_.vertices()) {
    const double d = near_of(v, model).distance;
    if (d > params_.far_gaps * params_.tighten_gap_length) far.emplace_back(d, v);
  }
  std::stable_sort(far.begin(), far.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  return far;
}

auto Improver::refine_to_minimum(const ModelSurface& model) -> void {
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

auto Improver::spend_budget_where_loosest(const ModelSurface& model) -> void {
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

}  // namespace obbcage
