//! Hierarchical cages (paper 3.5, Fig. 12) on a real mesh: the levels of one run share one
//! voxelization, each is the cage a single run gives, and larger thresholds give finer cages.
//!
//! Tier: fast (about 2 s in a release build on two cores).

use obbcage::io::{encode_mesh, read_mesh, Format};
use obbcage::{generate_cage, generate_levels, CageParams};
use std::path::PathBuf;

/// The paper's two horse levels (Fig. 12: 7 and 11 OBBs there).
const COARSE: (f64, f64) = (0.75, 0.3);
const FINE: (f64, f64) = (0.8, 0.6);

#[test]
fn homer_levels_share_the_voxels_match_single_runs_and_refine() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/homer.off");
    let model = read_mesh(&path).unwrap();
    let params = CageParams::default();
    let run = generate_levels(&model, &params, &[COARSE, FINE]).unwrap();
    let mut obbs = Vec::new();
    for (level, result) in [COARSE, FINE].iter().zip(&run.cages) {
        let cage = result
            .as_ref()
            .unwrap_or_else(|e| panic!("level {level:?}: {e}"));
        assert!(cage.verification.passed(), "level {level:?}");
        assert_eq!(
            cage.timings.voxelize.to_bits(),
            run.voxelized.seconds().to_bits(),
            "level {level:?} reports another voxelization"
        );
        assert_eq!(cage.info.grid, run.voxelized.voxels().dims);
        assert_eq!(
            cage.info.feature_voxels,
            run.voxelized.voxels().feature_count
        );
        let single = generate_cage(&model, &params.with_level(*level)).unwrap();
        assert!(
            encode_mesh(&cage.mesh, Format::Obj) == encode_mesh(&single.mesh, Format::Obj),
            "level {level:?}: the cage differs from generate_cage's"
        );
        assert_eq!(cage.metrics.obbs, single.metrics.obbs);
        obbs.push(cage.metrics.obbs);
    }
    assert!(
        obbs[0] < obbs[1],
        "eta, varsigma {COARSE:?} gave {} OBBs, {FINE:?} gave {}: larger thresholds should split more",
        obbs[0],
        obbs[1]
    );
}
