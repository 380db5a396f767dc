//! Stereolithography: ASCII and binary; written as binary (single precision).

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
