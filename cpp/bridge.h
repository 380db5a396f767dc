// The C++ side of the bridge: task-level calls only, no CGAL or OpenMesh type in sight.
// Every call may throw; cxx turns the exception into a Rust `Err` because each is declared
// `-> Result<..>` in src/ffi.rs.
#pragma once

#include "rust/cxx.h"

#include <memory>
#include <stdexcept>

namespace obbcage {

class ModelSurface;
struct ShellMesh;
struct CageCheck;
struct EditorParams;
struct RoundParams;
struct EditCounts;
struct CageMesh;
struct MeshQuality;
enum class ImproveStep : uint8_t;
struct WrapMesh;
struct Interrupt;  // src/ffi.rs: a run's cancel token, read through `requested()`

// What a long call throws once the run behind `interrupt` is cancelled: it is checked between
// the steps of a loop (two solids united, a sweep of the flow, a collapse), never inside one.
struct Interrupted : std::runtime_error {
  Interrupted() : std::runtime_error("cancelled") {}
};
void stop_if_requested(const Interrupt& interrupt);

// Exact union of boxes (15 doubles each: axes a0, a1, a2, then lo[3], then hi[3]; corner i is
// sum_k t_k a_k with t_k = hi[k] where bit k of i is set, else lo[k], computed exactly; each
// box's faces are the 12 triangles of `hex_triangles`) and of closed polyhedra (see src/ffi.rs
// for the layout). Returns the outer shell of every solid volume, triangulated, rounded to
// double once at the end. Polyhedron points come as 3 axes and 3 coordinates along them (12
// doubles), evaluated exactly. With `threads` 2 or more, two halves of the solids are united at
// once and the Nef polyhedra freed beside the triangulation; the same union with any count.
ShellMesh union_solids(rust::Slice<const double> boxes, rust::Slice<const uint32_t> hex_triangles,
                       rust::Slice<const double> points, rust::Slice<const uint32_t> triangles,
                       rust::Slice<const uint32_t> sizes, uint32_t threads, const Interrupt& interrupt);

// A model's surface as the checks see it (`ModelSurface`, cpp/model.h: its triangles in an
// AABB tree), built once for the improvement and the verification of a run.
class Model {
 public:
  explicit Model(std::unique_ptr<ModelSurface> surface);
  ~Model();
  const ModelSurface& surface() const { return *surface_; }

 private:
  std::unique_ptr<ModelSurface> surface_;
};

// The model of `positions` (3 doubles per vertex) and `triangles` (3 indices each), with the
// probes `probe_vertices` (indices into `positions`); `in_parallel`: on two threads.
std::unique_ptr<Model> model_surface(rust::Slice<const double> positions, rust::Slice<const uint32_t> triangles,
                                     rust::Slice<const uint32_t> probe_vertices, bool in_parallel);

rust::Vec<uint8_t> model_meets_both_ways(const Model& model, rust::Slice<const double> triangles, double clearance);
rust::Vec<uint8_t> model_nearer_both_ways(const Model& model, rust::Slice<const double> points, double radius);

// Exact-predicate checks of a cage against a model, its probes or (`every_vertex`) every vertex
// inside; see CageCheck in src/ffi.rs.
CageCheck check_cage(rust::Slice<const double> cage_positions, rust::Slice<const uint32_t> cage_triangles,
                     const Model& model, bool every_vertex);

// A cage being improved (cpp/editor.cpp): each call is one guarded operation of the paper's 2.5
// or ours, one round of the shrink flow, or a measure, as src/ffi.rs says. Rust runs the
// schedule and decides what is kept; the editor only edits, each operation kept only if the cage
// still passes the checks of check_cage (probes as there).
class CageSnapshot;
class CageEditor {
 public:
  struct State;
  explicit CageEditor(std::unique_ptr<State> state);
  ~CageEditor();

  void run(ImproveStep step, const Interrupt& interrupt);
  void shrink_round(const RoundParams& round, const Interrupt& interrupt);
  void shrink_round_beside(const RoundParams& round, CageEditor& other, rust::Slice<const ImproveStep> steps,
                           const Interrupt& interrupt);
  std::unique_ptr<CageEditor> fresh_copy() const;
  std::unique_ptr<CageSnapshot> snapshot() const;
  void restore(const CageSnapshot& snapshot);
  double volume() const;
  MeshQuality quality() const;
  uint32_t vertex_count() const;
  EditCounts counts() const;
  CageMesh export_mesh() const;

 private:
  std::unique_ptr<State> state_;
};

// A copy of an editor's cage and counts.
class CageSnapshot {
 public:
  struct State;
  explicit CageSnapshot(std::unique_ptr<State> state);
  ~CageSnapshot();
  const State& state() const { return *state_; }

 private:
  std::unique_ptr<State> state_;
};

std::unique_ptr<CageEditor> cage_editor(rust::Slice<const double> cage_positions,
                                        rust::Slice<const uint32_t> cage_triangles,
                                        rust::Slice<const int32_t> vertex_corner_of, const Model& model,
                                        const EditorParams& params);

// CGAL's alpha wrap of the triangle soup (alpha and offset are absolute lengths, checked by Rust):
// a closed, 2-manifold, self-intersection-free surface around the input, oriented outward.
WrapMesh alpha_wrap(rust::Slice<const double> positions, rust::Slice<const uint32_t> triangles, double alpha,
                    double offset);

// Distance from each point (3 doubles each) to the surface (degenerate triangles as segments).
rust::Vec<double> distances_to_surface(rust::Slice<const double> surface_positions,
                                       rust::Slice<const uint32_t> surface_triangles,
                                       rust::Slice<const double> points);

}  // namespace obbcage
