//! Preview pictures (`--preview FILE.png`): the model, the solids that went into the union and
//! the cage, in two or three orthographic views side by side, rendered on the CPU into one PNG.
//!
//! Not a stage of the pipeline: it only looks at a finished cage, so that a person sees at a
//! glance whether the boxes follow the parts (legs separated, one box per limb, paper 3.2).
//!
//! Each view is a small software rasterizer with one depth buffer per layer, composed back to
//! front:
//! 1. the model, opaque, flat Lambert shading in grey with a fixed light (two-sided, so an open
//!    or inside-out model still shades);
//! 2. each solid, its nearest surface blended translucently in its own colour, then its edges
//!    (edges between non-coplanar faces) in that colour: solid where nothing is in front of
//!    them, faint behind a solid's surface, hidden behind the model;
//! 3. the cage, its nearest surface blended translucently, then its triangle edges in a dark
//!    colour where neither the model nor the cage's own front surface hides them.
//!
//! Solid `i` gets [`palette`]`(i)`, `i` being its index in [`Cage::solids`] (the same index as
//! in the `solids` array of `--obbs FILE.json` and in the cage's provenance). Rendering uses
//! only plain `f64` arithmetic in a fixed order and PNG encoding with fixed settings, so the
//! same input always gives the same bytes.
//!
//! Known limitations: no text (no title, no legend); no anti-aliasing; fixed axis-aligned
//! views, so a model lying askew is seen askew; with a hundred solids or more, some colours
//! are close (the octopus is readable, but crowded at the default size).

use crate::io::{self, WriteError};
use crate::mesh::Mesh;
use crate::Cage;
use glam::DVec3;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Where a view looks from. All views are orthographic, and share one scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum View {
    /// From +z, looking along -z: x to the right, y up.
    #[cfg_attr(feature = "cli", value(help = "From +z: x to the right, y up"))]
    Front,
    /// From +x, looking along -x: -z to the right, y up.
    #[cfg_attr(feature = "cli", value(help = "From +x: -z to the right, y up"))]
    Side,
    /// From +y, looking down along -y: x to the right, -z up.
    #[cfg_attr(
        feature = "cli",
        value(help = "From +y, looking down: x to the right, -z up")
    )]
    Top,
}

impl View {
    /// The screen frame: right, up, and the direction toward the viewer (right-handed).
    fn frame(self) -> [DVec3; 3] {
        match self {
            View::Front => [DVec3::X, DVec3::Y, DVec3::Z],
            View::Side => [DVec3::NEG_Z, DVec3::Y, DVec3::X],
            View::Top => [DVec3::X, DVec3::NEG_Z, DVec3::Y],
        }
    }
}

/// Parameters of the preview picture. `Default` gives three views in 1200 x 450 pixels. Not
/// from the paper: every value is ours.
#[derive(Debug, Clone, PartialEq)]
pub struct PreviewParams {
    /// Width of the whole image in pixels, split evenly between the views. Default 1200;
    /// 16 per view to 4096 (a 4096 x 4096 picture needs about 1.2 GB of memory while drawn).
    pub width: u32,
    /// Height of the image in pixels. Default 450; 16 to 4096.
    pub height: u32,
    /// The views, left to right. Default front, side, top; one to four.
    pub views: Vec<View>,
    /// Opacity of each solid's fill, in [0, 1]. Default 0.16: low, because several solids
    /// overlap over most of the model.
    pub solid_alpha: f64,
    /// Opacity of the cage's fill, in [0, 1]. Default 0.12.
    pub cage_alpha: f64,
    /// Free border around the scene, as a fraction of a view's smaller side, in [0, 0.4).
    /// Default 0.04.
    pub margin: f64,
}

impl Default for PreviewParams {
    fn default() -> Self {
        PreviewParams {
            width: 1200,
            height: 450,
            views: vec![View::Front, View::Side, View::Top],
            solid_alpha: 0.16,
            cage_alpha: 0.12,
            margin: 0.04,
        }
    }
}

