//! The cut-through model the calibration judges its grid with: how much energy per millimetre of
//! path a burned move delivers, and how much cuts through a plate of a given thickness.
//!
//! It belongs to the calibration (which cell of the power × speed grid goes through), not to the
//! simulated engraver. The simulated engraver (mock-device) needs the same numbers to draw its
//! burned-plate picture, and edgelit depends on mock-device, not the other way round, so the mock
//! keeps its own copy in `mock_device::render` for the picture; the tests below pin that copy
//! to this model (same energy per move, same cut-through threshold), so the picture is black
//! exactly where the calibration says a cell cut through.

use crate::error::{Error, Result};
use crate::profile::Profile;
use mock_device::BurnRecord;
use std::path::Path;

/// Laser and material parameters of the cut-through model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CutModel {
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
}

/// The laser power the model assumes when none is given, watts (a 40 W CO2 tube).
pub const DEFAULT_LASER_WATTS: f64 = 40.0;

impl Default for CutModel {
    /// 40 W CO2 on 3 mm cast acrylic: a faint mark from 0.02 J/mm, through-cut at 1.2 J/mm per mm.
    fn default() -> Self {
        CutModel {
            laser_watts: DEFAULT_LASER_WATTS,
            s_max: 1000.0,
            thickness_mm: 3.0,
            mark_j_per_mm: 0.02,
            cut_j_per_mm_per_mm: 1.2,
        }
    }
}

impl CutModel {
    /// The model for `profile`'s machine (its `$30` full-power S), a plate `thickness_mm` thick
    /// and a laser of `laser_watts` at full S; the material constants are the defaults.
    pub fn for_machine(profile: &Profile, thickness_mm: f64, laser_watts: f64) -> Self {
        CutModel { laser_watts, s_max: profile.s_max, thickness_mm, ..CutModel::default() }
    }

