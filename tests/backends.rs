//! Other stages plugged into the pipeline (`obbcage::pipeline::Backends`): a union and an
//! improvement of the test's own are used, and their cage goes through the same verification,
//! repair loop and report as the default's.
//!
//! Tier: fast (about 10 s in a release build on two cores).

use obbcage::io::read_mesh;
use obbcage::mesh::Mesh;
use obbcage::pipeline::{generate_cage_with, Backends, CgalUnion, Improvement, ModelView, Union};
use obbcage::stages::improve::{ImproveError, ImproveParams, ImproveReport};
use obbcage::stages::merge::Shape;
use obbcage::stages::union::{Shell, UnionError};
use obbcage::{generate_cage, Cage, CageParams, Error, Execution};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

fn homer() -> Mesh {
    read_mesh(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/homer.off")).unwrap()
}

/// CGAL's union, counting its calls and the solids it was given.
#[derive(Default)]
struct Counting {
    calls: AtomicUsize,
    solids: AtomicUsize,
}

impl Union for Counting {
    fn unite(&self, solids: &[Shape], execution: &Execution) -> Result<Shell, UnionError> {
        self.calls.fetch_add(1, Ordering::Relaxed);
        self.solids.fetch_add(solids.len(), Ordering::Relaxed);
        CgalUnion.unite(solids, execution)
    }

    fn name(&self) -> &str {
        "counting"
    }
}

/// CGAL's union with the shell shrunk to `factor` about its centroid: a cage that lets the
/// model out.
struct Shrunk(f64);

impl Union for Shrunk {
    fn unite(&self, solids: &[Shape], execution: &Execution) -> Result<Shell, UnionError> {
        let mut shell = CgalUnion.unite(solids, execution)?;
        let p = shell.mesh.positions();
        let n = p.len() as f64;
        let c = [0, 1, 2].map(|k| p.iter().map(|q| q[k]).sum::<f64>() / n);
        let shrunk = p
            .iter()
            .map(|q| [0, 1, 2].map(|k| c[k] + self.0 * (q[k] - c[k])))
            .collect();
        shell.mesh = Mesh::new(shrunk, shell.mesh.triangles().to_vec()).unwrap();
        Ok(shell)
    }

    fn name(&self) -> &str {
        "shrunk"
    }
}

/// An improvement that hands the shell back as it came, counting its calls.
#[derive(Default)]
struct Unchanged {
    calls: AtomicUsize,
}

impl Improvement for Unchanged {
    fn improve(
        &self,
        shell: &Shell,
        model: &ModelView,
        params: &ImproveParams,
        _execution: &Execution,
    ) -> Result<(Mesh, Option<ImproveReport>), ImproveError> {
        assert!(model.diagonal() > 0.0 && model.mesh().triangles().len() > 100);
        assert!(params.enabled);
        self.calls.fetch_add(1, Ordering::Relaxed);
        Ok((shell.mesh.clone(), None))
    }

    fn name(&self) -> &str {
        "unchanged"
    }
}

fn same_mesh(a: &Cage, b: &Cage) -> bool {
    a.mesh.positions() == b.mesh.positions() && a.mesh.triangles() == b.mesh.triangles()
}

#[test]
fn an_improvement_that_changes_nothing_gives_the_cage_without_improvement() {
    let model = homer();
    let params = CageParams::default();
    let unchanged = Arc::new(Unchanged::default());
    let backends = Backends::with_improvement(unchanged.clone());
    let plugged = generate_cage_with(&model, &params, &backends).unwrap();
    let mut off = params.clone();
    off.improve.enabled = false;
    let without = generate_cage(&model, &off).unwrap();
    assert!(same_mesh(&plugged, &without));
    assert!(plugged.verification.passed());
    assert!(plugged.info.improve.is_none());
    assert_eq!(
        unchanged.calls.load(Ordering::Relaxed),
        1 + plugged.info.repairs
    );
    // The default improvement does change the shell: the plugged one was the one used.
    let default = generate_cage(&model, &params).unwrap();
    assert!(!same_mesh(&default, &plugged));
    assert!(default.mesh.positions().len() < plugged.mesh.positions().len());
}

#[test]
fn a_union_that_counts_its_calls_gives_the_default_cage() {
    let model = homer();
    let params = CageParams::default();
    let counting = Arc::new(Counting::default());
    let plugged =
        generate_cage_with(&model, &params, &Backends::with_union(counting.clone())).unwrap();
    let default = generate_cage(&model, &params).unwrap();
    assert!(same_mesh(&plugged, &default));
    assert!(plugged.verification.passed());
    assert_eq!(
        counting.calls.load(Ordering::Relaxed),
        1 + plugged.info.repairs
    );
    assert!(counting.solids.load(Ordering::Relaxed) >= plugged.solids.len());
}

#[test]
fn a_union_that_lets_the_model_out_fails_verification_after_every_repair() {
    let model = homer();
    let mut params = CageParams::default();
    params.improve.enabled = false;
    let shrunk = Arc::new(Shrunk(0.5));
    let err = generate_cage_with(&model, &params, &Backends::with_union(shrunk)).unwrap_err();
    match err {
        Error::Unverified { attempts, cage, .. } => {
            assert_eq!(attempts, params.repair.attempts);
            assert!(!cage.verification.passed());
            assert_eq!(cage.info.repairs, params.repair.attempts);
        }
        e => panic!("expected an unverified cage, got {e}"),
    }
}

#[cfg(feature = "baselines")]
#[test]
fn the_corefinement_union_runs_through_the_same_pipeline() {
    use obbcage::corefine::CorefineUnion;
    let model = homer();
    let backends = Backends::with_union(Arc::new(CorefineUnion));
    assert_eq!(backends.union.name(), "cgal-corefine");
    let params = CageParams::default();
    let cage = generate_cage_with(&model, &params, &backends).unwrap();
    assert!(cage.verification.passed());
    // The same solids: a cage of about the same volume as the default's, improved as it is.
    let default = generate_cage(&model, &params).unwrap();
    let (ours, theirs) = (
        cage.metrics.volume_ratio.unwrap(),
        default.metrics.volume_ratio.unwrap(),
    );
    assert!((ours - theirs).abs() < 0.1 * theirs, "{ours} vs {theirs}");
    assert!(cage.info.improve.is_some());
}
