//! Section polars: c_l, c_d, c_m against angle of attack.
//!
//! Either a table read from a CSV file `alpha_deg,cl,cd,cm` (the format of
//! `shared/reference/propeller/naca4412_re1.5e6_polar.csv`) or inline linear values.
//! Outside a table's range the values are clamped to its end rows and the lookup says so,
//! so the caller can warn (once per surface).

use crate::config::{LiftModel, SurfaceConfig, DEFAULT_CL_ALPHA};
use crate::error::{AeroError, Result};
use serde::{Deserialize, Serialize};

/// Half-width of the attached-flow range, degrees, over which c_lα is fitted to a table.
pub const LINEAR_FIT_HALF_RANGE_DEG: f64 = 5.0;

/// Section coefficients at one angle of attack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionCoefficients {
    pub cl: f64,
    pub cd: f64,
    pub cm: f64,
    /// True when α lay outside the polar's range and was clamped.
    pub clamped: bool,
}

/// A tabulated polar (α strictly increasing).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PolarTable {
    pub alpha_rad: Vec<f64>,
    pub cl: Vec<f64>,
    pub cd: Vec<f64>,
    pub cm: Vec<f64>,
}

/// The polar of one surface.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SectionPolar {
    /// Lift-curve slope, 1/rad.
    pub cl_alpha: f64,
    /// Zero-lift angle, rad.
    pub alpha0: f64,
    /// Drag and moment at zero lift when there is no table.
    pub cd0: f64,
    pub cm0: f64,
    /// Table, when the surface has a polar file.
    pub table: Option<PolarTable>,
    pub lift: LiftModel,
}

