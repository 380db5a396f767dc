//! Line plots for the examples: an RGB canvas with lines, markers and a 5x7 bitmap font, panels
//! with ticked axes and a legend, written as PNG through the library's `preview::Image` (fixed
//! settings: the same picture always gives the same bytes; written atomically).

use std::path::Path;

/// An RGB colour.
pub type Rgb = [u8; 3];

/// The background.
pub const WHITE: Rgb = [255, 255, 255];
/// Axes, ticks and text.
pub const BLACK: Rgb = [25, 25, 25];
/// Tick marks.
pub const GREY: Rgb = [150, 150, 150];
/// The grid lines behind the series.
pub const GRID: Rgb = [228, 228, 228];

/// An 8-bit RGB picture, rows top to bottom; coordinates outside it are clipped.
pub struct Canvas {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    pixels: Vec<Rgb>,
}

/// How a series marks its points.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    /// A filled square.
    Square,
    /// A filled disc.
    Disc,
    /// A filled triangle, point up.
    Triangle,
    /// A filled diamond.
    Diamond,
}

impl Canvas {
    /// A canvas of one colour.
    pub fn new(width: usize, height: usize, background: Rgb) -> Canvas {
        Canvas {
            width,
            height,
            pixels: vec![background; width * height],
        }
    }

    /// Sets one pixel; nothing outside the canvas.
    pub fn set(&mut self, x: i64, y: i64, colour: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            self.pixels[y as usize * self.width + x as usize] = colour;
        }
    }

    /// The pixel at (x, y); panics outside the canvas.
    pub fn get(&self, x: usize, y: usize) -> Rgb {
        self.pixels[y * self.width + x]
    }

    /// A filled rectangle, `w` by `h` from its top-left corner.
    pub fn fill(&mut self, x: i64, y: i64, w: i64, h: i64, colour: Rgb) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.set(xx, yy, colour);
            }
        }
    }

    /// A one-pixel rectangle outline.
    pub fn frame(&mut self, x: i64, y: i64, w: i64, h: i64, colour: Rgb) {
        self.fill(x, y, w, 1, colour);
        self.fill(x, y + h - 1, w, 1, colour);
        self.fill(x, y, 1, h, colour);
        self.fill(x + w - 1, y, 1, h, colour);
    }

    /// A line from (xa, ya) to (xb, yb), `width` pixels across (a square pen stepped along it).
    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), width: usize, colour: Rgb) {
        let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
        let lo = -((width as i64 - 1) / 2);
        let hi = width as i64 / 2;
        for i in 0..=steps {
            let t = i as f64 / steps as f64;
            let x = (a.0 + t * (b.0 - a.0)).round() as i64;
            let y = (a.1 + t * (b.1 - a.1)).round() as i64;
            for dy in lo..=hi {
                for dx in lo..=hi {
                    self.set(x + dx, y + dy, colour);
                }
            }
        }
    }

    /// A filled marker of radius `r` centred on (x, y), outlined in white so that markers over
    /// lines of another colour stay visible.
    pub fn marker(&mut self, x: f64, y: f64, r: i64, kind: Marker, colour: Rgb) {
        let (cx, cy) = (x.round() as i64, y.round() as i64);
        let inside = |dx: i64, dy: i64, r: i64| match kind {
            Marker::Square => dx.abs() <= r && dy.abs() <= r,
            Marker::Disc => dx * dx + dy * dy <= r * r + r,
            Marker::Diamond => dx.abs() + dy.abs() <= r + r / 3,
            // Point up: the half width grows from 0 at the top to r + 1 at the bottom.
            Marker::Triangle => dy >= -r && dy <= r && 2 * dx.abs() <= dy + r + 1,
        };
        for dy in -r - 2..=r + 2 {
            for dx in -r - 2..=r + 2 {
                if inside(dx, dy, r) {
                    self.set(cx + dx, cy + dy, colour);
                } else if inside(dx, dy, r + 1) {
                    self.set(cx + dx, cy + dy, WHITE);
                }
            }
        }
    }

    /// Text in the 5x7 font at `scale` pixels per font pixel, its top-left corner at (x, y).
    /// Lower-case letters are drawn as capitals; a character the font lacks is a blank.
    pub fn text(&mut self, x: i64, y: i64, text: &str, scale: i64, colour: Rgb) {
        for (i, ch) in text.chars().enumerate() {
            let rows = glyph(ch);
            let left = x + i as i64 * 6 * scale;
            for (r, bits) in rows.iter().enumerate() {
                for c in 0..5 {
                    if bits & (0b10000 >> c) != 0 {
                        self.fill(left + c * scale, y + r as i64 * scale, scale, scale, colour);
                    }
                }
            }
        }
    }

    /// Writes the PNG file atomically, through the library's image type (the preview's
    /// encoder and fixed settings).
    pub fn write_png(&self, path: &Path) -> Result<(), String> {
        let image = obbcage::preview::Image::from_pixels(
            self.width as u32,
            self.height as u32,
            self.pixels.clone(),
        )
        .ok_or("an empty canvas")?;
        image.write_png(path).map_err(|e| e.to_string())
    }
}

