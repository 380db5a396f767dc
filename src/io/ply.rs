//! Stanford PLY: ASCII and binary of either byte order; written as binary little endian.

use super::passthrough::{carried_normals, Corners};
use super::*;
use std::ops::Range;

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
    /// The property indices of nx, ny and nz, when the vertex element has all three as numbers.
    normal: Option<[usize; 3]>,
    /// The face element and the property index of its vertex list.
    face: Option<(usize, usize)>,
}

pub(super) fn parse(bytes: &[u8]) -> Result<Raw, ParseError> {
    parse_keeping(bytes, false).map(|(raw, _)| raw)
}

/// Where one number of a vertex sits in the file: its bytes (absolute) and, in a binary body,
/// its type.
#[derive(Debug, Clone)]
struct Slot {
    bytes: Range<usize>,
    scalar: Option<Scalar>,
    /// `3 * vertex + axis`.
    number: usize,
}

/// The slots of the positions (three a vertex) and, if the vertices have them, of the normals.
#[derive(Debug, Default)]
struct Slots {
    positions: Vec<Slot>,
    normals: Vec<Slot>,
    normal_values: Vec<[f64; 3]>,
    big_endian: bool,
}

/// [`parse`], and with `keep` the slots of the numbers [`encode_posed`] replaces.
fn parse_keeping(bytes: &[u8], keep: bool) -> Result<(Raw, Slots), ParseError> {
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
        slots: keep.then(|| Slots {
            big_endian: matches!(header.encoding, Encoding::Binary { big_endian: true }),
            ..Slots::default()
        }),
        body_offset: header.body,
    };
    match header.encoding {
        Encoding::Ascii => read_ascii(body, &header, &layout, &mut sink)?,
        Encoding::Binary { big_endian } => {
            read_binary(body, &header, &layout, big_endian, &mut sink)?
        }
    }
    Ok((
        Raw {
            positions: sink.positions,
            triangles: sink.triangles,
        },
        sink.slots.unwrap_or_default(),
    ))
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
    let mut normal = None;
    if let Some(e) = elements.iter().position(|e| e.name == b"vertex") {
        let properties = &elements[e].properties;
        let find = |axis: &str| match properties.iter().position(|p| p.name == axis.as_bytes()) {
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
        normal = ["nx", "ny", "nz"]
            .map(|axis| find(axis).ok())
            .into_iter()
            .collect::<Option<Vec<_>>>()
            .map(|n| [n[0], n[1], n[2]]);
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
    Ok(Layout {
        vertex,
        normal,
        face,
    })
}

/// Collects vertices and faces as the body is decoded, checking them on the way.
struct Sink {
    positions: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
    polygon: Vec<u32>,
    /// From the header, so faces can be checked even if they precede the vertices.
    vertex_count: usize,
    /// The slots of the numbers to replace, when kept.
    slots: Option<Slots>,
    /// Where the body starts in the file, to make the slots absolute.
    body_offset: usize,
}

impl Sink {
    /// Notes where property `index` of the current vertex sits (at `at` in the body, `len`
    /// bytes, of type `scalar` in a binary body), if it is a coordinate or a normal's.
    fn slot(
        &mut self,
        layout: &Layout,
        index: usize,
        at: usize,
        len: usize,
        scalar: Option<Scalar>,
        value: impl FnOnce() -> f64,
    ) {
        let (Some(slots), Some((_, axes))) = (&mut self.slots, layout.vertex) else {
            return;
        };
        // The vertex is pushed once all its properties are read.
        let vertex = self.positions.len();
        let slot = |axis: usize| Slot {
            bytes: self.body_offset + at..self.body_offset + at + len,
            scalar,
            number: 3 * vertex + axis,
        };
        if let Some(axis) = axes.iter().position(|&a| a == index) {
            slots.positions.push(slot(axis));
        } else if let Some(axis) = layout
            .normal
            .and_then(|n| n.iter().position(|&a| a == index))
        {
            if slots.normal_values.len() <= vertex {
                slots.normal_values.resize(vertex + 1, [0.0; 3]);
            }
            slots.normal_values[vertex][axis] = value();
            slots.normals.push(slot(axis));
        }
    }

    fn vertex(&mut self, p: [f64; 3], line: Option<usize>) -> Result<(), ParseError> {
        let p = finite(p, line, self.positions.len())?;
        self.positions.push(p);
        Ok(())
    }

    fn index(&mut self, face: usize, value: f64, line: Option<usize>) -> Result<(), ParseError> {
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
                        let at = pos;
                        let bytes = take(body, &mut pos, s.size())
                            .ok_or_else(|| truncated(pos, s.size()))?;
                        if let Role::Vertex(axes) = role {
                            sink.slot(layout, index, at, s.size(), Some(s), || {
                                s.decode(bytes, big_endian)
                            });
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
                            let at = word.as_ptr() as usize - body.as_ptr() as usize;
                            sink.slot(layout, index, at, word.len(), None, || {
                                number(word, None).unwrap_or(f64::NAN)
                            });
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

/// The file `bytes` with its vertices at `posed` instead of `rest` (both in file order) and
/// its normals, if it has them, carried along ([`carried_normals`]); every other byte as it
/// was, each number in its own type (a binary `float` rounded to it).
pub(super) fn encode_posed(bytes: &[u8], rest: &[[f64; 3]], posed: &[[f64; 3]]) -> Vec<u8> {
    let Ok((raw, slots)) = parse_keeping(bytes, true) else {
        // The file was parsed once already; it parses the same way again.
        return bytes.to_vec();
    };
    let triangles: Vec<Corners> = raw
        .triangles
        .iter()
        .map(|&t| Corners {
            vertices: t,
            normals: t.map(Some),
        })
        .collect();
    let normals = if slots.normal_values.len() == rest.len() {
        carried_normals(rest, posed, &triangles, &slots.normal_values)
    } else {
        Vec::new()
    };
    let big_endian = slots.big_endian;
    let flat: Vec<f64> = posed.iter().flatten().copied().collect();
    let mut replacements: Vec<(&Slot, f64)> = slots
        .positions
        .iter()
        .filter_map(|slot| Some((slot, *flat.get(slot.number)?)))
        .collect();
    for slot in &slots.normals {
        if let Some(Some(n)) = normals.get(slot.number / 3) {
            replacements.push((slot, n[slot.number % 3]));
        }
    }
    replacements.sort_by_key(|(slot, _)| slot.bytes.start);
    let mut out = Vec::with_capacity(bytes.len() + bytes.len() / 4);
    let mut copied = 0;
    for (slot, value) in replacements {
        out.extend_from_slice(&bytes[copied..slot.bytes.start]);
        copied = slot.bytes.end;
        match slot.scalar {
            Some(scalar) => out.extend_from_slice(&scalar.encode(value, big_endian)),
            None => {
                let mut number = String::new();
                push_number(&mut number, value);
                out.extend_from_slice(number.as_bytes());
            }
        }
    }
    out.extend_from_slice(&bytes[copied..]);
    out
}

impl Scalar {
    /// `value` in this type's bytes; integers rounded and saturated, `float` saturated.
    fn encode(self, value: f64, big_endian: bool) -> Vec<u8> {
        let mut bytes = match self {
            Scalar::I8 => (value.round() as i8).to_le_bytes().to_vec(),
            Scalar::U8 => (value.round() as u8).to_le_bytes().to_vec(),
            Scalar::I16 => (value.round() as i16).to_le_bytes().to_vec(),
            Scalar::U16 => (value.round() as u16).to_le_bytes().to_vec(),
            Scalar::I32 => (value.round() as i32).to_le_bytes().to_vec(),
            Scalar::U32 => (value.round() as u32).to_le_bytes().to_vec(),
            Scalar::F32 => super::gltf::to_f32(value).to_le_bytes().to_vec(),
            Scalar::F64 => value.to_le_bytes().to_vec(),
        };
        if big_endian {
            bytes.reverse();
        }
        bytes
    }
}
