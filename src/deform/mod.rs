//! Deformation with the cage (the paper's section 4, Figs. 19-21): bind a model to its rest
//! cage once ([`Weights::bind`]), then move the cage's vertices and [`Weights::apply`] the
//! weights to each pose; [`deform`] does both for one pose.
//!
//! Two kinds of [`Coordinates`]:
//! - [`Coordinates::Green`] (Lipman, Levin, Cohen-Or 2008; the paper's choice, `green.rs`): per
//!   model vertex, one weight per cage vertex and one per cage face; shape-preserving (a
//!   rotation with uniform scale of the cage moves the model rigidly, scaled). Defined strictly
//!   inside the cage only: a model vertex on or outside the cage is refused.
//! - [`Coordinates::MeanValue`] (Ju, Schaefer, Warren 2005, `mvc.rs`): one weight per cage
//!   vertex; reproduce any affine map of the cage; defined outside it too
//!   ([`Weights::outside`] counts such vertices, for a warning).
//!
//! The cage must be closed, oriented outward (positive volume, as every cage obbcage makes)
//! and without faces of zero area. A pose is the rest cage with its vertices moved: the same
//! vertex count and the same triangles in the same order.
//!
//! Weights live in memory as one row per model vertex (`f64`, or `f32` with
//! [`Precision::F32`] to halve the size of a big model's weights) and in a file
//! ([`Weights::encode`], [`Weights::decode`]), which also holds the rest cage and the model's
//! triangles, so that posing needs neither the model nor the rest cage again. Binding runs
//! across the model's vertices in parallel (rayon).
//!
//! Known limitations: a Green pose of a cage whose faces fold over gives what the formulas
//! give (the paper's 3D coordinates are not made for it); mean value coordinates lose digits
//! for a point near the plane of a distant cage triangle (the trigonometric form's
//! cancellation): their largest error in docs/deformation.md is 8e-10 of the diagonal; Green
//! coordinates lose digits next to a cage edge (about 5e-17 over the distance, in model units,
//! on a box 4 across); the weights are dense (rows of every cage vertex, and face for Green),
//! and reading a file holds its bytes and the weights in memory at once.

pub(crate) mod green;
pub(crate) mod mvc;

use crate::io::{self, WriteError};
use crate::mesh::Mesh;
use crate::stages::verify::topology;
use glam::DVec3;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Which generalized barycentric coordinates bind the model to the cage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Coordinates {
    /// Green coordinates (Lipman, Levin, Cohen-Or 2008): conformal in 3D up to the stretch
    /// factors, defined inside the cage; the paper's choice (section 4).
    #[cfg_attr(
        feature = "cli",
        value(
            help = "Green coordinates (Lipman et al. 2008): shape-preserving; the model must be strictly inside the cage [paper 4]"
        )
    )]
    Green,
    /// Mean value coordinates (Ju, Schaefer, Warren 2005): affine-invariant, defined
    /// everywhere.
    #[cfg_attr(
        feature = "cli",
        value(
            name = "mvc",
            help = "Mean value coordinates (Ju et al. 2005): reproduce any affine map; defined outside the cage too"
        )
    )]
    MeanValue,
}

impl Coordinates {
    /// The name the CLI and the weights file's messages use: `mvc` or `green`.
    pub fn name(self) -> &'static str {
        match self {
            Coordinates::MeanValue => "mvc",
            Coordinates::Green => "green",
        }
    }
}

/// How each weight is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum Precision {
    /// 8 bytes a weight: exact to rounding.
    #[cfg_attr(feature = "cli", value(help = "8 bytes a weight"))]
    F64,
    /// 4 bytes a weight: half the memory and file size, at an accuracy cost docs/deformation.md
    /// measures (weights are computed in `f64`, then rounded).
    #[cfg_attr(
        feature = "cli",
        value(
            help = "4 bytes a weight: half the memory and file, about 3e-8 of the model's size less accurate"
        )
    )]
    F32,
}

/// Parameters of [`Weights::bind`]. Not the cage generator's: the paper's section 4 uses Green
/// coordinates, so `paper()` and `Default` agree.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeformParams {
    /// Which coordinates. Default [`Coordinates::Green`], the paper's (section 4).
    pub coordinates: Coordinates,
    /// How the weights are stored. Default [`Precision::F64`]; [`Precision::F32`] for big
    /// models (ours).
    pub precision: Precision,
}

