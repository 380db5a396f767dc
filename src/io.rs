//! Reading and writing meshes as OBJ, OFF, PLY and STL files.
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

use crate::mesh::{Mesh, MeshError};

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
}

impl Format {
    /// Picks the format from the extension of `path` (`.obj`, `.off`, `.ply`, `.stl`, any case).
    ///
    /// # Errors
    /// [`ReadError::UnknownExtension`] for any other extension or none.
    pub fn from_path(path: &Path) -> Result<Format, ReadError> {
        format_of(path).map_err(|extension| ReadError::UnknownExtension {
            path: path.to_path_buf(),
            extension,
        })
    }
}

/// The format named by the extension, or the unrecognised extension itself (`None` if there is none).
fn format_of(path: &Path) -> Result<Format, Option<String>> {
    let extension = path.extension().map(|e| e.to_string_lossy().into_owned());
    match extension.as_deref().map(str::to_ascii_lowercase).as_deref() {
        Some("obj") => Ok(Format::Obj),
        Some("off") => Ok(Format::Off),
        Some("ply") => Ok(Format::Ply),
        Some("stl") => Ok(Format::Stl),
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
        line: Option<usize>,
        message: String,
    },
    /// A binary body ends before the data its header announces.
    #[error("truncated binary body: expected {expected} bytes of {what}, found {found}")]
    Truncated {
        what: String,
        expected: u64,
        found: u64,
    },
    /// A coordinate is NaN or infinite.
    #[error("{}vertex {vertex} has a non-finite coordinate ({value})", At(.line))]
    NonFinite {
        line: Option<usize>,
        vertex: usize,
        value: f64,
    },
    /// A face names a vertex that does not exist (`vertex` is the index as written in the file).
    #[error(
        "{}face {face} refers to vertex {vertex} but the file has {count} vertices",
        At(.line)
    )]
    IndexOutOfRange {
        line: Option<usize>,
        face: usize,
        vertex: i64,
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
    Io { path: PathBuf, error: io::Error },
    /// The extension names no supported format.
    #[error(
        "{}: {} (expected .obj, .off, .ply or .stl)",
        .path.display(),
        Extension(.extension)
    )]
    UnknownExtension {
        path: PathBuf,
        extension: Option<String>,
    },
    /// The text or header does not follow the format.
    #[error("{}: {}{message}", .path.display(), At(.line))]
    Parse {
        path: PathBuf,
        line: Option<usize>,
        message: String,
    },
    /// A binary body ends before the data its header announces.
    #[error(
        "{}: truncated binary body: expected {expected} bytes of {what}, found {found}",
        .path.display()
    )]
    Truncated {
        path: PathBuf,
        what: String,
        expected: u64,
        found: u64,
    },
    /// A coordinate is NaN or infinite.
    #[error(
        "{}: {}vertex {vertex} has a non-finite coordinate ({value})",
        .path.display(),
        At(.line)
    )]
    NonFinite {
        path: PathBuf,
        line: Option<usize>,
        vertex: usize,
        value: f64,
    },
    /// A face names a vertex that does not exist.
    #[error(
        "{}: {}face {face} refers to vertex {vertex} but the file has {count} vertices",
        .path.display(),
        At(.line)
    )]
    IndexOutOfRange {
        path: PathBuf,
        line: Option<usize>,
        face: usize,
        vertex: i64,
        count: usize,
    },
    /// The file holds no vertices at all.
    #[error("{}: the file holds no vertices", .path.display())]
    Empty { path: PathBuf },
}

/// Why [`write_mesh`] or [`write_atomic`] failed; renders as one line naming the file.
#[derive(Debug, Error)]
pub enum WriteError {
    /// The extension names no supported format.
    #[error(
        "{}: {} (expected .obj, .off, .ply or .stl)",
        .path.display(),
        Extension(.extension)
    )]
    UnknownExtension {
        path: PathBuf,
        extension: Option<String>,
    },
    /// A file-system step failed; `action` says which one.
    #[error("{}: cannot {action}: {}", .path.display(), IoMessage(.error))]
    Io {
        path: PathBuf,
        action: &'static str,
        error: io::Error,
    },
}

