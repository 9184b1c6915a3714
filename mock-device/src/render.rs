//! `--png FILE`: the burned plate as a grayscale picture. Each burned move deposits its energy
//! per millimetre of path on the pixels it crosses; a simple material model turns the total per
//! pixel into darkness: nothing below the mark threshold, a logarithmic grey ramp up to the
//! cut-through threshold (per mm of thickness), black at and above it.
//!
//! The material model here ([`Material`], [`energy_per_mm`], [`cut_through_j_per_mm`],
//! [`cuts_through`]) is the picture's copy of the calibration's cut-through model
//! (`edgelit::calibrate::cut_model`, which owns it): edgelit depends on this crate, so this crate
//! cannot use edgelit's, and a test in edgelit pins the two to the same numbers. Change both
//! together.

use crate::records::BurnRecord;
use std::fs::File;
use std::io::{self, BufWriter};
use std::path::Path;

/// Laser and material parameters of the render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Optical power at full S (`$30`), watts.
    pub laser_watts: f64,
    /// S value of full power (`$30`).
    pub s_max: f64,
    /// Plate thickness, mm.
    pub thickness_mm: f64,
    /// Energy per mm of path that starts to leave a visible mark, J/mm.
    pub mark_j_per_mm: f64,
    /// Energy per mm of path, per mm of thickness, that cuts through, J/mm per mm.
    pub cut_j_per_mm_per_mm: f64,
    /// Resolution, pixels per mm.
    pub px_per_mm: f64,
}

impl Default for Material {
    /// 40 W CO2 on 3 mm cast acrylic: a faint mark from 0.02 J/mm, through-cut at 1.2 J/mm per mm.
    fn default() -> Self {
        Material {
            laser_watts: 40.0,
            s_max: 1000.0,
            thickness_mm: 3.0,
            mark_j_per_mm: 0.02,
            cut_j_per_mm_per_mm: 1.2,
            px_per_mm: 4.0,
        }
    }
}

/// Energy per mm of path of one move, J/mm. M4 scales power with speed, so its energy per mm
/// is power / programmed speed; M3 holds power, so it is power * time / length.
pub fn energy_per_mm(b: &BurnRecord, m: &Material) -> f64 {
    let power = m.laser_watts * (b.s / m.s_max.max(1e-9)).clamp(0.0, 1.0);
    let length = b.length();
    if length <= 0.0 {
        return 0.0;
    }
    if b.mode == "M4" {
        power / (b.feed / 60.0).max(1e-9)
    } else {
        power * (b.t1 - b.t0).max(0.0) / length
    }
}

/// The energy per mm of path that cuts through the plate, J/mm: `cut_j_per_mm_per_mm ×
/// thickness_mm` (never below the mark threshold).
///
/// Physical basis: a through-cut removes the kerf's cross-section (kerf width × thickness) along
/// the whole path, and vaporising or depolymerising a volume of material takes a fixed energy
/// per mm³ (for PMMA about 2-3 J/mm³ absorbed, more delivered once reflection, conduction and the
/// plume are paid for). At a given kerf the energy needed per mm of path therefore grows in
/// proportion to the thickness; `cut_j_per_mm_per_mm` is that constant of proportion (the
/// default 1.2 J/mm per mm is 6 J per mm³ of a 0.2 mm kerf). Energy delivered more slowly than it
/// conducts away is not modelled: a low-power slow pass counts as fully as a fast hot one.
pub fn cut_through_j_per_mm(m: &Material) -> f64 {
    (m.cut_j_per_mm_per_mm * m.thickness_mm).max(m.mark_j_per_mm.max(1e-12) * 1.0001)
}

/// Whether a path burned with `e` J/mm (summed over its passes) goes through the plate: `e` at or
/// above [`cut_through_j_per_mm`]. The same threshold at which [`darkness`] reaches 1.
pub fn cuts_through(e: f64, m: &Material) -> bool {
    e >= cut_through_j_per_mm(m)
}

/// Darkness 0 (untouched) ..= 1 (cut through) for an energy per mm.
pub fn darkness(e: f64, m: &Material) -> f64 {
    let mark = m.mark_j_per_mm.max(1e-12);
    let cut = cut_through_j_per_mm(m);
    if e < mark {
        0.0
    } else if e >= cut {
        1.0
    } else {
        0.25 + 0.6 * ((e / mark).ln() / (cut / mark).ln())
    }
}

