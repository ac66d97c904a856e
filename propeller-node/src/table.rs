//! One-dimensional tables with linear interpolation, clamped at the ends (C_T(J), C_P(J), blade geometry).

use crate::error::PropellerError;
use crate::files::{CaseFiles, Csv};
use serde::{Deserialize, Serialize};

/// y(x) by piecewise-linear interpolation over strictly increasing abscissae.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Table1 {
    x: Vec<f64>,
    y: Vec<f64>,
}

impl Table1 {
    /// A table from (x, y) pairs; `what` names it in errors.
    pub fn new(x: Vec<f64>, y: Vec<f64>, what: &str) -> Result<Table1, PropellerError> {
        if x.len() != y.len() || x.is_empty() {
            return Err(PropellerError::Config(format!(
                "{what}: needs at least one (x, y) pair and as many x as y"
            )));
        }
        if let Some(i) = x.iter().chain(y.iter()).position(|v| !v.is_finite()) {
            return Err(PropellerError::Config(format!(
                "{what}: entry {i} is not finite"
            )));
        }
        if let Some(i) = x.windows(2).position(|w| w[1] <= w[0]) {
            return Err(PropellerError::Config(format!(
                "{what}: abscissae must increase strictly (rows {} and {})",
                i + 1,
                i + 2
            )));
        }
        Ok(Table1 { x, y })
    }

    /// From inline `[[x, y], ...]` pairs.
    pub fn from_pairs(pairs: &[[f64; 2]], what: &str) -> Result<Table1, PropellerError> {
        Table1::new(
            pairs.iter().map(|p| p[0]).collect(),
            pairs.iter().map(|p| p[1]).collect(),
            what,
        )
    }

    /// From a CSV file: the column named in `x_names` (else the first) against the column
    /// named in `y_names` (else the second).
    pub fn from_csv(
        files: &CaseFiles,
        path: &str,
        x_names: &[&str],
        y_names: &[&str],
    ) -> Result<Table1, PropellerError> {
        let csv = Csv::parse(files.text(path)?, path)?;
        let ncol = csv.rows[0].len();
        let jx = csv.column(x_names).unwrap_or(0);
        let jy = match csv.column(y_names) {
            Some(j) => j,
            None if csv.header.is_empty() && ncol >= 2 => 1,
            None => {
                return Err(PropellerError::File {
                    path: path.into(),
                    msg: format!("no column named any of {y_names:?}"),
                })
            }
        };
        Table1::new(csv.col(jx), csv.col(jy), path)
    }

    /// Range of the abscissae.
    pub fn range(&self) -> (f64, f64) {
        (self.x[0], self.x[self.x.len() - 1])
    }

    /// Interpolated value and whether `x` fell outside the table (and was clamped).
    pub fn eval(&self, x: f64) -> (f64, bool) {
        let n = self.x.len();
        if n == 1 {
            return (self.y[0], x != self.x[0]);
        }
        if x <= self.x[0] {
            return (self.y[0], x < self.x[0]);
        }
        if x >= self.x[n - 1] {
            return (self.y[n - 1], x > self.x[n - 1]);
        }
        // Binary search for the interval [x_k, x_{k+1}] containing x.
        let k = match self.x.partition_point(|&xi| xi <= x) {
            0 => 0,
            p => p - 1,
        };
        let t = (x - self.x[k]) / (self.x[k + 1] - self.x[k]);
        (self.y[k] + t * (self.y[k + 1] - self.y[k]), false)
    }

    /// Interpolated value, ignoring whether it was clamped.
    pub fn at(&self, x: f64) -> f64 {
        self.eval(x).0
    }
}
