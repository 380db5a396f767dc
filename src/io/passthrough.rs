//! A model written back as it came in, with only its positions changed: what `obbcage deform`
//! writes. The pipeline and the weights see the welded [`Mesh`]; the file keeps its own
//! vertices (seams and hard edges split), faces (polygons), records and properties.
//!
//! - OBJ: every record is copied as it is, but for the three numbers of each `v` (anything after
//!   them, a `w` or a colour, is kept) and of each `vn`. Normals are carried through the
//!   deformation's Jacobian, face by face: the affine map that takes a rest triangle to its
//!   posed triangle (its normal scaled by the square root of the areas' ratio, so that a
//!   similarity's `J` is the similarity) takes a normal `n` to `J^-T n` (kept at its length); a `vn` used by several corners gets the
//!   average of its corners' carried normals weighted by the posed triangles' areas. So the
//!   file's own normals (smooth, hard or hand-edited) stay what they were relative to the
//!   surface, where recomputing them would flatten the artist's choices.
//! - PLY: the header and every property of every element are kept (colours, uv, a face's
//!   material), in the file's own encoding and types; `x`, `y`, `z` and `nx`, `ny`, `nz`
//!   (carried as in OBJ, per vertex) are replaced.
//! - The other formats hold nothing beyond positions and faces, or nothing we could keep (STL
//!   splits every corner anyway): they are written from the welded mesh, as before.

use super::*;
use glam::{DMat3, DVec3};

/// A model file as read: the welded mesh the pipeline works on, and what it takes to write the
/// file back with other positions ([`ModelFile::encode_posed`]).
#[derive(Debug, Clone)]
pub struct ModelFile {
    format: Format,
    bytes: Vec<u8>,
    mesh: Mesh,
    /// For each vertex of the file, in file order, its vertex in `mesh`.
    welded: Vec<u32>,
    /// Where a glTF file's external buffers are.
    folder: Option<PathBuf>,
}