impl ParseError {
    fn at(self, path: &Path) -> ReadError {
        let path = path.to_path_buf();
        match self {
            ParseError::Syntax { line, message } => ReadError::Parse {
                path,
                line,
                message,
            },
            ParseError::Truncated {
                what,
                expected,
                found,
            } => ReadError::Truncated {
                path,
                what,
                expected,
                found,
            },
            ParseError::NonFinite {
                line,
                vertex,
                value,
            } => ReadError::NonFinite {
                path,
                line,
                vertex,
                value,
            },
            ParseError::IndexOutOfRange {
                line,
                face,
                vertex,
                count,
            } => ReadError::IndexOutOfRange {
                path,
                line,
                face,
                vertex,
                count,
            },
            ParseError::Empty => ReadError::Empty { path },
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
    parse_mesh(&bytes, format).map_err(|error| error.at(path))
}

/// Parses a whole file's bytes as `format`, then welds bit-identical vertices (order of first
/// occurrence kept), remaps the faces and drops triangles that repeat a vertex.
///
/// Polygons are fan-triangulated. A file with vertices but no faces gives a point cloud (a mesh
/// with no triangles). Never panics, whatever the bytes.
///
/// # Errors
/// Malformed text or header, a truncated binary body, a non-finite coordinate, a face naming a
/// missing vertex, a polygon with fewer than 3 vertices, or no vertices at all.
pub fn parse_mesh(bytes: &[u8], format: Format) -> Result<Mesh, ParseError> {
    parse_counted(bytes, format).map(|parsed| parsed.mesh)
}

/// A parsed mesh and how many triangles welding made degenerate (kept for the tests; callers
/// only need the mesh).
struct Parsed {
    mesh: Mesh,
    #[cfg_attr(not(test), allow(dead_code))]
    dropped: usize,
}

/// What a format parser produces: positions in file order and triangles indexing them, every
/// index already checked to be in range.
struct Raw {
    positions: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
}

fn parse_counted(bytes: &[u8], format: Format) -> Result<Parsed, ParseError> {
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
    };
    weld(raw)
}

fn weld(raw: Raw) -> Result<Parsed, ParseError> {
    let Raw {
        positions,
        triangles,
    } = raw;
    if positions.is_empty() {
        return Err(ParseError::Empty);
    }
    for (vertex, p) in positions.iter().enumerate() {
        if let Some(&value) = p.iter().find(|c| !c.is_finite()) {
            return Err(ParseError::NonFinite {
                line: None,
                vertex,
                value,
            });
        }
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
    Ok(Parsed { mesh, dropped })
}

fn too_many_vertices() -> ParseError {
    syntax(
        None,
        "the file has more vertices than 32-bit indices can address",
    )
}

/// Writes `mesh` to `path` atomically, in the format its extension names.
///
/// STL keeps only triangles, in single precision (coordinates beyond the `f32` range saturate),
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
/// Text formats print coordinates with the shortest digits that parse back to the same `f64`,
/// so OBJ, OFF and PLY round-trip bit for bit.
pub fn encode_mesh(mesh: &Mesh, format: Format) -> Vec<u8> {
    match format {
        Format::Obj => obj::encode(mesh),
        Format::Off => off::encode(mesh),
        Format::Ply => ply::encode(mesh),
        Format::Stl => stl::encode(mesh),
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
    let (temp, mut file) =
        create_temp(path, name).map_err(|e| fail("create a temporary file beside it", e))?;
    let written = file
        .write_all(bytes)
        .and_then(|()| file.sync_all())
        .map_err(|e| fail("write the temporary file", e));
    // Close before renaming: some platforms refuse to rename an open file.
    drop(file);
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
    match p.iter().find(|c| !c.is_finite()) {
        Some(&value) => Err(ParseError::NonFinite {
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

// ---------------------------------------------------------------------------------------------

mod obj {
    use super::*;

    pub(super) fn parse(bytes: &[u8]) -> Result<Raw, ParseError> {
        let mut positions: Vec<[f64; 3]> = Vec::new();
        let mut triangles = Vec::new();
        let mut polygon = Vec::new();
        let mut face = 0;
        // OBJ lets a face name a vertex defined further down, so positive indices can only be
        // checked at the end; remember the largest one and where it was.
        let mut furthest: Option<(usize, usize, usize)> = None;
        for (line_no, line) in lines(strip_bom(bytes)) {
            let mut words = tokens(strip_comment(line));
            match words.next() {
                Some(b"v") => {
                    let p = coordinates(&mut words, line_no, positions.len())?;
                    positions.push(p);
                }
                Some(b"f") => {
                    polygon.clear();
                    for word in words {
                        // `i`, `i/t`, `i//n`, `i/t/n`: only the position index matters here.
                        let index = word.split(|&b| b == b'/').next().unwrap_or(word);
                        let index = integer(index, Some(line_no))?;
                        let resolved = resolve(index, positions.len(), line_no, face)?;
                        if furthest.map_or(true, |(max, _, _)| resolved > max) {
                            furthest = Some((resolved, face, line_no));
                        }
                        polygon.push(index_u32(resolved)?);
                    }
                    if polygon.len() < 3 {
                        return Err(syntax(
                            Some(line_no),
                            format!(
                                "face {face} has {} vertices (need at least 3)",
                                polygon.len()
                            ),
                        ));
                    }
                    fan(&polygon, &mut triangles);
                    face += 1;
                }
                // Texture coordinates, normals, groups, materials, lines, points, free-form
                // geometry: none of it describes the surface positions we need.
                _ => {}
            }
        }
        if let Some((max, face, line)) = furthest {
            if max >= positions.len() {
                return Err(ParseError::IndexOutOfRange {
                    line: Some(line),
                    face,
                    vertex: i64::try_from(max).map_or(i64::MAX, |m| m.saturating_add(1)),
                    count: positions.len(),
                });
            }
        }
        Ok(Raw {
            positions,
            triangles,
        })
    }

    /// Turns a 1-based or negative (relative to the vertices so far) index into a 0-based one.
    fn resolve(index: i64, defined: usize, line: usize, face: usize) -> Result<usize, ParseError> {
        if index > 0 {
            // Checked against the final vertex count once the whole file is read.
            usize::try_from(index - 1).map_err(|_| too_many_vertices())
        } else if index < 0 {
            let back = usize::try_from(index.unsigned_abs()).unwrap_or(usize::MAX);
            defined.checked_sub(back).ok_or_else(|| {
                syntax(
                    Some(line),
                    format!(
                        "face {face} uses relative vertex index {index} but only {defined} \
                         vertices precede it"
                    ),
                )
            })
        } else {
            Err(syntax(
                Some(line),
                format!("face {face} uses vertex index 0 (OBJ indices start at 1)"),
            ))
        }
    }

    pub(super) fn encode(mesh: &Mesh) -> Vec<u8> {
        let mut out =
            String::with_capacity(mesh.positions().len() * 40 + mesh.triangles().len() * 24);
        for p in mesh.positions() {
            out.push_str("v ");
            push_point(&mut out, p);
            out.push('\n');
        }
        for t in mesh.triangles() {
            let [a, b, c] = t.map(|i| u64::from(i) + 1);
            let _ = writeln!(out, "f {a} {b} {c}");
        }
        out.into_bytes()
    }
}

mod off {
    use super::*;

    pub(super) fn parse(bytes: &[u8]) -> Result<Raw, ParseError> {
        let mut lines = lines(strip_bom(bytes))
            .map(|(n, line)| (n, strip_comment(line)))
            .filter(|(_, line)| tokens(line).next().is_some());
        let Some((header_line, header)) = lines.next() else {
            return Err(ParseError::Empty);
        };
        let mut header_words = tokens(header);
        let keyword = header_words.next().unwrap_or_default();
        if !is_off_keyword(keyword) {
            return Err(syntax(
                Some(header_line),
                format!("expected the OFF header, found {}", Shown(keyword)),
            ));
        }
        // The counts may share the header's line or follow on the next one.
        let mut counts: Vec<&[u8]> = header_words.collect();
        let mut counts_line = header_line;
        if counts
            .first()
            .is_some_and(|w| w.eq_ignore_ascii_case(b"BINARY"))
        {
            return Err(syntax(
                Some(header_line),
                "binary OFF is not supported; convert the file to text OFF, OBJ or PLY",
            ));
        }
        if counts.is_empty() {
            let Some((n, line)) = lines.next() else {
                return Err(syntax(
                    None,
                    "the file ends before the vertex and face counts",
                ));
            };
            counts = tokens(line).collect();
            counts_line = n;
        }
        let [vertices, faces, ..] = counts[..] else {
            return Err(syntax(
                Some(counts_line),
                "expected the vertex and face counts",
            ));
        };
        let vertex_count = count(vertices, Some(counts_line), "vertex count")?;
        let face_count = count(faces, Some(counts_line), "face count")?;

        // "x y z\n" takes at least 6 bytes.
        let mut positions = Vec::with_capacity(capacity(vertex_count, bytes.len(), 6));
        for vertex in 0..vertex_count {
            let Some((n, line)) = lines.next() else {
                return Err(syntax(
                    None,
                    format!(
                        "the header promises {vertex_count} vertices but the file ends after \
                         {vertex}"
                    ),
                ));
            };
            // Colours, normals and texture coordinates of the OFF variants follow x y z.
            positions.push(coordinates(&mut tokens(line), n, vertex)?);
        }

        // "3 a b c\n" takes at least 8 bytes and gives one triangle.
        let mut triangles = Vec::with_capacity(capacity(face_count, bytes.len(), 8));
        let mut polygon = Vec::new();
        for face in 0..face_count {
            let Some((n, line)) = lines.next() else {
                return Err(syntax(
                    None,
                    format!(
                        "the header promises {face_count} faces but the file ends after {face}"
                    ),
                ));
            };
            let mut words = tokens(line);
            let size = count(words.next().unwrap_or_default(), Some(n), "face size")?;
            if size < 3 {
                return Err(syntax(
                    Some(n),
                    format!("face {face} has {size} vertices (need at least 3)"),
                ));
            }
            polygon.clear();
            for found in 0..size {
                let Some(word) = words.next() else {
                    return Err(syntax(
                        Some(n),
                        format!("face {face} should list {size} vertex indices, found {found}"),
                    ));
                };
                let index = integer(word, Some(n))?;
                match usize::try_from(index) {
                    Ok(i) if i < vertex_count => polygon.push(index_u32(i)?),
                    _ => {
                        return Err(ParseError::IndexOutOfRange {
                            line: Some(n),
                            face,
                            vertex: index,
                            count: vertex_count,
                        })
                    }
                }
            }
            // Anything after the indices is a face colour.
            fan(&polygon, &mut triangles);
        }
        Ok(Raw {
            positions,
            triangles,
        })
    }

    /// `OFF` with any of the `ST`, `C`, `N` prefixes that only add per-vertex numbers after xyz.
    fn is_off_keyword(word: &[u8]) -> bool {
        word.len() >= 3 && {
            let (prefix, tail) = word.split_at(word.len() - 3);
            tail.eq_ignore_ascii_case(b"OFF") && prefix.iter().all(|b| b"STCNstcn".contains(b))
        }
    }

    pub(super) fn encode(mesh: &Mesh) -> Vec<u8> {
        let mut out =
            String::with_capacity(32 + mesh.positions().len() * 40 + mesh.triangles().len() * 24);
        let _ = writeln!(
            out,
            "OFF\n{} {} 0",
            mesh.positions().len(),
            mesh.triangles().len()
        );
        for p in mesh.positions() {
            push_point(&mut out, p);
            out.push('\n');
        }
        for [a, b, c] in mesh.triangles() {
            let _ = writeln!(out, "3 {a} {b} {c}");
        }
        out.into_bytes()
    }
}

mod ply {
    use super::*;

    #[derive(Debug, Clone, Copy, PartialEq)]
    enum Scalar {
        I8,
        U8,
        I16,
        U16,
        I32,
        U32,
        F32,
        F64,
    }

    impl Scalar {
        fn from_name(name: &[u8]) -> Option<Scalar> {
            Some(match name {
                b"char" | b"int8" => Scalar::I8,
                b"uchar" | b"uint8" => Scalar::U8,
                b"short" | b"int16" => Scalar::I16,
                b"ushort" | b"uint16" => Scalar::U16,
                b"int" | b"int32" => Scalar::I32,
                b"uint" | b"uint32" => Scalar::U32,
                b"float" | b"float32" => Scalar::F32,
                b"double" | b"float64" => Scalar::F64,
                _ => return None,
            })
        }

        fn size(self) -> usize {
            match self {
                Scalar::I8 | Scalar::U8 => 1,
                Scalar::I16 | Scalar::U16 => 2,
                Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
                Scalar::F64 => 8,
            }
        }

        /// Every PLY scalar type converts to `f64` exactly, so one decoder serves coordinates,
        /// list lengths and indices alike.
        fn decode(self, bytes: &[u8], big_endian: bool) -> f64 {
            fn array<const N: usize>(bytes: &[u8], big_endian: bool) -> [u8; N] {
                let mut a = [0; N];
                let n = N.min(bytes.len());
                a[..n].copy_from_slice(&bytes[..n]);
                if big_endian {
                    a.reverse();
                }
                a
            }
            let b = big_endian;
            match self {
                Scalar::I8 => f64::from(i8::from_le_bytes(array(bytes, b))),
                Scalar::U8 => f64::from(u8::from_le_bytes(array(bytes, b))),
                Scalar::I16 => f64::from(i16::from_le_bytes(array(bytes, b))),
                Scalar::U16 => f64::from(u16::from_le_bytes(array(bytes, b))),
                Scalar::I32 => f64::from(i32::from_le_bytes(array(bytes, b))),
                Scalar::U32 => f64::from(u32::from_le_bytes(array(bytes, b))),
                Scalar::F32 => f64::from(f32::from_le_bytes(array(bytes, b))),
                Scalar::F64 => f64::from_le_bytes(array(bytes, b)),
            }
        }
    }

    #[derive(Debug, Clone, Copy)]
    enum Kind {
        Scalar(Scalar),
        List { count: Scalar, item: Scalar },
    }

    #[derive(Debug)]
    struct Property {
        name: Vec<u8>,
        kind: Kind,
    }

    #[derive(Debug)]
    struct Element {
        name: Vec<u8>,
        count: usize,
        properties: Vec<Property>,
    }

    impl Element {
        /// Bytes per instance in a binary body, if no property is a list.
        fn fixed_size(&self) -> Option<usize> {
            self.properties.iter().try_fold(0, |sum, p| match p.kind {
                Kind::Scalar(s) => Some(sum + s.size()),
                Kind::List { .. } => None,
            })
        }

        fn what(&self) -> String {
            format!("{} data", String::from_utf8_lossy(&self.name))
        }
    }

    enum Encoding {
        Ascii,
        Binary { big_endian: bool },
    }

    struct Header {
        encoding: Encoding,
        elements: Vec<Element>,
        /// Byte offset of the body.
        body: usize,
        /// Number of header lines, so ASCII body errors can give file line numbers.
        lines: usize,
    }

    /// Where the data we need sits among the elements.
    struct Layout {
        /// The vertex element and the property indices of x, y and z.
        vertex: Option<(usize, [usize; 3])>,
        /// The face element and the property index of its vertex list.
        face: Option<(usize, usize)>,
    }

    pub(super) fn parse(bytes: &[u8]) -> Result<Raw, ParseError> {
        let header = parse_header(bytes)?;
        let layout = layout(&header.elements)?;
        let vertex_count = layout
            .vertex
            .and_then(|(e, _)| header.elements.get(e))
            .map_or(0, |e| e.count);
        let body = bytes.get(header.body..).unwrap_or_default();
        let mut sink = Sink {
            positions: Vec::with_capacity(capacity(vertex_count, body.len(), 3)),
            triangles: Vec::new(),
            polygon: Vec::new(),
            vertex_count,
        };
        match header.encoding {
            Encoding::Ascii => read_ascii(body, &header, &layout, &mut sink)?,
            Encoding::Binary { big_endian } => {
                read_binary(body, &header, &layout, big_endian, &mut sink)?
            }
        }
        Ok(Raw {
            positions: sink.positions,
            triangles: sink.triangles,
        })
    }

    fn parse_header(bytes: &[u8]) -> Result<Header, ParseError> {
        let mut pos = 0;
        let mut line_no = 0;
        let mut encoding = None;
        let mut elements: Vec<Element> = Vec::new();
        loop {
            let rest = bytes.get(pos..).unwrap_or_default();
            let Some(len) = rest.iter().position(|&b| b == b'\n') else {
                return Err(if line_no == 0 && !rest.starts_with(b"ply") {
                    not_ply()
                } else {
                    syntax(None, "the header has no end_header line")
                });
            };
            line_no += 1;
            let line = &rest[..len];
            pos += len + 1;
            let at = Some(line_no);
            let mut words = tokens(line);
            let keyword = words.next();
            if line_no == 1 {
                if keyword != Some(b"ply") || words.next().is_some() {
                    return Err(not_ply());
                }
                continue;
            }
            match keyword {
                None | Some(b"comment" | b"obj_info") => {}
                Some(b"format") => {
                    encoding = Some(match words.next() {
                        Some(b"ascii") => Encoding::Ascii,
                        Some(b"binary_little_endian") => Encoding::Binary { big_endian: false },
                        Some(b"binary_big_endian") => Encoding::Binary { big_endian: true },
                        other => {
                            return Err(syntax(
                                at,
                                format!(
                                    "unknown PLY format {} (expected ascii, \
                                     binary_little_endian or binary_big_endian)",
                                    Shown(other.unwrap_or_default())
                                ),
                            ))
                        }
                    });
                }
                Some(b"element") => {
                    let (Some(name), Some(n)) = (words.next(), words.next()) else {
                        return Err(syntax(at, "expected \"element NAME COUNT\""));
                    };
                    elements.push(Element {
                        name: name.to_vec(),
                        count: count(n, at, "element count")?,
                        properties: Vec::new(),
                    });
                }
                Some(b"property") => {
                    let Some(element) = elements.last_mut() else {
                        return Err(syntax(at, "a property comes before any element"));
                    };
                    let kind = match words.next() {
                        Some(b"list") => {
                            let count = scalar(words.next(), at)?;
                            let item = scalar(words.next(), at)?;
                            Kind::List { count, item }
                        }
                        other => Kind::Scalar(scalar(other, at)?),
                    };
                    let Some(name) = words.next() else {
                        return Err(syntax(at, "the property has no name"));
                    };
                    element.properties.push(Property {
                        name: name.to_vec(),
                        kind,
                    });
                }
                Some(b"end_header") => break,
                Some(other) => {
                    return Err(syntax(
                        at,
                        format!("unknown header keyword {}", Shown(other)),
                    ))
                }
            }
        }
        let Some(encoding) = encoding else {
            return Err(syntax(None, "the header has no format line"));
        };
        Ok(Header {
            encoding,
            elements,
            body: pos,
            lines: line_no,
        })
    }

    fn not_ply() -> ParseError {
        syntax(Some(1), "not a PLY file: the first line must be \"ply\"")
    }

    fn scalar(word: Option<&[u8]>, line: Option<usize>) -> Result<Scalar, ParseError> {
        let word = word.unwrap_or_default();
        Scalar::from_name(word)
            .ok_or_else(|| syntax(line, format!("unknown property type {}", Shown(word))))
    }

    fn layout(elements: &[Element]) -> Result<Layout, ParseError> {
        let mut vertex = None;
        if let Some(e) = elements.iter().position(|e| e.name == b"vertex") {
            let properties = &elements[e].properties;
            let find = |axis: &str| match properties.iter().position(|p| p.name == axis.as_bytes())
            {
                Some(p) if matches!(properties[p].kind, Kind::Scalar(_)) => Ok(p),
                Some(_) => Err(syntax(
                    None,
                    format!("the vertex property \"{axis}\" is a list, not a number"),
                )),
                None => Err(syntax(
                    None,
                    format!("the vertex element has no \"{axis}\" property"),
                )),
            };
            vertex = Some((e, [find("x")?, find("y")?, find("z")?]));
        }
        let mut face = None;
        if let Some(e) = elements.iter().position(|e| e.name == b"face") {
            let list = elements[e].properties.iter().position(|p| {
                matches!(p.kind, Kind::List { .. })
                    && (p.name == b"vertex_indices" || p.name == b"vertex_index")
            });
            match list {
                Some(p) => face = Some((e, p)),
                // An empty face element is harmless however it is declared.
                None if elements[e].count == 0 => {}
                None => return Err(syntax(None, "the face element has no vertex_indices list")),
            }
        }
        Ok(Layout { vertex, face })
    }

    /// Collects vertices and faces as the body is decoded, checking them on the way.
    struct Sink {
        positions: Vec<[f64; 3]>,
        triangles: Vec<[u32; 3]>,
        polygon: Vec<u32>,
        /// From the header, so faces can be checked even if they precede the vertices.
        vertex_count: usize,
    }

    impl Sink {
        fn vertex(&mut self, p: [f64; 3], line: Option<usize>) -> Result<(), ParseError> {
            let p = finite(p, line, self.positions.len())?;
            self.positions.push(p);
            Ok(())
        }

        fn index(
            &mut self,
            face: usize,
            value: f64,
            line: Option<usize>,
        ) -> Result<(), ParseError> {
            if value.fract() != 0.0 {
                return Err(syntax(
                    line,
                    format!("face {face} has a non-integer vertex index {value}"),
                ));
            }
            if value < 0.0 || value >= self.vertex_count as f64 {
                return Err(ParseError::IndexOutOfRange {
                    line,
                    face,
                    // Saturating conversion; the value is integral and within i64 for every
                    // PLY integer type.
                    vertex: value as i64,
                    count: self.vertex_count,
                });
            }
            // In range means below vertex_count, so the conversion is exact.
            self.polygon.push(index_u32(value as usize)?);
            Ok(())
        }

        fn end_face(&mut self, face: usize, line: Option<usize>) -> Result<(), ParseError> {
            if self.polygon.len() < 3 {
                return Err(syntax(
                    line,
                    format!(
                        "face {face} has {} vertices (need at least 3)",
                        self.polygon.len()
                    ),
                ));
            }
            fan(&self.polygon, &mut self.triangles);
            self.polygon.clear();
            Ok(())
        }
    }

    fn list_len(value: f64, line: Option<usize>) -> Result<usize, ParseError> {
        if value >= 0.0 && value.fract() == 0.0 && value <= usize::MAX as f64 {
            Ok(value as usize)
        } else {
            Err(syntax(line, format!("invalid list length {value}")))
        }
    }

    #[derive(Clone, Copy, PartialEq)]
    enum Role {
        Vertex([usize; 3]),
        Face(usize),
        Other,
    }

    fn role(layout: &Layout, element: usize) -> Role {
        match (layout.vertex, layout.face) {
            (Some((e, axes)), _) if e == element => Role::Vertex(axes),
            (_, Some((e, list))) if e == element => Role::Face(list),
            _ => Role::Other,
        }
    }

    fn read_binary(
        body: &[u8],
        header: &Header,
        layout: &Layout,
        big_endian: bool,
        sink: &mut Sink,
    ) -> Result<(), ParseError> {
        let mut pos = 0;
        for (e, element) in header.elements.iter().enumerate() {
            let role = role(layout, e);
            let start = pos;
            let available = body.len().saturating_sub(start);
            let truncated = |pos: usize, need: usize| ParseError::Truncated {
                what: element.what(),
                expected: (pos - start) as u64 + need as u64,
                found: available as u64,
            };
            if let Some(size) = element.fixed_size() {
                // Checking the whole element up front gives the exact size in the error.
                let total = element.count.saturating_mul(size);
                if total > available {
                    return Err(ParseError::Truncated {
                        what: element.what(),
                        expected: element.count as u64 * size as u64,
                        found: available as u64,
                    });
                }
                if role == Role::Other {
                    pos += total;
                    continue;
                }
            }
            for i in 0..element.count {
                let mut p = [0.0; 3];
                for (index, property) in element.properties.iter().enumerate() {
                    match property.kind {
                        Kind::Scalar(s) => {
                            let bytes = take(body, &mut pos, s.size())
                                .ok_or_else(|| truncated(pos, s.size()))?;
                            if let Role::Vertex(axes) = role {
                                if let Some(axis) = axes.iter().position(|&a| a == index) {
                                    p[axis] = s.decode(bytes, big_endian);
                                }
                            }
                        }
                        Kind::List { count, item } => {
                            let bytes = take(body, &mut pos, count.size())
                                .ok_or_else(|| truncated(pos, count.size()))?;
                            let len = list_len(count.decode(bytes, big_endian), None)?;
                            let need = len.saturating_mul(item.size());
                            let items =
                                take(body, &mut pos, need).ok_or_else(|| truncated(pos, need))?;
                            if role == Role::Face(index) {
                                for value in items.chunks_exact(item.size()) {
                                    sink.index(i, item.decode(value, big_endian), None)?;
                                }
                            }
                        }
                    }
                }
                match role {
                    Role::Vertex(_) => sink.vertex(p, None)?,
                    Role::Face(_) => sink.end_face(i, None)?,
                    Role::Other => {}
                }
            }
        }
        Ok(())
    }

    fn take<'a>(body: &'a [u8], pos: &mut usize, n: usize) -> Option<&'a [u8]> {
        let end = pos.checked_add(n)?;
        let bytes = body.get(*pos..end)?;
        *pos = end;
        Some(bytes)
    }

    /// Whitespace-separated words of an ASCII body with their line numbers; PLY does not require
    /// one element per line, so the body is read as a stream of words.
    struct Words<'a> {
        bytes: &'a [u8],
        pos: usize,
        line: usize,
    }

    impl<'a> Words<'a> {
        fn next(&mut self) -> Option<(&'a [u8], usize)> {
            while let Some(&b) = self.bytes.get(self.pos) {
                if !b.is_ascii_whitespace() {
                    break;
                }
                if b == b'\n' {
                    self.line += 1;
                }
                self.pos += 1;
            }
            let start = self.pos;
            while self
                .bytes
                .get(self.pos)
                .is_some_and(|b| !b.is_ascii_whitespace())
            {
                self.pos += 1;
            }
            let word = self.bytes.get(start..self.pos)?;
            (!word.is_empty()).then_some((word, self.line))
        }
    }

    fn read_ascii(
        body: &[u8],
        header: &Header,
        layout: &Layout,
        sink: &mut Sink,
    ) -> Result<(), ParseError> {
        let mut words = Words {
            bytes: body,
            pos: 0,
            line: header.lines + 1,
        };
        for (e, element) in header.elements.iter().enumerate() {
            // Without properties an instance has no words, and looping over a huge count
            // would achieve nothing.
            if element.properties.is_empty() {
                continue;
            }
            let role = role(layout, e);
            let name = String::from_utf8_lossy(&element.name);
            for i in 0..element.count {
                let mut next = || {
                    words
                        .next()
                        .ok_or_else(|| syntax(None, format!("the file ends inside {name} {i}")))
                };
                let mut p = [0.0; 3];
                let mut first_line = None;
                let mut last_line = None;
                for (index, property) in element.properties.iter().enumerate() {
                    let (word, line) = next()?;
                    first_line.get_or_insert(line);
                    last_line = Some(line);
                    match property.kind {
                        Kind::Scalar(_) => {
                            if let Role::Vertex(axes) = role {
                                if let Some(axis) = axes.iter().position(|&a| a == index) {
                                    p[axis] = number(word, Some(line))?;
                                }
                            }
                        }
                        Kind::List { .. } => {
                            let len = list_len(number(word, Some(line))?, Some(line))?;
                            for _ in 0..len {
                                let (word, line) = next()?;
                                last_line = Some(line);
                                if role == Role::Face(index) {
                                    sink.index(i, number(word, Some(line))?, Some(line))?;
                                }
                            }
                        }
                    }
                }
                match role {
                    Role::Vertex(_) => sink.vertex(p, first_line)?,
                    Role::Face(_) => sink.end_face(i, last_line)?,
                    Role::Other => {}
                }
            }
        }
        Ok(())
    }

    pub(super) fn encode(mesh: &Mesh) -> Vec<u8> {
        let positions = mesh.positions();
        let triangles = mesh.triangles();
        // `int` indices as asked for by most readers; `uint` only when they would not fit.
        let wide = positions.len() > i32::MAX as usize;
        let mut out = Vec::with_capacity(256 + positions.len() * 24 + triangles.len() * 13);
        let header = format!(
            "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty double x\n\
             property double y\nproperty double z\nelement face {}\n\
             property list uchar {} vertex_indices\nend_header\n",
            positions.len(),
            triangles.len(),
            if wide { "uint" } else { "int" }
        );
        out.extend_from_slice(header.as_bytes());
        for p in positions {
            for c in p {
                out.extend_from_slice(&c.to_le_bytes());
            }
        }
        for t in triangles {
            out.push(3);
            for &i in t {
                // Below 2^31 when not wide, so the signed and unsigned encodings agree.
                out.extend_from_slice(&i.to_le_bytes());
            }
        }
        out
    }
}

mod stl {
    use super::*;

    const HEADER: usize = 80;
    const RECORD: usize = 50;

    pub(super) fn parse(bytes: &[u8]) -> Result<Raw, ParseError> {
        let count = bytes
            .get(HEADER..HEADER + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
        // Size decides first: many binary files start their header with "solid" too.
        if let Some(count) = count {
            if (HEADER as u64 + 4) + RECORD as u64 * u64::from(count) == bytes.len() as u64 {
                return parse_binary(bytes);
            }
        }
        if starts_with_solid(bytes) {
            let ascii = parse_ascii(bytes);
            let failed = ascii.as_ref().map_or(true, |raw| raw.positions.is_empty());
            // "Text" with control bytes in it that yields nothing is a damaged binary file whose
            // header happens to say "solid"; the size mismatch explains the problem better.
            if failed && looks_binary(bytes) {
                return Err(size_error(bytes.len(), count));
            }
            return ascii;
        }
        Err(size_error(bytes.len(), count))
    }

    fn starts_with_solid(bytes: &[u8]) -> bool {
        strip_bom(bytes)
            .trim_ascii_start()
            .get(..5)
            .is_some_and(|w| w.eq_ignore_ascii_case(b"solid"))
    }

    fn looks_binary(bytes: &[u8]) -> bool {
        bytes
            .iter()
            .any(|&b| (b < 0x20 && !b.is_ascii_whitespace() && b != 0x0b) || b == 0x7f)
    }

    fn size_error(len: usize, count: Option<u32>) -> ParseError {
        let Some(count) = count else {
            return ParseError::Truncated {
                what: "STL header and triangle count".into(),
                expected: HEADER as u64 + 4,
                found: len as u64,
            };
        };
        let need = RECORD as u64 * u64::from(count);
        let found = len as u64 - (HEADER as u64 + 4);
        if found < need {
            ParseError::Truncated {
                what: "triangle data".into(),
                expected: need,
                found,
            }
        } else {
            syntax(
                None,
                format!(
                    "not a valid STL file: as binary, its {count} triangles need {need} bytes \
                     after the header but {found} follow; as ASCII, it would have to start \
                     with \"solid\""
                ),
            )
        }
    }

    fn parse_binary(bytes: &[u8]) -> Result<Raw, ParseError> {
        let body = bytes.get(HEADER + 4..).unwrap_or_default();
        let records = body.chunks_exact(RECORD);
        let mut positions = Vec::with_capacity(records.len() * 3);
        let mut triangles = Vec::with_capacity(records.len());
        for record in records {
            let first = index_u32(positions.len())?;
            // Bytes 0..12 are the stored normal, ignored: it is often wrong or zero, and the
            // vertex order defines the orientation anyway.
            for corner in 0..3 {
                let at = 12 + 12 * corner;
                let p = [at, at + 4, at + 8].map(|o| f64::from(f32_le(record, o)));
                positions.push(finite(p, None, positions.len())?);
            }
            triangles.push([first, first + 1, first + 2]);
        }
        Ok(Raw {
            positions,
            triangles,
        })
    }

    fn f32_le(bytes: &[u8], at: usize) -> f32 {
        let mut a = [0; 4];
        if let Some(b) = bytes.get(at..at + 4) {
            a.copy_from_slice(b);
        }
        f32::from_le_bytes(a)
    }

    fn parse_ascii(bytes: &[u8]) -> Result<Raw, ParseError> {
        let mut positions = Vec::new();
        let mut triangles = Vec::new();
        let mut polygon = Vec::new();
        // Where the vertices of the open `outer loop` start, if one is open.
        let mut open_loop: Option<usize> = None;
        let mut last_line = 1;
        for (n, line) in lines(strip_bom(bytes)) {
            last_line = n;
            let mut words = tokens(line);
            let Some(keyword) = words.next() else {
                continue;
            };
            let is = |name: &[u8]| keyword.eq_ignore_ascii_case(name);
            if is(b"vertex") {
                if open_loop.is_none() {
                    return Err(syntax(Some(n), "\"vertex\" outside an outer loop"));
                }
                let p = coordinates(&mut words, n, positions.len())?;
                positions.push(p);
            } else if is(b"outer") {
                if open_loop.is_some() {
                    return Err(syntax(Some(n), "\"outer loop\" inside another loop"));
                }
                open_loop = Some(positions.len());
            } else if is(b"endloop") {
                let Some(start) = open_loop.take() else {
                    return Err(syntax(Some(n), "\"endloop\" without \"outer loop\""));
                };
                let corners = positions.len() - start;
                if corners < 3 {
                    return Err(syntax(
                        Some(n),
                        format!("the loop has {corners} vertices (need at least 3)"),
                    ));
                }
                polygon.clear();
                for i in start..positions.len() {
                    polygon.push(index_u32(i)?);
                }
                fan(&polygon, &mut triangles);
            } else if is(b"facet") || is(b"endfacet") || is(b"solid") || is(b"endsolid") {
                // Normals are ignored (see parse_binary); solid names are free text. Several
                // solids may follow one another in one file.
                if open_loop.is_some() {
                    return Err(syntax(
                        Some(n),
                        format!("{} inside an outer loop", Shown(keyword)),
                    ));
                }
            } else {
                return Err(syntax(
                    Some(n),
                    format!("unexpected {} in ASCII STL", Shown(keyword)),
                ));
            }
        }
        if open_loop.is_some() {
            return Err(syntax(
                Some(last_line),
                "the file ends inside an outer loop",
            ));
        }
        Ok(Raw {
            positions,
            triangles,
        })
    }

    pub(super) fn encode(mesh: &Mesh) -> Vec<u8> {
        let positions = mesh.positions();
        // A binary STL cannot count more; no mesh that fits in memory gets near it.
        let count = mesh.triangles().len().min(u32::MAX as usize);
        let mut out = Vec::with_capacity(HEADER + 4 + RECORD * count);
        // Deliberately not starting with "solid", which would make naive readers try ASCII.
        out.extend_from_slice(b"binary STL written by obbcage");
        out.resize(HEADER, b' ');
        out.extend_from_slice(&(count as u32).to_le_bytes());
        for t in &mesh.triangles()[..count] {
            // Mesh guarantees the indices are in range.
            let [a, b, c] = t.map(|i| positions[i as usize].map(to_f32));
            // The normal of the triangle as stored, so that it matches what readers see, and
            // products of f32-range values cannot overflow in f64.
            let normal = unit_normal([a, b, c].map(|p| p.map(f64::from))).map(|x| x as f32);
            for v in [normal, a, b, c] {
                for x in v {
                    out.extend_from_slice(&x.to_le_bytes());
                }
            }
            out.extend_from_slice(&[0, 0]);
        }
        out
    }

    /// Saturates rather than writing an infinity that no reader would accept.
    fn to_f32(x: f64) -> f32 {
        x.clamp(-f64::from(f32::MAX), f64::from(f32::MAX)) as f32
    }

    fn unit_normal([a, b, c]: [[f64; 3]; 3]) -> [f64; 3] {
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let n = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if len > 0.0 && len.is_finite() {
            n.map(|x| x / len)
        } else {
            [0.0; 3]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scratch directory removed when the test ends.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(tag: &str) -> TempDir {
            static NEXT: AtomicU64 = AtomicU64::new(0);
            let n = NEXT.fetch_add(1, Ordering::Relaxed);
            let dir = std::env::temp_dir()
                .join(format!("obbcage-io-test-{tag}-{}-{n}", std::process::id()));
            fs::create_dir_all(&dir).expect("create test directory");
            TempDir(dir)
        }

        fn path(&self, name: &str) -> PathBuf {
            self.0.join(name)
        }

        fn names(&self) -> Vec<String> {
            let mut names: Vec<String> = fs::read_dir(&self.0)
                .expect("list test directory")
                .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
                .collect();
            names.sort();
            names
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = fs::remove_dir_all(&self.0);
        }
    }

    const ALL: [Format; 4] = [Format::Obj, Format::Off, Format::Ply, Format::Stl];

    fn mesh(positions: Vec<[f64; 3]>, triangles: Vec<[u32; 3]>) -> Mesh {
        Mesh::new(positions, triangles).expect("valid test mesh")
    }

    fn parse(text: &str, format: Format) -> Result<Mesh, ParseError> {
        parse_mesh(text.as_bytes(), format)
    }

    fn message(result: Result<Mesh, ParseError>, name: &str) -> String {
        result
            .expect_err("should fail")
            .at(Path::new(name))
            .to_string()
    }

    /// Values whose decimal form is tricky: shortest round-trip digits, signed zero, extremes,
    /// subnormals.
    fn awkward_mesh() -> Mesh {
        mesh(
            vec![
                [0.1, 1.0 / 3.0, -0.0],
                [std::f64::consts::PI, -2.5e-7, 1e300],
                [5e-324, f64::MAX, -f64::MIN_POSITIVE],
                [123456789.12345679, -1e16, 1e-5],
                [7.0, 8.0, 9.0],
            ],
            vec![[0, 1, 2], [0, 2, 3], [3, 2, 1]],
        )
    }

    fn bits(mesh: &Mesh) -> Vec<[u64; 3]> {
        mesh.positions()
            .iter()
            .map(|p| p.map(f64::to_bits))
            .collect()
    }

    /// A tetrahedron whose vertices first appear in index order, with f32-exact coordinates,
    /// so that even STL (which drops unreferenced vertices and stores f32) reproduces it.
    fn tetrahedron() -> Mesh {
        mesh(
            vec![
                [0.0, 0.0, 0.0],
                [1.5, 0.0, 0.0],
                [0.0, 2.25, 0.0],
                [0.0, 0.0, -3.125],
            ],
            vec![[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]],
        )
    }

    /// A unit cube as six separate quads, four fresh vertices each.
    fn cube_corners() -> Vec<[f64; 3]> {
        let faces: [[[f64; 3]; 4]; 6] = [
            [[0., 0., 0.], [0., 1., 0.], [1., 1., 0.], [1., 0., 0.]],
            [[0., 0., 1.], [1., 0., 1.], [1., 1., 1.], [0., 1., 1.]],
            [[0., 0., 0.], [1., 0., 0.], [1., 0., 1.], [0., 0., 1.]],
            [[0., 1., 0.], [0., 1., 1.], [1., 1., 1.], [1., 1., 0.]],
            [[0., 0., 0.], [0., 0., 1.], [0., 1., 1.], [0., 1., 0.]],
            [[1., 0., 0.], [1., 1., 0.], [1., 1., 1.], [1., 0., 1.]],
        ];
        faces.iter().flatten().copied().collect()
    }

    fn cube_obj() -> String {
        let mut s = String::from("# cube as 6 quads\n");
        for p in cube_corners() {
            s += &format!("v {} {} {}\n", p[0], p[1], p[2]);
        }
        for f in 0..6 {
            s += &format!(
                "f {} {} {} {}\n",
                4 * f + 1,
                4 * f + 2,
                4 * f + 3,
                4 * f + 4
            );
        }
        s
    }

    fn cube_off() -> String {
        let mut s = String::from("OFF\n24 6 0\n");
        for p in cube_corners() {
            s += &format!("{} {} {}\n", p[0], p[1], p[2]);
        }
        for f in 0..6 {
            s += &format!("4 {} {} {} {}\n", 4 * f, 4 * f + 1, 4 * f + 2, 4 * f + 3);
        }
        s
    }

    fn assert_closed_cube(m: &Mesh) {
        assert_eq!(m.positions().len(), 8);
        assert_eq!(m.triangles().len(), 12);
        assert!(
            (m.signed_volume() - 1.0).abs() < 1e-12,
            "{}",
            m.signed_volume()
        );
        // Welded and closed: every undirected edge is shared by exactly two triangles.
        let mut edges = HashMap::new();
        for t in m.triangles() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
            }
        }
        assert_eq!(edges.len(), 18);
        assert!(edges.values().all(|&n| n == 2));
    }

    // --- formats and paths -------------------------------------------------------------

    #[test]
    fn format_from_extension_ignores_case() {
        for (name, format) in [
            ("a.obj", Format::Obj),
            ("dir.v2/B.OBJ", Format::Obj),
            ("c.Off", Format::Off),
            ("d.PLY", Format::Ply),
            ("e.stl", Format::Stl),
            ("f.sTl", Format::Stl),
        ] {
            assert_eq!(
                Format::from_path(Path::new(name)).ok(),
                Some(format),
                "{name}"
            );
        }
    }

    #[test]
    fn unknown_extension_names_file_and_choices() {
        let e = Format::from_path(Path::new("homer.xyz")).expect_err("xyz");
        assert!(matches!(e, ReadError::UnknownExtension { .. }));
        assert_eq!(
            e.to_string(),
            "homer.xyz: unknown mesh format \".xyz\" (expected .obj, .off, .ply or .stl)"
        );
        let e = Format::from_path(Path::new("homer")).expect_err("none");
        assert_eq!(
            e.to_string(),
            "homer: no file extension to tell the mesh format (expected .obj, .off, .ply or .stl)"
        );
        // read_mesh refuses before touching the disk.
        assert!(matches!(
            read_mesh(Path::new("does/not/exist.xyz")),
            Err(ReadError::UnknownExtension { .. })
        ));
    }

    #[test]
    fn missing_file_is_an_io_error_without_os_error_noise() {
        let dir = TempDir::new("missing");
        let path = dir.path("missing.off");
        let e = read_mesh(&path).expect_err("missing");
        assert!(matches!(e, ReadError::Io { .. }));
        assert_eq!(
            e.to_string(),
            format!(
                "{}: cannot read file: No such file or directory",
                path.display()
            )
        );
    }

    // --- round trips -------------------------------------------------------------------

    #[test]
    fn text_and_ply_round_trips_are_bit_identical() {
        let original = awkward_mesh();
        for format in [Format::Obj, Format::Off, Format::Ply] {
            let bytes = encode_mesh(&original, format);
            let back = parse_mesh(&bytes, format).expect("parse own output");
            assert_eq!(bits(&back), bits(&original), "{format:?}");
            assert_eq!(back.triangles(), original.triangles(), "{format:?}");
        }
    }

    #[test]
    fn stl_round_trip_keeps_f32_exact_meshes() {
        let original = tetrahedron();
        let bytes = encode_mesh(&original, Format::Stl);
        assert_eq!(bytes.len(), 84 + 50 * 4);
        assert!(!bytes.starts_with(b"solid"));
        let back = parse_mesh(&bytes, Format::Stl).expect("parse own output");
        assert_eq!(back, original);
    }

    #[test]
    fn stl_saturates_coordinates_beyond_f32() {
        let m = mesh(
            vec![[1e300, 0.0, 0.0], [0.0, -1e300, 0.0], [0.0, 0.0, 1.0]],
            vec![[0, 1, 2]],
        );
        let back = parse_mesh(&encode_mesh(&m, Format::Stl), Format::Stl).expect("readable");
        let max = f64::from(f32::MAX);
        assert_eq!(
            back.positions(),
            [[max, 0.0, 0.0], [0.0, -max, 0.0], [0.0, 0.0, 1.0]]
        );
    }

    #[test]
    fn stl_normals_are_unit_and_outward() {
        let bytes = encode_mesh(&tetrahedron(), Format::Stl);
        // First triangle (0, 1, 2) lies in z = 0 and winds counter-clockwise seen from +z.
        let normal: Vec<f32> = (0..3)
            .map(|k| {
                let at = 84 + 4 * k;
                f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
            })
            .collect();
        assert_eq!(normal, [0.0, 0.0, 1.0]);
    }

    #[test]
    fn point_clouds_round_trip_where_the_format_can_hold_them() {
        let cloud = mesh(vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], vec![]);
        for format in [Format::Obj, Format::Off, Format::Ply] {
            let back = parse_mesh(&encode_mesh(&cloud, format), format).expect("cloud");
            assert_eq!(back, cloud, "{format:?}");
            assert!(back.is_point_cloud());
        }
        // STL has no way to store a lone vertex.
        assert_eq!(
            parse_mesh(&encode_mesh(&cloud, Format::Stl), Format::Stl),
            Err(ParseError::Empty)
        );
    }

    #[test]
    fn encoding_is_deterministic_and_stable() {
        let m = awkward_mesh();
        for format in ALL {
            let first = encode_mesh(&m, format);
            assert_eq!(first, encode_mesh(&m, format), "{format:?}");
            // Reading back and writing again gives the same bytes: nothing drifts.
            let back = parse_mesh(&first, format).expect("parse");
            assert_eq!(encode_mesh(&back, format), first, "{format:?}");
        }
    }

    #[test]
    fn writers_produce_the_documented_layouts() {
        let m = mesh(
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.5, 0.0]],
            vec![[0, 1, 2]],
        );
        assert_eq!(
            String::from_utf8(encode_mesh(&m, Format::Obj)).expect("utf8"),
            "v 0 0 0\nv 1 0 0\nv 0 1.5 0\nf 1 2 3\n"
        );
        assert_eq!(
            String::from_utf8(encode_mesh(&m, Format::Off)).expect("utf8"),
            "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1.5 0\n3 0 1 2\n"
        );
        let ply = encode_mesh(&m, Format::Ply);
        let header = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n\
                      property double x\nproperty double y\nproperty double z\n\
                      element face 1\nproperty list uchar int vertex_indices\nend_header\n";
        assert!(ply.starts_with(header.as_bytes()));
        assert_eq!(ply.len(), header.len() + 3 * 24 + 13);
        assert_eq!(
            ply[header.len() + 72..],
            [3, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]
        );
    }

    #[test]
    fn numbers_use_exponents_only_at_the_extremes() {
        let mut s = String::new();
        for x in [0.0, -0.0, 0.5, 1e-5, 123.25, 1e15, 1e16, 2.5e-7, 1e300] {
            push_number(&mut s, x);
            s.push(' ');
        }
        assert_eq!(
            s,
            "0 -0 0.5 0.00001 123.25 1000000000000000 1e16 2.5e-7 1e300 "
        );
    }

    #[test]
    fn write_and_read_through_files() {
        let dir = TempDir::new("files");
        let original = awkward_mesh();
        for name in ["m.obj", "m.OFF", "m.ply"] {
            let path = dir.path(name);
            write_mesh(&path, &original).expect("write");
            let back = read_mesh(&path).expect("read");
            assert_eq!(bits(&back), bits(&original), "{name}");
            assert_eq!(back.triangles(), original.triangles(), "{name}");
        }
        let path = dir.path("m.stl");
        write_mesh(&path, &tetrahedron()).expect("write stl");
        assert_eq!(read_mesh(&path).expect("read stl"), tetrahedron());
        assert_eq!(dir.names(), ["m.OFF", "m.obj", "m.ply", "m.stl"]);

        let e = write_mesh(&dir.path("m.xyz"), &original).expect_err("xyz");
        assert!(matches!(e, WriteError::UnknownExtension { .. }));
        assert!(e
            .to_string()
            .ends_with("m.xyz: unknown mesh format \".xyz\" (expected .obj, .off, .ply or .stl)"));
        assert!(!dir.path("m.xyz").exists());
    }

    #[test]
    fn reading_leaves_the_file_untouched() {
        let dir = TempDir::new("untouched");
        let path = dir.path("cube.obj");
        fs::write(&path, cube_obj()).expect("write");
        let before = fs::metadata(&path).expect("meta");
        let bytes = fs::read(&path).expect("read");
        read_mesh(&path).expect("parse");
        let after = fs::metadata(&path).expect("meta");
        assert_eq!(fs::read(&path).expect("read"), bytes);
        assert_eq!(before.modified().ok(), after.modified().ok());
        assert_eq!(before.permissions(), after.permissions());
        assert_eq!(dir.names(), ["cube.obj"]);
    }

    // --- write_atomic ------------------------------------------------------------------

    #[test]
    fn write_atomic_creates_and_replaces_without_leftovers() {
        let dir = TempDir::new("atomic");
        let path = dir.path("out.json");
        write_atomic(&path, b"first").expect("create");
        assert_eq!(fs::read(&path).expect("read"), b"first");
        write_atomic(&path, b"second, longer").expect("replace");
        assert_eq!(fs::read(&path).expect("read"), b"second, longer");
        write_atomic(&path, b"").expect("empty");
        assert_eq!(fs::read(&path).expect("read"), b"");
        assert_eq!(dir.names(), ["out.json"]);
    }

    #[test]
    fn write_atomic_failures_leave_nothing_behind() {
        let dir = TempDir::new("atomic-fail");
        // The directory does not exist: the temporary file cannot even be created.
        let e = write_atomic(&dir.path("nope/out.obj"), b"x").expect_err("no dir");
        assert!(matches!(e, WriteError::Io { .. }));
        assert!(
            e.to_string()
                .contains("cannot create a temporary file beside it"),
            "{e}"
        );

        // The target is a non-empty directory: the rename fails after the temporary file was
        // written, and that file must be cleaned up.
        let target = dir.path("taken");
        fs::create_dir(&target).expect("mkdir");
        fs::write(target.join("inner"), b"keep").expect("inner");
        let e = write_atomic(&target, b"data").expect_err("dir target");
        assert!(e.to_string().contains("cannot replace it"), "{e}");
        assert_eq!(dir.names(), ["taken"]);
        assert_eq!(fs::read(target.join("inner")).expect("inner"), b"keep");

        let e = write_atomic(Path::new("/"), b"x").expect_err("root");
        assert!(matches!(e, WriteError::Io { .. }));
    }

    #[test]
    fn write_atomic_from_many_threads_ends_with_one_whole_file() {
        let dir = TempDir::new("atomic-threads");
        let path = dir.path("shared.txt");
        std::thread::scope(|s| {
            for i in 0..8u8 {
                let path = &path;
                s.spawn(move || {
                    let body = vec![b'a' + i; 10_000];
                    write_atomic(path, &body).expect("write");
                });
            }
        });
        let body = fs::read(&path).expect("read");
        assert_eq!(body.len(), 10_000);
        assert!(body.iter().all(|&b| b == body[0]));
        assert_eq!(dir.names(), ["shared.txt"]);
    }

    // --- welding -----------------------------------------------------------------------

    #[test]
    fn cube_of_separate_quads_welds_to_eight_vertices() {
        for (text, format) in [(cube_obj(), Format::Obj), (cube_off(), Format::Off)] {
            let m = parse(&text, format).expect("cube");
            assert_closed_cube(&m);
            // First occurrence order: the first quad's corners come first.
            assert_eq!(m.positions()[..4], cube_corners()[..4]);
        }
        // The same cube as an STL soup of 12 triangles with 36 corners.
        let soup = Mesh::new(
            cube_corners(),
            (0..6u32)
                .flat_map(|f| [[4 * f, 4 * f + 1, 4 * f + 2], [4 * f, 4 * f + 2, 4 * f + 3]])
                .collect(),
        )
        .expect("soup");
        let stl = encode_mesh(&soup, Format::Stl);
        assert_closed_cube(&parse_mesh(&stl, Format::Stl).expect("stl cube"));
    }

    #[test]
    fn signed_zeros_weld_and_degenerate_triangles_are_dropped_and_counted() {
        let text = "OFF\n5 7 0\n0 0 0\n-0 0 -0\n1 0 0\n0 1 0\n1 0 0\n\
                    3 0 2 3\n3 1 2 3\n3 0 1 3\n3 4 3 1\n3 0 3 1\n3 2 4 3\n3 3 2 4\n";
        let parsed = parse_counted(text.as_bytes(), Format::Off).expect("parse");
        // Vertex 1 is vertex 0 with signed zeros, vertex 4 repeats vertex 2.
        assert_eq!(
            parsed.mesh.positions(),
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        );
        assert_eq!(parsed.mesh.positions()[0][2].to_bits(), 0.0f64.to_bits());
        // Kept: (0,1,2), (0,1,2), (1,2,0). Dropped, one for each pair of corners that can
        // coincide: (0,0,2), (0,2,0), (1,1,2), (2,1,1).
        assert_eq!(parsed.mesh.triangles(), [[0, 1, 2], [0, 1, 2], [1, 2, 0]]);
        assert_eq!(parsed.dropped, 4);

        // A face that repeats an index in the file is dropped the same way.
        let parsed = parse_counted(
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 1 2\nf 1 2 3\n",
            Format::Obj,
        )
        .expect("parse");
        assert_eq!(parsed.mesh.triangles(), [[0, 1, 2]]);
        assert_eq!(parsed.dropped, 1);
    }

    #[test]
    fn welding_keeps_first_occurrence_order() {
        let text = "v 3 3 3\nv 1 1 1\nv 3 3 3\nv 2 2 2\nv 1 1 1\nf 1 2 4\nf 3 5 4\n";
        let m = parse(text, Format::Obj).expect("parse");
        assert_eq!(m.positions(), [[3.0; 3], [1.0; 3], [2.0; 3]]);
        assert_eq!(m.triangles(), [[0, 1, 2], [0, 1, 2]]);
    }

    // --- OBJ ---------------------------------------------------------------------------

    #[test]
    fn obj_faces_with_slashes_negative_indices_and_ignored_statements() {
        let text = "# comment\r\nmtllib a.mtl\r\no thing\r\ng group\r\ns 1\r\nusemtl red\r\n\
                    v 0 0 0 1.0\r\nv 1 0 0 0.5 0.5 0.5\r\nv 1 1 0\r\nv 0 1 0 # trailing\r\n\
                    vt 0 0\r\nvt 1 0\r\nvn 0 0 1\r\nvp 0.5\r\nl 1 2\r\np 3\r\n\
                    f 1/1 2/2/1 3//1 4\r\nf -4/1/1 -2//1 -1/2\r\n\
                    v 5 5 5\r\nf -1 -4 -5\r\n";
        let m = parse(text, Format::Obj).expect("parse");
        assert_eq!(m.positions().len(), 5);
        assert_eq!(m.positions()[3], [0.0, 1.0, 0.0]);
        assert_eq!(m.triangles(), [[0, 1, 2], [0, 2, 3], [0, 2, 3], [4, 1, 0]]);
    }

    #[test]
    fn obj_polygons_are_fan_triangulated_and_forward_references_allowed() {
        let m = parse(
            "f 1 2 3 4 5\nv 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\n",
            Format::Obj,
        )
        .expect("parse");
        assert_eq!(m.triangles(), [[0, 1, 2], [0, 2, 3], [0, 3, 4]]);
    }

    #[test]
    fn obj_vertices_without_faces_are_a_point_cloud() {
        let m = parse("v 1 2 3\nv 4 5 6\nvn 0 0 1\n", Format::Obj).expect("cloud");
        assert!(m.is_point_cloud());
        assert_eq!(m.positions().len(), 2);
    }

    #[test]
    fn obj_errors() {
        let v3 = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
        let cases: [(String, &str); 9] = [
            (
                "v 1 2\n".into(),
                "x.obj: line 1: expected 3 coordinates, found 2",
            ),
            (
                "v 1 two 3\n".into(),
                "x.obj: line 1: invalid number \"two\"",
            ),
            (
                format!("{v3}f 1 2\n"),
                "x.obj: line 4: face 0 has 2 vertices (need at least 3)",
            ),
            (
                format!("{v3}f 1 x 3\n"),
                "x.obj: line 4: invalid integer \"x\"",
            ),
            (
                format!("{v3}f 0 1 2\n"),
                "x.obj: line 4: face 0 uses vertex index 0 (OBJ indices start at 1)",
            ),
            (
                format!("{v3}f -1 -2 -4\n"),
                "x.obj: line 4: face 0 uses relative vertex index -4 but only 3 vertices \
                 precede it",
            ),
            (
                format!("{v3}f 1 2 3\nf 1 99 3\nf 1 2 4\n"),
                "x.obj: line 5: face 1 refers to vertex 99 but the file has 3 vertices",
            ),
            (
                "v 0 0 0\nv 1 NaN 0\n".into(),
                "x.obj: line 2: vertex 1 has a non-finite coordinate (NaN)",
            ),
            (
                "# nothing here\ng empty\n".into(),
                "x.obj: the file holds no vertices",
            ),
        ];
        for (text, expected) in cases {
            assert_eq!(
                message(parse(&text, Format::Obj), "x.obj"),
                expected,
                "{text:?}"
            );
        }
        // One past the last vertex is the first index out of range.
        assert!(matches!(
            parse(&format!("{v3}f 1 2 4\n"), Format::Obj),
            Err(ParseError::IndexOutOfRange {
                vertex: 4,
                count: 3,
                ..
            })
        ));
        parse(&format!("{v3}f 1 2 3\n"), Format::Obj).expect("last vertex is in range");
        let e = parse("v 1e999 0 0\n", Format::Obj).expect_err("overflow");
        assert!(matches!(e, ParseError::NonFinite { value, .. } if value == f64::INFINITY));
        let e = parse("v 0 0 0\nf 1 1 99999999999999999999\n", Format::Obj).expect_err("big");
        assert!(matches!(e, ParseError::Syntax { line: Some(2), .. }));
        let e = parse(&format!("{v3}f 1 2 -9223372036854775808\n"), Format::Obj).expect_err("min");
        assert!(matches!(e, ParseError::Syntax { line: Some(4), .. }));
    }

    // --- OFF ---------------------------------------------------------------------------

    #[test]
    fn off_header_variants_comments_and_colours() {
        let expected = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let texts = [
            "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
            "OFF 4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
            "# leading comment\n\nOFF # header\n# between\n4 1\n0 0 0\n\n1 0 0 # c\n1 1 0\n\
             0 1 0\n# faces\n4 0 1 2 3 255 0 0\n",
            "COFF\r\n4 1 0\r\n0 0 0 255 0 0 255\r\n1 0 0 0 255 0 255\r\n1 1 0 0 0 255 255\r\n\
             0 1 0 9 9 9 255\r\n4 0 1 2 3\r\n",
            "NOFF\n4 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n1 1 0 0 0 1\n0 1 0 0 0 1\n4 0 1 2 3\n",
            "\u{feff}STOFF\n4 1 0\n0 0 0 0 0\n1 0 0 1 0\n1 1 0 1 1\n0 1 0 0 1\n4 0 1 2 3\n",
        ];
        for text in texts {
            let m = parse(text, Format::Off).unwrap_or_else(|e| panic!("{text:?}: {e}"));
            assert_eq!(m.positions(), expected, "{text:?}");
            assert_eq!(m.triangles(), [[0, 1, 2], [0, 2, 3]], "{text:?}");
        }
        let cloud = parse("OFF\n2 0 0\n1 2 3\n4 5 6\n", Format::Off).expect("cloud");
        assert!(cloud.is_point_cloud());
    }

    #[test]
    fn off_errors() {
        let head = "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n";
        let cases: [(String, &str); 11] = [
            (
                "PLY\n3 1 0\n".into(),
                "bad.off: line 1: expected the OFF header, found \"PLY\"",
            ),
            (
                "OFF\n".into(),
                "bad.off: the file ends before the vertex and face counts",
            ),
            (
                "OFF\n3\n".into(),
                "bad.off: line 2: expected the vertex and face counts",
            ),
            (
                "OFF\n-3 1 0\n".into(),
                "bad.off: line 2: invalid vertex count \"-3\"",
            ),
            (
                "OFF BINARY\n".into(),
                "bad.off: line 1: binary OFF is not supported; convert the file to text OFF, \
                 OBJ or PLY",
            ),
            (
                "# a\n# b\nOFF\n# c\n4 1 0\n0 0 0\n0 1\n".into(),
                "bad.off: line 7: expected 3 coordinates, found 2",
            ),
            (
                "OFF\n3 1 0\n0 0 0\n1 0 0\n".into(),
                "bad.off: the header promises 3 vertices but the file ends after 2",
            ),
            (
                format!("{head}1 0 0\n3 0 1 2\n"),
                "bad.off: the header promises 4 faces but the file ends after 1",
            ),
            (
                format!("{head}1 0 0\n3 0 1 2\n3 0 1 2\n2 0 1\n"),
                "bad.off: line 9: face 2 has 2 vertices (need at least 3)",
            ),
            (
                format!("{head}1 0 0\n4 0 1 2\n"),
                "bad.off: line 7: face 0 should list 4 vertex indices, found 3",
            ),
            ("OFF\n0 0 0\n".into(), "bad.off: the file holds no vertices"),
        ];
        for (text, expected) in cases {
            assert_eq!(
                message(parse(&text, Format::Off), "bad.off"),
                expected,
                "{text:?}"
            );
        }

        let mut text = String::from("OFF\n10 4 0\n");
        text += &"1 2 3\n".repeat(10);
        text += "3 0 1 2\n3 0 1 2\n3 0 1 2\n3 0 1 99\n";
        assert_eq!(
            message(parse(&text, Format::Off), "x.off"),
            "x.off: line 16: face 3 refers to vertex 99 but the file has 10 vertices"
        );
        assert!(matches!(
            parse(&format!("{head}1 0 0\n3 0 -1 2\n"), Format::Off),
            Err(ParseError::IndexOutOfRange {
                vertex: -1,
                count: 4,
                ..
            })
        ));
        assert!(matches!(
            parse("OFF\n2 0 0\n0 0 0\ninf 0 0\n", Format::Off),
            Err(ParseError::NonFinite {
                line: Some(4),
                vertex: 1,
                ..
            })
        ));
    }

    // --- PLY ---------------------------------------------------------------------------

    /// A header exercising everything a reader must skip: a list property and odd scalar
    /// types on the vertices, an element with lists between vertices and faces, and extra
    /// properties around the face list.
    fn ply_header(format: &str) -> String {
        format!(
            "ply\nformat {format} 1.0\ncomment made by hand\nobj_info test\n\
             element vertex 4\nproperty list uchar float junk\nproperty short z\n\
             property float32 y\nproperty uchar flags\nproperty double x\n\
             element material 2\nproperty uchar r\nproperty float shine\n\
             element edge 2\nproperty list uint int pair\nproperty int8 weight\n\
             element face 2\nproperty uchar red\nproperty list uint8 uint32 vertex_index\n\
             property list uchar float texcoord\nelement empty 0\nend_header\n"
        )
    }

    const PLY_POSITIONS: [[f64; 3]; 4] = [
        [0.1, 0.5, -2.0],
        [1.25, 0.25, 3.0],
        [-7.0, 1.5, 0.0],
        [2.0, -0.75, 1.0],
    ];

    /// Vertex records as (junk list, z, y, flags, x).
    fn ply_vertex_records() -> Vec<(Vec<f32>, i16, f32, u8, f64)> {
        PLY_POSITIONS
            .iter()
            .enumerate()
            .map(|(i, p)| (vec![9.5; i], p[2] as i16, p[1] as f32, i as u8, p[0]))
            .collect()
    }

    fn ply_binary(big_endian: bool) -> Vec<u8> {
        let format = if big_endian {
            "binary_big_endian"
        } else {
            "binary_little_endian"
        };
        let mut out = ply_header(format).into_bytes();
        fn put<const N: usize>(out: &mut Vec<u8>, mut le: [u8; N], big_endian: bool) {
            if big_endian {
                le.reverse();
            }
            out.extend_from_slice(&le);
        }
        let b = big_endian;
        for (junk, z, y, flags, x) in ply_vertex_records() {
            out.push(junk.len() as u8);
            for j in junk {
                put(&mut out, j.to_le_bytes(), b);
            }
            put(&mut out, z.to_le_bytes(), b);
            put(&mut out, y.to_le_bytes(), b);
            out.push(flags);
            put(&mut out, x.to_le_bytes(), b);
        }
        for (r, shine) in [(1u8, 0.5f32), (2, 0.25)] {
            out.push(r);
            put(&mut out, shine.to_le_bytes(), b);
        }
        for pair in [[0i32, 1], [2, 3]] {
            put(&mut out, 2u32.to_le_bytes(), b);
            for v in pair {
                put(&mut out, v.to_le_bytes(), b);
            }
            out.push(0xff);
        }
        for (red, face, texcoords) in [(7u8, vec![0u32, 1, 2, 3], 0u8), (8, vec![3, 1, 0], 2)] {
            out.push(red);
            out.push(face.len() as u8);
            for v in face {
                put(&mut out, v.to_le_bytes(), b);
            }
            out.push(texcoords);
            for _ in 0..texcoords {
                put(&mut out, 0.5f32.to_le_bytes(), b);
            }
        }
        out
    }

    fn ply_ascii() -> String {
        let mut out = ply_header("ascii");
        for (junk, z, y, flags, x) in ply_vertex_records() {
            out += &format!("{}", junk.len());
            for j in junk {
                out += &format!(" {j}");
            }
            out += &format!(" {z} {y} {flags} {x}\n");
        }
        // Elements need not sit one per line.
        out += "1 0.5\n2 0.25\n";
        out += "2 0 1 -1\n2 2 3\n-1\n";
        out += "7 4 0 1 2 3 0\n8 3 3 1 0 2 0.5 0.5\n";
        out
    }

    fn assert_ply_sample(m: &Mesh) {
        assert_eq!(m.positions(), PLY_POSITIONS);
        assert_eq!(m.triangles(), [[0, 1, 2], [0, 2, 3], [3, 1, 0]]);
    }

    #[test]
    fn ply_skips_extra_properties_lists_and_elements_in_every_encoding() {
        assert_ply_sample(&parse(&ply_ascii(), Format::Ply).expect("ascii"));
        assert_ply_sample(&parse_mesh(&ply_binary(false), Format::Ply).expect("little"));
        assert_ply_sample(&parse_mesh(&ply_binary(true), Format::Ply).expect("big"));
    }

    #[test]
    fn ply_big_endian_float_coordinates_and_int16_indices() {
        let mut bytes = b"ply\r\nformat binary_big_endian 1.0\r\nelement vertex 3\r\n\
            property float x\r\nproperty float y\r\nproperty float z\r\nelement face 1\r\n\
            property list int16 int16 vertex_indices\r\nend_header\r\n"
            .to_vec();
        for p in [[1.5f32, 0.0, 0.0], [0.0, 2.5, 0.0], [0.0, 0.0, -3.5]] {
            for c in p {
                bytes.extend_from_slice(&c.to_be_bytes());
            }
        }
        for v in [3i16, 2, 1, 0] {
            bytes.extend_from_slice(&v.to_be_bytes());
        }
        let m = parse_mesh(&bytes, Format::Ply).expect("big endian");
        assert_eq!(
            m.positions(),
            [[1.5, 0.0, 0.0], [0.0, 2.5, 0.0], [0.0, 0.0, -3.5]]
        );
        assert_eq!(m.triangles(), [[2, 1, 0]]);
    }

    #[test]
    fn ply_without_faces_is_a_point_cloud() {
        let text = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n\
                    property float y\nproperty float z\nend_header\n1 2 3\n4 5 6\n";
        assert!(parse(text, Format::Ply).expect("cloud").is_point_cloud());
    }

    #[test]
    fn ply_truncated_binary_bodies() {
        let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement vertex 100\n\
            property float x\nproperty float y\nproperty float z\nend_header\n"
            .to_vec();
        bytes.extend_from_slice(&[0; 16]);
        assert_eq!(
            message(parse_mesh(&bytes, Format::Ply), "x.ply"),
            "x.ply: truncated binary body: expected 1200 bytes of vertex data, found 16"
        );

        // Cut inside the face element: the list sizes are only known while reading.
        let full = ply_binary(false);
        let e = parse_mesh(&full[..full.len() - 5], Format::Ply).expect_err("cut");
        assert!(
            matches!(&e, ParseError::Truncated { what, expected, found }
                if what == "face data" && expected > found),
            "{e}"
        );

        // A header promising billions of vertices must fail fast, not allocate.
        let mut huge = b"ply\nformat binary_big_endian 1.0\nelement vertex 4000000000\n\
            property list uchar uchar junk\nproperty uchar x\nproperty uchar y\n\
            property uchar z\nend_header\n"
            .to_vec();
        huge.extend_from_slice(&[0; 64]);
        let e = parse_mesh(&huge, Format::Ply).expect_err("huge");
        assert!(e.to_string().contains("vertex data"), "{e}");
    }

    #[test]
    fn ply_errors() {
        let vertex = "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n";
        let ascii = format!("ply\nformat ascii 1.0\n{vertex}");
        let faces = "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
        let body = "0 0 0\n1 0 0\n0 1 0\n";
        let cases: [(String, &str); 13] = [
            (
                "OFF\n3 1 0\n".into(),
                "x.ply: line 1: not a PLY file: the first line must be \"ply\"",
            ),
            (
                "ply\nformat ascii 1.0\nelement vertex 1\n".into(),
                "x.ply: the header has no end_header line",
            ),
            (
                format!("ply\n{vertex}end_header\n"),
                "x.ply: the header has no format line",
            ),
            (
                "ply\nformat utf8 1.0\nend_header\n".into(),
                "x.ply: line 2: unknown PLY format \"utf8\" (expected ascii, \
                 binary_little_endian or binary_big_endian)",
            ),
            (
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\n".into(),
                "x.ply: line 4: unknown property type \"float128\"",
            ),
            (
                "ply\nformat ascii 1.0\nproperty float x\n".into(),
                "x.ply: line 3: a property comes before any element",
            ),
            (
                "ply\nformat ascii 1.0\nelemnt vertex 1\n".into(),
                "x.ply: line 3: unknown header keyword \"elemnt\"",
            ),
            (
                "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
                 end_header\n1 2\n"
                    .into(),
                "x.ply: the vertex element has no \"z\" property",
            ),
            (
                format!("{ascii}element face 1\nproperty list uchar int other\nend_header\n"),
                "x.ply: the face element has no vertex_indices list",
            ),
            (
                format!("{ascii}{faces}{body}2 0 1\n"),
                "x.ply: line 13: face 0 has 2 vertices (need at least 3)",
            ),
            (
                format!("{ascii}{faces}{body}3 0 1 7\n"),
                "x.ply: line 13: face 0 refers to vertex 7 but the file has 3 vertices",
            ),
            (
                format!("{ascii}{faces}0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n"),
                "x.ply: line 11: vertex 1 has a non-finite coordinate (NaN)",
            ),
            (
                format!("{ascii}{faces}{body}3 0 1\n"),
                "x.ply: the file ends inside face 0",
            ),
        ];
        for (text, expected) in cases {
            assert_eq!(
                message(parse(&text, Format::Ply), "x.ply"),
                expected,
                "{text:?}"
            );
        }
        let empty = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\n\
                     property float y\nproperty float z\nend_header\n";
        assert_eq!(parse(empty, Format::Ply), Err(ParseError::Empty));
        assert!(matches!(
            parse(&format!("{ascii}{faces}{body}3 0 1.5 2\n"), Format::Ply),
            Err(ParseError::Syntax { line: Some(13), .. })
        ));
        assert!(matches!(
            parse(&format!("{ascii}{faces}{body}-3 0 1 2\n"), Format::Ply),
            Err(ParseError::Syntax { line: Some(13), .. })
        ));

        // The same checks in a binary body, where there is no line to report.
        let mut bin = format!("ply\nformat binary_little_endian 1.0\n{vertex}{faces}").into_bytes();
        for c in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, f32::NAN, 0.0] {
            bin.extend_from_slice(&c.to_le_bytes());
        }
        bin.push(3);
        for v in [0i32, 1, 2] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
        assert!(matches!(
            parse_mesh(&bin, Format::Ply),
            Err(ParseError::NonFinite {
                line: None,
                vertex: 2,
                ..
            })
        ));
        let nan_at = bin.len() - 13 - 8;
        bin[nan_at..nan_at + 4].copy_from_slice(&1.0f32.to_le_bytes());
        parse_mesh(&bin, Format::Ply).expect("valid once the NaN is gone");
        let last = bin.len() - 4;
        bin[last..].copy_from_slice(&(-5i32).to_le_bytes());
        assert_eq!(
            message(parse_mesh(&bin, Format::Ply), "x.ply"),
            "x.ply: face 0 refers to vertex -5 but the file has 3 vertices"
        );
    }

