//! PNG previews (tiny-skia): the finished lamp as it will look lit.
//!
//! [`render_lamp`] draws what the operator approves before the laser fires: a dark room, the
//! acrylic plate cut to its outline (a faint sheen and a glowing cut edge — the edges of an
//! edge-lit plate catch the light), the engraved lines glowing from the LEDs in the base (brighter
//! near the base, fading upward as the light is scattered out), the base the tab stands in, with
//! the light leaking from its slot, and a faint outline of the raw plate for reference.
//!
//! The glow is additive light: each line is drawn as a few strokes of falling width and rising
//! intensity with the `Plus` blend, so crossings and dense regions shine brighter, as on the real
//! plate. Colours are linear RGB in [0, 1] before blending.

use crate::error::{Error, Result};
use crate::output::write_atomic;
use crate::pattern::Pattern;
use glam::DVec2;
use rayon::prelude::*;
use std::io::Write;
use std::path::Path;
use tiny_skia::{
    BlendMode, Color, FillRule, GradientStop, LineCap, LineJoin, LinearGradient, Paint, PathBuilder, Pixmap, Point,
    RadialGradient, Rect, Shader, SpreadMode, Stroke, Transform,
};

/// How the preview looks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LampOptions {
    /// Pixels per plate mm (4: a 150 × 200 plate is 600 × 800 px plus the base).
    pub px_per_mm: f64,
    /// Light colour of the LEDs, RGB in [0, 1] (an ice blue by default).
    pub light: [f32; 3],
    /// Distance over which the glow falls to 1/e of its brightness at the base (mm).
    pub falloff_mm: f64,
    /// Brightness far from the base never falls below this fraction.
    pub min_brightness: f32,
    /// Whether the pattern was mirrored for back-face engraving (the preview shows the front).
    pub mirrored: bool,
}

impl Default for LampOptions {
    fn default() -> Self {
        Self { px_per_mm: 4.0, light: [0.45, 0.78, 1.0], falloff_mm: 160.0, min_brightness: 0.35, mirrored: false }
    }
}

/// Height of the drawn LED base (mm) and how far it reaches past the tab on each side.
const BASE_HEIGHT_MM: f64 = 26.0;
const BASE_OVERHANG_MM: f64 = 22.0;
/// Space around the plate in the picture (mm).
const BORDER_MM: f64 = 6.0;

