//! glTF 2.0: `.glb` (binary) and `.gltf` (JSON, with embedded `data:` or external buffers).
//! The document is parsed and validated by the `gltf` crate; the buffers and accessors are
//! read here, every range checked, so that no file can make a read go out of bounds.
//!
//! Read: the meshes of the default scene (the first scene without one; every mesh once when
//! the file has no scene), each node's transform applied down the tree, the triangle
//! primitives (triangles, strips and fans) of all of them together, in the order of the node
//! tree. Points and lines are left out, as are skins and morph targets (the rest pose is read).
//! Draco and meshopt compression are refused: no maintained Rust crate decodes them.
//!
//! Written: one mesh of one primitive in one node (positions as `f32`, the only type glTF
//! allows for them, indices as `u32`); with poses, one morph target each and, on request, an
//! animation that steps through them.

use super::*;
use ::gltf::accessor::{DataType, Dimensions};
use ::gltf::buffer::Source;
use ::gltf::json;
use ::gltf::mesh::Mode;
use glam::{DMat4, DVec3};

/// The compression extensions no maintained Rust crate reads, and what they are.
const COMPRESSION: [(&str, &str); 3] = [
    ("KHR_draco_mesh_compression", "Draco"),
    ("EXT_meshopt_compression", "meshopt"),
    ("KHR_meshopt_compression", "meshopt"),
];

fn invalid(message: impl fmt::Display) -> ParseError {
    // The crate's messages may span lines; ours are one.
    let text = message.to_string().replace(['\n', '\r'], " ");
    syntax(None, format!("not a glTF file we can read: {text}"))
}

/// Parses glTF bytes; `folder` is where external buffers are looked for (none: they are
/// refused).
pub(super) fn parse(bytes: &[u8], folder: Option<&Path>) -> Result<Raw, ParseError> {
    parse_scene(bytes, folder).map(|scene| scene.raw)
}

/// One triangle primitive of the scene as read: which node, mesh and primitive, the node's
/// transform, and where its vertices are among the file's (`first`, `count`).
struct Instance {
    node: Option<usize>,
    mesh: usize,
    primitive: usize,
    transform: DMat4,
    first: usize,
    count: usize,
}

/// What [`parse_scene`] read: the positions and triangles, the primitives they came from, the
/// buffers' bytes.
struct Scene {
    raw: Raw,
    instances: Vec<Instance>,
    buffers: Vec<Vec<u8>>,
}