    // --- STL ---------------------------------------------------------------------------

    fn binary_stl(header: &[u8], triangles: &[[[f32; 3]; 3]]) -> Vec<u8> {
        let mut out = header.to_vec();
        out.resize(80, 0);
        out.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
        for t in triangles {
            out.extend_from_slice(&[0; 12]);
            for c in t.iter().flatten() {
                out.extend_from_slice(&c.to_le_bytes());
            }
            out.extend_from_slice(&[0, 0]);
        }
        out
    }

    const TRIANGLES: [[[f32; 3]; 3]; 2] = [
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
    ];

    #[test]
    fn binary_stl_whose_header_starts_with_solid() {
        let bytes = binary_stl(b"solid but actually binary", &TRIANGLES);
        let m = parse_mesh(&bytes, Format::Stl).expect("binary");
        assert_eq!(m.positions().len(), 4);
        assert_eq!(m.triangles(), [[0, 1, 2], [1, 3, 2]]);

        // Cut short, it cannot be taken for ASCII either: the size is what is wrong.
        let e = parse_mesh(&bytes[..bytes.len() - 1], Format::Stl).expect_err("cut");
        assert_eq!(
            e,
            ParseError::Truncated {
                what: "triangle data".into(),
                expected: 100,
                found: 99
            }
        );
    }