/// Why a preview could not be made or written.
#[derive(Debug, Error)]
pub enum PreviewError {
    /// A parameter is out of its range.
    #[error("preview {name} = {value} is out of range ({range})")]
    BadParam {
        /// The field, as the message names it.
        name: &'static str,
        /// The value given, as text.
        value: String,
        /// The valid range, as text.
        range: &'static str,
    },
    /// The output path does not end in `.png`.
    #[error("{}: the preview is a PNG image; name it FILE.png", .path.display())]
    NotPng {
        /// The path given.
        path: PathBuf,
    },
    /// Writing the file failed.
    #[error(transparent)]
    Write(#[from] WriteError),
}

impl PreviewParams {
    /// Checks every field against its range.
    pub fn validate(&self) -> Result<(), PreviewError> {
        let bad = |name, value: String, range| Err(PreviewError::BadParam { name, value, range });
        if !(1..=4).contains(&self.views.len()) {
            return bad("views", self.views.len().to_string(), "1 to 4 views");
        }
        if !(16..=4096).contains(&self.height) {
            return bad("height", self.height.to_string(), "16 to 4096 pixels");
        }
        let per_view = 16 * self.views.len() as u32;
        if !(per_view..=4096).contains(&self.width) {
            return bad(
                "width",
                self.width.to_string(),
                "16 pixels per view to 4096 pixels",
            );
        }
        for (name, a) in [
            ("solid alpha", self.solid_alpha),
            ("cage alpha", self.cage_alpha),
        ] {
            if !(0.0..=1.0).contains(&a) {
                return bad(name, a.to_string(), "0 to 1");
            }
        }
        if !(0.0..0.4).contains(&self.margin) {
            return bad("margin", self.margin.to_string(), "0 to 0.4");
        }
        Ok(())
    }
}

/// An 8-bit RGB image, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    width: u32,
    height: u32,
    /// `width * height` pixels, row by row.
    pixels: Vec<[u8; 3]>,
}

impl Image {
    /// An image of `width * height` pixels given row by row from the top (for pictures drawn
    /// elsewhere, such as the plots of `examples/fplot.rs`, to reuse the PNG writer). `None`
    /// when the count does not match or a side is 0.
    pub fn from_pixels(width: u32, height: u32, pixels: Vec<[u8; 3]>) -> Option<Image> {
        (width > 0 && height > 0 && pixels.len() == width as usize * height as usize).then_some(
            Image {
                width,
                height,
                pixels,
            },
        )
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// All pixels, `width * height` of them, row by row from the top.
    pub fn pixels(&self) -> &[[u8; 3]] {
        &self.pixels
    }

    /// The pixel in column `x`, row `y` (row 0 at the top); panics outside the image.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        self.pixels[(y * self.width + x) as usize]
    }

    /// The image as the bytes of a PNG file (RGB, 8 bits, fixed settings: the same image
    /// always gives the same bytes).
    pub fn encode_png(&self) -> Vec<u8> {
        let mut bytes = Vec::new();
        let mut encoder = png::Encoder::new(&mut bytes, self.width, self.height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Balanced);
        encoder.set_filter(png::Filter::Adaptive);
        let data: Vec<u8> = self.pixels.iter().flatten().copied().collect();
        // Writing into memory cannot fail, and the header matches the data by construction.
        let mut writer = encoder.write_header().expect("PNG header into memory");
        writer
            .write_image_data(&data)
            .expect("PNG data of the header's size into memory");
        writer.finish().expect("PNG end into memory");
        bytes
    }

    /// Writes the image as a PNG file, atomically (temporary file, then rename): an existing
    /// file is replaced whole or not at all. Refuses a path that does not end in `.png`.
    pub fn write_png(&self, path: &Path) -> Result<(), PreviewError> {
        check_png_path(path)?;
        io::write_atomic(path, &self.encode_png())?;
        Ok(())
    }
}

/// Refuses a preview path whose extension is not `.png` (any case).
pub fn check_png_path(path: &Path) -> Result<(), PreviewError> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
    {
        Ok(())
    } else {
        Err(PreviewError::NotPng {
            path: path.to_path_buf(),
        })
    }
}

/// The colour of solid `id`: hues a golden-ratio turn apart, so that neighbouring ids (which
/// are often neighbouring boxes) differ most, alternating between a light and a dark shade.
pub fn palette(id: usize) -> [u8; 3] {
    let hue = (0.08 + id as f64 * 0.618_033_988_749_895).fract();
    let (saturation, value) = if id % 2 == 0 {
        (0.80, 0.95)
    } else {
        (0.90, 0.70)
    };
    hsv(hue, saturation, value)
}

/// HSV (each in [0, 1]) to 8-bit RGB.
fn hsv(hue: f64, saturation: f64, value: f64) -> [u8; 3] {
    let h = hue * 6.0;
    let sector = h.floor();
    let f = h - sector;
    let (p, q, t) = (
        value * (1.0 - saturation),
        value * (1.0 - saturation * f),
        value * (1.0 - saturation * (1.0 - f)),
    );
    let rgb = match sector as i64 % 6 {
        0 => [value, t, p],
        1 => [q, value, p],
        2 => [p, value, t],
        3 => [p, q, value],
        4 => [t, p, value],
        _ => [value, p, q],
    };
    rgb.map(|c| (c * 255.0).round() as u8)
}