    /// Energy per mm of path of one burned move, J/mm. M4 scales power with speed, so its energy
    /// per mm is power / programmed speed; M3 holds power, so it is power × time / length.
    pub fn energy_per_mm(&self, b: &BurnRecord) -> f64 {
        let power = self.laser_watts * (b.s / self.s_max.max(1e-9)).clamp(0.0, 1.0);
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
    /// Physical basis: a through-cut removes the kerf's cross-section (kerf width × thickness)
    /// along the whole path, and vaporising or depolymerising a volume of material takes a fixed
    /// energy per mm³ (for PMMA about 2-3 J/mm³ absorbed, more delivered once reflection,
    /// conduction and the plume are paid for). At a given kerf the energy needed per mm of path
    /// therefore grows in proportion to the thickness; `cut_j_per_mm_per_mm` is that constant of
    /// proportion (the default 1.2 J/mm per mm is 6 J per mm³ of a 0.2 mm kerf). Energy delivered
    /// more slowly than it conducts away is not modelled: a low-power slow pass counts as fully
    /// as a fast hot one.
    pub fn cut_through_j_per_mm(&self) -> f64 {
        (self.cut_j_per_mm_per_mm * self.thickness_mm).max(self.mark_j_per_mm.max(1e-12) * 1.0001)
    }

    /// Whether a path burned with `e` J/mm (summed over its passes) goes through the plate: `e`
    /// at or above [`CutModel::cut_through_j_per_mm`].
    pub fn cuts_through(&self, e: f64) -> bool {
        e >= self.cut_through_j_per_mm()
    }

    /// The simulated engraver's picture parameters for this model (its default resolution).
    fn render_material(&self) -> mock_device::render::Material {
        mock_device::render::Material {
            laser_watts: self.laser_watts,
            s_max: self.s_max,
            thickness_mm: self.thickness_mm,
            mark_j_per_mm: self.mark_j_per_mm,
            cut_j_per_mm_per_mm: self.cut_j_per_mm_per_mm,
            ..mock_device::render::Material::default()
        }
    }
}

/// Draws the simulated plate as `burns` left it under `model` (the profile's work area) into the
/// PNG `path`: grey where it marked, black where it cut through.
pub fn write_burn_png(path: &Path, burns: &[BurnRecord], profile: &Profile, model: &CutModel) -> Result<()> {
    let size = (profile.work_area_mm[0], profile.work_area_mm[1]);
    mock_device::render::write_png(path, burns, size, &model.render_material())
        .map_err(|e| Error::other(format!("{}: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn burn(s: f64, feed: f64, mode: &str, seconds: f64) -> BurnRecord {
        BurnRecord {
            from: [0.0, 0.0, 0.0],
            to: [10.0, 0.0, 0.0],
            s,
            feed,
            mode: mode.into(),
            t0: 1.0,
            t1: 1.0 + seconds,
        }
    }

    #[test]
    fn energy_per_mm_follows_the_laser_mode() {
        let m = CutModel::default();
        // M4: 50 % of 40 W at 10 mm/s = 2 J/mm, whatever the move took.
        assert!((m.energy_per_mm(&burn(500.0, 600.0, "M4", 7.0)) - 2.0).abs() < 1e-12);
        // M3: 50 % of 40 W for 2 s over 10 mm = 4 J/mm.
        assert!((m.energy_per_mm(&burn(500.0, 600.0, "M3", 2.0)) - 4.0).abs() < 1e-12);
        // S above $30 is full power; a zero-length move delivers nothing per mm.
        assert!((m.energy_per_mm(&burn(5000.0, 600.0, "M4", 1.0)) - 4.0).abs() < 1e-12);
        let still = BurnRecord { to: [0.0, 0.0, 0.0], ..burn(500.0, 600.0, "M3", 2.0) };
        assert_eq!(m.energy_per_mm(&still), 0.0);
    }

    #[test]
    fn cut_through_grows_with_thickness_and_never_drops_below_a_mark() {
        let thin = CutModel { thickness_mm: 2.0, ..CutModel::default() };
        let thick = CutModel { thickness_mm: 5.0, ..CutModel::default() };
        assert!((thin.cut_through_j_per_mm() - 2.4).abs() < 1e-12);
        assert!((thick.cut_through_j_per_mm() - 6.0).abs() < 1e-12);
        assert!(thick.cuts_through(6.0) && !thick.cuts_through(5.999));
        let paper = CutModel { thickness_mm: 0.0, ..CutModel::default() };
        assert!(paper.cut_through_j_per_mm() > paper.mark_j_per_mm);
    }

    /// The simulated engraver's copy of the model (its picture) agrees with this one: the same
    /// energy per move and the same cut-through threshold, over a spread of parameters, so its
    /// picture turns black exactly where the calibration reports a cut.
    #[test]
    fn the_mock_picture_uses_the_same_model() {
        use mock_device::render;
        for (watts, s_max, thickness, cut) in [(40.0, 1000.0, 3.0, 1.2), (5.5, 255.0, 1.5, 0.8), (100.0, 1.0, 8.0, 2.0)]
        {
            let m = CutModel {
                laser_watts: watts,
                s_max,
                thickness_mm: thickness,
                cut_j_per_mm_per_mm: cut,
                ..CutModel::default()
            };
            let r = m.render_material();
            assert_eq!(m.cut_through_j_per_mm(), render::cut_through_j_per_mm(&r));
            for b in [burn(0.3 * s_max, 300.0, "M4", 1.0), burn(s_max, 1200.0, "M3", 0.4), burn(0.0, 600.0, "M3", 1.0)]
            {
                let e = m.energy_per_mm(&b);
                assert_eq!(e, render::energy_per_mm(&b, &r));
                assert_eq!(m.cuts_through(e), render::cuts_through(e, &r));
            }
            let cut = m.cut_through_j_per_mm();
            assert_eq!(render::darkness(cut, &r), 1.0, "black at the calibration's cut-through");
            assert!(render::darkness(cut * 0.999, &r) < 1.0);
        }
        assert_eq!(CutModel::default().render_material(), render::Material::default());
    }
}
