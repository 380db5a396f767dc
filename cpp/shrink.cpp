// One round of the shrink flow (ours): refine, move every vertex down the volume gradient by the
// largest step the guard accepts, collapse back to the count where that adds the least volume,
// and mend the angles; Rust decides which rounds are kept (src/stages/improve/shrink.rs).

#include "obbcage/cpp/cgal.h"  // first: see there
#include "obbcage/cpp/editor.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>

namespace obbcage {

auto Improver::volume_gradient(VH v) const -> OpenMesh::Vec3d {
  const OpenMesh::Vec3d p = m_.point(v);
  OpenMesh::Vec3d g(0, 0, 0);
  for (auto h : m_.voh_range(v)) {
    if (m_.is_boundary(h)) continue;
    const VH b = m_.to_vertex_handle(h), c = m_.to_vertex_handle(m_.next_halfedge_handle(h));
    g += OpenMesh::cross(m_.point(b) - p, m_.point(c) - p);
  }
  return g / 6.0;
}

auto Improver::near_of(VH v, const ModelSurface& model) -> Near& {
  if (near_.size() < m_.n_vertices()) near_.resize(m_.n_vertices());
  Near& n = near_[v.idx()];
  if (n.distance < 0.0 || n.at != m_.point(v)) n = near_at(m_.point(v), model);
  return n;
}

auto Improver::near_now(VH v, const ModelSurface& model) const -> Near {
  if (v.idx() < static_cast<int>(near_.size())) {
    const Near& n = near_[v.idx()];
    if (n.distance >= 0.0 && n.at == m_.point(v)) return n;
  }
  return near_at(m_.point(v), model);
}

auto Improver::near_at(const OpenMesh::Vec3d& x, const ModelSurface& model) -> Near {
  Near n;
  n.at = x;
  std::tie(n.nearest, n.distance) = model.closest_and_distance(to_cgal(x));
  return n;
}

auto Improver::fan_angles_above(VH v, const AngleBound& bound, bool or_at, const OpenMesh::Vec3d* x) const -> bool {
  for (auto f : m_.vf_range(v)) {
    const auto c = corners(m_, f);
    const int sign = compare_smallest_angle(at(c[0], v, x), at(c[1], v, x), at(c[2], v, x), bound);
    if (sign < 0 || (sign == 0 && !or_at)) return false;
  }
  return true;
}

auto Improver::fan_min_angle(VH v) const -> double {
  double worst = M_PI;
  for (auto f : m_.vf_range(v)) {
    const auto c = corners(m_, f);
    worst = std::min(worst, smallest_angle(m_.point(c[0]), m_.point(c[1]), m_.point(c[2])));
  }
  return worst;
}

auto Improver::fan_normals(VH v, const OpenMesh::Vec3d* x) const -> std::vector<OpenMesh::Vec3d> {
  std::vector<OpenMesh::Vec3d> normals;
  for (auto f : m_.vf_range(v)) {
    const auto c = corners(m_, f);
    const OpenMesh::Vec3d &p = at(c[0], v, x), &q = at(c[1], v, x), &r = at(c[2], v, x);
    normals.push_back(OpenMesh::cross(q - p, r - p));
  }
  return normals;
}

auto Improver::none_turned(VH v, const std::vector<OpenMesh::Vec3d>& before, const OpenMesh::Vec3d* x) const -> bool {
  const std::vector<OpenMesh::Vec3d> now = fan_normals(v, x);
  for (std::size_t i = 0; i < before.size(); ++i)
    if (!(OpenMesh::dot(before[i], now[i]) > 0.0)) return false;
  return true;
}

auto Improver::shrink_round(const RoundParams& round, const ModelSurface& model,
                            const std::function<void()>& beside) -> void {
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

auto Improver::split_longest_edges(std::size_t count, const ModelSurface& model, bool keep_angles) -> void {
  while (live_vertices() < count) {
    check_interrupt();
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

auto Improver::collapse_effect(TriMesh::HalfedgeHandle h, const OpenMesh::Vec3d& x, double quality,
                               bool valence_rule) const -> std::pair<double, bool> {
  if (!collapse_allowed(h, valence_rule)) return {0.0, false};
  return {collapse_volume(h, x), collapse_keeps_shape(h, x, quality)};
}

auto Improver::collapse_allowed(TriMesh::HalfedgeHandle h, bool valence_rule) const -> bool {
  const VH a = m_.from_vertex_handle(h), b = m_.to_vertex_handle(h);
  const int ca = m_.property(corner_of_, a), cb = m_.property(corner_of_, b);
  if (ca >= 0 && ca == cb) return false;
  return !valence_rule ||
         merged_valence(a, b) <= std::max<std::size_t>({params_.max_valence, m_.valence(a), m_.valence(b)});
}

auto Improver::collapse_volume(TriMesh::HalfedgeHandle h, const OpenMesh::Vec3d& x) const -> double {
  double change = 0.0;
  each_fan_face(h, x, [&](const auto& p, const auto& q, bool) {
    change += (OpenMesh::dot(q[0], OpenMesh::cross(q[1], q[2])) - OpenMesh::dot(p[0], OpenMesh::cross(p[1], p[2]))) / 6.0;
  });
  return change;
}

auto Improver::collapse_keeps_shape(TriMesh::HalfedgeHandle h, const OpenMesh::Vec3d& x, double quality) const -> bool {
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

auto Improver::collapse_point(TriMesh::HalfedgeHandle h, int where) const -> OpenMesh::Vec3d {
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

auto Improver::collapse_least_volume(std::size_t count, double quality, const ModelSurface& model) -> void {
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
      check_interrupt();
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

auto Improver::flow(const ModelSurface& model) -> void {
  const Guard::FixedConnectivity fixed(guard_, m_);  // the flow only moves vertices
  const double floor = params_.tighten_gap_length;
  const double quality = quality_angle(params_);
  std::vector<char> stuck(m_.n_vertices(), 0);
  const double vertices = static_cast<double>(live_vertices());  // the flow keeps the count
  double cage_volume = volume();
  for (std::uint32_t sweep = 0; sweep < params_.shrink_sweeps; ++sweep) {
    check_interrupt();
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

auto Improver::fan_box(VH v, const OpenMesh::Vec3d& x) const -> CGAL::Bbox_3 {
  CGAL::Bbox_3 box = to_cgal(x).bbox() + to_cgal(m_.point(v)).bbox();
  for (VH w : m_.vv_range(v)) box += to_cgal(m_.point(w)).bbox();
  return box;
}

auto Improver::shrink_plan(VH v, const ModelSurface& model, double floor, double quality, double least_gain,
                           Guard::Scratch& scratch) -> Plan {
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

auto Improver::slides(const OpenMesh::Vec3d& g,
                      const std::vector<OpenMesh::Vec3d>& normals) const -> std::vector<OpenMesh::Vec3d> {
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

auto Improver::flip_for_angles(double quality) -> bool {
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

auto Improver::trade_for_angles(double quality, const ModelSurface& model) -> bool {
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

auto Improver::split_cleanly(double quality, const ModelSurface& model) -> bool {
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

auto Improver::relax(const ModelSurface& model, double quality) -> bool {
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

}  // namespace obbcage