const BACKGROUND: [f64; 3] = [250.0, 250.0, 250.0];
const SEPARATOR: [f64; 3] = [200.0, 200.0, 200.0];
/// Grey of a model face lit head-on.
const MODEL_GREY: f64 = 215.0;
/// The grey of a point cloud's points.
const POINT_GREY: f64 = 90.0;
/// Share of the grey a face turned away from the light keeps.
const AMBIENT: f64 = 0.28;
const CAGE_FILL: [f64; 3] = [70.0, 110.0, 190.0];
const CAGE_WIRE: [f64; 3] = [25.0, 30.0, 45.0];
/// Opacity of a solid's edge behind another solid's surface (or its own).
const HIDDEN_EDGE: f64 = 0.3;
/// Toward the light, in the view's frame (right, up, toward the viewer): upper left, in front.
const LIGHT: [f64; 3] = [-0.35, 0.55, 0.76];

/// Renders the model, its cage and the cage's solids (see the module documentation). Solid
/// `i` gets colour [`palette`]`(i)`.
pub fn render_cage(
    model: &Mesh,
    cage: &Cage,
    params: &PreviewParams,
) -> Result<Image, PreviewError> {
    let solids: Vec<Mesh> = cage
        .solids
        .iter()
        .map(|s| {
            let points = s.shape.points().iter().map(|p| p.to_array()).collect();
            Mesh::new(points, s.shape.triangles()).expect("finite solids make a valid mesh")
        })
        .collect();
    render(model, &solids, &cage.mesh, params)
}

/// Renders `model` (opaque, grey), `solids[i]` (translucent, [`palette`]`(i)`) and `cage`
/// (translucent fill, dark wireframe) in `params.views`, side by side, all at one scale fitted
/// to the bounding box of everything.
///
/// The solids and the cage are taken as closed meshes: their far side is skipped (which side
/// is far follows the sign of their volume, so an inward-oriented mesh draws too). The model
/// may be open.
pub fn render(
    model: &Mesh,
    solids: &[Mesh],
    cage: &Mesh,
    params: &PreviewParams,
) -> Result<Image, PreviewError> {
    params.validate()?;
    let all = std::iter::once(model)
        .chain(solids)
        .chain(std::iter::once(cage));
    let (lo, hi) = bounds(all.flat_map(|m| m.positions()));
    Ok(render_in(model, solids, cage, params, lo, hi))
}

/// Renders a model and its cage before and after a deformation (section 4, Figs. 19-21): the
/// rest pose in the left half of the picture, the pose in the right half, each half with
/// `params.views` side by side, all at one scale fitted to both poses.
pub fn render_pose(
    before: (&Mesh, &Mesh),
    after: (&Mesh, &Mesh),
    params: &PreviewParams,
) -> Result<Image, PreviewError> {
    let half = PreviewParams {
        width: params.width / 2,
        ..params.clone()
    };
    half.validate().map_err(|e| match e {
        PreviewError::BadParam { name: "width", .. } => PreviewError::BadParam {
            name: "width",
            value: params.width.to_string(),
            range: "32 pixels per view to 4096 pixels (two poses)",
        },
        e => e,
    })?;
    let meshes = [before.0, before.1, after.0, after.1];
    let (lo, hi) = bounds(meshes.iter().flat_map(|m| m.positions()));
    let sides = [before, after].map(|(model, cage)| render_in(model, &[], cage, &half, lo, hi));
    let (width, height) = (params.width as usize, params.height as usize);
    let w = half.width as usize;
    let mut pixels = vec![BACKGROUND.map(|v| v as u8); width * height];
    for y in 0..height {
        for (k, side) in sides.iter().enumerate() {
            pixels[y * width + k * w..y * width + (k + 1) * w]
                .copy_from_slice(&side.pixels[y * w..(y + 1) * w]);
        }
        pixels[y * width + w] = CAGE_WIRE.map(|v| v as u8);
    }
    Ok(Image {
        width: params.width,
        height: params.height,
        pixels,
    })
}

/// [`render`] with the scene's box given: `lo` to `hi`.
fn render_in(
    model: &Mesh,
    solids: &[Mesh],
    cage: &Mesh,
    params: &PreviewParams,
    lo: DVec3,
    hi: DVec3,
) -> Image {
    let (width, height) = (params.width as usize, params.height as usize);
    let views = params.views.len();
    let panel_width = width / views;
    let layers = Layers::new(model, solids, cage);
    let centre = (lo + hi) * 0.5;
    let diagonal = (hi - lo).length().max(f64::MIN_POSITIVE);

    // One scale for all views: the largest at which the box fits every panel with its margin.
    let border = params.margin * panel_width.min(height) as f64;
    let corners: Vec<DVec3> = (0..8)
        .map(|i| DVec3::new(pick(i, 0, lo, hi), pick(i, 1, lo, hi), pick(i, 2, lo, hi)))
        .collect();
    let mut scale = f64::INFINITY;
    for view in &params.views {
        let [right, up, _] = view.frame();
        let extent = |axis: DVec3| {
            let (a, b) = corners
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), c| {
                    (a.min(c.dot(axis)), b.max(c.dot(axis)))
                });
            (b - a).max(1e-12 * diagonal)
        };
        scale = scale
            .min((panel_width as f64 - 2.0 * border) / extent(right))
            .min((height as f64 - 2.0 * border) / extent(up));
    }
    let scale = scale.max(f64::MIN_POSITIVE);

    let mut pixels = vec![[0u8; 3]; width * height];
    for (k, &view) in params.views.iter().enumerate() {
        let camera = Camera::new(view, centre, scale, panel_width, height);
        let mut panel = layers.draw(&camera, diagonal, params);
        if k > 0 {
            for y in 0..height {
                panel.colour[y * panel_width] = SEPARATOR;
            }
        }
        for y in 0..height {
            for x in 0..panel_width {
                let c = panel.colour[y * panel_width + x];
                pixels[y * width + k * panel_width + x] =
                    c.map(|v| v.round().clamp(0.0, 255.0) as u8);
            }
        }
    }
    // Columns left over when the width does not divide evenly stay background.
    for y in 0..height {
        for x in views * panel_width..width {
            pixels[y * width + x] = BACKGROUND.map(|v| v as u8);
        }
    }
    Image {
        width: params.width,
        height: params.height,
        pixels,
    }
}

