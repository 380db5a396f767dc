//! The parameters of the cage generator: one struct per stage, and the profiles they start from.

use super::control::Control;
use crate::error::Error;
use crate::stages::handles::HandleParams;
use crate::stages::improve::ImproveParams;
use crate::stages::merge::MergeParams;
use crate::stages::tree::{RefineParams, TreeParams};
use crate::stages::verify::VerifyParams;
use crate::stages::voxel::VoxelParams;
use serde::{Deserialize, Serialize};

/// Which pipeline a set of parameters starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Profile {
    /// This project's best pipeline: the paper's stages and thresholds plus our additions
    /// ([`CageParams::ours`], the default).
    #[default]
    #[cfg_attr(
        feature = "cli",
        value(help = "This project's best pipeline: the paper's stages plus ours (the default)")
    )]
    Ours,
    /// The paper's method ([`CageParams::paper`]): its voxel size and readings, none of our
    /// additions but the guards and our reading of T1.
    #[cfg_attr(
        feature = "cli",
        value(
            help = "The paper's steps only, as far as they are implemented (see docs/paper-profile.md)"
        )
    )]
    Paper,
}

/// Parameters of the cage generator, one struct per stage. `Default` is [`CageParams::ours`],
/// this project's best pipeline: the paper's stages and thresholds, plus the additions each
/// field marks as ours. [`CageParams::paper`] is the paper's method.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CageParams {
    /// The profile these parameters started from; single fields may have been changed since.
    pub profile: Profile,
    /// Voxelization (2.1).
    pub voxel: VoxelParams,
    /// The OBB tree: slicing rule, termination and guards (2.2, 2.3, 3.1).
    pub tree: TreeParams,
    /// Registration and merging (2.4, Alg. 2).
    pub merge: MergeParams,
    /// Filling the tunnels the union of boxes has beyond the model's genus (ours).
    pub handles: HandleParams,
    /// Mesh improvement (2.5) and our additions to it.
    pub improve: ImproveParams,
    /// What to do when a cage fails verification (ours).
    pub repair: RepairParams,
    /// What the verification requires beyond the fixed checks (ours).
    pub verify: VerifyParams,
    /// Leaves of the tree to slice further, local modification (3.4, Fig. 18). Default none.
    pub refine: RefineParams,
    /// How the run is executed: not part of the method (the cage is the same byte for byte
    /// with any setting), so not in the report.
    #[serde(skip)]
    pub execution: Execution,
}

/// How a run is executed, apart from the method's parameters: the same cage with any setting.
/// Two executions are equal when their thread counts are: the control is not compared.
#[derive(Debug, Clone)]
pub struct Execution {
    /// Threads, 1 or 2 (more are not used). With 2: the shrink flow plans the moves of the next
    /// four vertices of a sweep at once, shared by the two threads, and makes them in order
    /// while each plan holds (no move made since it was planned can have changed it); it makes
    /// its baseline beside its first collapses; the union makes two halves of the boxes at
    /// once and the model's search tree beside them; [`crate::generate_levels`] makes two
    /// levels at once, each flow on one thread. Default 1 (ours): once a process has had a
    /// second thread, glibc's allocator and CGAL's reference counts take their locks for good,
    /// and every later exact union in it is slower (the catalogue example's octopus union
    /// 0.329 s against 0.289 s), so a program that makes many cages in one process gains
    /// nothing. The command line, one model per process, passes 2 where the machine has two
    /// cores (`--threads`).
    pub threads: u32,
    /// The run's cancel token and progress sink ([`Control`]). Default neither.
    pub control: Control,
}

impl Default for Execution {
    fn default() -> Self {
        Execution {
            threads: 1,
            control: Control::default(),
        }
    }
}

impl PartialEq for Execution {
    fn eq(&self, other: &Execution) -> bool {
        self.threads == other.threads
    }
}