impl Default for DeformParams {
    fn default() -> Self {
        DeformParams::paper()
    }
}

impl DeformParams {
    /// The paper's choice: Green coordinates, stored in `f64`.
    pub fn paper() -> DeformParams {
        DeformParams {
            coordinates: Coordinates::Green,
            precision: Precision::F64,
        }
    }
}

/// Why a model cannot be bound, a pose applied, or a weights file used.
#[derive(Debug, Error)]
pub enum DeformError {
    /// The cage does not bound a solid.
    #[error("the cage is not a closed, oriented, manifold surface; the coordinates need a cage that bounds a solid (every obbcage cage does)")]
    OpenCage,
    /// The cage is oriented inward.
    #[error("the cage is oriented inward (its volume is {volume:.6e}); flip its triangles")]
    InwardCage {
        /// Its signed volume, in cubic model units.
        volume: f64,
    },
    /// A cage face of zero area has no normal.
    #[error("cage triangle {index} has zero area; remove it")]
    DegenerateFace {
        /// The triangle's index.
        index: usize,
    },
    /// Green coordinates are defined strictly inside the cage.
    #[error("{count} of {total} model vertices are not strictly inside the cage, where Green coordinates are defined; the farthest, vertex {index} at ({:.6}, {:.6}, {:.6}), {}; use a cage that encloses the model, or --coords mvc", .position[0], .position[1], .position[2], place(*.distance))]
    NotInside {
        /// Model vertices on or outside the cage.
        count: usize,
        /// Model vertices in all.
        total: usize,
        /// The one farthest outside.
        index: usize,
        /// Its position.
        position: [f64; 3],
        /// Its distance to the cage, in model units (0 for a vertex on the cage).
        distance: f64,
    },
    /// The posed cage is not the rest cage with its vertices moved.
    #[error("the posed cage does not match the rest cage: {difference}; a pose must be the rest cage with its vertices moved, the same vertices and triangles in the same order (exporters often reorder vertices: export with the vertex order kept)")]
    PoseMismatch {
        /// The first difference, as a phrase.
        difference: String,
    },
    /// Not an obbcage weights file.
    #[error("not an obbcage weights file (no magic number); make one with `obbcage bind`")]
    NotWeights,
    /// A weights file of another version.
    #[error("weights file version {found}; this obbcage reads version {VERSION}: bind again")]
    Version {
        /// The version the file has.
        found: u32,
    },
    /// A weights file cut short or with inconsistent counts.
    #[error("the weights file is damaged ({0}); bind again")]
    Corrupt(String),
    /// The weights were computed for another model.
    #[error("the weights were bound to another model ({bound} vertices, hash {bound_hash:016x}; this one has {given} vertices, hash {given_hash:016x}); bind again with this model")]
    ModelMismatch {
        /// Vertices of the model the weights are for.
        bound: usize,
        /// Its hash.
        bound_hash: u64,
        /// Vertices of the model given.
        given: usize,
        /// Its hash.
        given_hash: u64,
    },
    /// The weights were computed for another rest cage.
    #[error("the weights were bound to another rest cage ({bound} vertices, hash {bound_hash:016x}; this one has {given} vertices, hash {given_hash:016x}); bind again with this cage")]
    CageMismatch {
        /// Vertices of the cage the weights are for.
        bound: usize,
        /// Its hash.
        bound_hash: u64,
        /// Vertices of the cage given.
        given: usize,
        /// Its hash.
        given_hash: u64,
    },
    /// Reading a weights file failed.
    #[error("{}: cannot read: {error}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        error: std::io::Error,
    },
    /// Writing a weights file failed.
    #[error(transparent)]
    Write(#[from] WriteError),
    /// The coordinates gave a non-finite position (a failure of the tool).
    #[error("the deformed model has a non-finite vertex ({0}); please report it")]
    NonFinite(String),
}

/// Where a refused model vertex lies: outside the cage by `distance`, or on it.
fn place(distance: f64) -> String {
    if distance > 0.0 {
        format!("is {distance:.6} outside it")
    } else {
        "lies on it".into()
    }
}

impl DeformError {
    /// True when the input is at fault (exit code 2 in the CLI), not the tool.
    pub fn is_input_error(&self) -> bool {
        !matches!(self, DeformError::NonFinite(_) | DeformError::Write(_))
    }
}

