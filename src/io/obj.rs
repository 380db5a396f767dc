//! Wavefront OBJ: positions and faces (negative indices relative), other records ignored. A
//! line ending in `\` continues on the next one, as the OBJ specification allows.

use super::*;

pub(super) fn parse(bytes: &[u8]) -> Result<Raw, ParseError> {
    let mut positions: Vec<[f64; 3]> = Vec::new();
    let mut triangles = Vec::new();
    let mut polygon = Vec::new();
    let mut face = 0;
    // OBJ lets a face name a vertex defined further down, so positive indices can only be
    // checked at the end; remember the largest one and where it was.
    let mut furthest: Option<(usize, usize, usize)> = None;
    for (line_no, line) in joined_lines(bytes) {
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
/// next (the backslash dropped), with the number of the line each starts on.
fn joined_lines(bytes: &[u8]) -> impl Iterator<Item = (usize, std::borrow::Cow<'_, [u8]>)> {
    let mut lines = lines(strip_bom(bytes)).map(|(n, line)| (n, strip_comment(line)));
    std::iter::from_fn(move || {
        let (first, mut line) = lines.next()?;
        let mut joined: Option<Vec<u8>> = None;
        while let Some(head) = line.trim_ascii_end().strip_suffix(b"\\") {
            let buffer = joined.get_or_insert_with(Vec::new);
            buffer.extend_from_slice(head);
            buffer.push(b' ');
            match lines.next() {
                Some((_, next)) => line = next,
                None => {
                    line = b"";
                    break;
                }
            }
        }
        Some(match joined {
            Some(mut buffer) => {
                buffer.extend_from_slice(line);
                (first, buffer.into())
            }
            None => (first, line.into()),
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