/// Width in pixels of `text` drawn at `scale` (the last character's spacing column excluded).
pub fn text_width(text: &str, scale: i64) -> i64 {
    (6 * text.chars().count() as i64 - 1).max(0) * scale
}

/// Height in pixels of a line of text at `scale`.
pub fn text_height(scale: i64) -> i64 {
    7 * scale
}

/// One polyline with markers and its legend label.
pub struct Series {
    /// Its legend label.
    pub label: String,
    /// The colour of its line and markers.
    pub colour: Rgb,
    /// How it marks its points.
    pub marker: Marker,
    /// Points in data units; drawn in this order.
    pub points: Vec<(f64, f64)>,
}

/// A panel's axes: ranges in data units and the tick values labelled on each.
pub struct Axes {
    /// The panel's title, above it.
    pub title: String,
    /// The label under the x axis.
    pub x_label: String,
    /// The label beside the y axis.
    pub y_label: String,
    /// The x range shown, data units.
    pub x_range: (f64, f64),
    /// The y range shown, data units.
    pub y_range: (f64, f64),
    /// The labelled x ticks.
    pub x_ticks: Vec<f64>,
    /// The labelled y ticks.
    pub y_ticks: Vec<f64>,
    /// Decimals of the y tick labels (the x labels are whole numbers).
    pub y_decimals: usize,
}

/// Ticks at a round step (1, 2 or 5 times a power of ten) covering `[lo, hi]` with about
/// `count` intervals; returns the ticks and the decimals their labels need.
pub fn nice_ticks(lo: f64, hi: f64, count: usize) -> (Vec<f64>, usize) {
    let raw = (hi - lo) / count.max(1) as f64;
    if !(raw.is_finite() && raw > 0.0) {
        return (vec![lo], 0);
    }
    let power = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * power)
        .find(|s| *s >= raw * 0.999)
        .unwrap_or(10.0 * power);
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    let first = (lo / step).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    ((first..=last).map(|k| k as f64 * step).collect(), decimals)
}

/// Font scale of panel text.
const SCALE: i64 = 2;
/// Space left of the plot area for the y tick labels.
const LEFT: i64 = 62;
/// Space under the plot area for the x tick labels and the x label.
const BOTTOM: i64 = 52;
/// Space above the plot area for the title and the y label.
const TOP: i64 = 50;
/// Space right of the plot area.
const RIGHT: i64 = 14;