/// Where a point lies against the cage, as the coordinates found it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Location {
    /// The cage's winding number around the point: 1 inside, 0 outside; NaN when unknown.
    winding: f64,
    /// Distance to the cage's surface, in model units; NaN when unknown.
    distance: f64,
}

/// A point closer to the cage than this, relative to its bounding-box diagonal, is on it.
const ON_CAGE: f64 = 1e-10;

/// The weights binding one model to one rest cage: one row per model vertex, of one weight
/// per cage vertex (then, for Green coordinates, one per cage face).
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    coordinates: Coordinates,
    rest: Mesh,
    model_triangles: Vec<[u32; 3]>,
    model_vertices: usize,
    model_hash: u64,
    cage_hash: u64,
    outside: usize,
    data: Data,
}

/// One model vertex's weights as [`Weights::row`] reads them, in the precision they are stored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Row<'a> {
    /// Stored in `f64`.
    F64(&'a [f64]),
    /// Stored in `f32`.
    F32(&'a [f32]),
}

impl Row<'_> {
    /// The weights, each as an `f64`.
    pub fn to_f64(&self) -> Vec<f64> {
        match self {
            Row::F64(r) => r.to_vec(),
            Row::F32(r) => r.iter().map(|&w| f64::from(w)).collect(),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Data {
    F64(Vec<f64>),
    F32(Vec<f32>),
}

/// What both kinds of coordinates offer the binding loop.
trait Kernel: Sync {
    type Scratch;
    fn scratch(&self) -> Self::Scratch;
    fn coordinates(&self, x: DVec3, row: &mut [f64], scratch: &mut Self::Scratch) -> Location;
}

impl Kernel for green::GreenCage {
    type Scratch = green::Scratch;
    fn scratch(&self) -> green::Scratch {
        green::GreenCage::scratch(self)
    }
    fn coordinates(&self, x: DVec3, row: &mut [f64], s: &mut green::Scratch) -> Location {
        green::GreenCage::coordinates(self, x, row, s)
    }
}

impl Kernel for mvc::MvcCage {
    type Scratch = mvc::Scratch;
    fn scratch(&self) -> mvc::Scratch {
        mvc::MvcCage::scratch(self)
    }
    fn coordinates(&self, x: DVec3, row: &mut [f64], s: &mut mvc::Scratch) -> Location {
        mvc::MvcCage::coordinates(self, x, row, s)
    }
}

/// Fills one row of `T` per point of `points`, through an `f64` row per thread; returns each
/// point's location.
fn fill_rows<K: Kernel, T: Send + Copy>(
    kernel: &K,
    points: &[[f64; 3]],
    row_len: usize,
    convert: fn(f64) -> T,
    data: &mut [T],
) -> Vec<Location> {
    let mut locations = vec![
        Location {
            winding: f64::NAN,
            distance: f64::NAN
        };
        points.len()
    ];
    data.par_chunks_mut(row_len)
        .zip(locations.par_iter_mut())
        .zip(points.par_iter())
        .for_each_init(
            || (kernel.scratch(), vec![0.0; row_len]),
            |(scratch, buffer), ((row, location), p)| {
                *location = kernel.coordinates(DVec3::from(*p), buffer, scratch);
                for (out, w) in row.iter_mut().zip(buffer.iter()) {
                    *out = convert(*w);
                }
            },
        );
    locations
}

impl Weights {
    /// Green coordinates of `model`'s vertices in `cage`, stored in `f64`.
    pub fn green(model: &Mesh, cage: &Mesh) -> Result<Weights, DeformError> {
        Weights::bind(model, cage, &DeformParams::paper())
    }

    /// Mean value coordinates of `model`'s vertices in `cage`, stored in `f64`.
    pub fn mean_value(model: &Mesh, cage: &Mesh) -> Result<Weights, DeformError> {
        let params = DeformParams {
            coordinates: Coordinates::MeanValue,
            ..DeformParams::paper()
        };
        Weights::bind(model, cage, &params)
    }

    /// Binds `model` (its vertices; the triangles are kept for the output) to the rest `cage`.
    ///
    /// # Errors
    /// A cage that is not closed and outward, or has a face of zero area; for Green
    /// coordinates, model vertices on or outside the cage ([`DeformError::NotInside`]).
    pub fn bind(model: &Mesh, cage: &Mesh, params: &DeformParams) -> Result<Weights, DeformError> {
        check_cage(cage)?;
        let size = crate::mesh::aabb_diagonal(cage);
        let points = model.positions();
        let (locations, data) = match params.coordinates {
            Coordinates::Green => {
                let kernel = green::GreenCage::new(cage);
                let (nv, nf) = kernel.counts();
                fill(&kernel, points, nv + nf, params.precision)
            }
            Coordinates::MeanValue => {
                let kernel = mvc::MvcCage::new(cage, size);
                fill(&kernel, points, cage.positions().len(), params.precision)
            }
        };
        let mut outside = 0;
        if params.coordinates == Coordinates::Green {
            let refused: Vec<usize> = (0..points.len())
                .filter(|&i| {
                    let l = locations[i];
                    !(l.winding > 0.5 && l.distance > ON_CAGE * size)
                })
                .collect();
            if let Some(&index) = refused.iter().max_by(|&&a, &&b| {
                outside_distance(&locations[a]).total_cmp(&outside_distance(&locations[b]))
            }) {
                return Err(DeformError::NotInside {
                    count: refused.len(),
                    total: points.len(),
                    index,
                    position: points[index],
                    distance: outside_distance(&locations[index]),
                });
            }
        } else {
            outside = locations.iter().filter(|l| l.winding < 0.5).count();
        }
        Ok(Weights {
            coordinates: params.coordinates,
            rest: cage.clone(),
            model_triangles: model.triangles().to_vec(),
            model_vertices: points.len(),
            model_hash: mesh_hash(model),
            cage_hash: mesh_hash(cage),
            outside,
            data,
        })
    }

    /// The pose of the model that `posed` (the rest cage with its vertices moved) gives: the
    /// model's triangles with the new positions.
    ///
    /// # Errors
    /// [`DeformError::PoseMismatch`] naming the first difference between `posed` and the rest
    /// cage's vertex count and triangles.
    pub fn apply(&self, posed: &Mesh) -> Result<Mesh, DeformError> {
        self.check_pose(posed)?;
        let mut targets: Vec<DVec3> = posed.positions().iter().map(|&p| DVec3::from(p)).collect();
        if self.coordinates == Coordinates::Green {
            targets.extend(green::scaled_normals(&self.rest, posed));
        }
        let positions: Vec<[f64; 3]> = match &self.data {
            Data::F64(d) => combine_rows(d, &targets, |w| w),
            Data::F32(d) => combine_rows(d, &targets, f64::from),
        };
        Mesh::new(positions, self.model_triangles.clone())
            .map_err(|e| DeformError::NonFinite(e.to_string()))
    }

    /// Checks that `posed` is the rest cage with its vertices moved: the same vertex count and
    /// the same triangles in the same order ([`DeformError::PoseMismatch`] names the first
    /// difference).
    pub fn check_pose(&self, posed: &Mesh) -> Result<(), DeformError> {
        same_connectivity(&self.rest, posed)
    }

    /// Which coordinates these are.
    pub fn coordinates(&self) -> Coordinates {
        self.coordinates
    }

    /// How the weights are stored.
    pub fn precision(&self) -> Precision {
        match self.data {
            Data::F64(_) => Precision::F64,
            Data::F32(_) => Precision::F32,
        }
    }

    /// The rest cage the weights were bound to.
    pub fn rest_cage(&self) -> &Mesh {
        &self.rest
    }

    /// The number of model vertices (rows).
    pub fn model_vertices(&self) -> usize {
        self.model_vertices
    }

    /// Mean value coordinates only: model vertices outside the rest cage (0 for Green, which
    /// refuses them).
    pub fn outside(&self) -> usize {
        self.outside
    }

    /// The weights of model vertex `vertex` as stored, one per cage vertex (then, for Green
    /// coordinates, one per cage face); `None` past the last vertex.
    pub fn row(&self, vertex: usize) -> Option<Row<'_>> {
        if vertex >= self.model_vertices {
            return None;
        }
        let n = self.row_len();
        let range = vertex * n..(vertex + 1) * n;
        Some(match &self.data {
            Data::F64(d) => Row::F64(&d[range]),
            Data::F32(d) => Row::F32(&d[range]),
        })
    }

    /// Weights per model vertex: cage vertices, plus cage faces for Green coordinates.
    pub fn row_len(&self) -> usize {
        match self.coordinates {
            Coordinates::MeanValue => self.rest.positions().len(),
            Coordinates::Green => self.rest.positions().len() + self.rest.triangles().len(),
        }
    }

    /// Bytes of weights per model vertex in memory and in the file.
    pub fn bytes_per_vertex(&self) -> usize {
        self.row_len()
            * match self.data {
                Data::F64(_) => 8,
                Data::F32(_) => 4,
            }
    }

    /// Checks that `model` is the one the weights were bound to (its positions and triangles).
    pub fn check_model(&self, model: &Mesh) -> Result<(), DeformError> {
        let given_hash = mesh_hash(model);
        if given_hash == self.model_hash {
            return Ok(());
        }
        Err(DeformError::ModelMismatch {
            bound: self.model_vertices,
            bound_hash: self.model_hash,
            given: model.positions().len(),
            given_hash,
        })
    }

    /// Checks that `cage` is the rest cage the weights were bound to.
    pub fn check_cage(&self, cage: &Mesh) -> Result<(), DeformError> {
        let given_hash = mesh_hash(cage);
        if given_hash == self.cage_hash {
            return Ok(());
        }
        Err(DeformError::CageMismatch {
            bound: self.rest.positions().len(),
            bound_hash: self.cage_hash,
            given: cage.positions().len(),
            given_hash,
        })
    }

    /// The weights file's bytes (little-endian): the header (magic `OBBCAGEW`, version,
    /// coordinates, precision, counts, the model's and the rest cage's hashes), the rest cage,
    /// the model's triangles, then one row of weights per model vertex.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(HEADER + self.row_len() * self.model_vertices * 8);
        self.write_to(&mut out)
            .expect("writing into memory cannot fail");
        out
    }

    /// Writes the bytes of [`Weights::encode`] to `out`, piece by piece.
    fn write_to(&self, out: &mut impl std::io::Write) -> std::io::Result<()> {
        out.write_all(MAGIC)?;
        out.write_all(&VERSION.to_le_bytes())?;
        let kind: u8 = match self.coordinates {
            Coordinates::MeanValue => 0,
            Coordinates::Green => 1,
        };
        let precision: u8 = match self.precision() {
            Precision::F64 => 0,
            Precision::F32 => 1,
        };
        out.write_all(&[kind, precision, 0, 0])?;
        for count in [
            self.model_vertices,
            self.model_triangles.len(),
            self.rest.positions().len(),
            self.rest.triangles().len(),
            self.outside,
        ] {
            out.write_all(&(count as u64).to_le_bytes())?;
        }
        out.write_all(&self.model_hash.to_le_bytes())?;
        out.write_all(&self.cage_hash.to_le_bytes())?;
        for c in self.rest.positions().iter().flatten() {
            out.write_all(&c.to_le_bytes())?;
        }
        for i in self
            .rest
            .triangles()
            .iter()
            .chain(&self.model_triangles)
            .flatten()
        {
            out.write_all(&i.to_le_bytes())?;
        }
        match &self.data {
            Data::F64(d) => d.iter().try_for_each(|w| out.write_all(&w.to_le_bytes())),
            Data::F32(d) => d.iter().try_for_each(|w| out.write_all(&w.to_le_bytes())),
        }
    }

    /// Reads the bytes [`Weights::encode`] writes.
    ///
    /// # Errors
    /// [`DeformError::NotWeights`], [`DeformError::Version`] or [`DeformError::Corrupt`].
    pub fn decode(bytes: &[u8]) -> Result<Weights, DeformError> {
        const MAX_WEIGHT: f64 = 1e200;
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(DeformError::NotWeights);
        }
        let mut r = Reader {
            bytes,
            at: MAGIC.len(),
        };
        let version = u32::from_le_bytes(r.take::<4>()?);
        if version != VERSION {
            return Err(DeformError::Version { found: version });
        }
        let [kind, precision, _, _] = r.take::<4>()?;
        let coordinates = match kind {
            0 => Coordinates::MeanValue,
            1 => Coordinates::Green,
            k => return Err(DeformError::Corrupt(format!("unknown coordinates {k}"))),
        };
        let mut count = || r.take::<8>().map(u64::from_le_bytes);
        let [model_vertices, model_triangles, cage_vertices, cage_triangles, outside] =
            [count()?, count()?, count()?, count()?, count()?];
        let (model_hash, cage_hash) = (count()?, count()?);
        let row_len = cage_vertices
            + match coordinates {
                Coordinates::MeanValue => 0,
                Coordinates::Green => cage_triangles,
            };
        let width = match precision {
            0 => 8,
            1 => 4,
            p => return Err(DeformError::Corrupt(format!("unknown precision {p}"))),
        };
        let expected = [
            cage_vertices.checked_mul(24),
            (cage_triangles.checked_add(model_triangles)).and_then(|t| t.checked_mul(12)),
            row_len
                .checked_mul(model_vertices)
                .and_then(|n| n.checked_mul(width)),
        ]
        .into_iter()
        .try_fold(HEADER as u64, |sum, part| sum.checked_add(part?));
        if expected != Some(bytes.len() as u64) {
            return Err(DeformError::Corrupt(format!(
                "{} bytes, where its header announces {}",
                bytes.len(),
                expected.map_or("more than can be".to_string(), |e| e.to_string())
            )));
        }
        let mut f64s = |n: u64| -> Vec<f64> {
            (0..n)
                .map(|_| f64::from_le_bytes(r.take::<8>().expect("length checked")))
                .collect()
        };
        let positions: Vec<[f64; 3]> = f64s(cage_vertices * 3)
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        let mut triangles = |n: u64| -> Vec<[u32; 3]> {
            (0..n)
                .map(|_| {
                    std::array::from_fn(|_| {
                        u32::from_le_bytes(r.take::<4>().expect("length checked"))
                    })
                })
                .collect()
        };
        let cage_tris = triangles(cage_triangles);
        let model_tris = triangles(model_triangles);
        let rest = Mesh::new(positions, cage_tris)
            .map_err(|e| DeformError::Corrupt(format!("rest cage: {e}")))?;
        if let Some(t) = model_tris
            .iter()
            .find(|t| t.iter().any(|&i| i as u64 >= model_vertices))
        {
            return Err(DeformError::Corrupt(format!(
                "model triangle {t:?} out of range"
            )));
        }
        let n = row_len * model_vertices;
        let data = if width == 8 {
            Data::F64(
                (0..n)
                    .map(|_| f64::from_le_bytes(r.take::<8>().expect("length checked")))
                    .collect(),
            )
        } else {
            Data::F32(
                (0..n)
                    .map(|_| f32::from_le_bytes(r.take::<4>().expect("length checked")))
                    .collect(),
            )
        };
        // A weight the binding cannot have made (a damaged file): refused here, not found as a
        // non-finite pose later. Bound weights are far below 1e200, and times coordinates
        // within MAX_COORDINATE they stay finite.
        let bad = match &data {
            Data::F64(w) => w.iter().position(|x| !(x.abs() <= MAX_WEIGHT)),
            Data::F32(w) => w.iter().position(|x| !x.is_finite()),
        };
        if let Some(at) = bad {
            return Err(DeformError::Corrupt(format!(
                "weight {at} is not a finite number within 1e200"
            )));
        }
        Ok(Weights {
            coordinates,
            rest,
            model_triangles: model_tris,
            model_vertices: model_vertices as usize,
            model_hash,
            cage_hash,
            outside: outside as usize,
            data,
        })
    }

    /// Writes the weights file atomically (see [`io::write_atomic_with`]), piece by piece: a
    /// big model's weights are not copied into memory first.
    pub fn write(&self, path: &Path) -> Result<(), DeformError> {
        Ok(io::write_atomic_with(path, |file| self.write_to(file))?)
    }

    /// Reads a weights file.
    pub fn read(path: &Path) -> Result<Weights, DeformError> {
        let bytes = std::fs::read(path).map_err(|error| DeformError::Read {
            path: path.to_path_buf(),
            error,
        })?;
        Weights::decode(&bytes)
    }
}