fn parse_scene(bytes: &[u8], folder: Option<&Path>) -> Result<Scene, ParseError> {
    let unchecked = ::gltf::Gltf::from_slice_without_validation(bytes).map_err(invalid)?;
    for (extension, name) in COMPRESSION {
        let named = |mut names: std::slice::Iter<'_, String>| names.any(|e| e == extension);
        let root = unchecked.document.as_json();
        if named(root.extensions_required.iter()) || named(root.extensions_used.iter()) {
            return Err(syntax(
                None,
                format!(
                    "the file is compressed with {name} ({extension}), which no maintained Rust \
                     crate decodes: export it without compression"
                ),
            ));
        }
    }
    // The crate's validation indexes the accessors with each POSITION unchecked (gltf-json
    // 1.4.1, mesh.rs): a bad index would panic there, so it is refused here first.
    let root = unchecked.document.as_json();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            let position = json::validation::Checked::Valid(json::mesh::Semantic::Positions);
            if let Some(index) = primitive.attributes.get(&position) {
                if index.value() >= root.accessors.len() {
                    return Err(syntax(
                        None,
                        format!(
                            "primitive {p} of mesh {m} has its POSITION in accessor {}, but the \
                             file has {} accessors",
                            index.value(),
                            root.accessors.len()
                        ),
                    ));
                }
            }
        }
    }
    let file = ::gltf::Gltf::from_slice(bytes).map_err(invalid)?;
    let buffers = buffers(&file, folder)?;
    let document = &file.document;

    let mut raw = Raw {
        positions: Vec::new(),
        triangles: Vec::new(),
    };
    let mut instances = Vec::new();
    let mut instance =
        |node: Option<usize>, mesh: ::gltf::Mesh<'_>, transform: DMat4| -> Result<(), ParseError> {
            for primitive in mesh.primitives() {
                let first = raw.positions.len();
                if read_primitive(&primitive, transform, &buffers, &mut raw)? {
                    instances.push(Instance {
                        node,
                        mesh: mesh.index(),
                        primitive: primitive.index(),
                        transform,
                        first,
                        count: raw.positions.len() - first,
                    });
                }
            }
            Ok(())
        };
    match document
        .default_scene()
        .or_else(|| document.scenes().next())
    {
        Some(scene) => {
            // Depth-first, children in order; validation keeps the tree free of cycles, and a
            // depth bound keeps a deep chain from the stack.
            let mut stack: Vec<(::gltf::Node<'_>, DMat4, usize)> =
                scene.nodes().map(|n| (n, DMat4::IDENTITY, 0)).collect();
            stack.reverse();
            while let Some((node, parent, depth)) = stack.pop() {
                if depth > 1000 {
                    return Err(syntax(None, "the node tree is more than 1000 levels deep"));
                }
                let local = node.transform().matrix();
                let local = DMat4::from_cols_array_2d(&local.map(|c| c.map(f64::from)));
                let transform = parent * local;
                if let Some(mesh) = node.mesh() {
                    instance(Some(node.index()), mesh, transform)?;
                }
                let at = stack.len();
                stack.extend(node.children().map(|c| (c, transform, depth + 1)));
                stack[at..].reverse();
            }
        }
        None => {
            for mesh in document.meshes() {
                instance(None, mesh, DMat4::IDENTITY)?;
            }
        }
    }
    Ok(Scene {
        raw,
        instances,
        buffers,
    })
}

/// Each buffer's bytes: the GLB's binary chunk, a `data:` URI's, or an external file's.
fn buffers(file: &::gltf::Gltf, folder: Option<&Path>) -> Result<Vec<Vec<u8>>, ParseError> {
    let mut out = Vec::new();
    for buffer in file.document.buffers() {
        let data = match buffer.source() {
            Source::Bin => file.blob.clone().ok_or_else(|| {
                syntax(
                    None,
                    format!(
                        "buffer {} is the GLB's binary chunk, which is missing",
                        buffer.index()
                    ),
                )
            })?,
            Source::Uri(uri) => match uri.strip_prefix("data:") {
                Some(data) => {
                    let Some((_, encoded)) = data.split_once(";base64,") else {
                        return Err(syntax(
                            None,
                            format!("buffer {}: a data URI that is not base64", buffer.index()),
                        ));
                    };
                    base64_decode(encoded).ok_or_else(|| {
                        syntax(
                            None,
                            format!("buffer {}: invalid base64 data", buffer.index()),
                        )
                    })?
                }
                None => external(uri, buffer.index(), folder)?,
            },
        };
        if data.len() < buffer.length() {
            return Err(ParseError::Truncated {
                what: format!("buffer {}", buffer.index()),
                expected: buffer.length() as u64,
                found: data.len() as u64,
            });
        }
        out.push(data);
    }
    Ok(out)
}

/// An external buffer: a relative path beside the file (percent escapes decoded).
fn external(uri: &str, index: usize, folder: Option<&Path>) -> Result<Vec<u8>, ParseError> {
    if uri.contains("://") || uri.starts_with('/') || uri.contains('\\') {
        return Err(syntax(
            None,
            format!(
                "buffer {index} is at {}, not a file beside this one: only relative paths are read",
                Shown(uri.as_bytes())
            ),
        ));
    }
    let Some(folder) = folder else {
        return Err(syntax(
            None,
            format!(
                "buffer {index} is the external file {}, and no folder was given to find it in",
                Shown(uri.as_bytes())
            ),
        ));
    };
    let name = percent_decode(uri);
    let path = folder.join(&name);
    fs::read(&path).map_err(|e| {
        syntax(
            None,
            format!(
                "buffer {index}: cannot read {}: {}",
                path.display(),
                IoMessage(&e)
            ),
        )
    })
}

