//! Reading and writing meshes as OBJ, OFF, PLY and STL files, and point clouds as `.xyz` /
//! `.pts` text (any mesh format with vertices and no faces is a point cloud too).
//!
//! Every reader ends the same way: vertices with bit-identical coordinates are welded (keeping
//! the order of first occurrence), triangles are remapped, and triangles left with a repeated
//! vertex are dropped. STL stores every triangle's corners separately, and many OBJ/OFF exports
//! duplicate vertices along seams, so without welding the later stages would see a soup of
//! disconnected triangles. Welding is exact on purpose: merging *nearby* vertices is a modelling
//! decision that does not belong in a file reader.

use std::collections::hash_map::{Entry, HashMap};
use std::ffi::{OsStr, OsString};
use std::fmt::{self, Write as _};
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use thiserror::Error;

use crate::mesh::{in_range, range_hint, Mesh, MeshError};

/// Mesh file formats, chosen by file extension (case-insensitive).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    /// Wavefront OBJ (text). Only positions and faces are read.
    Obj,
    /// Object File Format (text), including the `COFF`/`NOFF`/`STOFF`-style variants.
    Off,
    /// Stanford polygon format: ASCII or binary of either byte order; written as binary little endian.
    Ply,
    /// Stereolithography: ASCII or binary; written as binary (single precision).
    Stl,
    /// glTF 2.0 binary (`.glb`): the default scene's triangles, node transforms applied; written
    /// with single-precision positions, the only kind glTF has.
    Glb,
    /// glTF 2.0 JSON (`.gltf`), its buffers embedded (`data:` URIs) or in files beside it; read
    /// as [`Format::Glb`], written with the buffer embedded.
    Gltf,
    /// Points as text (`.xyz` or `.pts`): `x y z` per line, further columns ignored, `#`
    /// comments; a point cloud, so written without the triangles.
    Xyz,
}

impl Format {
    /// Whether the format holds faces: a cage can be written in it.
    pub fn has_faces(self) -> bool {
        self != Format::Xyz
    }
}

impl Format {
    /// Picks the format from the extension of `path` (`.obj`, `.off`, `.ply`, `.stl`, `.glb`,
    /// `.gltf`, `.xyz`, `.pts`, any case).
    ///
    /// # Errors
    /// [`ReadError::UnknownExtension`] for any other extension or none.
    pub fn from_path(path: &Path) -> Result<Format, ReadError> {
        format_of(path).map_err(|extension| match extension {
            Some(extension) if is_not_read(&extension) => ReadError::NotRead {
                path: path.to_path_buf(),
                extension,
            },
            extension => ReadError::UnknownExtension {
                path: path.to_path_buf(),
                extension,
            },
        })
    }
}

/// The extensions of the formats modellers save in that we do not read (FBX, Blender's own,
/// USD, 3DS, COLLADA): they get [`ReadError::NotRead`], which says what to export instead.
pub const NOT_READ: [&str; 8] = ["fbx", "blend", "usd", "usda", "usdc", "usdz", "3ds", "dae"];

fn is_not_read(extension: &str) -> bool {
    NOT_READ.iter().any(|e| extension.eq_ignore_ascii_case(e))
}

/// The format named by the extension, or the unrecognised extension itself (`None` if there is none).
fn format_of(path: &Path) -> Result<Format, Option<String>> {
    let extension = path.extension().map(|e| e.to_string_lossy().into_owned());
    match extension.as_deref().map(str::to_ascii_lowercase).as_deref() {
        Some("obj") => Ok(Format::Obj),
        Some("off") => Ok(Format::Off),
        Some("ply") => Ok(Format::Ply),
        Some("stl") => Ok(Format::Stl),
        Some("glb") => Ok(Format::Glb),
        Some("gltf") => Ok(Format::Gltf),
        Some("xyz" | "pts") => Ok(Format::Xyz),
        _ => Err(extension),
    }
}