/// Renders the lamp preview of `pattern` on a plate of `plate_mm`; `tab` is the base tab
/// `[xmin, ymin, xmax, ymax]` in plate mm (without one, the base goes under the lowest point).
pub fn render_lamp(
    pattern: &Pattern,
    plate_mm: [f64; 2],
    tab: Option<[f64; 4]>,
    options: &LampOptions,
) -> Result<Pixmap> {
    let k = options.px_per_mm;
    let [pw, ph] = plate_mm;
    if !(k > 0.0 && pw > 0.0 && ph > 0.0) {
        return Err(Error::input("preview: plate size and resolution must be > 0"));
    }
    let bounds = pattern.bounds().unwrap_or([0.0, 0.0, pw, ph]);
    // Where the base stands: under the tab, or under the lowest point of the pattern.
    let (slot_x0, slot_x1, slot_y) = match tab {
        Some(t) => (t[0], t[2], t[1]),
        None => {
            let cx = (bounds[0] + bounds[2]) / 2.0;
            (cx - 30.0, cx + 30.0, bounds[3])
        }
    };
    let width_mm = pw + 2.0 * BORDER_MM;
    let height_mm = ph.max(slot_y + BASE_HEIGHT_MM) + 2.0 * BORDER_MM;
    let (w, h) = ((width_mm * k).round() as u32, (height_mm * k).round() as u32);
    if w as u64 * h as u64 > 64_000_000 {
        return Err(Error::input(format!("preview: {w} x {h} pixels is too large; lower the resolution")));
    }
    let mut pixmap = Pixmap::new(w.max(1), h.max(1)).ok_or_else(|| Error::other("preview: cannot allocate"))?;
    // Plate mm → pixels (un-mirrored: the preview shows the lamp from the front).
    let mirrored = options.mirrored;
    let to_px = move |p: DVec2| {
        let x = if mirrored { pw - p.x } else { p.x };
        Point::from_xy(((x + BORDER_MM) * k) as f32, ((p.y + BORDER_MM) * k) as f32)
    };
    let (sx0, sx1) = if mirrored { (pw - slot_x1, pw - slot_x0) } else { (slot_x0, slot_x1) };
    let slot_px = (
        to_px(DVec2::new(slot_x0.min(slot_x1), slot_y)).y,
        ((sx0 + BORDER_MM) * k) as f32,
        ((sx1 + BORDER_MM) * k) as f32,
    );

    draw_room(&mut pixmap, slot_px, options);
    // The raw plate, faintly, for where the part sits on the stock.
    if let Some(path) = rect_path(to_px(DVec2::ZERO), to_px(DVec2::new(pw, ph))) {
        let mut paint = solid(0.5, 0.55, 0.6, 0.10);
        paint.anti_alias = true;
        let mut stroke = Stroke { width: 1.0, ..Stroke::default() };
        stroke.dash = tiny_skia::StrokeDash::new(vec![6.0, 6.0], 0.0);
        pixmap.stroke_path(&path, &paint, &stroke, Transform::identity(), None);
    }
    // The cut part: a faint acrylic sheen, then its glowing edge.
    for cut in &pattern.cut {
        let Some(path) = polyline_path(cut.points.iter().map(|&p| to_px(p)), cut.closed) else { continue };
        if cut.closed {
            let shader = LinearGradient::new(
                Point::from_xy(0.0, slot_px.0),
                Point::from_xy(0.0, slot_px.0 - (ph * k) as f32),
                vec![
                    GradientStop::new(0.0, rgba(options.light, 0.10)),
                    GradientStop::new(1.0, rgba(options.light, 0.03)),
                ],
                SpreadMode::Pad,
                Transform::identity(),
            );
            if let Some(shader) = shader {
                let paint = Paint { shader, blend_mode: BlendMode::Plus, anti_alias: true, ..Paint::default() };
                pixmap.fill_path(&path, &paint, FillRule::Winding, Transform::identity(), None);
            }
        }
        glow_stroke(&mut pixmap, &path, options.light, 0.55, k, &[(2.0, 0.05), (0.8, 0.12), (0.25, 0.5)]);
    }
    // The engraving: the brightness follows each segment's distance from the base, in
    // [`BRIGHTNESS_LEVELS`] steps, one path per step (a few dozen strokes instead of three per
    // segment: the preview of a 3,000-segment lamp renders in a few milliseconds). The wide glow
    // layers stroke each run of segments on one level as one sub-path, joined, with caps only at
    // its ends: a round cap per segment was most of the stroking on a plate of long slices
    // (0.3-0.5 s of the page's re-render). The hairline core keeps a sub-path per segment, as
    // its look was tuned: a hairline is drawn segment by segment, and the overlaps at the
    // vertices whiten it.
    let mut joined: Vec<PathBuilder> = (0..BRIGHTNESS_LEVELS).map(|_| PathBuilder::new()).collect();
    let mut split: Vec<PathBuilder> = (0..BRIGHTNESS_LEVELS).map(|_| PathBuilder::new()).collect();
    for line in &pattern.engrave {
        let n = line.points.len();
        let count = if line.closed && n >= 3 { n } else { n.saturating_sub(1) };
        let mut run_level = None;
        for i in 0..count {
            let (a, b) = (line.points[i], line.points[(i + 1) % n]);
            let distance = (slot_y - (a.y + b.y) / 2.0).max(0.0);
            let fade = (-distance / options.falloff_mm).exp();
            let level = ((fade * (BRIGHTNESS_LEVELS - 1) as f64).round() as usize).min(BRIGHTNESS_LEVELS - 1);
            let (pa, pb) = (to_px(a), to_px(b));
            if run_level != Some(level) {
                joined[level].move_to(pa.x, pa.y);
                run_level = Some(level);
            }
            joined[level].line_to(pb.x, pb.y);
            split[level].move_to(pa.x, pa.y);
            split[level].line_to(pb.x, pb.y);
        }
    }
    for (level, (wide, core)) in joined.into_iter().zip(split).enumerate() {
        let fade = level as f32 / (BRIGHTNESS_LEVELS - 1) as f32;
        let brightness = options.min_brightness + (1.0 - options.min_brightness) * fade;
        if let Some(path) = wide.finish() {
            glow_stroke(&mut pixmap, &path, options.light, brightness, k, &[(1.6, 0.035), (0.7, 0.09)]);
        }
        if let Some(path) = core.finish() {
            glow_stroke(&mut pixmap, &path, options.light, brightness, k, &[(0.22, 0.75)]);
        }
    }
    draw_base(&mut pixmap, slot_px, options);
    Ok(pixmap)
}