impl ModelFile {
    /// Reads the model at `path` as [`read_mesh`] does, keeping the file for
    /// [`ModelFile::encode_posed`].
    ///
    /// # Errors
    /// As [`read_mesh`].
    pub fn read(path: &Path) -> Result<ModelFile, ReadError> {
        let format = Format::from_path(path)?;
        let bytes = fs::read(path).map_err(|error| ReadError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        ModelFile::parse_in(bytes, format, path.parent()).map_err(|error| error.at(path))
    }

    /// Parses a whole file's bytes as `format` ([`parse_mesh`]), keeping them.
    ///
    /// # Errors
    /// As [`parse_mesh`].
    pub fn parse(bytes: Vec<u8>, format: Format) -> Result<ModelFile, ParseError> {
        ModelFile::parse_in(bytes, format, None)
    }

    fn parse_in(
        bytes: Vec<u8>,
        format: Format,
        folder: Option<&Path>,
    ) -> Result<ModelFile, ParseError> {
        let parsed = parse_counted(&bytes, format, folder)?;
        Ok(ModelFile {
            format,
            bytes,
            mesh: parsed.mesh,
            welded: parsed.welded,
            folder: folder.map(Path::to_path_buf),
        })
    }

    /// The welded mesh, as [`read_mesh`] gives it.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The format the file was read as.
    pub fn format(&self) -> Format {
        self.format
    }

    /// The vertices of the file, before welding.
    pub fn file_vertices(&self) -> usize {
        self.welded.len()
    }

    /// Whether a file of `format` written by [`ModelFile::encode_posed`] keeps this file's
    /// layout (its vertices, faces and other records): the same format, OBJ or PLY.
    pub fn keeps_layout(&self, format: Format) -> bool {
        format == self.format && matches!(format, Format::Obj | Format::Ply)
    }

    /// The bytes of a `format` file of this model with the positions of `posed`, a mesh with
    /// the welded mesh's vertices (the model posed by [`crate::Weights::apply`]). With
    /// [`ModelFile::keeps_layout`], the file as it came in with only its positions (and
    /// normals) changed; otherwise `posed` encoded as [`encode_mesh`] does. The same inputs
    /// always give the same bytes.
    ///
    /// # Panics
    /// If `posed` has not the welded mesh's vertex count (a caller's mistake, not the input's).
    pub fn encode_posed(&self, posed: &Mesh, format: Format) -> Vec<u8> {
        assert_eq!(
            posed.positions().len(),
            self.mesh.positions().len(),
            "the posed mesh must have the model's vertices"
        );
        if !self.keeps_layout(format) {
            return encode_mesh(posed, format);
        }
        let (rest, posed) = (self.in_file(&self.mesh), self.in_file(posed));
        match format {
            Format::Obj => obj::encode_posed(&self.bytes, &rest, &posed),
            Format::Ply => ply::encode_posed(&self.bytes, &rest, &posed),
            _ => unreachable!("keeps_layout holds for OBJ and PLY only"),
        }
    }

    /// The positions of `mesh` (with the welded mesh's vertices) for each vertex of the file.
    fn in_file(&self, mesh: &Mesh) -> Vec<[f64; 3]> {
        self.welded
            .iter()
            .map(|&w| mesh.positions()[w as usize])
            .collect()
    }

    /// The bytes of a glTF file (`binary`: `.glb`) of this model at rest with each of `poses`
    /// (meshes with the welded mesh's vertices) as a morph target and, with `animate` (frames
    /// a second), an animation stepping through them. A glTF model keeps its file: its JSON,
    /// node tree, materials and attributes as they were, the targets added to its meshes
    /// (their normals and tangents are the rest pose's); any other model gives the welded
    /// mesh with the targets ([`encode_poses`]). The same inputs always give the same bytes.
    ///
    /// # Panics
    /// If a pose has not the welded mesh's vertex count (a caller's mistake).
    pub fn encode_poses(&self, poses: &[&Mesh], animate: Option<f64>, binary: bool) -> Vec<u8> {
        for posed in poses {
            assert_eq!(
                posed.positions().len(),
                self.mesh.positions().len(),
                "the posed mesh must have the model's vertices"
            );
        }
        if matches!(self.format, Format::Glb | Format::Gltf) {
            let rest = self.in_file(&self.mesh);
            let posed: Vec<Vec<[f64; 3]>> = poses.iter().map(|p| self.in_file(p)).collect();
            if let Some(bytes) = gltf::encode_onto(
                &self.bytes,
                self.folder.as_deref(),
                &rest,
                &posed,
                animate,
                binary,
            ) {
                return bytes;
            }
        }
        encode_poses(&self.mesh, poses, animate, binary)
    }

    /// Writes [`ModelFile::encode_posed`] to `path` atomically, in the format its extension
    /// names.
    ///
    /// # Errors
    /// An unknown extension, or a failure of [`write_atomic`].
    pub fn write_posed(&self, path: &Path, posed: &Mesh) -> Result<(), WriteError> {
        let format = format_of(path).map_err(|extension| WriteError::UnknownExtension {
            path: path.to_path_buf(),
            extension,
        })?;
        write_atomic(path, &self.encode_posed(posed, format))
    }
}

/// One triangle of the file for [`carried_normals`]: its three vertices (file order) and,
/// for each corner, the normal it uses, if any.
pub(super) struct Corners {
    pub(super) vertices: [u32; 3],
    pub(super) normals: [Option<u32>; 3],
}

/// The file's `normals` carried from the `rest` to the `posed` positions (file order) through
/// each triangle's Jacobian; `None` where no non-degenerate triangle uses a normal (it is kept
/// as it was).
pub(super) fn carried_normals(
    rest: &[[f64; 3]],
    posed: &[[f64; 3]],
    triangles: &[Corners],
    normals: &[[f64; 3]],
) -> Vec<Option<[f64; 3]>> {
    let mut sums = vec![DVec3::ZERO; normals.len()];
    for t in triangles {
        let Some(frame) = t
            .vertices
            .iter()
            .all(|&v| (v as usize) < rest.len())
            .then(|| {
                normal_map(
                    t.vertices.map(|v| rest[v as usize]),
                    t.vertices.map(|v| posed[v as usize]),
                )
            })
            .flatten()
        else {
            continue;
        };
        let (map, area) = frame;
        for n in t.normals.iter().flatten() {
            let Some(normal) = normals.get(*n as usize) else {
                continue;
            };
            let carried = (map * DVec3::from_array(*normal)).normalize_or_zero();
            sums[*n as usize] += area * carried;
        }
    }
    // Each normal keeps its length (a file's unit normals stay unit, to their digits).
    sums.iter()
        .zip(normals)
        .map(|(s, n)| {
            let unit = s.normalize_or_zero();
            let carried = unit * DVec3::from_array(*n).length();
            (unit != DVec3::ZERO && carried.is_finite()).then(|| carried.to_array())
        })
        .collect()
}

/// The map `J^-T` of the affine map `J` taking the triangle `rest` to `posed` (its edges to
/// their edges, its unit normal to their unit normal scaled by the square root of the area's
/// ratio, so that a similarity's `J` is the similarity), and the posed triangle's area;
/// `None` for a degenerate triangle in either pose.
fn normal_map(rest: [[f64; 3]; 3], posed: [[f64; 3]; 3]) -> Option<(DMat3, f64)> {
    let frame = |p: [[f64; 3]; 3]| {
        let [a, b, c] = p.map(DVec3::from_array);
        let (e1, e2) = (b - a, c - a);
        let n = e1.cross(e2);
        let length = n.length();
        (length > 0.0 && length.is_finite()).then_some((e1, e2, n / length, length))
    };
    let (e1, e2, n, doubled) = frame(rest)?;
    let a = DMat3::from_cols(e1, e2, n);
    let (f1, f2, m, posed_doubled) = frame(posed)?;
    let b = DMat3::from_cols(f1, f2, m * (posed_doubled / doubled).sqrt());
    // J = B A^-1, so J^-T = B^-T A^T.
    if b.determinant() == 0.0 {
        return None;
    }
    let map = b.inverse().transpose() * a.transpose();
    map.is_finite().then_some((map, posed_doubled / 2.0))
}