fn percent_decode(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        match (
            bytes[i],
            bytes.get(i + 1).and_then(|&b| hex(b)),
            bytes.get(i + 2).and_then(|&b| hex(b)),
        ) {
            (b'%', Some(h), Some(l)) => {
                out.push((h * 16 + l) as u8);
                i += 3;
            }
            (b, _, _) => {
                out.push(b);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

const BASE64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

fn base64_decode(text: &str) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(text.len() / 4 * 3);
    let mut bits = 0u32;
    let mut count = 0;
    for &b in text.trim_end_matches('=').as_bytes() {
        let value = BASE64.iter().position(|&c| c == b)? as u32;
        bits = bits << 6 | value;
        count += 6;
        if count >= 8 {
            count -= 8;
            out.push((bits >> count) as u8);
        }
    }
    Some(out)
}

fn base64_encode(bytes: &[u8]) -> String {
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = u32::from(b[0]) << 16 | u32::from(b[1]) << 8 | u32::from(b[2]);
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(BASE64[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Appends a primitive's triangles, their positions moved by `transform`; `false` for a
/// primitive that holds no triangles (points, lines) or no positions, left out.
fn read_primitive(
    primitive: &::gltf::Primitive<'_>,
    transform: DMat4,
    buffers: &[Vec<u8>],
    raw: &mut Raw,
) -> Result<bool, ParseError> {
    let mode = primitive.mode();
    if !matches!(
        mode,
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        return Ok(false);
    }
    let Some(accessor) = primitive.get(&::gltf::Semantic::Positions) else {
        return Ok(false);
    };
    if accessor.dimensions() != Dimensions::Vec3 {
        return Err(syntax(
            None,
            format!("primitive {}: POSITION is not a VEC3", primitive.index()),
        ));
    }
    let values = read_accessor(&accessor, buffers)?;
    let first = raw.positions.len();
    for (k, p) in values.chunks_exact(3).enumerate() {
        let world = transform
            .transform_point3(DVec3::new(p[0], p[1], p[2]))
            .to_array();
        raw.positions.push(finite(world, None, first + k)?);
    }
    let count = values.len() / 3;
    let indices: Vec<u32> = match primitive.indices() {
        Some(accessor) => {
            if accessor.dimensions() != Dimensions::Scalar
                || !matches!(
                    accessor.data_type(),
                    DataType::U8 | DataType::U16 | DataType::U32
                )
            {
                return Err(syntax(None, "indices that are not unsigned integers"));
            }
            read_accessor(&accessor, buffers)?
                .into_iter()
                .map(|i| i as u32)
                .collect()
        }
        None => (0..index_u32(count)?).collect(),
    };
    let corners = |a: u32, b: u32, c: u32| [a, b, c];
    let mut triangles: Vec<[u32; 3]> = match mode {
        Mode::Triangles => indices
            .chunks_exact(3)
            .map(|t| corners(t[0], t[1], t[2]))
            .collect(),
        Mode::TriangleStrip => indices
            .windows(3)
            .enumerate()
            .map(|(k, t)| {
                if k % 2 == 0 {
                    corners(t[0], t[1], t[2])
                } else {
                    corners(t[1], t[0], t[2])
                }
            })
            .collect(),
        _ => indices
            .get(1..)
            .unwrap_or_default()
            .windows(2)
            .map(|t| corners(indices[0], t[0], t[1]))
            .collect(),
    };
    // A mirroring transform turns the faces inside out; their order turns them back.
    let mirrored = transform.determinant() < 0.0;
    for (face, t) in triangles.iter_mut().enumerate() {
        if let Some(&v) = t.iter().find(|&&v| v as usize >= count) {
            return Err(ParseError::IndexOutOfRange {
                line: None,
                face: raw.triangles.len() + face,
                vertex: i64::from(v),
                count,
            });
        }
        if mirrored {
            t.swap(1, 2);
        }
        let offset = index_u32(first)?;
        *t = t.map(|v| v + offset);
    }
    raw.triangles.extend(triangles);
    Ok(true)
}

/// An accessor's values, `dimensions` of them per element, as `f64` (normalized integers
/// scaled as the specification says). Sparse accessors are refused.
fn read_accessor(
    accessor: &::gltf::Accessor<'_>,
    buffers: &[Vec<u8>],
) -> Result<Vec<f64>, ParseError> {
    let index = accessor.index();
    if accessor.sparse().is_some() {
        return Err(syntax(
            None,
            format!("accessor {index} is sparse, which is not read"),
        ));
    }
    let components = accessor.dimensions().multiplicity();
    let size = accessor.data_type().size();
    let count = accessor.count();
    let Some(view) = accessor.view() else {
        // No buffer view: all zeros, as the specification says.
        return Ok(vec![0.0; count.saturating_mul(components).min(1 << 28)]);
    };
    let element = components * size;
    let stride = view.stride().unwrap_or(element);
    let buffer = buffers
        .get(view.buffer().index())
        .map(Vec::as_slice)
        .unwrap_or_default();
    let start = view.offset().checked_add(accessor.offset());
    let needed = count.checked_sub(1).map_or(Some(0), |n| {
        n.checked_mul(stride).and_then(|n| n.checked_add(element))
    });
    let fits = match (start, needed) {
        (Some(start), Some(needed)) => {
            accessor.offset() + needed <= view.length()
                && view.offset().saturating_add(view.length()) <= buffer.len()
                && start + needed <= buffer.len()
        }
        _ => false,
    };
    if !fits || stride < element {
        return Err(ParseError::Truncated {
            what: format!("accessor {index}"),
            expected: needed.map_or(u64::MAX, |n| n as u64),
            found: view.length().saturating_sub(accessor.offset()) as u64,
        });
    }
    let start = start.unwrap_or_default();
    let normalized = accessor.normalized();
    let data_type = accessor.data_type();
    let mut out = Vec::with_capacity(count * components);
    for k in 0..count {
        let at = start + k * stride;
        for c in 0..components {
            let b = &buffer[at + c * size..at + (c + 1) * size];
            out.push(decode(data_type, b, normalized));
        }
    }
    Ok(out)
}

fn decode(data_type: DataType, b: &[u8], normalized: bool) -> f64 {
    let (value, scale) = match data_type {
        DataType::I8 => (f64::from(b[0] as i8), 127.0),
        DataType::U8 => (f64::from(b[0]), 255.0),
        DataType::I16 => (f64::from(i16::from_le_bytes([b[0], b[1]])), 32767.0),
        DataType::U16 => (f64::from(u16::from_le_bytes([b[0], b[1]])), 65535.0),
        DataType::U32 => (f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])), 1.0),
        DataType::F32 => (f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])), 1.0),
    };
    if normalized && scale != 1.0 {
        (value / scale).max(-1.0)
    } else {
        value
    }
}