impl Execution {
    /// What the command line and the Python module run with unless told: two threads where the
    /// machine has two cores or more, else one.
    pub fn default_threads() -> u32 {
        std::thread::available_parallelism().map_or(1, |n| n.get().min(2) as u32)
    }

    /// Checks the settings.
    pub fn validate(&self) -> Result<(), Error> {
        if self.threads == 0 {
            return Err(crate::stages::improve::ImproveError::BadParam {
                name: "thread count",
                value: 0.0,
                range: "[1, inf)",
            }
            .into());
        }
        Ok(())
    }
}

/// What to do when a cage fails verification (ours: the paper has no verification step).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RepairParams {
    /// How many times to redo the union after a failed verification, first without the
    /// merges, then with every solid grown by `growth`, before giving up. Default 3.
    pub attempts: usize,
    /// Relative growth of every solid per attempt (a factor of its enlarged size, no unit).
    /// Default 0.01.
    pub growth: f64,
}

impl Default for RepairParams {
    fn default() -> Self {
        RepairParams {
            attempts: 3,
            growth: 0.01,
        }
    }
}

impl CageParams {
    /// This project's best pipeline (the default): every stage's `Default`.
    pub fn ours() -> CageParams {
        CageParams::default()
    }

    /// The paper's method: the voxel size of 2.1 (the minimum distance between two mesh
    /// vertices; the finest grid under the cell cap where that one is over it), the paper's
    /// thresholds everywhere, and none of this project's additions (no
    /// fill rule, no short-edge collapses, no tightening, no rebalancing). The guards against
    /// endless splitting, the verification and the repair stay, as in every profile.
    ///
    /// Every stage reads the paper's text as literally as it allows, each reading written down
    /// beside its field: the tree ([`TreeParams::paper`]: f counts the whole cross-section, a
    /// least-squares B-spline fit of f, the jump against the nearest maximum), the merge test
    /// ([`MergeParams::paper`]: a merged solid that meets the model or another box is
    /// discarded) and the improvement ([`ImproveParams::paper`]: caps split at the midpoint of
    /// the opposite edge and the halves taken as needles, needles merged where the exact guard
    /// finds no contact with the model, swept until none collapses, then one sweep of flips).
    /// Two things of ours remain: T1 is read over f's interior
    /// minima, as in ours, because min f over every sample never lets a box end (the readings
    /// the text allows were measured, docs/paper-profile.md), and the guards against
    /// endless splitting, `min_share` above all, also decide where a box may be cut; the box
    /// count depends on them.
    pub fn paper() -> CageParams {
        CageParams {
            profile: Profile::Paper,
            voxel: VoxelParams::paper(),
            tree: TreeParams::paper(),
            merge: MergeParams::paper(),
            handles: HandleParams::paper(),
            improve: ImproveParams::paper(),
            repair: RepairParams::default(),
            verify: VerifyParams::default(),
            refine: RefineParams::default(),
            execution: Execution::default(),
        }
    }

    /// Checks every stage's parameters, before any work is done.
    pub fn validate(&self) -> Result<(), Error> {
        self.tree.validate()?;
        self.refine.validate()?;
        self.improve.validate()?;
        self.merge.validate()?;
        self.handles.validate()?;
        self.verify.validate()?;
        self.execution.validate()?;
        Ok(())
    }

