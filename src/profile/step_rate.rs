//! Whether a controller can pulse the steps a profile's rates ask for: `$100 × $110 / 60` steps
//! per second on X (and the same on Y and Z) against the firmware's step rate.
//!
//! The step rates, per firmware (what the step generator sustains, not a hard limit):
//! - `grbl-1.1`: about **30 kHz**, GRBL 1.1 on a 16 MHz ATmega328p (its documentation's figure;
//!   above it the stepper interrupt cannot keep up and the axis loses steps or stutters);
//! - `grblhal`: about **200 kHz**, a conservative figure for the 32-bit boards it runs on;
//! - `fluidnc`: about **100 kHz**, an ESP32 with its RMT or I2S step engine.
//!
//! Z uses GRBL's default Z rate (`$112` = 500 mm/min, the rate the job writer plans Z steps with),
//! because profiles carry no Z rate.

use super::{Firmware, Profile};

/// The step rate a firmware's step generator sustains, steps per second (see the module doc).
pub fn max_step_rate_hz(firmware: Firmware) -> f64 {
    match firmware {
        Firmware::Grbl11 => 30_000.0,
        Firmware::GrblHal => 200_000.0,
        Firmware::FluidNc => 100_000.0,
    }
}

/// What the firmware runs on, for messages.
fn controller(firmware: Firmware) -> &'static str {
    match firmware {
        Firmware::Grbl11 => "GRBL 1.1 on an ATmega328p",
        Firmware::GrblHal => "grblHAL",
        Firmware::FluidNc => "FluidNC on an ESP32",
    }
}

/// One axis whose max rate asks for more steps than the controller pulses.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StepRateWarning {
    /// `X`, `Y` or `Z`.
    pub axis: char,
    /// Steps per mm (`$100`–`$102`).
    pub steps_per_mm: f64,
    /// Max rate, mm/min (`$110`–`$112`).
    pub max_rate_mm_min: f64,
    /// `steps_per_mm × max_rate / 60`, steps per second.
    pub step_rate_hz: f64,
    /// The firmware's step rate, steps per second.
    pub limit_hz: f64,
    /// The fastest rate the controller can run this axis at, mm/min.
    pub highest_rate_mm_min: f64,
}

impl StepRateWarning {
    /// The warning in words.
    pub fn message(&self, firmware: Firmware) -> String {
        let (setting, rate_key) = match self.axis {
            'X' => ("$100 x $110", "max_rate_mm_min[0]"),
            'Y' => ("$101 x $111", "max_rate_mm_min[1]"),
            _ => ("$102 x $112", "the controller's $112"),
        };
        format!(
            "{} axis: {setting} / 60 = {} x {} / 60 = {:.0} steps/s, above the about {:.0} steps/s of {}: at full \
             rate the axis would lose steps (the job lands in the wrong place) or stall; lower {rate_key} to {:.0} \
             mm/min or less",
            self.axis,
            super::fmt_num(self.steps_per_mm),
            super::fmt_num(self.max_rate_mm_min),
            self.step_rate_hz,
            self.limit_hz,
            controller(firmware),
            self.highest_rate_mm_min.floor()
        )
    }
}

/// Every axis of `profile` whose max rate asks for more steps per second than its firmware
/// pulses; empty when the profile has no `steps_per_mm` or every axis fits.
pub fn step_rate_warnings(profile: &Profile) -> Vec<StepRateWarning> {
    let Some(steps) = profile.steps_per_mm else { return Vec::new() };
    let limit = max_step_rate_hz(profile.firmware);
    let z_rate = crate::gcode::JobSettings::default().z_max_rate_mm_min;
    let rates = [profile.max_rate_mm_min[0], profile.max_rate_mm_min[1], z_rate];
    ['X', 'Y', 'Z']
        .into_iter()
        .zip(steps.into_iter().zip(rates))
        .filter_map(|(axis, (steps_per_mm, max_rate_mm_min))| {
            let step_rate_hz = steps_per_mm * max_rate_mm_min / 60.0;
            (step_rate_hz > limit).then(|| StepRateWarning {
                axis,
                steps_per_mm,
                max_rate_mm_min,
                step_rate_hz,
                limit_hz: limit,
                highest_rate_mm_min: limit * 60.0 / steps_per_mm,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_k40_rates_ask_for_100_khz_where_an_atmega_pulses_30() {
        let mut p = Profile::load(crate::profile::DEFAULT_PROFILE, None).unwrap();
        p.steps_per_mm = Some([250.0, 250.0, 250.0]);
        let w = step_rate_warnings(&p);
        assert_eq!(w.iter().map(|w| w.axis).collect::<String>(), "XY", "Z: 250 x 500 / 60 = 2083 steps/s fits");
        assert!((w[0].step_rate_hz - 100_000.0).abs() < 1e-9);
        assert!((w[0].highest_rate_mm_min - 7200.0).abs() < 1e-9);
        let m = w[0].message(p.firmware);
        assert!(m.contains("100000 steps/s") && m.contains("30000") && m.contains("7200"), "{m}");
        // The same rates on a grblHAL board fit.
        p.firmware = Firmware::GrblHal;
        assert!(step_rate_warnings(&p).is_empty());
        // Just at the limit is fine; a hair above is not.
        p.firmware = Firmware::Grbl11;
        p.max_rate_mm_min = [7200.0, 7200.01];
        assert_eq!(step_rate_warnings(&p).iter().map(|w| w.axis).collect::<String>(), "Y");
        p.steps_per_mm = None;
        assert!(step_rate_warnings(&p).is_empty());
    }
}