// ---------------------------------------------------------------------------------------------
// Writing.

/// `x` in single precision, beyond its range saturated (as STL writes), never infinite.
pub(super) fn to_f32(x: f64) -> f32 {
    (x as f32).clamp(-f32::MAX, f32::MAX)
}

/// The bytes of a glTF file (`binary`: `.glb`, else `.gltf` with its buffer embedded) holding
/// `mesh` and, as morph targets, each of `poses` (meshes with `mesh`'s vertices and
/// triangles); with `animate` (frames a second), an animation that shows the poses one after
/// another, one a frame, the rest pose first.
pub(super) fn encode(mesh: &Mesh, poses: &[&Mesh], animate: Option<f64>, binary: bool) -> Vec<u8> {
    use json::validation::Checked::Valid;
    use json::validation::USize64;
    let mut bin: Vec<u8> = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut push_view = |bin: &mut Vec<u8>, data: &[u8], target: Option<json::buffer::Target>| {
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        let offset = bin.len();
        bin.extend_from_slice(data);
        views.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(data.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            extensions: None,
            extras: Default::default(),
            name: None,
            target: target.map(Valid),
        });
        json::Index::new(views.len() as u32 - 1)
    };
    let mut push_accessor =
        |view, count: usize, component, type_, bounds: Option<([f32; 3], [f32; 3])>| {
            accessors.push(json::Accessor {
                buffer_view: Some(view),
                byte_offset: None,
                count: USize64::from(count),
                component_type: Valid(json::accessor::GenericComponentType(component)),
                extensions: None,
                extras: Default::default(),
                type_: Valid(type_),
                min: bounds.map(|b| serde_json::json!(b.0)),
                max: bounds.map(|b| serde_json::json!(b.1)),
                name: None,
                normalized: false,
                sparse: None,
            });
            json::Index::<json::Accessor>::new(accessors.len() as u32 - 1)
        };
    let vec3 = |points: &mut dyn Iterator<Item = [f32; 3]>| {
        let mut bytes = Vec::new();
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        let mut n = 0;
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
                bytes.extend_from_slice(&p[k].to_le_bytes());
            }
            n += 1;
        }
        if n == 0 {
            (lo, hi) = ([0.0; 3], [0.0; 3]);
        }
        (bytes, lo, hi)
    };
    let single = |p: &[f64; 3]| p.map(to_f32);
    let (bytes, lo, hi) = vec3(&mut mesh.positions().iter().map(single));
    let view = push_view(&mut bin, &bytes, Some(json::buffer::Target::ArrayBuffer));
    let positions = push_accessor(
        view,
        mesh.positions().len(),
        json::accessor::ComponentType::F32,
        json::accessor::Type::Vec3,
        Some((lo, hi)),
    );
    let mut targets = Vec::new();
    for pose in poses {
        // A morph target holds displacements from the base positions.
        let (bytes, lo, hi) = vec3(&mut pose.positions().iter().zip(mesh.positions()).map(
            |(p, q)| {
                let (p, q) = (single(p), single(q));
                [0, 1, 2].map(|k| (p[k] - q[k]).clamp(-f32::MAX, f32::MAX))
            },
        ));
        let view = push_view(&mut bin, &bytes, Some(json::buffer::Target::ArrayBuffer));
        let accessor = push_accessor(
            view,
            pose.positions().len(),
            json::accessor::ComponentType::F32,
            json::accessor::Type::Vec3,
            Some((lo, hi)),
        );
        targets.push(json::mesh::MorphTarget {
            positions: Some(accessor),
            normals: None,
            tangents: None,
        });
    }
    let indices: Vec<u8> = mesh
        .triangles()
        .iter()
        .flatten()
        .flat_map(|i| i.to_le_bytes())
        .collect();
    let primitive_indices = (!mesh.triangles().is_empty()).then(|| {
        let view = push_view(
            &mut bin,
            &indices,
            Some(json::buffer::Target::ElementArrayBuffer),
        );
        push_accessor(
            view,
            mesh.triangles().len() * 3,
            json::accessor::ComponentType::U32,
            json::accessor::Type::Scalar,
            None,
        )
    });
    let mut animations = Vec::new();
    if let (Some(fps), false) = (animate, poses.is_empty()) {
        // Frame k shows pose k (0: the rest pose), held until the next (step interpolation).
        let frames = poses.len() + 1;
        let times: Vec<f32> = (0..frames).map(|k| (k as f64 / fps) as f32).collect();
        let mut weights = Vec::new();
        for k in 0..frames {
            for target in 0..poses.len() {
                weights.push(if target + 1 == k { 1.0f32 } else { 0.0 });
            }
        }
        let time_bytes: Vec<u8> = times.iter().flat_map(|t| t.to_le_bytes()).collect();
        let view = push_view(&mut bin, &time_bytes, None);
        let last = times[frames - 1];
        let input = push_accessor(
            view,
            frames,
            json::accessor::ComponentType::F32,
            json::accessor::Type::Scalar,
            None,
        );
        let weight_bytes: Vec<u8> = weights.iter().flat_map(|w| w.to_le_bytes()).collect();
        let view = push_view(&mut bin, &weight_bytes, None);
        let output = push_accessor(
            view,
            weights.len(),
            json::accessor::ComponentType::F32,
            json::accessor::Type::Scalar,
            None,
        );
        // An animation's input accessor must give its min and max.
        if let Some(a) = accessors.get_mut(input.value()) {
            a.min = Some(serde_json::json!([0.0f32]));
            a.max = Some(serde_json::json!([last]));
        }
        animations.push(json::Animation {
            channels: vec![json::animation::Channel {
                sampler: json::Index::new(0),
                target: json::animation::Target {
                    node: json::Index::new(0),
                    path: Valid(json::animation::Property::MorphTargetWeights),
                    extensions: None,
                    extras: Default::default(),
                },
                extensions: None,
                extras: Default::default(),
            }],
            samplers: vec![json::animation::Sampler {
                input,
                interpolation: Valid(json::animation::Interpolation::Step),
                output,
                extensions: None,
                extras: Default::default(),
            }],
            extensions: None,
            extras: Default::default(),
            name: Some("poses".into()),
        });
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let mut attributes = std::collections::BTreeMap::new();
    attributes.insert(Valid(json::mesh::Semantic::Positions), positions);
    let primitive = json::mesh::Primitive {
        attributes,
        extensions: None,
        extras: Default::default(),
        indices: primitive_indices,
        material: None,
        mode: Valid(if mesh.triangles().is_empty() {
            json::mesh::Mode::Points
        } else {
            json::mesh::Mode::Triangles
        }),
        targets: (!targets.is_empty()).then_some(targets),
    };
    let root = json::Root {
        accessors,
        animations,
        asset: json::Asset {
            generator: Some("obbcage".into()),
            ..Default::default()
        },
        buffers: vec![json::Buffer {
            byte_length: USize64::from(bin.len()),
            extensions: None,
            extras: Default::default(),
            name: None,
            uri: (!binary).then(|| {
                format!(
                    "data:application/octet-stream;base64,{}",
                    base64_encode(&bin)
                )
            }),
        }],
        buffer_views: views,
        meshes: vec![json::Mesh {
            extensions: None,
            extras: Default::default(),
            name: None,
            primitives: vec![primitive],
            weights: (!poses.is_empty()).then(|| vec![0.0; poses.len()]),
        }],
        nodes: vec![json::Node {
            mesh: Some(json::Index::new(0)),
            ..Default::default()
        }],
        scene: Some(json::Index::new(0)),
        scenes: vec![json::Scene {
            extensions: None,
            extras: Default::default(),
            name: None,
            nodes: vec![json::Index::new(0)],
        }],
        ..Default::default()
    };
    let text = json::serialize::to_string(&root).expect("glTF JSON serializes");
    if !binary {
        return text.into_bytes();
    }
    let glb = ::gltf::binary::Glb {
        header: ::gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            // Written by `to_vec` from the chunks.
            length: 0,
        },
        json: std::borrow::Cow::Owned(text.into_bytes()),
        bin: Some(std::borrow::Cow::Owned(bin)),
    };
    glb.to_vec().expect("a GLB in memory writes")
}