    #[test]
    fn ascii_stl_with_several_solids_crlf_and_upper_case() {
        let text = "solid first part\r\n  facet normal 0 0 1\r\n    outer loop\r\n\
                    \x20     vertex 0 0 0\r\n      vertex 1 0 0\r\n      vertex 0 1 0\r\n\
                    \x20   endloop\r\n  endfacet\r\nendsolid first part\r\n\
                    SOLID second\nFACET NORMAL 0 0 0\nOUTER LOOP\nVERTEX 1 0 0\nVERTEX 1 1 0\n\
                    VERTEX 0 1 0\nENDLOOP\nENDFACET\nENDSOLID\n";
        let m = parse(text, Format::Stl).expect("ascii");
        assert_eq!(
            m.positions(),
            [
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [1.0, 1.0, 0.0]
            ]
        );
        assert_eq!(m.triangles(), [[0, 1, 2], [1, 3, 2]]);
        // Coordinates keep their full decimal precision rather than being rounded to f32.
        let m = parse(
            "solid\nfacet normal 0 0 1\nouter loop\nvertex 0.1 0 0\nvertex 1 0 0\n\
             vertex 0 1 0\nendloop\nendfacet\nendsolid\n",
            Format::Stl,
        )
        .expect("precise");
        assert_eq!(m.positions()[0][0], 0.1);
    }