/// Coordinate `axis` of corner `i` of the box `[lo, hi]` (bit `axis` of `i` picks the side).
fn pick(i: usize, axis: usize, lo: DVec3, hi: DVec3) -> f64 {
    if i >> axis & 1 == 1 {
        hi[axis]
    } else {
        lo[axis]
    }
}

fn bounds<'a>(points: impl Iterator<Item = &'a [f64; 3]>) -> (DVec3, DVec3) {
    points.fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(DVec3::from_array(p)), hi.max(DVec3::from_array(p))),
    )
}

/// An orthographic camera on one panel: world point to pixel coordinates and depth.
struct Camera {
    frame: [DVec3; 3],
    centre: DVec3,
    scale: f64,
    width: usize,
    height: usize,
}

impl Camera {
    fn new(view: View, centre: DVec3, scale: f64, width: usize, height: usize) -> Camera {
        Camera {
            frame: view.frame(),
            centre,
            scale,
            width,
            height,
        }
    }

    /// Pixel coordinates (x right, y down, pixel centres at half integers) and depth (smaller
    /// is nearer the viewer, in world units).
    fn project(&self, p: [f64; 3]) -> [f64; 3] {
        let d = DVec3::from_array(p) - self.centre;
        [
            0.5 * self.width as f64 + self.scale * d.dot(self.frame[0]),
            0.5 * self.height as f64 - self.scale * d.dot(self.frame[1]),
            -d.dot(self.frame[2]),
        ]
    }
}

/// A mesh ready to draw: its triangles and the edges to draw as lines.
struct Layer<'a> {
    mesh: &'a Mesh,
    /// Vertex index pairs, sorted.
    edges: Vec<[u32; 2]>,
    cull: Cull,
}

/// The three kinds of layer, in drawing order.
struct Layers<'a> {
    model: &'a Mesh,
    solids: Vec<Layer<'a>>,
    cage: Layer<'a>,
}