/// Why bytes could not be parsed as a mesh; [`ReadError`] is the same with the file's path attached.
///
/// Vertex and face numbers count from 0 in file order (before welding); line numbers count from 1.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ParseError {
    /// The text or header does not follow the format.
    #[error("{}{message}", At(.line))]
    Syntax {
        /// The line, when the problem has one (text formats).
        line: Option<usize>,
        /// What is wrong, as one line.
        message: String,
    },
    /// A binary body ends before the data its header announces.
    #[error("truncated binary body: expected {expected} bytes of {what}, found {found}")]
    Truncated {
        /// Which part of the body (`"vertex data"`, `"triangle data"`, ...).
        what: String,
        /// Bytes that part needs.
        expected: u64,
        /// Bytes left in the file for it.
        found: u64,
    },
    /// A coordinate is NaN or infinite.
    #[error("{}vertex {vertex} has a non-finite coordinate ({value})", At(.line))]
    NonFinite {
        /// The line, in a text format.
        line: Option<usize>,
        /// The vertex, counted from 0 in file order.
        vertex: usize,
        /// The offending coordinate.
        value: f64,
    },
    /// A coordinate out of [`crate::mesh::in_range`]: beyond 1e50, or other than 0 and under
    /// 1e-50, in magnitude.
    #[error("{}vertex {vertex} has coordinate {value:e}, {}", At(.line), range_hint(*.value))]
    OutOfRange {
        /// The line, in a text format.
        line: Option<usize>,
        /// The vertex, counted from 0 in file order.
        vertex: usize,
        /// The offending coordinate.
        value: f64,
    },
    /// A face names a vertex that does not exist (`vertex` is the index as written in the file).
    #[error(
        "{}face {face} refers to vertex {vertex} but the file has {count} vertices",
        At(.line)
    )]
    IndexOutOfRange {
        /// The line, in a text format.
        line: Option<usize>,
        /// The face, counted from 0 in file order.
        face: usize,
        /// The index as written (1-based in OBJ).
        vertex: i64,
        /// The number of vertices in the file.
        count: usize,
    },
    /// The file holds no vertices at all.
    #[error("the file holds no vertices")]
    Empty,
}

/// Why [`read_mesh`] failed; every variant names the file and renders as one line.
#[derive(Debug, Error)]
pub enum ReadError {
    /// The file could not be read from disk.
    #[error("{}: cannot read file: {}", .path.display(), IoMessage(.error))]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        error: io::Error,
    },
    /// The extension names no supported format.
    #[error(
        "{}: {} (expected .obj, .off, .ply, .stl, .glb or .gltf, or .xyz or .pts for points)",
        .path.display(),
        Extension(.extension)
    )]
    UnknownExtension {
        /// The file.
        path: PathBuf,
        /// Its extension, `None` when it has none.
        extension: Option<String>,
    },
    /// A modeller's format that is not read ([`NOT_READ`]).
    #[error(
        "{}: the .{extension} format is not read; export glTF or OBJ instead (or OFF, PLY, STL)",
        .path.display()
    )]
    NotRead {
        /// The file.
        path: PathBuf,
        /// Its extension, as written.
        extension: String,
    },
    /// The bytes are not a mesh of the format: the file's [`ParseError`].
    #[error("{}: {error}", .path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong with its bytes.
        error: ParseError,
    },
}

/// Why [`write_mesh`] or [`write_atomic`] failed; renders as one line naming the file.
#[derive(Debug, Error)]
pub enum WriteError {
    /// The extension names no supported format.
    #[error(
        "{}: {} (expected .obj, .off, .ply, .stl, .glb or .gltf)",
        .path.display(),
        Extension(.extension)
    )]
    UnknownExtension {
        /// The file.
        path: PathBuf,
        /// Its extension, `None` when it has none.
        extension: Option<String>,
    },
    /// A file-system step failed; `action` says which one.
    #[error("{}: cannot {action}: {}", .path.display(), IoMessage(.error))]
    Io {
        /// The file to be written (not the temporary one).
        path: PathBuf,
        /// The step, as a verb phrase (`"write the temporary file"`).
        action: &'static str,
        /// The operating system's error.
        error: io::Error,
    },
}

impl ParseError {
    fn at(self, path: &Path) -> ReadError {
        ReadError::Parse {
            path: path.to_path_buf(),
            error: self,
        }
    }
}

