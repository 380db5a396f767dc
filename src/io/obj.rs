//! Wavefront OBJ: positions and faces (negative indices relative), other records ignored. A
//! line ending in `\` continues on the next one, as the OBJ specification allows.

use super::passthrough::{carried_normals, Corners};
use super::*;
use std::borrow::Cow;
use std::ops::Range;

pub(super) fn parse(bytes: &[u8]) -> Result<Raw, ParseError> {
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut triangles = Vec::new();
    let mut polygon = Vec::new();
    let mut face = 0;
    // OBJ lets a face name a vertex defined further down, so positive indices can only be
    // checked at the end; remember the largest one and where it was.
    let mut furthest: Option<(usize, usize, usize)> = None;
    for (line_no, line, _) in joined_lines(bytes) {
        let mut words = tokens(&line);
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

/// The lines of the file without their comments, each line ending in `\` joined with the
/// next (the backslash dropped), with the number of the line each starts on and the bytes of
/// `strip_bom(bytes)` its physical lines span (without the last line's end).
fn joined_lines(bytes: &[u8]) -> impl Iterator<Item = (usize, Cow<'_, [u8]>, Range<usize>)> {
    let body = strip_bom(bytes);
    let mut start = 0;
    let mut physical = lines(body).map(move |(n, line)| {
        // `lines` splits at every `\n`, so the next line starts after this one's end.
        let at = start;
        start += body[at..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(body.len() - at, |e| e + 1);
        (n, strip_comment(line), at..at + line.len())
    });
    std::iter::from_fn(move || {
        let (first, mut line, mut span) = physical.next()?;
        let mut joined: Option<Vec<u8>> = None;
        while let Some(head) = line.trim_ascii_end().strip_suffix(b"\\") {
            let buffer = joined.get_or_insert_with(Vec::new);
            buffer.extend_from_slice(head);
            buffer.push(b' ');
            match physical.next() {
                Some((_, next, next_span)) => {
                    line = next;
                    span.end = next_span.end;
                }
                None => {
                    line = b"";
                    break;
                }
            }
        }
        Some(match joined {
            Some(mut buffer) => {
                buffer.extend_from_slice(line);
                (first, buffer.into(), span)
            }
            None => (first, line.into(), span),
        })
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
    let mut out = String::with_capacity(mesh.positions().len() * 40 + mesh.triangles().len() * 24);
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

/// The file `bytes` with the `v` records at `posed` instead of `rest` (both in file order) and
/// the `vn` records carried along ([`carried_normals`]); every other byte as it was.
pub(super) fn encode_posed(bytes: &[u8], rest: &[[f64; 3]], posed: &[[f64; 3]]) -> Vec<u8> {
    // First the normals and which corners use them, as the faces resolve their indices.
    let mut normals: Vec<[f64; 3]> = Vec::new();
    let mut triangles = Vec::new();
    let mut vertices = 0usize;
    let mut polygon: Vec<(u32, Option<u32>)> = Vec::new();
    for (_, line, _) in joined_lines(bytes) {
        let mut words = tokens(&line);
        match words.next() {
            Some(b"v") => vertices += 1,
            Some(b"vn") => normals.push(three(words).unwrap_or([f64::NAN; 3])),
            Some(b"f") => {
                polygon.clear();
                for word in words {
                    let mut parts = word.split(|&b| b == b'/');
                    let v = parts.next().and_then(|i| reference(i, vertices));
                    let n = parts.nth(1).and_then(|i| reference(i, normals.len()));
                    if let Some(v) = v {
                        polygon.push((v, n));
                    }
                }
                if let Some((&first, others)) = polygon.split_first() {
                    for pair in others.windows(2) {
                        let corners = [first, pair[0], pair[1]];
                        triangles.push(Corners {
                            vertices: corners.map(|c| c.0),
                            normals: corners.map(|c| c.1),
                        });
                    }
                }
            }
            _ => {}
        }
    }
    let carried = carried_normals(rest, posed, &triangles, &normals);

    let body = strip_bom(bytes);
    let mut out = Vec::with_capacity(bytes.len() + bytes.len() / 4);
    out.extend_from_slice(&bytes[..bytes.len() - body.len()]);
    let (mut vertex, mut normal, mut copied) = (0, 0, 0);
    for (_, line, span) in joined_lines(bytes) {
        let keyword = tokens(&line).next().map(<[u8]>::to_vec);
        let replacement = match keyword.as_deref() {
            Some(b"v") => {
                vertex += 1;
                posed.get(vertex - 1).copied()
            }
            Some(b"vn") => {
                normal += 1;
                carried.get(normal - 1).copied().flatten()
            }
            _ => None,
        };
        let Some(p) = replacement else {
            continue;
        };
        out.extend_from_slice(&body[copied..span.start]);
        copied = span.end;
        let keyword = keyword.unwrap_or_default();
        match line {
            // One physical line: the three numbers replaced where they stand.
            Cow::Borrowed(text) => {
                let ranges = token_ranges(text);
                let mut at = 0;
                for (range, c) in ranges[1..4].iter().zip(p) {
                    out.extend_from_slice(&text[at..range.start]);
                    let mut number = String::new();
                    push_number(&mut number, c);
                    out.extend_from_slice(number.as_bytes());
                    at = range.end;
                }
                // The rest of the physical line, comment included.
                out.extend_from_slice(&body[span.start + at..span.end]);
            }
            // A record continued over lines is written on one.
            Cow::Owned(text) => {
                let mut record = String::from_utf8_lossy(&keyword).into_owned();
                record.push(' ');
                push_point(&mut record, &p);
                out.extend_from_slice(record.as_bytes());
                for word in tokens(&text).skip(4) {
                    out.push(b' ');
                    out.extend_from_slice(word);
                }
            }
        }
    }
    out.extend_from_slice(&body[copied..]);
    out
}

/// Three numbers from the front of `words`.
fn three<'a>(mut words: impl Iterator<Item = &'a [u8]>) -> Option<[f64; 3]> {
    let mut p = [0.0; 3];
    for c in &mut p {
        *c = number(words.next()?, None).ok()?;
    }
    Some(p)
}

/// A 1-based or negative OBJ index among `defined` items, 0-based; `None` when it names none.
fn reference(word: &[u8], defined: usize) -> Option<u32> {
    let index = integer(word, None).ok()?;
    let resolved = if index > 0 {
        usize::try_from(index - 1).ok()?
    } else {
        defined.checked_sub(usize::try_from(index.unsigned_abs()).ok()?)?
    };
    u32::try_from(resolved).ok()
}

/// The byte ranges of the words of `line`.
fn token_ranges(line: &[u8]) -> Vec<Range<usize>> {
    let mut ranges = Vec::new();
    let mut start = None;
    for (i, b) in line.iter().enumerate() {
        match (b.is_ascii_whitespace(), start) {
            (false, None) => start = Some(i),
            (true, Some(s)) => {
                ranges.push(s..i);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        ranges.push(s..line.len());
    }
    ranges
}