impl<'a> Layers<'a> {
    fn new(model: &'a Mesh, solids: &'a [Mesh], cage: &'a Mesh) -> Layers<'a> {
        Layers {
            model,
            solids: solids
                .iter()
                .map(|mesh| Layer {
                    mesh,
                    edges: crease_edges(mesh),
                    cull: Cull::for_closed(mesh),
                })
                .collect(),
            cage: Layer {
                mesh: cage,
                edges: all_edges(cage),
                cull: Cull::for_closed(cage),
            },
        }
    }

    /// Draws one view into a fresh panel.
    fn draw(&self, camera: &Camera, diagonal: f64, params: &PreviewParams) -> Panel {
        let mut panel = Panel::new(camera.width, camera.height);
        // An edge lies on its own surface: let it through the depth test by a pixel's worth of
        // depth plus a little, never by as much as a thin part of the model.
        let bias = 0.004 * diagonal + 2.0 / camera.scale;
        let (w, h) = (panel.width, panel.height);

        // The model, opaque and shaded; a point cloud as one dark pixel per point.
        let model_depth = if self.model.is_point_cloud() {
            let depth = panel.points(self.model, camera);
            for (i, &z) in depth.iter().enumerate() {
                if z < f64::INFINITY {
                    panel.colour[i] = [POINT_GREY; 3];
                }
            }
            depth
        } else {
            let (depth, face) = panel.nearest(self.model, camera, Cull::Nothing);
            let shade = shades(self.model, camera);
            for (i, &t) in face.iter().enumerate() {
                if t != usize::MAX {
                    panel.colour[i] = [MODEL_GREY * shade[t]; 3];
                }
            }
            depth
        };

        // Each solid: its nearest surface, blended where the model does not hide it, then its
        // creases: faint where another solid (or its own front) is in front of them, so that
        // the outermost boxes read first. One scratch buffer for all, reset on the pixels each
        // solid touched.
        let mut nearest_solid = model_depth.clone();
        for solid in &self.solids {
            for_each_fragment(solid.mesh, camera, solid.cull, |i, _, z| {
                nearest_solid[i] = nearest_solid[i].min(z);
            });
        }
        let mut depth = vec![f64::INFINITY; model_depth.len()];
        let mut touched = Vec::new();
        for (id, solid) in self.solids.iter().enumerate() {
            let colour = palette(id).map(f64::from);
            for_each_fragment(solid.mesh, camera, solid.cull, |i, _, z| {
                if depth[i] == f64::INFINITY {
                    touched.push(i);
                }
                depth[i] = depth[i].min(z);
            });
            for &i in &touched {
                if depth[i] < model_depth[i] {
                    panel.blend(i, colour, params.solid_alpha);
                }
                depth[i] = f64::INFINITY;
            }
            touched.clear();
            panel.lines(solid, camera, 2, colour, |i, z| {
                if z <= deepest_around(&nearest_solid, w, h, i) + bias {
                    1.0
                } else if z <= deepest_around(&model_depth, w, h, i) + bias {
                    HIDDEN_EDGE
                } else {
                    0.0
                }
            });
        }

        // The cage: its nearest surface, then the edges of that surface.
        let (cage_depth, _) = panel.nearest(self.cage.mesh, camera, self.cage.cull);
        for (i, &z) in cage_depth.iter().enumerate() {
            if z < model_depth[i] {
                panel.blend(i, CAGE_FILL, params.cage_alpha);
            }
        }
        let nearest: Vec<f64> = model_depth
            .iter()
            .zip(&cage_depth)
            .map(|(a, b)| a.min(*b))
            .collect();
        panel.lines(&self.cage, camera, 1, CAGE_WIRE, |i, z| {
            if z <= deepest_around(&nearest, w, h, i) + bias {
                1.0
            } else {
                0.0
            }
        });
        panel
    }
}

/// The colour buffer of one view.
struct Panel {
    width: usize,
    height: usize,
    colour: Vec<[f64; 3]>,
}

impl Panel {
    fn new(width: usize, height: usize) -> Panel {
        Panel {
            width,
            height,
            colour: vec![BACKGROUND; width * height],
        }
    }

    fn blend(&mut self, i: usize, colour: [f64; 3], alpha: f64) {
        let c = &mut self.colour[i];
        for k in 0..3 {
            c[k] += alpha * (colour[k] - c[k]);
        }
    }

    /// The depth of the nearest point of `mesh` at each pixel (infinite where none).
    fn points(&self, mesh: &Mesh, camera: &Camera) -> Vec<f64> {
        let mut depth = vec![f64::INFINITY; self.width * self.height];
        for &p in mesh.positions() {
            let [x, y, z] = camera.project(p);
            if x >= 0.0 && y >= 0.0 && (x as usize) < self.width && (y as usize) < self.height {
                let i = y as usize * self.width + x as usize;
                depth[i] = depth[i].min(z);
            }
        }
        depth
    }

    /// The depth of the nearest triangle of `mesh` at each pixel (infinite where none), and
    /// that triangle's index (`usize::MAX` where none).
    fn nearest(&self, mesh: &Mesh, camera: &Camera, cull: Cull) -> (Vec<f64>, Vec<usize>) {
        let mut depth = vec![f64::INFINITY; self.width * self.height];
        let mut face = vec![usize::MAX; self.width * self.height];
        for_each_fragment(mesh, camera, cull, |i, t, z| {
            if z < depth[i] {
                depth[i] = z;
                face[i] = t;
            }
        });
        (depth, face)
    }