/// Writes the lamp preview PNG atomically (see [`render_lamp`]).
pub fn save_lamp_png(
    path: &Path,
    pattern: &Pattern,
    plate_mm: [f64; 2],
    tab: Option<[f64; 4]>,
    options: &LampOptions,
) -> Result<()> {
    let pixmap = render_lamp(pattern, plate_mm, tab, options)?;
    let bytes = encode_png(&pixmap).map_err(|e| Error::other(format!("preview: PNG encoding failed: {e}")))?;
    write_atomic(path, |w| w.write_all(&bytes))
}

/// One picture of the views sheet: a pattern and the lines of its label.
#[derive(Debug, Clone, Copy)]
pub struct SheetCell<'a> {
    /// The pattern as it would be engraved from this view.
    pub pattern: &'a Pattern,
    /// Its base tab on the plate (mm), as [`render_lamp`] takes it.
    pub tab: Option<[f64; 4]>,
    /// Label lines under the picture (ASCII; the first is the `--view` value).
    pub label: [&'a str; 2],
    /// The automatic choice: drawn with a bright frame.
    pub chosen: bool,
}

/// Pixels per plate mm of each small lamp of the views sheet.
const SHEET_PX_PER_MM: f64 = 1.3;
/// Text scale of the sheet's labels (pixels per font pixel).
const SHEET_TEXT_SCALE: u32 = 1;