    #[test]
    fn stl_errors() {
        let facet = |body: &str| format!("solid s\nfacet normal 0 0 1\nouter loop\n{body}");
        let cases: [(String, &str); 7] = [
            (
                facet("vertex 0 0\n"),
                "x.stl: line 4: expected 3 coordinates, found 2",
            ),
            (
                facet("vertex 0 0 0\nvertex 1 0 0\nendloop\n"),
                "x.stl: line 6: the loop has 2 vertices (need at least 3)",
            ),
            (
                facet("vertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"),
                "x.stl: line 7: the file ends inside an outer loop",
            ),
            (
                "solid s\nfacet normal 0 0 1\nvertex 0 0 0\n".into(),
                "x.stl: line 3: \"vertex\" outside an outer loop",
            ),
            (
                facet("vertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nbogus\n"),
                "x.stl: line 9: unexpected \"bogus\" in ASCII STL",
            ),
            (
                facet("vertex 0 0 0\nvertex 1 0 0\nvertex 0 inf 0\nendloop\n"),
                "x.stl: line 6: vertex 2 has a non-finite coordinate (inf)",
            ),
            (
                "solid empty\nendsolid empty\n".into(),
                "x.stl: the file holds no vertices",
            ),
        ];
        for (text, expected) in cases {
            assert_eq!(
                message(parse(&text, Format::Stl), "x.stl"),
                expected,
                "{text:?}"
            );
        }

        assert_eq!(
            message(
                parse_mesh(&binary_stl(b"nothing", &[]), Format::Stl),
                "x.stl"
            ),
            "x.stl: the file holds no vertices"
        );
        let full = binary_stl(b"binary", &TRIANGLES);
        assert_eq!(
            message(parse_mesh(&full[..60], Format::Stl), "x.stl"),
            "x.stl: truncated binary body: expected 84 bytes of STL header and triangle count, \
             found 60"
        );
        assert_eq!(
            message(parse_mesh(&full[..120], Format::Stl), "x.stl"),
            "x.stl: truncated binary body: expected 100 bytes of triangle data, found 36"
        );
        let mut long = full.clone();
        long.push(0);
        assert!(matches!(
            parse_mesh(&long, Format::Stl),
            Err(ParseError::Syntax { line: None, .. })
        ));
        let mut nan = full;
        let at = 84 + 50 + 12 + 12 + 4;
        nan[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(matches!(
            parse_mesh(&nan, Format::Stl),
            Err(ParseError::NonFinite {
                line: None,
                vertex: 4,
                ..
            })
        ));
        // A count near u32::MAX in a tiny file is a size error, found without allocating.
        let mut huge = binary_stl(b"", &TRIANGLES);
        huge[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(
            parse_mesh(&huge, Format::Stl),
            Err(ParseError::Truncated { .. })
        ));
    }

    #[test]
    fn blank_input_is_empty_in_every_format() {
        for format in ALL {
            assert_eq!(
                parse_mesh(b"", format),
                Err(ParseError::Empty),
                "{format:?}"
            );
            assert_eq!(
                parse_mesh(b" \n\r\n\t", format),
                Err(ParseError::Empty),
                "{format:?}"
            );
        }
    }

    #[test]
    fn mesh_errors_map_to_read_error_kinds() {
        let e = ParseError::from(MeshError::IndexOutOfRange {
            triangle: 3,
            vertex: 99,
            count: 10,
        });
        assert_eq!(
            e.at(Path::new("x.off")).to_string(),
            "x.off: face 3 refers to vertex 99 but the file has 10 vertices"
        );
        let e = ParseError::from(MeshError::NonFinite {
            index: 12,
            value: f64::NAN,
        });
        assert_eq!(
            e.at(Path::new("x.obj")).to_string(),
            "x.obj: vertex 12 has a non-finite coordinate (NaN)"
        );
        assert!(matches!(
            ParseError::from(MeshError::Empty).at(Path::new("x.stl")),
            ReadError::Empty { .. }
        ));
    }

    // --- robustness --------------------------------------------------------------------

    /// xorshift64*: deterministic, so a failure reproduces.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }

        fn below(&mut self, n: usize) -> usize {
            (self.next() % n.max(1) as u64) as usize
        }
    }

