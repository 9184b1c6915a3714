//! Length units. STL carries none, so the loader either takes the user's word (`--units`) or
//! guesses from the size: a bounding-box diagonal under 5 units is taken as metres (a 5 m object
//! does not fit a lamp plate, a 5 mm one is not a scan), anything else as millimetres.

use serde::Serialize;
use std::str::FromStr;

/// The unit a mesh file's coordinates are in (or the request to guess it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    /// Guess from the bounding-box diagonal (see the module docs).
    Auto,
    /// Millimetres.
    Mm,
    /// Centimetres.
    Cm,
    /// Metres.
    M,
    /// Inches.
    In,
}

/// Diagonal (file units) below which `auto` takes the file to be in metres.
pub const AUTO_METRES_BELOW_DIAGONAL: f64 = 5.0;

impl Units {
    /// Millimetres per file unit. `Auto` has no factor of its own; resolve it first.
    pub fn mm_per_unit(self) -> f32 {
        match self {
            Units::Auto | Units::Mm => 1.0,
            Units::Cm => 10.0,
            Units::M => 1000.0,
            Units::In => 25.4,
        }
    }

    /// Resolves `Auto` from the bounding-box diagonal in file units; other units stay as they are.
    pub fn resolve(self, diagonal: f64) -> Units {
        match self {
            Units::Auto if diagonal < AUTO_METRES_BELOW_DIAGONAL => Units::M,
            Units::Auto => Units::Mm,
            u => u,
        }
    }

    /// The name used in JSON reports (`"mm"`, `"cm"`, `"m"`, `"in"`, `"auto"`).
    pub fn name(self) -> &'static str {
        match self {
            Units::Auto => "auto",
            Units::Mm => "mm",
            Units::Cm => "cm",
            Units::M => "m",
            Units::In => "in",
        }
    }
}

impl FromStr for Units {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Units::Auto),
            "mm" => Ok(Units::Mm),
            "cm" => Ok(Units::Cm),
            "m" => Ok(Units::M),
            "in" => Ok(Units::In),
            other => Err(format!("unknown unit {other:?}: expected auto, mm, cm, m or in")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_takes_small_diagonals_as_metres() {
        assert_eq!(Units::Auto.resolve(0.23), Units::M);
        assert_eq!(Units::Auto.resolve(4.999), Units::M);
        assert_eq!(Units::Auto.resolve(5.0), Units::Mm);
        assert_eq!(Units::Auto.resolve(660.0), Units::Mm);
        assert_eq!(Units::In.resolve(0.1), Units::In);
    }

    #[test]
    fn factors() {
        assert_eq!(Units::M.mm_per_unit(), 1000.0);
        assert_eq!(Units::In.mm_per_unit(), 25.4);
        assert_eq!("cm".parse::<Units>().unwrap(), Units::Cm);
        assert!("feet".parse::<Units>().is_err());
    }
}