impl From<MeshError> for ParseError {
    fn from(error: MeshError) -> Self {
        match error {
            MeshError::NonFinite { index, value } => ParseError::NonFinite {
                line: None,
                vertex: index,
                value,
            },
            MeshError::OutOfRange { index, value } => ParseError::OutOfRange {
                line: None,
                vertex: index,
                value,
            },
            MeshError::IndexOutOfRange {
                triangle,
                vertex,
                count,
            } => ParseError::IndexOutOfRange {
                line: None,
                face: triangle,
                vertex: i64::from(vertex),
                count,
            },
            MeshError::Empty => ParseError::Empty,
        }
    }
}

/// Renders `line 7: ` when there is a line number, nothing otherwise.
struct At<'a>(&'a Option<usize>);

impl fmt::Display for At<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(line) => write!(f, "line {line}: "),
            None => Ok(()),
        }
    }
}

struct Extension<'a>(&'a Option<String>);

impl fmt::Display for Extension<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(extension) => write!(f, "unknown mesh format \".{extension}\""),
            None => f.write_str("no file extension to tell the mesh format"),
        }
    }
}

/// An I/O error's message without the ` (os error 2)` suffix, which means nothing to a user.
struct IoMessage<'a>(&'a io::Error);

impl fmt::Display for IoMessage<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let text = self.0.to_string();
        let trimmed = match text.rfind(" (os error ") {
            Some(at) if text.ends_with(')') => &text[..at],
            _ => &text,
        };
        f.write_str(trimmed)
    }
}

/// A token from the file, quoted, escaped and shortened so that garbage input cannot break the
/// one-line error message.
struct Shown<'a>(&'a [u8]);

impl fmt::Display for Shown<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const MAX: usize = 40;
        let cut = &self.0[..self.0.len().min(MAX)];
        write!(f, "\"{}\"", cut.escape_ascii())?;
        if self.0.len() > MAX {
            f.write_str("...")?;
        }
        Ok(())
    }
}

fn syntax(line: Option<usize>, message: impl Into<String>) -> ParseError {
    ParseError::Syntax {
        line,
        message: message.into(),
    }
}

/// Reads and parses the mesh at `path`, with the format taken from its extension.
///
/// The file is only read, never modified. See [`parse_mesh`] for what happens to the data.
///
/// # Errors
/// An unknown extension, an unreadable file, or any [`ParseError`], each with the path attached.
pub fn read_mesh(path: &Path) -> Result<Mesh, ReadError> {
    let format = Format::from_path(path)?;
    let bytes = fs::read(path).map_err(|error| ReadError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    parse_counted(&bytes, format, path.parent())
        .map(|parsed| parsed.mesh)
        .map_err(|error| error.at(path))
}

/// Parses a whole file's bytes as `format`, then welds bit-identical vertices (order of first
/// occurrence kept), remaps the faces and drops triangles that repeat a vertex.
///
/// Polygons are fan-triangulated. A file with vertices but no faces gives a point cloud (a mesh
/// with no triangles). A glTF file's external buffers are not found from bytes alone (use
/// [`read_mesh`]). Never panics, whatever the bytes.
///
/// # Errors
/// Malformed text or header, a truncated binary body, a non-finite coordinate, a face naming a
/// missing vertex, a polygon with fewer than 3 vertices, or no vertices at all.
pub fn parse_mesh(bytes: &[u8], format: Format) -> Result<Mesh, ParseError> {
    parse_counted(bytes, format, None).map(|parsed| parsed.mesh)
}

/// A parsed mesh and how many triangles welding made degenerate (kept for the tests; callers
/// only need the mesh).
struct Parsed {
    mesh: Mesh,
    #[cfg_attr(not(test), allow(dead_code))]
    dropped: usize,
    /// For each vertex of the file, in file order, its vertex in `mesh`.
    welded: Vec<u32>,
}

/// What a format parser produces: positions in file order and triangles indexing them, every
/// index already checked to be in range.
struct Raw {
    positions: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
}

/// `folder`: where a glTF file's external buffers are (none: they are refused).
fn parse_counted(
    bytes: &[u8],
    format: Format,
    folder: Option<&Path>,
) -> Result<Parsed, ParseError> {
    // A blank file is "no vertices" in every format, rather than a format-specific complaint
    // about a missing header.
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(ParseError::Empty);
    }
    let raw = match format {
        Format::Obj => obj::parse(bytes)?,
        Format::Off => off::parse(bytes)?,
        Format::Ply => ply::parse(bytes)?,
        Format::Stl => stl::parse(bytes)?,
        Format::Glb | Format::Gltf => gltf::parse(bytes, folder)?,
        Format::Xyz => xyz::parse(bytes)?,
    };
    weld_counted(raw)
}