    /// Draws the edges of `layer` as lines `thickness` pixels wide, blended with the opacity
    /// `opacity(pixel, depth)` (0: hidden).
    ///
    /// A line is sampled once per pixel column (or row, when steeper) at the pixel centre, so
    /// it has no gaps however its ends fall between pixels.
    fn lines(
        &mut self,
        layer: &Layer,
        camera: &Camera,
        thickness: usize,
        colour: [f64; 3],
        opacity: impl Fn(usize, f64) -> f64,
    ) {
        let p = layer.mesh.positions();
        let (w, h) = (self.width as f64, self.height as f64);
        for &[a, b] in &layer.edges {
            let (a, b) = (camera.project(p[a as usize]), camera.project(p[b as usize]));
            // Major axis `m` (0 = x), minor axis `n`.
            let m = if (b[0] - a[0]).abs() >= (b[1] - a[1]).abs() {
                0
            } else {
                1
            };
            let n = 1 - m;
            let (extent_m, extent_n) = if m == 0 { (w, h) } else { (h, w) };
            let (lo, hi) = (a[m].min(b[m]), a[m].max(b[m]));
            let first = lo.floor().max(0.0);
            let last = hi.floor().min(extent_m - 1.0);
            let mut cell = first;
            while cell <= last {
                let at = (cell + 0.5).clamp(lo, hi);
                let t = if hi > lo {
                    (at - a[m]) / (b[m] - a[m])
                } else {
                    0.0
                };
                let across = a[n] + t * (b[n] - a[n]);
                let z = a[2] + t * (b[2] - a[2]);
                let start = (across - 0.5 * (thickness as f64 - 1.0)).floor();
                for k in 0..thickness {
                    let other = start + k as f64;
                    if other < 0.0 || other >= extent_n {
                        continue;
                    }
                    let (x, y) = if m == 0 { (cell, other) } else { (other, cell) };
                    let i = y as usize * self.width + x as usize;
                    let alpha = opacity(i, z);
                    if alpha > 0.0 {
                        self.blend(i, colour, alpha);
                    }
                }
                cell += 1.0;
            }
        }
    }
}

/// Which triangles a closed mesh can skip when only its nearest surface matters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cull {
    /// Keep all: the mesh may be open (the model).
    Nothing,
    /// Skip triangles turned away from the viewer: a closed mesh oriented outward.
    Back,
    /// Skip triangles turned toward the viewer: a closed mesh oriented inward.
    Front,
}

impl Cull {
    /// For a closed mesh, from the sign of its volume, so that an inside-out one still draws.
    fn for_closed(mesh: &Mesh) -> Cull {
        let volume = mesh.signed_volume();
        if volume > 0.0 {
            Cull::Back
        } else if volume < 0.0 {
            Cull::Front
        } else {
            Cull::Nothing
        }
    }
}

/// Calls `f(pixel, triangle, depth)` for every pixel centre inside every triangle of `mesh`
/// (both orientations; a centre on an edge counts for both triangles, harmless for depth).
fn for_each_fragment(
    mesh: &Mesh,
    camera: &Camera,
    cull: Cull,
    mut f: impl FnMut(usize, usize, f64),
) {
    let (w, h) = (camera.width, camera.height);
    let projected: Vec<[f64; 3]> = mesh
        .positions()
        .iter()
        .map(|&p| camera.project(p))
        .collect();
    for (t, tri) in mesh.triangles().iter().enumerate() {
        let [a, b, c] = tri.map(|v| projected[v as usize]);
        // The screen's y points down: a triangle counter-clockwise seen from the viewer has a
        // negative area here.
        let area = edge(a, b, c);
        let skip = match cull {
            Cull::Nothing => false,
            Cull::Back => area > 0.0,
            Cull::Front => area < 0.0,
        };
        if skip || area.abs() < 1e-12 {
            continue;
        }
        let x_lo = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
        let y_lo = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
        let x_hi = (a[0].max(b[0]).max(c[0]).ceil().max(0.0) as usize).min(w);
        let y_hi = (a[1].max(b[1]).max(c[1]).ceil().max(0.0) as usize).min(h);
        for y in y_lo..y_hi {
            for x in x_lo..x_hi {
                let p = [x as f64 + 0.5, y as f64 + 0.5, 0.0];
                let (wa, wb, wc) = (
                    edge(b, c, p) / area,
                    edge(c, a, p) / area,
                    edge(a, b, p) / area,
                );
                if wa >= 0.0 && wb >= 0.0 && wc >= 0.0 {
                    f(y * w + x, t, wa * a[2] + wb * b[2] + wc * c[2]);
                }
            }
        }
    }
}

/// The deepest value of `depth` over pixel `i` and its 8 neighbours. An edge is hidden only
/// where a surface is in front of it over the whole neighbourhood: a face seen nearly edge-on,
/// thinner than a pixel, then neither hides its own edges nor breaks them into dashes.
fn deepest_around(depth: &[f64], width: usize, height: usize, i: usize) -> f64 {
    let (x, y) = (i % width, i / width);
    let mut deepest = f64::NEG_INFINITY;
    for row in y.saturating_sub(1)..=(y + 1).min(height - 1) {
        for column in x.saturating_sub(1)..=(x + 1).min(width - 1) {
            deepest = deepest.max(depth[row * width + column]);
        }
    }
    deepest
}

/// Twice the signed area of the screen triangle `a, b, p`.
fn edge(a: [f64; 3], b: [f64; 3], p: [f64; 3]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// Lambert factor of each triangle of `mesh` in `camera`'s frame, in [AMBIENT, 1].
fn shades(mesh: &Mesh, camera: &Camera) -> Vec<f64> {
    let light =
        (camera.frame[0] * LIGHT[0] + camera.frame[1] * LIGHT[1] + camera.frame[2] * LIGHT[2])
            .normalize();
    let p = mesh.positions();
    mesh.triangles()
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|v| DVec3::from_array(p[v as usize]));
            let n = (b - a).cross(c - a).normalize_or_zero();
            AMBIENT + (1.0 - AMBIENT) * n.dot(light).abs()
        })
        .collect()
}