/// The one-call shortcut: binds `model` to `rest` and applies the weights to `posed`.
pub fn deform(
    model: &Mesh,
    rest: &Mesh,
    posed: &Mesh,
    coordinates: Coordinates,
) -> Result<Mesh, DeformError> {
    let params = DeformParams {
        coordinates,
        ..DeformParams::paper()
    };
    Weights::bind(model, rest, &params)?.apply(posed)
}

const MAGIC: &[u8; 8] = b"OBBCAGEW";
const VERSION: u32 = 1;
/// Magic, version, 4 bytes of kinds, 5 counts and 2 hashes.
const HEADER: usize = 8 + 4 + 4 + 5 * 8 + 2 * 8;

/// Reads fixed-size pieces off a byte slice.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], DeformError> {
        let piece = self
            .bytes
            .get(self.at..self.at + N)
            .ok_or_else(|| DeformError::Corrupt("cut short in its header".into()))?;
        self.at += N;
        Ok(piece.try_into().expect("N bytes"))
    }
}

/// The rows of `points` in `kernel`, stored at `precision`, and each point's location.
fn fill<K: Kernel>(
    kernel: &K,
    points: &[[f64; 3]],
    row_len: usize,
    precision: Precision,
) -> (Vec<Location>, Data) {
    let n = points.len() * row_len;
    match precision {
        Precision::F64 => {
            let mut d = vec![0.0; n];
            (
                fill_rows(kernel, points, row_len, |w| w, &mut d),
                Data::F64(d),
            )
        }
        Precision::F32 => {
            let mut d = vec![0.0; n];
            (
                fill_rows(kernel, points, row_len, |w| w as f32, &mut d),
                Data::F32(d),
            )
        }
    }
}