/// Welds bit-identical vertices of `positions` as [`read_mesh`] does for every file (order of
/// first occurrence kept, -0.0 and +0.0 one), remaps `triangles` and drops those that then
/// repeat a vertex: the mesh the command line would make of the same data in a file.
///
/// # Errors
/// No vertices, a non-finite coordinate or a triangle naming a missing vertex, with the
/// messages the readers give (vertices and faces counted from 0).
pub fn weld(positions: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Result<Mesh, ParseError> {
    weld_counted(Raw {
        positions,
        triangles,
    })
    .map(|parsed| parsed.mesh)
}

fn weld_counted(raw: Raw) -> Result<Parsed, ParseError> {
    let Raw {
        positions,
        triangles,
    } = raw;
    if positions.is_empty() {
        return Err(ParseError::Empty);
    }
    for (vertex, p) in positions.iter().enumerate() {
        finite(*p, None, vertex)?;
    }
    let mut ids: HashMap<[u64; 3], u32> = HashMap::with_capacity(positions.len());
    let mut remap = Vec::with_capacity(positions.len());
    let mut welded = Vec::new();
    for p in &positions {
        // Adding +0.0 turns -0.0 into +0.0 and leaves every other finite value as it is, so the
        // two zeros share a key. The map is only looked up, never iterated, so the output order
        // is the order of first occurrence.
        let key = p.map(|c| (c + 0.0).to_bits());
        let id = match ids.entry(key) {
            Entry::Occupied(entry) => *entry.get(),
            Entry::Vacant(entry) => {
                let id = u32::try_from(welded.len()).map_err(|_| too_many_vertices())?;
                welded.push(*p);
                *entry.insert(id)
            }
        };
        remap.push(id);
    }
    let mut kept = Vec::with_capacity(triangles.len());
    let mut dropped = 0;
    for (face, t) in triangles.iter().enumerate() {
        let lookup = |v: u32| {
            remap
                .get(v as usize)
                .copied()
                .ok_or(ParseError::IndexOutOfRange {
                    line: None,
                    face,
                    vertex: i64::from(v),
                    count: positions.len(),
                })
        };
        let w = [lookup(t[0])?, lookup(t[1])?, lookup(t[2])?];
        if w[0] == w[1] || w[1] == w[2] || w[0] == w[2] {
            dropped += 1;
        } else {
            kept.push(w);
        }
    }
    let mesh = Mesh::new(welded, kept)?;
    Ok(Parsed {
        mesh,
        dropped,
        welded: remap,
    })
}

fn too_many_vertices() -> ParseError {
    syntax(
        None,
        "the file has more vertices than 32-bit indices can address",
    )
}

/// Writes `mesh` to `path` atomically, in the format its extension names.
///
/// glTF keeps positions in single precision. STL keeps only triangles, in single precision
/// (coordinates beyond the `f32` range saturate),
/// so a point cloud written as STL reads back as empty and unreferenced vertices are lost; the
/// other formats keep everything exactly.
///
/// # Errors
/// An unknown extension, or a failure of [`write_atomic`].
pub fn write_mesh(path: &Path, mesh: &Mesh) -> Result<(), WriteError> {
    let format = format_of(path).map_err(|extension| WriteError::UnknownExtension {
        path: path.to_path_buf(),
        extension,
    })?;
    write_atomic(path, &encode_mesh(mesh, format))
}

/// Encodes `mesh` as the bytes of a `format` file; the same mesh always gives the same bytes.
///
/// STL and glTF hold positions in single precision.
///
/// Text formats print coordinates with the shortest digits that parse back to the same `f64`,
/// so OBJ, OFF and PLY round-trip bit for bit.
pub fn encode_mesh(mesh: &Mesh, format: Format) -> Vec<u8> {
    match format {
        Format::Obj => obj::encode(mesh),
        Format::Off => off::encode(mesh),
        Format::Ply => ply::encode(mesh),
        Format::Stl => stl::encode(mesh),
        Format::Glb => gltf::encode(mesh, &[], None, true),
        Format::Gltf => gltf::encode(mesh, &[], None, false),
        Format::Xyz => xyz::encode(mesh),
    }
}

/// Replaces the file at `path` with `bytes` so that readers see either the old file or the whole
/// new one, never a partial write.
///
/// The bytes go to a temporary file beside `path` (same directory, so the rename cannot cross
/// file systems), which is synced and then renamed over `path`. On any failure the temporary
/// file is removed and `path` is left as it was.
///
/// # Errors
/// [`WriteError::Io`] naming the step that failed: creating the temporary file (e.g. missing
/// directory, no permission), writing and syncing it, or renaming it over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_atomic_with(path, |file| file.write_all(bytes))
}