/// Renders the views sheet: the small lit-lamp previews of `cells` (ranked by the caller) in a
/// grid of up to four columns, each labelled with its `--view` value and score, the automatic
/// choice framed, on a plate of `plate_mm`.
pub fn render_views_sheet(cells: &[SheetCell<'_>], plate_mm: [f64; 2]) -> Result<Pixmap> {
    if cells.is_empty() {
        return Err(Error::input("views: no views to draw"));
    }
    let options = LampOptions { px_per_mm: SHEET_PX_PER_MM, ..LampOptions::default() };
    // The small lamps are independent pictures: drawn on all cores.
    let lamps: Vec<Pixmap> =
        cells.par_iter().map(|c| render_lamp(c.pattern, plate_mm, c.tab, &options)).collect::<Result<_>>()?;
    let cell_w = lamps.iter().map(Pixmap::width).max().unwrap_or(1);
    let cell_h = lamps.iter().map(Pixmap::height).max().unwrap_or(1);
    let line_h = 8 * SHEET_TEXT_SCALE + 6;
    let (pad, label_h) = (10u32, 2 * line_h + 6);
    let columns = cells.len().min(4) as u32;
    let rows = (cells.len() as u32).div_ceil(columns);
    let (w, h) = (columns * (cell_w + pad) + pad, rows * (cell_h + label_h + pad) + pad);
    let mut sheet = Pixmap::new(w, h).ok_or_else(|| Error::other("views: cannot allocate the sheet"))?;
    sheet.fill(Color::from_rgba8(10, 12, 16, 255));
    for (i, (cell, lamp)) in cells.iter().zip(&lamps).enumerate() {
        let (col, row) = (i as u32 % columns, i as u32 / columns);
        let (x, y) = (pad + col * (cell_w + pad), pad + row * (cell_h + label_h + pad));
        sheet.draw_pixmap(
            x as i32,
            y as i32,
            lamp.as_ref(),
            &tiny_skia::PixmapPaint::default(),
            Transform::identity(),
            None,
        );
        if cell.chosen {
            let frame =
                Rect::from_xywh(x as f32 - 3.0, y as f32 - 3.0, cell_w as f32 + 6.0, (cell_h + label_h) as f32 + 3.0);
            if let Some(r) = frame {
                let path = PathBuilder::from_rect(r);
                let stroke = Stroke { width: 3.0, ..Stroke::default() };
                sheet.stroke_path(&path, &solid(0.55, 0.85, 1.0, 1.0), &stroke, Transform::identity(), None);
            }
        }
        let colour = if cell.chosen { [170, 225, 255] } else { [200, 200, 205] };
        for (k, text) in cell.label.iter().enumerate() {
            draw_text(&mut sheet, x + 4, y + cell_h + 4 + k as u32 * line_h, text, colour);
        }
    }
    Ok(sheet)
}

/// Writes the views sheet PNG atomically (see [`render_views_sheet`]).
pub fn save_views_png(path: &Path, cells: &[SheetCell<'_>], plate_mm: [f64; 2]) -> Result<()> {
    let pixmap = render_views_sheet(cells, plate_mm)?;
    let bytes = encode_png(&pixmap).map_err(|e| Error::other(format!("views: PNG encoding failed: {e}")))?;
    write_atomic(path, |w| w.write_all(&bytes))
}

/// Draws ASCII `text` with the 8×8 bitmap font at pixel `(x, y)` (top-left), scaled by
/// [`SHEET_TEXT_SCALE`]; characters outside ASCII are drawn as `?`, text past the edge is cut.
fn draw_text(pixmap: &mut Pixmap, x: u32, y: u32, text: &str, rgb: [u8; 3]) {
    let (w, h) = (pixmap.width(), pixmap.height());
    let k = SHEET_TEXT_SCALE;
    let colour = tiny_skia::PremultipliedColorU8::from_rgba(rgb[0], rgb[1], rgb[2], 255).expect("opaque");
    let pixels = pixmap.pixels_mut();
    for (i, ch) in text.chars().enumerate() {
        let code = if ch.is_ascii() { ch as usize } else { b'?' as usize };
        let glyph = font8x8::legacy::BASIC_LEGACY[code];
        for (gy, bits) in glyph.iter().enumerate() {
            for gx in 0..8u32 {
                if bits & (1 << gx) == 0 {
                    continue;
                }
                for dy in 0..k {
                    for dx in 0..k {
                        let px = x + (i as u32 * 8 + gx) * k + dx;
                        let py = y + gy as u32 * k + dy;
                        if px < w && py < h {
                            pixels[(py * w + px) as usize] = colour;
                        }
                    }
                }
            }
        }
    }
}

/// Steps of the engraving's brightness in the preview.
const BRIGHTNESS_LEVELS: usize = 48;

/// `pixmap` as an RGBA PNG with fast compression (tiny-skia's own encoder uses the default
/// level, which takes longer than rendering the picture).
fn encode_png(pixmap: &Pixmap) -> std::result::Result<Vec<u8>, png::EncodingError> {
    let rgba: Vec<u8> = pixmap
        .pixels()
        .iter()
        .flat_map(|p| {
            let c = p.demultiply();
            [c.red(), c.green(), c.blue(), c.alpha()]
        })
        .collect();
    let mut bytes = Vec::new();
    let mut enc = png::Encoder::new(&mut bytes, pixmap.width(), pixmap.height());
    enc.set_color(png::ColorType::Rgba);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    enc.write_header()?.write_image_data(&rgba)?;
    Ok(bytes)
}

/// The dark room: a near-black background with a soft glow on the wall above the base.
fn draw_room(pixmap: &mut Pixmap, (slot_y, x0, x1): (f32, f32, f32), options: &LampOptions) {
    let (w, h) = (pixmap.width() as f32, pixmap.height() as f32);
    if let Some(shader) = LinearGradient::new(
        Point::from_xy(0.0, 0.0),
        Point::from_xy(0.0, h),
        vec![
            GradientStop::new(0.0, Color::from_rgba(0.015, 0.018, 0.028, 1.0).unwrap()),
            GradientStop::new(1.0, Color::from_rgba(0.035, 0.035, 0.045, 1.0).unwrap()),
        ],
        SpreadMode::Pad,
        Transform::identity(),
    ) {
        let paint = Paint { shader, ..Paint::default() };
        if let Some(r) = Rect::from_xywh(0.0, 0.0, w, h) {
            pixmap.fill_rect(r, &paint, Transform::identity(), None);
        }
    }
    let cx = (x0 + x1) / 2.0;
    let radius = (x1 - x0).max(40.0) * 2.2;
    if let Some(shader) = RadialGradient::new(
        Point::from_xy(cx, slot_y),
        0.0,
        Point::from_xy(cx, slot_y),
        radius,
        vec![GradientStop::new(0.0, rgba(options.light, 0.10)), GradientStop::new(1.0, rgba(options.light, 0.0))],
        SpreadMode::Pad,
        Transform::identity(),
    ) {
        let paint = Paint { shader, blend_mode: BlendMode::Plus, ..Paint::default() };
        if let Some(r) = Rect::from_xywh(0.0, 0.0, w, h) {
            pixmap.fill_rect(r, &paint, Transform::identity(), None);
        }
    }
}

/// The LED base: a dark box with a lit slot and a soft reflection on the table.
fn draw_base(pixmap: &mut Pixmap, (slot_y, x0, x1): (f32, f32, f32), options: &LampOptions) {
    let k = options.px_per_mm as f32;
    let (bx0, bx1) = (x0 - BASE_OVERHANG_MM as f32 * k, x1 + BASE_OVERHANG_MM as f32 * k);
    let (by0, by1) = (slot_y, slot_y + BASE_HEIGHT_MM as f32 * k);
    // Light on the table around the base.
    if let Some(shader) = RadialGradient::new(
        Point::from_xy((bx0 + bx1) / 2.0, by1),
        0.0,
        Point::from_xy((bx0 + bx1) / 2.0, by1),
        (bx1 - bx0) * 0.9,
        vec![GradientStop::new(0.0, rgba(options.light, 0.08)), GradientStop::new(1.0, rgba(options.light, 0.0))],
        SpreadMode::Pad,
        Transform::identity(),
    ) {
        let paint = Paint { shader, blend_mode: BlendMode::Plus, ..Paint::default() };
        if let Some(r) = Rect::from_xywh(bx0 - (bx1 - bx0), by1 - 4.0 * k, 3.0 * (bx1 - bx0), 12.0 * k) {
            pixmap.fill_rect(r, &paint, Transform::identity(), None);
        }
    }
    // The box: dark satin with a lighter top edge.
    if let Some(shader) = LinearGradient::new(
        Point::from_xy(0.0, by0),
        Point::from_xy(0.0, by1),
        vec![
            GradientStop::new(0.0, Color::from_rgba(0.20, 0.20, 0.22, 1.0).unwrap()),
            GradientStop::new(0.08, Color::from_rgba(0.10, 0.10, 0.11, 1.0).unwrap()),
            GradientStop::new(1.0, Color::from_rgba(0.04, 0.04, 0.045, 1.0).unwrap()),
        ],
        SpreadMode::Pad,
        Transform::identity(),
    ) {
        let paint = Paint { shader, anti_alias: true, ..Paint::default() };
        let mut pb = PathBuilder::new();
        let r = 2.5 * k;
        pb.move_to(bx0 + r, by0);
        pb.line_to(bx1 - r, by0);
        pb.quad_to(bx1, by0, bx1, by0 + r);
        pb.line_to(bx1, by1);
        pb.line_to(bx0, by1);
        pb.line_to(bx0, by0 + r);
        pb.quad_to(bx0, by0, bx0 + r, by0);
        pb.close();
        if let Some(path) = pb.finish() {
            pixmap.fill_path(&path, &paint, FillRule::Winding, Transform::identity(), None);
        }
    }
    // The slot glows where the plate goes in.
    if let Some(r) = Rect::from_xywh(x0, by0 - 0.4 * k, x1 - x0, 0.9 * k) {
        let paint = Paint {
            shader: Shader::SolidColor(rgba(options.light, 0.85)),
            blend_mode: BlendMode::Plus,
            ..Paint::default()
        };
        pixmap.fill_rect(r, &paint, Transform::identity(), None);
    }
    // A thin line of light along the front edge of the base.
    if let Some(r) = Rect::from_xywh(bx0 + 3.0 * k, by1 - 5.0 * k, bx1 - bx0 - 6.0 * k, 0.5 * k) {
        let paint = Paint {
            shader: Shader::SolidColor(rgba(options.light, 0.35)),
            blend_mode: BlendMode::Plus,
            ..Paint::default()
        };
        pixmap.fill_rect(r, &paint, Transform::identity(), None);
    }
}

/// Strokes `path` as light: for each `(width mm, intensity)` a stroke of the light colour scaled
/// by `brightness × intensity`, added to what is there.
/// Strokes narrower than this (pixels) get butt caps and bevel joins (see [`glow_stroke`]).
const ROUND_CAP_MIN_PX: f32 = 2.5;

fn glow_stroke(
    pixmap: &mut Pixmap,
    path: &tiny_skia::Path,
    light: [f32; 3],
    brightness: f32,
    k: f64,
    layers: &[(f64, f32)],
) {
    for &(width_mm, intensity) in layers {
        let a = (brightness * intensity).clamp(0.0, 1.0);
        // The core of a bright line turns white, as an over-exposed photo of a lamp does.
        let whiten = if width_mm < 0.3 { 0.55 * brightness } else { 0.0 };
        let c = light.map(|v| v + (1.0 - v) * whiten);
        let paint = Paint {
            shader: Shader::SolidColor(rgba(c, a)),
            blend_mode: BlendMode::Plus,
            anti_alias: true,
            ..Paint::default()
        };
        let width = ((width_mm * k) as f32).max(0.8);
        // Round ends matter only on a wide stroke: between a hairline (1 px, drawn without a
        // fill and kept as it was) and ROUND_CAP_MIN_PX a round cap reaches past the end by about
        // a pixel, at the faint outer glow (the views sheet's 1.6 mm layer at 1.3 px/mm), and its
        // curves cost most of the fill. The 4 px/mm preview has no stroke in that range.
        let round = width <= 1.0 || width >= ROUND_CAP_MIN_PX;
        let stroke = Stroke {
            width,
            line_cap: if round { LineCap::Round } else { LineCap::Butt },
            line_join: if round { LineJoin::Round } else { LineJoin::Bevel },
            ..Stroke::default()
        };
        pixmap.stroke_path(path, &paint, &stroke, Transform::identity(), None);
    }
}

fn rgba(c: [f32; 3], a: f32) -> Color {
    Color::from_rgba(c[0].clamp(0.0, 1.0), c[1].clamp(0.0, 1.0), c[2].clamp(0.0, 1.0), a.clamp(0.0, 1.0))
        .unwrap_or(Color::BLACK)
}

fn solid(r: f32, g: f32, b: f32, a: f32) -> Paint<'static> {
    Paint { shader: Shader::SolidColor(rgba([r, g, b], a)), ..Paint::default() }
}

fn polyline_path(points: impl Iterator<Item = Point>, closed: bool) -> Option<tiny_skia::Path> {
    let mut pb = PathBuilder::new();
    for (i, p) in points.enumerate() {
        if i == 0 {
            pb.move_to(p.x, p.y);
        } else {
            pb.line_to(p.x, p.y);
        }
    }
    if closed {
        pb.close();
    }
    pb.finish()
}

fn rect_path(a: Point, b: Point) -> Option<tiny_skia::Path> {
    Rect::from_ltrb(a.x.min(b.x), a.y.min(b.y), a.x.max(b.x), a.y.max(b.y)).map(PathBuilder::from_rect)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pattern::Polyline;

    fn brightness(p: &Pixmap, x: u32, y: u32) -> u32 {
        let c = p.pixel(x, y).unwrap();
        c.red() as u32 + c.green() as u32 + c.blue() as u32
    }

    /// Two equal horizontal lines, one near the base and one far up: both glow over a dark
    /// background, the lower one brighter.
    #[test]
    fn lines_glow_brighter_near_the_base_over_a_dark_room() {
        let pattern = Pattern {
            engrave: vec![
                Polyline::open(vec![DVec2::new(40.0, 170.0), DVec2::new(110.0, 170.0)]),
                Polyline::open(vec![DVec2::new(40.0, 20.0), DVec2::new(110.0, 20.0)]),
            ],
            cut: vec![Polyline::closed(vec![
                DVec2::new(10.0, 10.0),
                DVec2::new(140.0, 10.0),
                DVec2::new(140.0, 180.0),
                DVec2::new(10.0, 180.0),
            ])],
        };
        let options = LampOptions::default();
        let p = render_lamp(&pattern, [150.0, 200.0], Some([45.0, 180.0, 105.0, 188.0]), &options).unwrap();
        let k = options.px_per_mm;
        let at = |x: f64, y: f64| brightness(&p, ((x + BORDER_MM) * k) as u32, ((y + BORDER_MM) * k) as u32);
        let (low, high, dark) = (at(75.0, 170.0), at(75.0, 20.0), at(75.0, 95.0));
        assert!(low > high && high > dark + 100, "low {low}, high {high}, background {dark}");
        assert!(dark < 150, "the room is dark: {dark}");
        // Outside the plate, far from the base, it is darker still.
        assert!(brightness(&p, 2, 2) < 40);
    }
}