/// One output position per row: the row's weights times `targets` (cage vertices, then the
/// scaled face normals for Green coordinates). Four running sums, so that the additions do not
/// wait on each other.
fn combine_rows<T: Copy + Sync>(
    data: &[T],
    targets: &[DVec3],
    to_f64: fn(T) -> f64,
) -> Vec<[f64; 3]> {
    data.par_chunks(targets.len())
        .map(|row| {
            let mut sums = [DVec3::ZERO; 4];
            let (rows, targets_4) = (row.chunks_exact(4), targets.chunks_exact(4));
            let (row_rest, targets_rest) = (rows.remainder(), targets_4.remainder());
            for (w, t) in rows.zip(targets_4) {
                for k in 0..4 {
                    sums[k] += t[k] * to_f64(w[k]);
                }
            }
            for (&w, t) in row_rest.iter().zip(targets_rest) {
                sums[0] += *t * to_f64(w);
            }
            ((sums[0] + sums[1]) + (sums[2] + sums[3])).to_array()
        })
        .collect()
}

/// How far outside the cage a refused point is: its distance, or 0 for one inside but on it.
fn outside_distance(l: &Location) -> f64 {
    if l.winding > 0.5 {
        0.0
    } else {
        l.distance
    }
}

/// A cage the coordinates can use: closed, outward, no face of zero area.
fn check_cage(cage: &Mesh) -> Result<(), DeformError> {
    if cage.triangles().is_empty() || !topology(cage).is_closed_manifold() {
        return Err(DeformError::OpenCage);
    }
    let volume = cage.signed_volume();
    if volume <= 0.0 {
        return Err(DeformError::InwardCage { volume });
    }
    let p = cage.positions();
    for (index, t) in cage.triangles().iter().enumerate() {
        let [a, b, c] = t.map(|i| DVec3::from(p[i as usize]));
        if (b - a).cross(c - a).length_squared() == 0.0 {
            return Err(DeformError::DegenerateFace { index });
        }
    }
    Ok(())
}

