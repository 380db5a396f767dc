//! Object File Format, with the COFF/NOFF/STOFF-style variants.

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
                format!("the header promises {face_count} faces but the file ends after {face}"),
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
