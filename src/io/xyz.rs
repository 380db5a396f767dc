//! Points as text (`.xyz`, `.pts`): `x y z` on each line; further columns (normals, colours,
//! intensities) are ignored, `#` starts a comment, blank lines are skipped. The file is a point
//! cloud: it has no faces.

use super::*;

pub(super) fn parse(bytes: &[u8]) -> Result<Raw, ParseError> {
    let mut positions = Vec::new();
    for (line_no, line) in lines(strip_bom(bytes)) {
        let mut words = tokens(strip_comment(line)).peekable();
        if words.peek().is_none() {
            continue;
        }
        positions.push(coordinates(&mut words, line_no, positions.len())?);
    }
    Ok(Raw {
        positions,
        triangles: Vec::new(),
    })
}

/// One `x y z` line per vertex, coordinates as [`encode_mesh`] prints them; the triangles are
/// not written (the format has none).
pub(super) fn encode(mesh: &Mesh) -> Vec<u8> {
    let mut out = String::with_capacity(mesh.positions().len() * 40);
    for p in mesh.positions() {
        push_point(&mut out, p);
        out.push('\n');
    }
    out.into_bytes()
}