/// Every edge of `mesh` once, sorted.
fn all_edges(mesh: &Mesh) -> Vec<[u32; 2]> {
    let mut edges: Vec<[u32; 2]> = mesh
        .triangles()
        .iter()
        .flat_map(|t| [[t[0], t[1]], [t[1], t[2]], [t[2], t[0]]])
        .map(|[a, b]| [a.min(b), a.max(b)])
        .collect();
    edges.sort_unstable();
    edges.dedup();
    edges
}

/// The edges of `mesh` where its surface bends, or that border one triangle only: a box's 12
/// edges, not the diagonals of its faces.
fn crease_edges(mesh: &Mesh) -> Vec<[u32; 2]> {
    let p = mesh.positions();
    let normal = |t: &[u32; 3]| {
        let [a, b, c] = t.map(|v| DVec3::from_array(p[v as usize]));
        (b - a).cross(c - a).normalize_or_zero()
    };
    let mut sides: Vec<([u32; 2], DVec3)> = mesh
        .triangles()
        .iter()
        .flat_map(|t| {
            let n = normal(t);
            [[t[0], t[1]], [t[1], t[2]], [t[2], t[0]]].map(|[a, b]| ([a.min(b), a.max(b)], n))
        })
        .collect();
    sides.sort_by_key(|x| x.0);
    let mut creases = Vec::new();
    for group in sides.chunk_by(|x, y| x.0 == y.0) {
        let flat = group.len() == 2 && group[0].1.dot(group[1].1) > 1.0 - 1e-9;
        if !flat {
            creases.push(group[0].0);
        }
    }
    creases
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testshapes::cuboid;

    fn front(size: u32) -> PreviewParams {
        PreviewParams {
            width: size,
            height: size,
            views: vec![View::Front],
            ..Default::default()
        }
    }

    fn is(c: [u8; 3], expected: [f64; 3], tolerance: f64) -> bool {
        c.iter()
            .zip(expected)
            .all(|(&a, b)| (a as f64 - b).abs() <= tolerance)
    }

    fn cube() -> Mesh {
        cuboid([-1.0; 3], [1.0; 3])
    }

    #[test]
    fn a_cube_from_the_front_covers_its_square() {
        // The cage, a cube of side 3, fits 200 pixels less 2 x 8 of margin: 184 / 3 pixels per
        // unit, so the model's front face (side 2) covers 122.7 pixels square.
        let cage = cuboid([-1.5; 3], [1.5; 3]);
        let image = render(&cube(), &[], &cage, &front(200)).unwrap();
        // Off the cage's diagonal wire, which runs through the centre.
        let centre = image.pixel(80, 110);
        let covered = (0..200)
            .flat_map(|y| (0..200).map(move |x| (x, y)))
            .filter(|&(x, y)| is(image.pixel(x, y), centre.map(f64::from), 1.0))
            .count() as f64;
        let expected = (2.0 * 184.0 / 3.0_f64).powi(2);
        // The cage's wireframe crosses the face along its diagonal: 2 x 123 pixels at most.
        assert!(
            (covered - expected).abs() < 0.03 * expected,
            "covered {covered} pixels, expected {expected}"
        );
    }

    #[test]
    fn the_model_is_grey_and_the_background_is_background() {
        let image = render(&cube(), &[], &cube(), &front(100)).unwrap();
        let c = image.pixel(40, 45);
        assert!(
            c[0] == c[1] && c[1] == c[2] && c[0] > 60,
            "model pixel {c:?} is not grey; cage fill is off"
        );
        let cage_free = PreviewParams {
            cage_alpha: 0.0,
            ..front(100)
        };
        let image = render(&cube(), &[], &cube(), &cage_free).unwrap();
        let c = image.pixel(40, 45);
        // Head-on face: Lambert with the light's component toward the viewer.
        let lit =
            MODEL_GREY * (AMBIENT + (1.0 - AMBIENT) * LIGHT[2] / DVec3::from_array(LIGHT).length());
        assert!(is(c, [lit; 3], 1.0), "model pixel {c:?}, expected {lit}");
        assert!(is(image.pixel(1, 1), BACKGROUND, 0.0));
        assert!(is(image.pixel(98, 50), BACKGROUND, 0.0));
    }

    #[test]
    fn a_solid_shows_its_colour_on_its_edges_and_tints_its_fill() {
        // A solid wider than the model: between the two, only the solid's fill.
        let solid = cuboid([-2.0, -1.0, -1.0], [2.0, 1.0, 1.0]);
        let image = render(&cube(), std::slice::from_ref(&solid), &solid, &front(200)).unwrap();
        let colour = palette(0).map(f64::from);
        // Scene width 4 in 184 pixels: x = 1.5 is at pixel 100 + 69.
        let tint = image.pixel(169, 80);
        assert!(
            tint[0] != tint[2] && !is(tint, BACKGROUND, 2.0),
            "no tint at {tint:?}"
        );
        // The solid's top edge y = 1, from x = 1 to 2: rows 54 or 55.
        let on_edge = (150..190)
            .filter(|&x| (53..57).any(|y| is(image.pixel(x, y), colour, 0.0)))
            .count();
        assert!(
            on_edge > 30,
            "the solid's colour along its edge in {on_edge} of 40 columns"
        );
    }

    #[test]
    fn the_wireframe_is_drawn_along_the_cage_edges() {
        let cage = cuboid([-1.5; 3], [1.5; 3]);
        let image = render(&cube(), &[], &cage, &front(200)).unwrap();
        // The cage's right edge x = 1.5 is at pixel 100 + 92 = 192.
        let rows = (20..180)
            .filter(|&y| (190..194).any(|x| is(image.pixel(x, y), CAGE_WIRE, 0.0)))
            .count();
        assert_eq!(rows, 160, "the right edge is drawn in {rows} of 160 rows");
        // Its front face's diagonal passes the centre, over the model.
        let near_centre = (95..105)
            .flat_map(|y| (95..105).map(move |x| (x, y)))
            .filter(|&(x, y)| is(image.pixel(x, y), CAGE_WIRE, 0.0))
            .count();
        assert!(near_centre > 0, "no wire near the centre");
        // A face's back edges are hidden behind the model... but not behind nothing: the
        // cube's edge straight behind its front edge coincides with it in this view.
    }

    #[test]
    fn culling_keeps_the_nearest_surface_of_a_closed_mesh_either_way_round() {
        let outward = cube();
        let inward = Mesh::new(
            outward.positions().to_vec(),
            outward
                .triangles()
                .iter()
                .map(|t| [t[0], t[2], t[1]])
                .collect(),
        )
        .unwrap();
        assert_eq!(Cull::for_closed(&outward), Cull::Back);
        assert_eq!(Cull::for_closed(&inward), Cull::Front);
        for view in [View::Front, View::Side, View::Top] {
            let camera = Camera::new(view, DVec3::ZERO, 10.0, 40, 40);
            let panel = Panel::new(40, 40);
            for mesh in [&outward, &inward] {
                let (depth, _) = panel.nearest(mesh, &camera, Cull::for_closed(mesh));
                let (all, _) = panel.nearest(mesh, &camera, Cull::Nothing);
                assert_eq!(depth, all, "{view:?}: culling changed the nearest surface");
                assert_eq!(depth[20 * 40 + 20], -1.0, "{view:?}: centre depth");
            }
        }
    }

    #[test]
    fn the_views_differ_and_share_the_image() {
        // A bar along x: wide from the front and the top, a square from the side.
        let bar = cuboid([-3.0, -0.5, -0.5], [3.0, 0.5, 0.5]);
        let image = render(&bar, &[], &bar, &PreviewParams::default()).unwrap();
        let covered = |x0: u32| {
            (x0..x0 + 400)
                .filter(|&x| !is(image.pixel(x, 225), BACKGROUND, 0.0))
                .count()
        };
        let (f, s, t) = (covered(0), covered(400), covered(800));
        assert!(f > 300 && t > 300, "front {f}, top {t} pixels wide");
        assert!(s < f / 4, "side {s} pixels wide, front {f}");
    }

    #[test]
    fn the_same_scene_gives_the_same_bytes() {
        let cage = cuboid([-1.5; 3], [1.5; 3]);
        let a = render(
            &cube(),
            std::slice::from_ref(&cage),
            &cage,
            &PreviewParams::default(),
        )
        .unwrap();
        let b = render(
            &cube(),
            std::slice::from_ref(&cage),
            &cage,
            &PreviewParams::default(),
        )
        .unwrap();
        assert_eq!(a.encode_png(), b.encode_png());
        let png = a.encode_png();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    }

    #[test]
    fn bad_parameters_and_paths_are_refused() {
        let cube = cube();
        for params in [
            PreviewParams {
                width: 0,
                ..Default::default()
            },
            PreviewParams {
                views: vec![],
                ..Default::default()
            },
            PreviewParams {
                cage_alpha: 1.5,
                ..Default::default()
            },
        ] {
            assert!(matches!(
                render(&cube, &[], &cube, &params),
                Err(PreviewError::BadParam { .. })
            ));
        }
        assert!(check_png_path(Path::new("a/b.PNG")).is_ok());
        for bad in ["b.jpg", "b", "png"] {
            assert!(
                matches!(
                    check_png_path(Path::new(bad)),
                    Err(PreviewError::NotPng { .. })
                ),
                "{bad} accepted"
            );
        }
    }
}