    fn samples() -> Vec<Vec<u8>> {
        let m = awkward_mesh();
        let mut samples: Vec<Vec<u8>> = ALL.iter().map(|&f| encode_mesh(&m, f)).collect();
        samples.push(cube_obj().into_bytes());
        samples.push(cube_off().into_bytes());
        samples.push(ply_ascii().into_bytes());
        samples.push(ply_binary(false));
        samples.push(ply_binary(true));
        samples.push(binary_stl(b"solid trap", &TRIANGLES));
        samples.push(
            b"solid a\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n\
              vertex 0 1 0\nendloop\nendfacet\nendsolid a\n"
                .to_vec(),
        );
        samples.push(b"v 1 2 3\nv 4 5 6\nv 7 8 9\nf -3/1/1 -2//2 -1/3\n".to_vec());
        samples
    }

    /// Feeds every format every input; the test passes if nothing panics (the Ok/Err
    /// outcome is irrelevant).
    fn feed(bytes: &[u8]) {
        for format in ALL {
            let _ = parse_mesh(bytes, format);
        }
    }

    #[test]
    fn no_input_makes_a_reader_panic() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let samples = samples();
        for sample in &samples {
            for len in 0..=sample.len() {
                feed(&sample[..len]);
            }
            for _ in 0..300 {
                let mut bytes = sample.clone();
                for _ in 0..1 + rng.below(4) {
                    let at = rng.below(bytes.len());
                    match rng.below(3) {
                        0 => bytes[at] = rng.next() as u8,
                        1 => bytes[at] = b"0123456789-. \n/#e"[rng.below(17)],
                        _ => {
                            bytes.remove(at);
                        }
                    }
                }
                feed(&bytes);
            }
        }
        let magics: [&[u8]; 7] = [
            b"",
            b"OFF\n",
            b"ply\nformat ascii 1.0\n",
            b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty list int int x\n",
            b"solid ",
            b"v ",
            b"f ",
        ];
        for magic in magics {
            for _ in 0..300 {
                let mut bytes = magic.to_vec();
                let n = rng.below(300);
                bytes.extend((0..n).map(|_| rng.next() as u8));
                feed(&bytes);
            }
        }
        // Random sentences over each format's vocabulary reach deeper than random bytes.
        let words: [&str; 34] = [
            "v",
            "f",
            "vt",
            "1",
            "2",
            "3",
            "-1",
            "-7",
            "0",
            "1.5",
            "nan",
            "-inf",
            "1e999",
            "1/2/3",
            "4//5",
            "/",
            "#",
            "OFF",
            "COFF",
            "ply",
            "format",
            "ascii",
            "binary_big_endian",
            "element",
            "vertex",
            "face",
            "property",
            "list",
            "uchar",
            "float",
            "x",
            "vertex_indices",
            "end_header",
            "18446744073709551616",
        ];
        let stl_words = [
            "solid", "facet", "normal", "outer", "loop", "endloop", "endfacet",
        ];
        for _ in 0..3000 {
            let mut text = String::new();
            for _ in 0..rng.below(60) {
                let word = if rng.below(5) == 0 {
                    stl_words[rng.below(stl_words.len())]
                } else {
                    words[rng.below(words.len())]
                };
                text += word;
                text += if rng.below(4) == 0 { "\n" } else { " " };
            }
            feed(text.as_bytes());
            feed(format!("ply\nformat ascii 1.0\n{text}").as_bytes());
        }
    }

    #[test]
    fn lying_counts_fail_fast_without_huge_allocations() {
        let cases: [(&[u8], Format); 4] = [
            (b"OFF\n999999999999 999999999999 0\n0 0 0\n", Format::Off),
            (b"OFF\n1 1 0\n0 0 0\n999999999999 0 0 0\n", Format::Off),
            (
                b"ply\nformat ascii 1.0\nelement vertex 999999999999\nproperty float x\n\
                  property float y\nproperty float z\nelement nothing 999999999999999\n\
                  end_header\n0 0 0\n",
                Format::Ply,
            ),
            (
                b"ply\nformat binary_little_endian 1.0\nelement blob 999999999999999\n\
                  end_header\nelement face 1\n",
                Format::Ply,
            ),
        ];
        for (bytes, format) in cases {
            let start = std::time::Instant::now();
            let _ = parse_mesh(bytes, format);
            assert!(
                start.elapsed().as_secs() < 1,
                "{}",
                String::from_utf8_lossy(bytes)
            );
        }
    }
}