/// The first way `posed` differs from `rest` other than by its positions.
fn same_connectivity(rest: &Mesh, posed: &Mesh) -> Result<(), DeformError> {
    let mismatch = |difference: String| Err(DeformError::PoseMismatch { difference });
    let (nr, np) = (rest.positions().len(), posed.positions().len());
    if nr != np {
        return mismatch(format!("it has {np} vertices, the rest cage {nr}"));
    }
    let (tr, tp) = (rest.triangles(), posed.triangles());
    if let Some(k) = (0..tr.len().min(tp.len())).find(|&k| tr[k] != tp[k]) {
        return mismatch(format!(
            "its triangle {k} has vertices {:?}, the rest cage's {:?}",
            tp[k], tr[k]
        ));
    }
    if tr.len() != tp.len() {
        return mismatch(format!(
            "it has {} triangles, the rest cage {}",
            tp.len(),
            tr.len()
        ));
    }
    Ok(())
}

/// FNV-1a (64 bits) of a mesh's counts, positions (their bits) and triangles.
fn mesh_hash(mesh: &Mesh) -> u64 {
    let mut hash = crate::io::Fnv1a::default();
    let mut eat = |bytes: &[u8]| hash.update(bytes);
    eat(&(mesh.positions().len() as u64).to_le_bytes());
    eat(&(mesh.triangles().len() as u64).to_le_bytes());
    for p in mesh.positions() {
        p.iter().for_each(|c| eat(&c.to_bits().to_le_bytes()));
    }
    for t in mesh.triangles() {
        t.iter().for_each(|i| eat(&i.to_le_bytes()));
    }
    hash.finish()
}

#[cfg(test)]
mod tests;