/// Renders `burns` over the plate `[0, size_mm.0] x [0, size_mm.1]` (grown to include every
/// move), Y up, and returns (width, height, gray pixels, 255 = untouched).
pub fn rasterize(burns: &[BurnRecord], size_mm: (f64, f64), m: &Material) -> (u32, u32, Vec<u8>) {
    let (mut x0, mut y0, mut x1, mut y1) = (0.0f64, 0.0f64, size_mm.0.max(1.0), size_mm.1.max(1.0));
    for b in burns {
        for p in [b.from, b.to] {
            x0 = x0.min(p[0]);
            y0 = y0.min(p[1]);
            x1 = x1.max(p[0]);
            y1 = y1.max(p[1]);
        }
    }
    let ppm = m.px_per_mm.clamp(0.1, 50.0);
    // Keep the picture under 25 megapixels whatever the coordinates.
    let scale = ppm.min((25e6 / ((x1 - x0) * (y1 - y0)).max(1.0)).sqrt());
    let w = ((x1 - x0) * scale).ceil().max(1.0) as usize;
    let h = ((y1 - y0) * scale).ceil().max(1.0) as usize;
    let mut energy = vec![0.0f64; w * h];
    for b in burns {
        let e = energy_per_mm(b, m);
        let (ax, ay) = ((b.from[0] - x0) * scale, (y1 - b.from[1]) * scale);
        let (bx, by) = ((b.to[0] - x0) * scale, (y1 - b.to[1]) * scale);
        let steps = (bx - ax).abs().max((by - ay).abs()).ceil().max(1.0) as usize;
        let mut last = usize::MAX;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let px = (ax + (bx - ax) * t).floor().clamp(0.0, (w - 1) as f64) as usize;
            let py = (ay + (by - ay) * t).floor().clamp(0.0, (h - 1) as f64) as usize;
            let i = py * w + px;
            if i != last {
                energy[i] += e;
                last = i;
            }
        }
    }
    let pixels = energy.iter().map(|&e| (255.0 * (1.0 - darkness(e, m))).round() as u8).collect();
    (w as u32, h as u32, pixels)
}

/// Writes the render as an 8-bit grayscale PNG.
pub fn write_png(path: &Path, burns: &[BurnRecord], size_mm: (f64, f64), m: &Material) -> io::Result<()> {
    let (w, h, pixels) = rasterize(burns, size_mm, m);
    let file = BufWriter::new(File::create(path)?);
    let mut enc = png::Encoder::new(file, w, h);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header().map_err(io::Error::other)?;
    writer.write_image_data(&pixels).map_err(io::Error::other)?;
    writer.finish().map_err(io::Error::other)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(s: f64, feed: f64, mode: &str) -> BurnRecord {
        BurnRecord {
            from: [1.0, 1.0, 0.0],
            to: [9.0, 1.0, 0.0],
            s,
            feed,
            mode: mode.into(),
            t0: 0.0,
            t1: 8.0 / (feed / 60.0),
        }
    }

    #[test]
    fn energy_and_darkness_follow_the_material_model() {
        let m = Material::default();
        // 10% of 40 W at 100 mm/s: 0.04 J/mm, a light mark.
        let e = energy_per_mm(&rec(100.0, 6000.0, "M4"), &m);
        assert!((e - 0.04).abs() < 1e-12);
        assert!(darkness(e, &m) > 0.25 && darkness(e, &m) < 0.5);
        assert_eq!(darkness(0.01, &m), 0.0);
        // Full power at 10 mm/s: 4 J/mm > 3.6 J/mm for 3 mm.
        assert_eq!(darkness(energy_per_mm(&rec(1000.0, 600.0, "M3"), &m), &m), 1.0);
        // The through-cut threshold is 1.2 J/mm per mm of the 3 mm plate, and darkness is 1 there.
        assert!((cut_through_j_per_mm(&m) - 3.6).abs() < 1e-12);
        assert!(cuts_through(3.6, &m) && !cuts_through(3.599, &m));
        assert_eq!(darkness(3.6, &m), 1.0);
        assert!(darkness(3.599, &m) < 1.0);
    }

    #[test]
    fn raster_marks_only_the_burned_row() {
        let m = Material::default();
        let (w, h, px) = rasterize(&[rec(1000.0, 600.0, "M4")], (10.0, 10.0), &m);
        assert_eq!((w, h), (40, 40));
        // y = 1 mm from the bottom is row 36 of 40.
        let row = |y: usize| &px[y * w as usize..(y + 1) * w as usize];
        assert_eq!(row(36).iter().filter(|&&p| p == 0).count(), 33);
        assert!(row(10).iter().all(|&p| p == 255));
    }
}
