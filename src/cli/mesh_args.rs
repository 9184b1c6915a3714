//! Arguments shared by every subcommand that reads a mesh file.

use edgelit::error::{Error, Result};
use edgelit::mesh::load::LoadOptions;
use edgelit::mesh::repair::DegenerateOptions;
use edgelit::mesh::units::Units;

/// How to read the input mesh.
#[derive(Debug, Clone, clap::Args)]
pub struct MeshInputArgs {
    /// Unit of the file's coordinates: auto (bounding-box diagonal under 5 → metres, else mm), mm, cm, m, in.
    #[arg(long, default_value = "auto")]
    pub units: Units,
    /// Also merge positions closer than this many mm (spatial hash) after the exact weld.
    #[arg(long, value_name = "MM", default_value_t = 0.0)]
    pub weld_tolerance: f64,
}

impl MeshInputArgs {
    /// The loader options, validated.
    pub fn load_options(&self) -> Result<LoadOptions> {
        if !self.weld_tolerance.is_finite() || self.weld_tolerance < 0.0 {
            return Err(Error::input(format!("--weld-tolerance must be a number ≥ 0 mm, got {}", self.weld_tolerance)));
        }
        Ok(LoadOptions { units: self.units, weld_tolerance_mm: self.weld_tolerance as f32 })
    }
}

/// Thresholds for degenerate triangles (paper §II-B).
#[derive(Debug, Clone, clap::Args)]
pub struct DegenerateArgs {
    /// Triangles with an angle under this many degrees are degenerate.
    #[arg(long, value_name = "DEG", default_value_t = 2.0)]
    pub min_angle: f64,
    /// Triangles with a side under this many mm are degenerate.
    #[arg(long, value_name = "MM", default_value_t = 0.01)]
    pub min_edge: f64,
}

impl DegenerateArgs {
    /// The thresholds, validated (finite, angle in [0, 60), edge ≥ 0).
    pub fn options(&self) -> Result<DegenerateOptions> {
        if !self.min_angle.is_finite() || !(0.0..60.0).contains(&self.min_angle) {
            return Err(Error::input(format!("--min-angle must be between 0 and 60 degrees, got {}", self.min_angle)));
        }
        if !self.min_edge.is_finite() || self.min_edge < 0.0 {
            return Err(Error::input(format!("--min-edge must be a number ≥ 0 mm, got {}", self.min_edge)));
        }
        Ok(DegenerateOptions { min_angle_deg: self.min_angle, min_edge_mm: self.min_edge })
    }
}