/// [`write_atomic`] for contents written piece by piece: `write` gets the temporary file
/// (buffered), so a large file need not be built in memory first.
///
/// # Errors
/// As [`write_atomic`]; a failure of `write` counts as writing the temporary file.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut io::BufWriter<File>) -> io::Result<()>,
) -> Result<(), WriteError> {
    let fail = |action, error| WriteError::Io {
        path: path.to_path_buf(),
        action,
        error,
    };
    let Some(name) = path.file_name() else {
        return Err(fail(
            "write",
            io::Error::new(io::ErrorKind::InvalidInput, "the path does not name a file"),
        ));
    };
    let (temp, file) =
        create_temp(path, name).map_err(|e| fail("create a temporary file beside it", e))?;
    let mut buffered = io::BufWriter::new(file);
    let written = write(&mut buffered)
        .and_then(|()| buffered.into_inner().map_err(|e| e.into_error()))
        .and_then(|file| file.sync_all())
        .map_err(|e| fail("write the temporary file", e));
    // The file is closed here (dropped with the writer): some platforms refuse to rename an
    // open file.
    let result = written.and_then(|()| {
        fs::rename(&temp, path).map_err(|e| fail("replace it with the temporary file", e))
    });
    if result.is_err() {
        // Best effort: the original error is the one worth reporting.
        let _ = fs::remove_file(&temp);
    }
    result
}

/// Creates `.NAME.tmp-PID-N` beside `path`; the counter keeps threads of one process apart and
/// `create_new` keeps us from truncating someone else's file.
fn create_temp(path: &Path, name: &OsStr) -> io::Result<(PathBuf, File)> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let mut attempts = 0;
    loop {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let mut temp_name = OsString::from(".");
        temp_name.push(name);
        temp_name.push(format!(".tmp-{}-{n}", std::process::id()));
        let temp = path.with_file_name(temp_name);
        match OpenOptions::new().write(true).create_new(true).open(&temp) {
            Ok(file) => return Ok((temp, file)),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists && attempts < 100 => attempts += 1,
            Err(e) => return Err(e),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Helpers shared by the text formats.

/// Lines numbered from 1, with a trailing `\r` removed so CRLF files behave like LF files.
fn lines(bytes: &[u8]) -> impl Iterator<Item = (usize, &[u8])> + '_ {
    bytes
        .split(|&b| b == b'\n')
        .enumerate()
        .map(|(i, line)| (i + 1, line.strip_suffix(b"\r").unwrap_or(line)))
}

fn tokens(line: &[u8]) -> impl Iterator<Item = &[u8]> + '_ {
    line.split(u8::is_ascii_whitespace)
        .filter(|token| !token.is_empty())
}

fn strip_comment(line: &[u8]) -> &[u8] {
    match line.iter().position(|&b| b == b'#') {
        Some(at) => &line[..at],
        None => line,
    }
}

/// Some editors put a UTF-8 byte order mark in front of text files.
fn strip_bom(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes)
}

fn number(token: &[u8], line: Option<usize>) -> Result<f64, ParseError> {
    std::str::from_utf8(token)
        .ok()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| syntax(line, format!("invalid number {}", Shown(token))))
}

