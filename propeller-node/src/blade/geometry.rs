//! Blade geometry: chord and twist over radius, and the lifting-line discretisation.

use crate::error::PropellerError;
use crate::files::{CaseFiles, Csv};
use crate::table::Table1;

/// Chord c(r/R)/R and twist β(r/R) (angle from the plane of rotation) of a blade.
#[derive(Debug, Clone)]
pub struct BladeGeometry {
    /// Tip radius R, m.
    pub radius: f64,
    chord_over_r: Table1,
    /// Twist in radians.
    beta: Table1,
}

/// One lifting-line segment between radii r_a and r_b, control point at the middle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Station {
    pub r_a: f64,
    pub r_b: f64,
    pub r: f64,
    pub chord: f64,
    /// Twist plus collective pitch, rad.
    pub beta: f64,
}

impl BladeGeometry {
    /// From a CSV with columns `r_over_R`, `c_over_R`, `beta_deg`, scaled to tip radius `radius`.
    pub fn from_csv(
        files: &CaseFiles,
        path: &str,
        radius: f64,
    ) -> Result<BladeGeometry, PropellerError> {
        let csv = Csv::parse(files.text(path)?, path)?;
        let col = |n: &str| {
            csv.column(&[n]).ok_or_else(|| PropellerError::File {
                path: path.into(),
                msg: format!("needs a column `{n}`"),
            })
        };
        let jr = col("r_over_r")?;
        let jc = col("c_over_r")?;
        let jb = col("beta_deg")?;
        let r = csv.col(jr);
        Ok(BladeGeometry {
            radius,
            chord_over_r: Table1::new(r.clone(), csv.col(jc), path)?,
            beta: Table1::new(
                r,
                csv.col(jb).iter().map(|b| b.to_radians()).collect(),
                path,
            )?,
        })
    }

    /// `segments` stations from r_hub = `hub_fraction`·R to R, uniform in r (or cosine-spaced
    /// towards the root and tip when `cosine`), twist raised by `pitch` (rad).
    pub fn stations(
        &self,
        segments: usize,
        hub_fraction: f64,
        cosine: bool,
        pitch: f64,
    ) -> Vec<Station> {
        let r0 = hub_fraction * self.radius;
        let edge = |k: usize| {
            let s = k as f64 / segments as f64;
            let s = if cosine {
                0.5 * (1.0 - (std::f64::consts::PI * s).cos())
            } else {
                s
            };
            r0 + s * (self.radius - r0)
        };
        (0..segments)
            .map(|k| {
                let (a, b) = (edge(k), edge(k + 1));
                let r = 0.5 * (a + b);
                let x = r / self.radius;
                Station {
                    r_a: a,
                    r_b: b,
                    r,
                    chord: self.chord_over_r.at(x) * self.radius,
                    beta: self.beta.at(x) + pitch,
                }
            })
            .collect()
    }
}
