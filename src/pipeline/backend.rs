//! The two stages a variant may replace: the union of the solids (2.4) and the improvement of
//! its shell (2.5), each behind a trait, with CGAL's as the defaults ([`CgalUnion`],
//! [`CgalImprovement`]). [`Backends`] holds one of each; [`generate_cage_with`] and
//! [`Voxelized::cage_with`] run the same pipeline with them: the same tree, merge, handles,
//! repair loop, exact verification, metrics and report as [`generate_cage`].
//!
//! ```no_run
//! use obbcage::pipeline::{generate_cage_with, Backends, Union};
//! use obbcage::Execution;
//! use obbcage::stages::merge::Shape;
//! use obbcage::stages::union::{Shell, UnionError};
//! use std::sync::Arc;
//!
//! /// A union that prints how many solids it was given, then unites them as CGAL does.
//! struct Counting;
//! impl Union for Counting {
//!     fn unite(&self, solids: &[Shape], execution: &Execution) -> Result<Shell, UnionError> {
//!         eprintln!("{} solids", solids.len());
//!         obbcage::pipeline::CgalUnion.unite(solids, execution)
//!     }
//!     fn name(&self) -> &str {
//!         "counting"
//!     }
//! }
//!
//! let model = obbcage::io::read_mesh("models/bunny.off".as_ref())?;
//! let backends = Backends::with_union(Arc::new(Counting));
//! let cage = generate_cage_with(&model, &obbcage::CageParams::default(), &backends)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! [`generate_cage`]: super::generate_cage

use super::{CageParams, Execution, Voxelized};
use crate::error::Error;
use crate::mesh::Mesh;
use crate::stages::improve::{self, ImproveError, ImproveParams, ImproveReport};
use crate::stages::merge::Shape;
use crate::stages::model::ModelContext;
use crate::stages::union::{self, Shell, UnionError};
use std::fmt;
use std::sync::Arc;

/// The union of the solids (2.4): the merged boxes and the handles' fillers, each a closed
/// solid, into the outer shell of every solid part of their union. The pipeline improves and
/// verifies what it returns; a shell that lets a part of the model out fails verification and
/// goes through the repair loop (the solids unmerged, then grown) like any other.
pub trait Union: Send + Sync {
    /// The outer shells of the union of `solids`, triangulated, with each vertex's solid
    /// ([`Shell::vertex_corner_of`]: the improvement never merges two corners of one solid).
    /// `execution` is the run's: its thread count ([`crate::Execution::threads`]), which a
    /// union may use or not (the cage must not depend on it), and its
    /// [`Control`](crate::Control), whose cancel token a union may check.
    fn unite(&self, solids: &[Shape], execution: &Execution) -> Result<Shell, UnionError>;

    /// A short name for tables and logs.
    fn name(&self) -> &str;
}

/// The improvement of the union's shell (2.5), run when `improve.enabled`. Its cage is then
/// verified exactly against the model, as the default's is.
pub trait Improvement: Send + Sync {
    /// `shell` improved without letting it meet `model`, with the report of what was done
    /// when there is one (the run's `info.improve`; `None` leaves it out, as a run with the
    /// improvement off does). `params` are the run's, with the clearance the verification asks
    /// for already folded in ([`ImproveParams::kept_clear`]); `model.diagonal()` is the length
    /// their fractions are of. `execution`: the run's threads (as for [`Union::unite`]) and its
    /// [`Control`](crate::Control), to check between steps
    /// ([`ImproveError::Cancelled`]) and to tell of them.
    fn improve(
        &self,
        shell: &Shell,
        model: &ModelView,
        params: &ImproveParams,
        execution: &Execution,
    ) -> Result<(Mesh, Option<ImproveReport>), ImproveError>;

    /// A short name for tables and logs.
    fn name(&self) -> &str;
}

/// The model as the stages after the union see it: the mesh (the whole model, or a cluster
/// of its parts), its diagonal, volume and genus, and (for the default improvement) its
/// surface in CGAL's AABB tree, built once per run.
pub struct ModelView<'a> {
    context: &'a ModelContext<'a>,
}

impl<'a> ModelView<'a> {
    pub(crate) fn new(context: &'a ModelContext<'a>) -> ModelView<'a> {
        ModelView { context }
    }

    /// The model's mesh (the whole model, or the cluster of its parts this cage is for).
    pub fn mesh(&self) -> &Mesh {
        self.context.mesh
    }

    /// Diagonal of the model's initial box, in model units: the length every parameter given
    /// as a fraction of the diagonal is a fraction of.
    pub fn diagonal(&self) -> f64 {
        self.context.diagonal
    }

    /// The model's volume, `None` when it has none (a point cloud, an open surface).
    pub fn volume(&self) -> Option<f64> {
        self.context.volume
    }

    /// The model's genus, `None` for a point cloud.
    pub fn genus(&self) -> Option<usize> {
        self.context.genus
    }
}

/// CGAL's exact Nef union ([`union::union_solids`]), the default.
#[derive(Debug, Clone, Copy, Default)]
pub struct CgalUnion;

impl Union for CgalUnion {
    fn unite(&self, solids: &[Shape], execution: &Execution) -> Result<Shell, UnionError> {
        let interrupt = crate::ffi::Interrupt(execution.control.cancel.clone());
        union::union_checked(solids, execution.threads, &interrupt)
    }

    fn name(&self) -> &str {
        "cgal-nef"
    }
}

/// Our guarded improvement on CGAL's exact checks ([`improve::improve`]), the default.
#[derive(Debug, Clone, Copy, Default)]
pub struct CgalImprovement;

impl Improvement for CgalImprovement {
    fn improve(
        &self,
        shell: &Shell,
        model: &ModelView,
        params: &ImproveParams,
        execution: &Execution,
    ) -> Result<(Mesh, Option<ImproveReport>), ImproveError> {
        let improved = improve::improve_in(
            &shell.mesh,
            &shell.vertex_corner_of,
            model.context,
            params,
            execution,
        )?;
        Ok((improved.mesh, Some(improved.report)))
    }

    fn name(&self) -> &str {
        "cgal-guarded"
    }
}

/// The union and the improvement a run uses; [`Backends::default`] is CGAL's for both, the
/// pipeline of [`generate_cage`](super::generate_cage).
#[derive(Clone)]
pub struct Backends {
    /// The union of the solids (2.4).
    pub union: Arc<dyn Union>,
    /// The improvement of the union's shell (2.5).
    pub improvement: Arc<dyn Improvement>,
}

impl Default for Backends {
    fn default() -> Backends {
        Backends {
            union: Arc::new(CgalUnion),
            improvement: Arc::new(CgalImprovement),
        }
    }
}

impl Backends {
    /// `union` with the default improvement.
    pub fn with_union(union: Arc<dyn Union>) -> Backends {
        Backends {
            union,
            ..Backends::default()
        }
    }

    /// `improvement` with the default union.
    pub fn with_improvement(improvement: Arc<dyn Improvement>) -> Backends {
        Backends {
            improvement,
            ..Backends::default()
        }
    }
}

impl fmt::Debug for Backends {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Backends")
            .field("union", &self.union.name())
            .field("improvement", &self.improvement.name())
            .finish()
    }
}

/// As [`generate_cage`](super::generate_cage), with the union and the improvement of
/// `backends`.
pub fn generate_cage_with(
    model: &Mesh,
    params: &CageParams,
    backends: &Backends,
) -> Result<super::Cage, Error> {
    params.validate()?;
    Voxelized::new_on(model, &params.voxel, params.execution.threads)?.cage_with(params, backends)
}