    /// These parameters with the fields `overrides` names replaced. `overrides` is a JSON object
    /// shaped like the report's `params` (`{"tree": {"eta": 0.8}, "improve": {"max_vertices":
    /// 60}}`): each key it gives replaces that field, objects within objects field by field,
    /// and every other field keeps its value here. A variant of an enum replaces the variant
    /// (`{"improve": {"tightening": "off"}}`). The execution is kept as it is.
    ///
    /// # Errors
    /// [`Error::Params`] naming a key that is no parameter, or a value of the wrong kind; the
    /// values are not checked against their ranges here ([`CageParams::validate`] does that).
    pub fn with_overrides(&self, overrides: &serde_json::Value) -> Result<CageParams, Error> {
        if !overrides.is_object() {
            return Err(Error::Params(format!(
                "expected an object of parameters by stage, got {overrides}"
            )));
        }
        if overrides.get("profile").is_some() {
            return Err(Error::Params(
                "profile: the profile is where the parameters start, not a field to change: start from CageParams::paper() (profile=\"paper\" in Python)".into(),
            ));
        }
        let mut merged = serde_json::to_value(self).expect("plain data serializes");
        overlay(&mut merged, overrides);
        let mut params: CageParams =
            serde_json::from_value(merged).map_err(|e| Error::Params(e.to_string()))?;
        params.execution = self.execution.clone();
        Ok(params)
    }

    /// These parameters with the termination thresholds of one level of a hierarchy (3.5).
    pub fn with_level(&self, (eta, varsigma): (f64, f64)) -> CageParams {
        let mut params = self.clone();
        params.tree.eta = eta;
        params.tree.varsigma = varsigma;
        params
    }
}

/// Writes `over` onto `base`: objects key by key, anything else replaced. An object of one key
/// over an object of one other key is an enum's other variant, and replaces it whole.
fn overlay(base: &mut serde_json::Value, over: &serde_json::Value) {
    use serde_json::Value;
    match (base, over) {
        (Value::Object(b), Value::Object(o))
            if !(b.len() == 1 && o.len() == 1 && b.keys().ne(o.keys())) =>
        {
            for (key, value) in o {
                match b.get_mut(key) {
                    Some(slot) => overlay(slot, value),
                    None => {
                        b.insert(key.clone(), value.clone());
                    }
                }
            }
        }
        (base, over) => *base = over.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::voxel::VoxelSize;
    use crate::Tightening;
    use serde_json::json;

    #[test]
    fn the_report_params_read_back_as_the_same_params() {
        for params in [CageParams::ours(), CageParams::paper()] {
            let text = serde_json::to_string(&params).unwrap();
            let back: CageParams = serde_json::from_str(&text).unwrap();
            assert_eq!(back, params);
        }
    }

    #[test]
    fn overrides_replace_the_fields_they_name_and_keep_the_rest() {
        let base = CageParams::paper();
        let over = json!({
            "tree": {"eta": 0.8},
            "voxel": {"size": {"resolution": 40}},
            "improve": {"max_vertices": 60, "tightening": "off"},
        });
        let got = base.with_overrides(&over).unwrap();
        let mut want = base.clone();
        want.tree.eta = 0.8;
        want.voxel.size = VoxelSize::Resolution(40);
        want.improve.max_vertices = Some(60);
        want.improve.tightening = Tightening::Off;
        assert_eq!(got, want);
        // A variant of one key over another: the shrink flow replaced by the moves.
        let moves = CageParams::ours()
            .with_overrides(&json!({"improve": {"tightening": {"moves": {"rebalance": false}}}}))
            .unwrap();
        assert_eq!(
            moves.improve.tightening,
            Tightening::Moves { rebalance: false }
        );
    }

    #[test]
    fn an_unknown_key_or_a_wrong_kind_is_named() {
        let base = CageParams::ours();
        for (over, says) in [
            (json!({"tree": {"etta": 0.8}}), "unknown field `etta`"),
            (
                json!({"tree": {"eta": "high"}}),
                "invalid type: string \"high\"",
            ),
            (json!({"voxels": {}}), "unknown field `voxels`"),
            (json!([1, 2]), "expected an object"),
            (json!({"profile": "paper"}), "profile: the profile is where"),
        ] {
            let e = base.with_overrides(&over).unwrap_err();
            assert!(matches!(e, Error::Params(_)) && e.is_input_error());
            assert!(e.to_string().contains(says), "{e} lacks {says:?}");
        }
    }
}