fn integer(token: &[u8], line: Option<usize>) -> Result<i64, ParseError> {
    std::str::from_utf8(token)
        .ok()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| syntax(line, format!("invalid integer {}", Shown(token))))
}

fn count(token: &[u8], line: Option<usize>, what: &str) -> Result<usize, ParseError> {
    std::str::from_utf8(token)
        .ok()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| syntax(line, format!("invalid {what} {}", Shown(token))))
}

/// Reads `x y z` from the front of a line and checks them; the rest of the line (OBJ's `w`,
/// colours, normals) is left alone.
fn coordinates<'a>(
    tokens: &mut impl Iterator<Item = &'a [u8]>,
    line: usize,
    vertex: usize,
) -> Result<[f64; 3], ParseError> {
    let mut p = [0.0; 3];
    for (found, c) in p.iter_mut().enumerate() {
        let Some(token) = tokens.next() else {
            return Err(syntax(
                Some(line),
                format!("expected 3 coordinates, found {found}"),
            ));
        };
        *c = number(token, Some(line))?;
    }
    finite(p, Some(line), vertex)
}

fn finite(p: [f64; 3], line: Option<usize>, vertex: usize) -> Result<[f64; 3], ParseError> {
    if let Some(&value) = p.iter().find(|c| !c.is_finite()) {
        return Err(ParseError::NonFinite {
            line,
            vertex,
            value,
        });
    }
    match p.iter().find(|&&c| !in_range(c)) {
        Some(&value) => Err(ParseError::OutOfRange {
            line,
            vertex,
            value,
        }),
        None => Ok(p),
    }
}

/// Splits a convex-ish polygon into the triangles `(p0, p[i], p[i+1])`.
fn fan(polygon: &[u32], out: &mut Vec<[u32; 3]>) {
    if let Some((&first, rest)) = polygon.split_first() {
        out.extend(rest.windows(2).map(|w| [first, w[0], w[1]]));
    }
}

/// A capacity to reserve for `count` items announced by a header: never more than the input
/// could hold at `min_bytes` per item, so a lying header cannot make us allocate gigabytes.
fn capacity(count: usize, input_len: usize, min_bytes: usize) -> usize {
    count.min(input_len / min_bytes.max(1))
}

fn index_u32(index: usize) -> Result<u32, ParseError> {
    u32::try_from(index).map_err(|_| too_many_vertices())
}

/// Appends `x` with the shortest digits that parse back to the same `f64`.
fn push_number(out: &mut String, x: f64) {
    let magnitude = x.abs();
    // `{}` never switches to exponent notation, so 1e-300 would print 300 zeros; `{:e}` gives
    // the same shortest round-trip digits in a compact form for the extremes.
    // Writing to a String cannot fail.
    let _ = if magnitude == 0.0 || (1e-5..1e16).contains(&magnitude) {
        write!(out, "{x}")
    } else {
        write!(out, "{x:e}")
    };
}

fn push_point(out: &mut String, p: &[f64; 3]) {
    push_number(out, p[0]);
    out.push(' ');
    push_number(out, p[1]);
    out.push(' ');
    push_number(out, p[2]);
}

/// FNV-1a, 64 bits: a fast content hash that is the same on every machine (not a
/// cryptographic one). The weights file keeps one of its model and cage, and `obbcage batch`
/// one of each input file.
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    /// Takes in `bytes`, after those taken before.
    pub fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }

    /// The hash of every byte taken in.
    pub fn finish(self) -> u64 {
        self.0
    }
}

// ---------------------------------------------------------------------------------------------

mod gltf;

mod obj;

mod off;

mod passthrough;
pub use passthrough::ModelFile;

/// The bytes of a glTF file (`binary`: `.glb`, else `.gltf` with its buffer embedded) of
/// `rest` with each of `poses` (meshes with `rest`'s vertices and triangles) as a morph
/// target, and with `animate` (frames a second) an animation stepping from the rest pose
/// through the poses, one a frame. Positions in single precision; the same meshes always give
/// the same bytes.
pub fn encode_poses(rest: &Mesh, poses: &[&Mesh], animate: Option<f64>, binary: bool) -> Vec<u8> {
    gltf::encode(rest, poses, animate, binary)
}

mod ply;

mod stl;

mod xyz;

#[cfg(test)]
mod tests;
