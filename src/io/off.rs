//! Object File Format, with the COFF/NOFF/STOFF-style variants.
//!
//! Read as the format is used (libigl and trimesh read it so): whitespace-separated tokens,
//! `#` comments anywhere. The counts may follow the header on its line, glued to it
//! (`OFF8 6 12`) or on the next lines; a vertex's three coordinates and a face's indices may run
//! over several lines. What follows the last number a record needs on its line is the
//! variants' extra values (colours, normals, texture coordinates), skipped.

use super::*;

/// The tokens of a file line by line, each with its line number: a record takes the tokens it
/// needs across lines, then drops what is left of the line it ended on.
struct Tokens<'a, L: Iterator<Item = (usize, &'a [u8])>> {
    lines: L,
    /// The line being read and its tokens not yet taken.
    line: usize,
    rest: Vec<&'a [u8]>,
}

impl<'a, L: Iterator<Item = (usize, &'a [u8])>> Tokens<'a, L> {
    fn next(&mut self) -> Option<(usize, &'a [u8])> {
        while self.rest.is_empty() {
            let (n, line) = self.lines.next()?;
            self.line = n;
            // Reversed, so that the next token is popped off the end.
            self.rest = tokens(line).collect();
            self.rest.reverse();
        }
        self.rest.pop().map(|t| (self.line, t))
    }

    /// Drops what is left of the current line: the extra values after a record.
    fn end_line(&mut self) {
        self.rest.clear();
    }
}

pub(super) fn parse(bytes: &[u8]) -> Result<Raw, ParseError> {
    let mut words = Tokens {
        lines: lines(strip_bom(bytes)).map(|(n, line)| (n, strip_comment(line))),
        line: 0,
        rest: Vec::new(),
    };
    let Some((header_line, header)) = words.next() else {
        return Err(ParseError::Empty);
    };
    // The keyword, and a count glued to it (`OFF8`).
    let digits = header
        .iter()
        .position(u8::is_ascii_digit)
        .unwrap_or(header.len());
    let (keyword, glued) = header.split_at(digits);
    if !is_off_keyword(keyword) {
        return Err(syntax(
            Some(header_line),
            format!("expected the OFF header, found {}", Shown(header)),
        ));
    }
    let vertex_count = if glued.is_empty() {
        if words
            .rest
            .last()
            .is_some_and(|w| w.eq_ignore_ascii_case(b"BINARY"))
        {
            return Err(syntax(
                Some(header_line),
                "binary OFF is not supported; convert the file to text OFF, OBJ or PLY",
            ));
        }
        next_count(&mut words, "vertex count")?
    } else {
        count(glued, Some(header_line), "vertex count")?
    };
    let face_count = next_count(&mut words, "face count")?;
    // The edge count, when there is one, ends the line of the face count; it means nothing.
    words.end_line();

    // "x y z\n" takes at least 6 bytes.
    let mut positions = Vec::with_capacity(capacity(vertex_count, bytes.len(), 6));
    for vertex in 0..vertex_count {
        let mut p = [0.0; 3];
        for (found, c) in p.iter_mut().enumerate() {
            let Some((n, word)) = words.next() else {
                return Err(syntax(
                    None,
                    format!(
                        "the header promises {vertex_count} vertices but the file ends after \
                         {vertex}{}",
                        if found > 0 {
                            format!(" and {found} coordinate(s) of the next")
                        } else {
                            String::new()
                        }
                    ),
                ));
            };
            *c = number(word, Some(n))?;
        }
        positions.push(finite(p, Some(words.line), vertex)?);
        // Colours, normals and texture coordinates of the OFF variants follow x y z.
        words.end_line();
    }

    // "3 a b c\n" takes at least 8 bytes and gives one triangle.
    let mut triangles = Vec::with_capacity(capacity(face_count, bytes.len(), 8));
    let mut polygon = Vec::new();
    for face in 0..face_count {
        let Some((n, word)) = words.next() else {
            return Err(syntax(
                None,
                format!("the header promises {face_count} faces but the file ends after {face}"),
            ));
        };
        let size = count(word, Some(n), "face size")?;
        if size < 3 {
            return Err(syntax(
                Some(n),
                format!("face {face} has {size} vertices (need at least 3)"),
            ));
        }
        polygon.clear();
        for found in 0..size {
            let Some((n, word)) = words.next() else {
                return Err(syntax(
                    None,
                    format!(
                        "the file ends in face {face}, which should list {size} vertex indices \
                         but has {found}"
                    ),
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
        // Anything after the indices on the face's last line is a face colour.
        words.end_line();
        fan(&polygon, &mut triangles);
    }
    Ok(Raw {
        positions,
        triangles,
    })
}

/// The next token as a count of the header.
fn next_count<'a>(
    words: &mut Tokens<'a, impl Iterator<Item = (usize, &'a [u8])>>,
    what: &str,
) -> Result<usize, ParseError> {
    match words.next() {
        Some((n, word)) => count(word, Some(n), what),
        None => Err(syntax(
            None,
            "the file ends before the vertex and face counts",
        )),
    }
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
