// The guarded primitives and measures the operations are written on, and the cage editor
// over the bridge (cpp/bridge.h): Rust runs the schedule and keeps or restores the cage.

#include "obbcage/cpp/cgal.h"  // first: see there
#include "obbcage/cpp/bridge.h"
#include "obbcage/cpp/editor.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace obbcage {

auto Improver::split_at(TriMesh::EdgeHandle e, const OpenMesh::Vec3d& mid, const ModelSurface& model) -> bool {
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

auto Improver::volume() const -> double {
  double six = 0.0;
  for (auto f : m_.faces()) {
    const auto c = corners(m_, f);
    six += OpenMesh::dot(m_.point(c[0]), OpenMesh::cross(m_.point(c[1]), m_.point(c[2])));
  }
  return six / 6.0;
}

auto Improver::try_collapse(TriMesh::HalfedgeHandle h, NeedleTest rules) -> bool {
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

auto Improver::collapse_into_any(VH v) -> bool {
  std::vector<std::pair<double, VH>> neighbours;
  for (VH n : m_.vv_range(v)) neighbours.emplace_back((m_.point(n) - m_.point(v)).sqrnorm(), n);
  std::sort(neighbours.begin(), neighbours.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [_, n] : neighbours)
    if (try_collapse(m_.find_halfedge(v, n))) return true;
  return false;
}

auto Improver::live_vertices() const -> std::size_t {
  std::size_t n = 0;
  for (auto v : m_.vertices()) n += !m_.status(v).deleted();
  return n;
}

auto Improver::largest_angle(TriMesh::FaceHandle f) const -> std::pair<double, TriMesh::HalfedgeHandle> {
  auto h = m_.halfedge_handle(f);
  std::pair<double, TriMesh::HalfedgeHandle> best{-1.0, h};
  for (int k = 0; k < 3; ++k, h = m_.next_halfedge_handle(h)) {
    const VH apex = m_.to_vertex_handle(m_.next_halfedge_handle(h));
    const double angle = corner_angle(m_.point(apex), m_.point(m_.from_vertex_handle(h)), m_.point(m_.to_vertex_handle(h)));
    if (angle > best.first) best = {angle, h};
  }
  return best;
}

auto Improver::largest_around(VH v) const -> double {
  double worst = 0.0;
  for (auto f : m_.vf_range(v)) worst = std::max(worst, largest_angle(f).first);
  return worst;
}

auto Improver::caps_around(VH v, double cap) const -> std::size_t {
  std::size_t n = 0;
  for (auto f : m_.vf_range(v)) n += is_cap(largest_angle(f).first, cap);
  return n;
}

auto Improver::caps_beside(TriMesh::HalfedgeHandle h, double cap) const -> std::size_t {
  std::size_t n = 0;
  for (auto g : {h, m_.opposite_halfedge_handle(h)})
    if (!m_.is_boundary(g)) n += is_cap(largest_angle(m_.face_handle(g)).first, cap);
  return n;
}

auto Improver::adds_cap(const Guard::Proposal& change) const -> bool {
  const AngleBound cap(cap_);
  for (const auto& c : change.added)
    if (is_cap_triangle(change.at(c[0]), change.at(c[1]), change.at(c[2]), cap)) return true;
  return false;
}

auto Improver::has_cap_around(VH v, double cap, const OpenMesh::Vec3d* x) const -> bool {
  const AngleBound bound(cap);
  for (auto f : m_.vf_range(v)) {
    const auto c = corners(m_, f);
    if (is_cap_triangle(at(c[0], v, x), at(c[1], v, x), at(c[2], v, x), bound)) return true;
  }
  return false;
}

auto Improver::flip_removes_cap(TriMesh::EdgeHandle e, double largest) const -> bool {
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

auto Improver::faces_snapshot() const -> std::vector<TriMesh::FaceHandle> {
  std::vector<TriMesh::FaceHandle> faces;
  for (auto f : m_.faces()) faces.push_back(f);
  return faces;
}

auto Improver::concave(TriMesh::EdgeHandle e) const -> bool {
  const auto h = m_.halfedge_handle(e, 0), o = m_.halfedge_handle(e, 1);
  const Point a = to_cgal(m_.point(m_.from_vertex_handle(h))), b = to_cgal(m_.point(m_.to_vertex_handle(h)));
  const Point c = to_cgal(m_.point(m_.to_vertex_handle(m_.next_halfedge_handle(h))));
  const Point d = to_cgal(m_.point(m_.to_vertex_handle(m_.next_halfedge_handle(o))));
  return CGAL::orientation(a, b, c, d) == CGAL::POSITIVE;
}

auto Improver::only_adds_volume(TriMesh::HalfedgeHandle h) const -> bool {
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

auto Improver::keeps_orientation(TriMesh::HalfedgeHandle h) const -> bool {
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

auto Improver::flipped_min_angle(TriMesh::EdgeHandle e) const -> double {
  const auto h = m_.halfedge_handle(e, 0), o = m_.halfedge_handle(e, 1);
  const auto& a = m_.point(m_.from_vertex_handle(h));
  const auto& b = m_.point(m_.to_vertex_handle(h));
  const auto& c = m_.point(m_.to_vertex_handle(m_.next_halfedge_handle(h)));
  const auto& d = m_.point(m_.to_vertex_handle(m_.next_halfedge_handle(o)));
  return std::min(min_angle(c, d, b), min_angle(d, c, a));
}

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

void stop_if_requested(const Interrupt& interrupt) {
  if (interrupt.requested()) throw Interrupted();
}

namespace {
// Lets `improver` check `interrupt` for the length of one call.
class Checking {
 public:
  Checking(Improver& improver, const Interrupt& interrupt) : improver_(improver) { improver_.interrupt_ = &interrupt; }
  ~Checking() { improver_.interrupt_ = nullptr; }
  Checking(const Checking&) = delete;
  Checking& operator=(const Checking&) = delete;

 private:
  Improver& improver_;
};
}  // namespace

void CageEditor::run(ImproveStep step, const Interrupt& interrupt) {
  const Checking checking(state_->improver, interrupt);
  if (step == ImproveStep::CollapseToBudget && state_->params.max_vertices == 0)
    throw std::invalid_argument("improve: a budget step without a budget");
  if (step == ImproveStep::Refine && state_->params.min_vertices == 0)
    throw std::invalid_argument("improve: a refinement step without a vertex count");
  state_->improver.run(step, state_->model);
}

void CageEditor::shrink_round(const RoundParams& round, const Interrupt& interrupt) {
  const Checking checking(state_->improver, interrupt);
  state_->improver.shrink_round(round, state_->model);
}

void CageEditor::shrink_round_beside(const RoundParams& round, CageEditor& other, rust::Slice<const ImproveStep> steps,
                                     const Interrupt& interrupt) {
  if (&other == this) throw std::invalid_argument("improve: a cage beside itself");
  for (ImproveStep step : steps) {
    if (step == ImproveStep::Shrink) throw std::invalid_argument("improve: the shrink flow beside itself");
    if (step == ImproveStep::Refine && other.state_->params.min_vertices == 0)
      throw std::invalid_argument("improve: a refinement step without a vertex count");
  }
  State& o = *other.state_;
  const Checking checking(state_->improver, interrupt), other_checking(o.improver, interrupt);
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
                                        const EditorParams& params) {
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
  auto guard = std::make_unique<Guard>(model, model.probes());
  return std::make_unique<CageEditor>(
      std::make_unique<CageEditor::State>(std::move(mesh), corner_of, model, std::move(guard), params, EditCounts{}));
}

}  // namespace obbcage