impl PolarTable {
    /// Parse CSV text with a header naming `alpha_deg`, `cl`, `cd` and (optionally) `cm`.
    pub fn parse_csv(file: &str, text: &str) -> Result<Self> {
        let err = |line: usize, message: String| AeroError::Polar {
            file: file.to_string(),
            line,
            message,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (hl, header) = lines.next().ok_or_else(|| err(1, "empty file".into()))?;
        let cols: Vec<String> = header.split(',').map(|c| c.trim().to_lowercase()).collect();
        let find = |name: &str| cols.iter().position(|c| c == name);
        let ia = find("alpha_deg").ok_or_else(|| err(hl + 1, "no `alpha_deg` column".into()))?;
        let il = find("cl").ok_or_else(|| err(hl + 1, "no `cl` column".into()))?;
        let id = find("cd").ok_or_else(|| err(hl + 1, "no `cd` column".into()))?;
        let im = find("cm");
        let mut t = PolarTable {
            alpha_rad: vec![],
            cl: vec![],
            cd: vec![],
            cm: vec![],
        };
        for (ln, line) in lines {
            let f: Vec<&str> = line.split(',').map(|c| c.trim()).collect();
            let get = |i: usize, name: &str| -> Result<f64> {
                let s = f
                    .get(i)
                    .ok_or_else(|| err(ln + 1, format!("missing `{name}` value")))?;
                let v: f64 = s
                    .parse()
                    .map_err(|_| err(ln + 1, format!("`{name}` value `{s}` is not a number")))?;
                if !v.is_finite() {
                    return Err(err(ln + 1, format!("`{name}` is not finite")));
                }
                Ok(v)
            };
            let a = get(ia, "alpha_deg")?.to_radians();
            if let Some(&prev) = t.alpha_rad.last() {
                if a <= prev {
                    return Err(err(ln + 1, "alpha_deg must increase strictly".into()));
                }
            }
            t.alpha_rad.push(a);
            t.cl.push(get(il, "cl")?);
            t.cd.push(get(id, "cd")?);
            t.cm.push(match im {
                Some(i) => get(i, "cm")?,
                None => 0.0,
            });
        }
        if t.alpha_rad.len() < 2 {
            return Err(err(hl + 1, "a polar needs at least two rows".into()));
        }
        Ok(t)
    }

    /// Linear interpolation of column `y` at α, clamped to the table range.
    fn interp(&self, y: &[f64], a: f64) -> f64 {
        let x = &self.alpha_rad;
        let n = x.len();
        if a <= x[0] {
            return y[0];
        }
        if a >= x[n - 1] {
            return y[n - 1];
        }
        // First index with x[i] > a.
        let i = x.partition_point(|&xi| xi <= a);
        let (x0, x1) = (x[i - 1], x[i]);
        let w = (a - x0) / (x1 - x0);
        y[i - 1] + w * (y[i] - y[i - 1])
    }

    /// Zero-lift angle (crossing of c_l nearest to α = 0) and the least-squares slope over
    /// |α − α0| ≤ [`LINEAR_FIT_HALF_RANGE_DEG`].
    pub fn linear_fit(&self, file: &str) -> Result<(f64, f64)> {
        let x = &self.alpha_rad;
        let y = &self.cl;
        let mut best: Option<f64> = None;
        for i in 1..x.len() {
            if (y[i - 1] <= 0.0 && y[i] >= 0.0) || (y[i - 1] >= 0.0 && y[i] <= 0.0) {
                let a0 = if y[i] == y[i - 1] {
                    x[i - 1]
                } else {
                    x[i - 1] - y[i - 1] * (x[i] - x[i - 1]) / (y[i] - y[i - 1])
                };
                if best.is_none_or(|b| a0.abs() < b.abs()) {
                    best = Some(a0);
                }
            }
        }
        let a0 = best.ok_or_else(|| AeroError::Polar {
            file: file.into(),
            line: 0,
            message: "c_l never crosses zero: no zero-lift angle to fit".into(),
        })?;
        let h = LINEAR_FIT_HALF_RANGE_DEG.to_radians();
        let pts: Vec<(f64, f64)> = x
            .iter()
            .zip(y)
            .filter(|(a, _)| (**a - a0).abs() <= h)
            .map(|(a, c)| (*a, *c))
            .collect();
        if pts.len() < 2 {
            return Err(AeroError::Polar {
                file: file.into(),
                line: 0,
                message: format!(
                    "fewer than two rows within ±{LINEAR_FIT_HALF_RANGE_DEG}° of the zero-lift angle"
                ),
            });
        }
        // Slope through (α0, 0): c_lα = Σ(α−α0)c_l / Σ(α−α0)².
        let (num, den) = pts.iter().fold((0.0, 0.0), |(n, d), (a, c)| {
            (n + (a - a0) * c, d + (a - a0) * (a - a0))
        });
        if den <= 0.0 {
            return Err(AeroError::Polar {
                file: file.into(),
                line: 0,
                message: "degenerate lift-slope fit".into(),
            });
        }
        Ok((num / den, a0))
    }
}

impl SectionPolar {
    /// Build the polar of a surface from its config and the shipped files.
    pub fn from_surface(
        s: &SurfaceConfig,
        file_text: &dyn Fn(&str) -> Result<String>,
    ) -> Result<Self> {
        match &s.polar_file {
            Some(f) => {
                let text = file_text(f)?;
                let table = PolarTable::parse_csv(f, &text)?;
                let (cl_alpha, alpha0) = table.linear_fit(f)?;
                Ok(SectionPolar {
                    cl_alpha,
                    alpha0,
                    cd0: 0.0,
                    cm0: 0.0,
                    table: Some(table),
                    lift: s.lift,
                })
            }
            None => Ok(SectionPolar {
                cl_alpha: s.cl_alpha.unwrap_or(DEFAULT_CL_ALPHA),
                alpha0: s.alpha0_deg.unwrap_or(0.0).to_radians(),
                cd0: s.cd0.unwrap_or(0.0),
                cm0: s.cm0.unwrap_or(0.0),
                table: None,
                lift: LiftModel::Linear,
            }),
        }
    }

    /// Coefficients at angle of attack α (rad). With a table, α is clamped to its range.
    pub fn at(&self, alpha: f64) -> SectionCoefficients {
        match &self.table {
            None => SectionCoefficients {
                cl: self.cl_alpha * (alpha - self.alpha0),
                cd: self.cd0,
                cm: self.cm0,
                clamped: false,
            },
            Some(t) => {
                let lo = t.alpha_rad[0];
                let hi = t.alpha_rad[t.alpha_rad.len() - 1];
                let clamped = alpha < lo || alpha > hi;
                let a = alpha.clamp(lo, hi);
                let cl = match self.lift {
                    LiftModel::Linear => self.cl_alpha * (a - self.alpha0),
                    LiftModel::Table => t.interp(&t.cl, a),
                };
                SectionCoefficients {
                    cl,
                    cd: t.interp(&t.cd, a),
                    cm: t.interp(&t.cm, a),
                    clamped,
                }
            }
        }
    }

    /// Profile drag for a given section lift coefficient (UVLM: c_l → α → c_d, paper §2.2).
    /// Returns (c_d, clamped).
    pub fn cd_from_cl(&self, cl: f64) -> (f64, bool) {
        let alpha = self.alpha0 + cl / self.cl_alpha;
        let c = self.at(alpha);
        (c.cd, c.clamped)
    }
}