/// The glTF file `bytes` (its external buffers in `folder`) as it came in, its JSON, nodes,
/// materials and attributes untouched, with each of `poses` (the file's vertices posed, in
/// file order, as [`parse`] reads them; `rest` the same at rest) added as a morph target of
/// positions to every mesh the scene's triangles come from (after the targets it had), and
/// with `animate` one animation per such mesh stepping through them. Its buffers become one
/// (the GLB's binary chunk, or a `data:` URI in a `.gltf`). A mesh used by several nodes gets
/// the targets of its first use. `None` when the file no longer reads as it did.
pub(super) fn encode_onto(
    bytes: &[u8],
    folder: Option<&Path>,
    rest: &[[f64; 3]],
    poses: &[Vec<[f64; 3]>],
    animate: Option<f64>,
    binary: bool,
) -> Option<Vec<u8>> {
    use serde_json::{json, Value};
    let scene = parse_scene(bytes, folder).ok()?;
    let text: Vec<u8> = if bytes.starts_with(b"glTF") {
        ::gltf::binary::Glb::from_slice(bytes)
            .ok()?
            .json
            .into_owned()
    } else {
        bytes.to_vec()
    };
    let mut root: Value = serde_json::from_slice(&text).ok()?;
    let root_map = root.as_object_mut()?;

    // One buffer: the old ones one after another, each view moved to where its buffer went.
    let mut bin: Vec<u8> = Vec::new();
    let mut starts = Vec::new();
    for data in &scene.buffers {
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        starts.push(bin.len());
        bin.extend_from_slice(data);
    }
    let mut views: Vec<Value> = root_map
        .get("bufferViews")
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    for view in &mut views {
        let buffer = view.get("buffer").and_then(Value::as_u64)? as usize;
        let offset = view.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
        view["buffer"] = json!(0);
        view["byteOffset"] = json!(starts.get(buffer)? + offset);
    }
    let mut accessors: Vec<Value> = root_map
        .get("accessors")
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    /// Appends `data` to the buffer with a view and `accessor` over it; the accessor's index.
    fn add(
        (bin, views, accessors): (&mut Vec<u8>, &mut Vec<Value>, &mut Vec<Value>),
        data: &[u8],
        mut accessor: Value,
    ) -> usize {
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len()}));
        bin.extend_from_slice(data);
        accessor["bufferView"] = json!(views.len() - 1);
        accessors.push(accessor);
        accessors.len() - 1
    }

    let mut meshes: Vec<Value> = root_map
        .get("meshes")
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    // The first instance of each (mesh, primitive).
    let mut done = std::collections::BTreeSet::new();
    let mut posed_meshes = std::collections::BTreeMap::<usize, Vec<Option<usize>>>::new();
    let mut targets: std::collections::BTreeMap<(usize, usize), Vec<usize>> = Default::default();
    for instance in &scene.instances {
        posed_meshes
            .entry(instance.mesh)
            .or_default()
            .push(instance.node);
        if !done.insert((instance.mesh, instance.primitive)) {
            continue;
        }
        let inverse = instance.transform.inverse();
        let local = |p: &[f64; 3]| inverse.transform_point3(DVec3::from_array(*p));
        let range = instance.first..instance.first + instance.count;
        for pose in poses {
            let mut data = Vec::with_capacity(instance.count * 12);
            let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
            for (p, q) in pose
                .get(range.clone())?
                .iter()
                .zip(rest.get(range.clone())?)
            {
                let d = (local(p) - local(q)).to_array();
                for k in 0..3 {
                    let c = to_f32(d[k]);
                    lo[k] = lo[k].min(c);
                    hi[k] = hi[k].max(c);
                    data.extend_from_slice(&c.to_le_bytes());
                }
            }
            let accessor = json!({"componentType": 5126, "count": instance.count,
                "type": "VEC3", "min": lo, "max": hi});
            let at = add((&mut bin, &mut views, &mut accessors), &data, accessor);
            targets
                .entry((instance.mesh, instance.primitive))
                .or_default()
                .push(at);
        }
    }
    for (&m, _) in posed_meshes.iter() {
        let mesh = meshes.get_mut(m)?;
        let primitives = mesh.get_mut("primitives")?.as_array_mut()?;
        let mut had = 0;
        for (p, primitive) in primitives.iter_mut().enumerate() {
            let mut list: Vec<Value> = primitive
                .get("targets")
                .and_then(Value::as_array)
                .cloned()
                .unwrap_or_default();
            had = list.len();
            let ours: Vec<usize> = match targets.get(&(m, p)) {
                Some(ours) => ours.clone(),
                // A primitive left out (points, lines) holds still: targets of zeros (an
                // accessor without a view is zeros).
                None => {
                    let count = primitive
                        .pointer("/attributes/POSITION")
                        .and_then(Value::as_u64)
                        .and_then(|a| accessors.get(a as usize))
                        .and_then(|a| a.get("count"))
                        .cloned()
                        .unwrap_or(json!(0));
                    (0..poses.len())
                        .map(|_| {
                            accessors.push(json!({"componentType": 5126, "count": count,
                                "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [0.0, 0.0, 0.0]}));
                            accessors.len() - 1
                        })
                        .collect()
                }
            };
            list.extend(ours.into_iter().map(|a| json!({"POSITION": a})));
            primitive["targets"] = Value::Array(list);
        }
        let mut weights: Vec<Value> = mesh
            .get("weights")
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_else(|| vec![json!(0.0); had]);
        weights.extend(std::iter::repeat(json!(0.0)).take(poses.len()));
        mesh["weights"] = Value::Array(weights);
    }

    let mut animations: Vec<Value> = root_map
        .get("animations")
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    if let (Some(fps), false) = (animate, poses.is_empty()) {
        let frames = poses.len() + 1;
        let times: Vec<f32> = (0..frames).map(|k| (k as f64 / fps) as f32).collect();
        let time_bytes: Vec<u8> = times.iter().flat_map(|t| t.to_le_bytes()).collect();
        let input = add(
            (&mut bin, &mut views, &mut accessors),
            &time_bytes,
            json!({"componentType": 5126, "count": frames, "type": "SCALAR",
                "min": [times[0]], "max": [times[frames - 1]]}),
        );
        for (&m, nodes) in &posed_meshes {
            let total = meshes.get(m)?.get("weights")?.as_array()?.len();
            let had = total - poses.len();
            let mut weights = Vec::new();
            for k in 0..frames {
                for target in 0..total {
                    weights.push(if target >= had && target - had + 1 == k {
                        1.0f32
                    } else {
                        0.0
                    });
                }
            }
            let weight_bytes: Vec<u8> = weights.iter().flat_map(|w| w.to_le_bytes()).collect();
            let output = add(
                (&mut bin, &mut views, &mut accessors),
                &weight_bytes,
                json!({"componentType": 5126, "count": weights.len(), "type": "SCALAR"}),
            );
            let mut channels = Vec::new();
            let mut seen = std::collections::BTreeSet::new();
            for node in nodes.iter().flatten() {
                if seen.insert(*node) {
                    channels
                        .push(json!({"sampler": 0, "target": {"node": node, "path": "weights"}}));
                }
            }
            if !channels.is_empty() {
                animations.push(json!({"name": "obbcage poses", "channels": channels,
                    "samplers": [{"input": input, "output": output, "interpolation": "STEP"}]}));
            }
        }
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let mut buffer = json!({"byteLength": bin.len()});
    if !binary {
        buffer["uri"] = json!(format!(
            "data:application/octet-stream;base64,{}",
            base64_encode(&bin)
        ));
    }
    root_map.insert("buffers".into(), json!([buffer]));
    root_map.insert("bufferViews".into(), Value::Array(views));
    root_map.insert("accessors".into(), Value::Array(accessors));
    root_map.insert("meshes".into(), Value::Array(meshes));
    if !animations.is_empty() {
        root_map.insert("animations".into(), Value::Array(animations));
    }
    let text = serde_json::to_vec(&root).ok()?;
    if !binary {
        return Some(text);
    }
    let glb = ::gltf::binary::Glb {
        header: ::gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0,
        },
        json: std::borrow::Cow::Owned(text),
        bin: Some(std::borrow::Cow::Owned(bin)),
    };
    glb.to_vec().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips_every_length_and_refuses_other_letters() {
        for n in 0..10 {
            let bytes: Vec<u8> = (0..n).map(|k| (k * 37 + 200) as u8).collect();
            assert_eq!(base64_decode(&base64_encode(&bytes)), Some(bytes));
        }
        assert_eq!(base64_encode(b"Man"), "TWFu");
        assert_eq!(base64_encode(b"M"), "TQ==");
        assert_eq!(base64_decode("TW*u"), None);
    }

    #[test]
    fn a_written_glb_reads_back_and_a_cut_one_is_refused() {
        let mesh = crate::testshapes::cuboid([0.0, -1.0, 0.5], [1.0, 2.0, 3.0]);
        let bytes = encode(&mesh, &[], None, true);
        let back = weld_counted(parse(&bytes, None).unwrap()).unwrap().mesh;
        assert_eq!(back, mesh);
        let text = encode(&mesh, &[], None, false);
        assert_eq!(
            weld_counted(parse(&text, None).unwrap()).unwrap().mesh,
            mesh
        );
        for cut in [12, 100, bytes.len() - 8] {
            assert!(parse(&bytes[..cut], None).is_err(), "cut at {cut}");
        }
        assert_eq!(percent_decode("a%20b%2"), "a b%2");
    }
}