/// Draws one panel in the rectangle `(x, y, w, h)` of the canvas: title, grid, ticks and their
/// labels, every series (lines 2 pixels wide, then the markers over all lines), and a legend in
/// the plot area's top-right corner.
pub fn panel(c: &mut Canvas, rect: (i64, i64, i64, i64), axes: &Axes, series: &[Series]) {
    let (x0, y0, w, h) = rect;
    let (px, py) = (x0 + LEFT, y0 + TOP);
    let (pw, ph) = (w - LEFT - RIGHT, h - TOP - BOTTOM);
    let to_px = |(x, y): (f64, f64)| {
        let (xa, xb) = axes.x_range;
        let (ya, yb) = axes.y_range;
        (
            px as f64 + (x - xa) / (xb - xa) * (pw - 1) as f64,
            (py + ph - 1) as f64 - (y - ya) / (yb - ya) * (ph - 1) as f64,
        )
    };
    let th = text_height(SCALE);
    c.text(
        x0 + (w - text_width(&axes.title, SCALE + 1)) / 2,
        y0 + 4,
        &axes.title,
        SCALE + 1,
        BLACK,
    );
    c.text(px, py - th - 8, &axes.y_label, SCALE, BLACK);
    c.text(
        px + (pw - text_width(&axes.x_label, SCALE)) / 2,
        py + ph + th + 18,
        &axes.x_label,
        SCALE,
        BLACK,
    );
    for &t in &axes.x_ticks {
        let (x, _) = to_px((t, axes.y_range.0));
        let x = x.round() as i64;
        c.fill(x, py, 1, ph, GRID);
        c.fill(x, py + ph, 1, 6, GREY);
        let label = format!("{t:.0}");
        c.text(
            x - text_width(&label, SCALE) / 2,
            py + ph + 9,
            &label,
            SCALE,
            BLACK,
        );
    }
    for &t in &axes.y_ticks {
        let (_, y) = to_px((axes.x_range.0, t));
        let y = y.round() as i64;
        c.fill(px, y, pw, 1, GRID);
        c.fill(px - 6, y, 6, 1, GREY);
        let label = format!("{t:.*}", axes.y_decimals);
        c.text(
            px - 9 - text_width(&label, SCALE),
            y - th / 2,
            &label,
            SCALE,
            BLACK,
        );
    }
    c.frame(px, py, pw, ph, GREY);
    for s in series {
        for pair in s.points.windows(2) {
            c.line(to_px(pair[0]), to_px(pair[1]), 2, s.colour);
        }
    }
    for s in series {
        for &p in &s.points {
            let (x, y) = to_px(p);
            c.marker(x, y, 4, s.marker, s.colour);
        }
    }
    // The legend: a white box with a marker on a short line and the label for each series.
    let row = th + 8;
    let label_w = series
        .iter()
        .map(|s| text_width(&s.label, SCALE))
        .max()
        .unwrap_or(0);
    let (lw, lh) = (label_w + 50, row * series.len() as i64 + 8);
    let (lx, ly) = (px + pw - lw - 8, py + 8);
    c.fill(lx, ly, lw, lh, WHITE);
    c.frame(lx, ly, lw, lh, GREY);
    for (i, s) in series.iter().enumerate() {
        let cy = (ly + 4 + i as i64 * row + row / 2) as f64;
        c.line((lx as f64 + 8.0, cy), (lx as f64 + 34.0, cy), 2, s.colour);
        c.marker(lx as f64 + 21.0, cy, 4, s.marker, s.colour);
        c.text(lx + 42, cy as i64 - th / 2, &s.label, SCALE, BLACK);
    }
}

/// The 5x7 glyph of `ch`: seven rows, top first, the five low bits of each left to right.
fn glyph(ch: char) -> [u8; 7] {
    match ch.to_ascii_uppercase() {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C],
        ',' => [0x00, 0x00, 0x00, 0x00, 0x0C, 0x04, 0x08],
        ':' => [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00],
        '-' => [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00],
        '+' => [0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00],
        '<' => [0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02],
        '>' => [0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08],
        '=' => [0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00],
        '/' => [0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        _ => [0; 7],
    }
}
