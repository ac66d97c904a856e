//! Aerofoil polar tables c_l, c_d, c_m over angle of attack and Reynolds number, interpolated
//! bilinearly (linear in α within each Re table, then linear in Re), clamped at the table edges.

use crate::error::PropellerError;
use crate::files::{CaseFiles, Csv};
use crate::table::Table1;

/// One Reynolds number's table.
#[derive(Debug, Clone)]
struct ReTable {
    re: f64,
    cl: Table1,
    cd: Table1,
    cm: Table1,
}

/// Section coefficients at (α, Re).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    pub cl: f64,
    pub cd: f64,
    pub cm: f64,
    /// α was outside the table (clamped).
    pub alpha_clamped: bool,
    /// Re was outside the table's range (clamped).
    pub re_clamped: bool,
}

/// A polar: tables at one or more Reynolds numbers, α in radians.
#[derive(Debug, Clone)]
pub struct Polar {
    tables: Vec<ReTable>,
    pub name: String,
}

impl Polar {
    /// From a CSV with columns `alpha_deg`, `cl`, `cd`, optional `cm` and optional `re`
    /// (rows grouped by Re; without an `re` column the table is at `default_re`).
    pub fn from_csv(
        files: &CaseFiles,
        path: &str,
        default_re: f64,
    ) -> Result<Polar, PropellerError> {
        let csv = Csv::parse(files.text(path)?, path)?;
        let col = |names: &[&str]| {
            csv.column(names).ok_or_else(|| PropellerError::File {
                path: path.into(),
                msg: format!("needs a column named {}", names[0]),
            })
        };
        let ja = col(&["alpha_deg", "alpha"])?;
        let jl = col(&["cl", "c_l"])?;
        let jd = col(&["cd", "c_d"])?;
        let jm = csv.column(&["cm", "c_m"]);
        let jr = csv.column(&["re", "reynolds"]);
        let mut res: Vec<f64> = Vec::new();
        for r in &csv.rows {
            let re = jr.map_or(default_re, |j| r[j]);
            if !res.contains(&re) {
                res.push(re);
            }
        }
        res.sort_by(f64::total_cmp);
        let mut tables = Vec::new();
        for &re in &res {
            let rows: Vec<&Vec<f64>> = csv
                .rows
                .iter()
                .filter(|r| jr.map_or(default_re, |j| r[j]) == re)
                .collect();
            let a: Vec<f64> = rows.iter().map(|r| r[ja].to_radians()).collect();
            let what = format!("{path} (Re = {re})");
            tables.push(ReTable {
                re,
                cl: Table1::new(a.clone(), rows.iter().map(|r| r[jl]).collect(), &what)?,
                cd: Table1::new(a.clone(), rows.iter().map(|r| r[jd]).collect(), &what)?,
                cm: Table1::new(
                    a,
                    rows.iter().map(|r| jm.map_or(0.0, |j| r[j])).collect(),
                    &what,
                )?,
            });
        }
        Ok(Polar {
            tables,
            name: path.to_string(),
        })
    }

    /// Range of Reynolds numbers covered.
    pub fn re_range(&self) -> (f64, f64) {
        (self.tables[0].re, self.tables[self.tables.len() - 1].re)
    }

    /// c_l, c_d, c_m at angle of attack `alpha` (rad) and Reynolds number `re`.
    pub fn eval(&self, alpha: f64, re: f64) -> Coefficients {
        let one = |t: &ReTable| {
            let (cl, c1) = t.cl.eval(alpha);
            (cl, t.cd.at(alpha), t.cm.at(alpha), c1)
        };
        let (lo, hi) = self.re_range();
        let re_clamped = re < lo || re > hi;
        let k = self.tables.partition_point(|t| t.re <= re);
        let (cl, cd, cm, ac) = if k == 0 {
            one(&self.tables[0])
        } else if k >= self.tables.len() {
            one(&self.tables[self.tables.len() - 1])
        } else {
            let (a, b) = (&self.tables[k - 1], &self.tables[k]);
            let t = (re - a.re) / (b.re - a.re);
            let (la, da, ma, ca) = one(a);
            let (lb, db, mb, cb) = one(b);
            (
                la + t * (lb - la),
                da + t * (db - da),
                ma + t * (mb - ma),
                ca || cb,
            )
        };
        Coefficients {
            cl,
            cd,
            cm,
            alpha_clamped: ac,
            re_clamped,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The NACA 4412 table at Re = 1.5e6: c_l(0°) = 0.3485 and c_l,max = 1.5816 at 17.27°,
    /// c_d,min = 0.00792 at −2.73° (ref: shared/reference/propeller.md §5; tolerance 2e-3 on c_l
    /// for the interpolation between the table's 0.606° rows).
    #[test]
    fn naca4412_table_values() {
        let mut f = CaseFiles::default();
        f.insert(
            "p.csv",
            include_bytes!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../cases/propellers/naca4412_re1.5e6_polar.csv"
            ))
            .to_vec(),
        );
        let p = Polar::from_csv(&f, "p.csv", 1.5e6).unwrap();
        let c = p.eval(0.0, 1.5e6);
        assert!((c.cl - 0.3485).abs() < 2e-3, "{c:?}");
        assert!(!c.re_clamped);
        let c = p.eval(17.27f64.to_radians(), 1.5e6);
        assert!((c.cl - 1.5816).abs() < 2e-3, "{c:?}");
        assert!(p.eval(0.0, 1e5).re_clamped);
        assert!(p.eval(40f64.to_radians(), 1.5e6).alpha_clamped);
    }
}
