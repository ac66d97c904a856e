//! Experimental or exported data as CSV: a header line of column names whose first column is the time `t`
//! (s, uniformly sampled), then one row of numbers per sample. Blank lines and lines starting with `#` are
//! skipped; fields are comma-separated and may be quoted in the header.

use std::path::Path;

use super::{IdData, SysidError};

/// A parsed CSV file: the time column and the named data columns.
#[derive(Clone, Debug)]
pub struct CsvTable {
    /// Column names after `t`.
    pub names: Vec<String>,
    /// Time of each row, s.
    pub times: Vec<f64>,
    /// `rows[k][c]`: column c (after `t`) of row k.
    pub rows: Vec<Vec<f64>>,
}

/// Parse CSV text. Errors name the line: a header without `t` first, duplicate names, ragged rows,
/// unparsable or non-finite numbers.
pub fn parse_csv(text: &str) -> Result<CsvTable, SysidError> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| {
        let t = l.trim();
        !t.is_empty() && !t.starts_with('#')
    });
    let (hline, header) = lines.next().ok_or(SysidError::Csv {
        line: 0,
        message: "the file is empty".into(),
    })?;
    let cols: Vec<String> = header
        .split(',')
        .map(|c| c.trim().trim_matches('"').trim().to_string())
        .collect();
    if cols[0] != "t" {
        return Err(SysidError::Csv {
            line: hline + 1,
            message: format!(
                "the first column must be the time `t` in seconds, found `{}`",
                cols[0]
            ),
        });
    }
    if cols.len() < 2 {
        return Err(SysidError::Csv {
            line: hline + 1,
            message: "no data column after `t`".into(),
        });
    }
    for (a, name) in cols.iter().enumerate() {
        if name.is_empty() {
            return Err(SysidError::Csv {
                line: hline + 1,
                message: format!("column {} has no name", a + 1),
            });
        }
        if cols[..a].contains(name) {
            return Err(SysidError::Csv {
                line: hline + 1,
                message: format!("column `{name}` appears twice"),
            });
        }
    }
    let mut times = Vec::new();
    let mut rows = Vec::new();
    for (ln, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != cols.len() {
            return Err(SysidError::Csv {
                line: ln + 1,
                message: format!(
                    "{} fields, but the header has {} columns",
                    fields.len(),
                    cols.len()
                ),
            });
        }
        let mut vals = Vec::with_capacity(cols.len());
        for (c, f) in fields.iter().enumerate() {
            let v: f64 = f.parse().map_err(|_| SysidError::Csv {
                line: ln + 1,
                message: format!("column `{}`: `{f}` is not a number", cols[c]),
            })?;
            if !v.is_finite() {
                return Err(SysidError::Csv {
                    line: ln + 1,
                    message: format!("column `{}` is {v}: every value must be finite", cols[c]),
                });
            }
            vals.push(v);
        }
        times.push(vals[0]);
        rows.push(vals[1..].to_vec());
    }
    Ok(CsvTable {
        names: cols[1..].to_vec(),
        times,
        rows,
    })
}

impl CsvTable {
    /// Select inputs and outputs by column name (outputs default to every column that is not an input) into a
    /// checked, uniformly sampled record.
    pub fn select(
        &self,
        inputs: &[String],
        outputs: Option<&[String]>,
    ) -> Result<IdData, SysidError> {
        let find = |what: &'static str, name: &String| -> Result<usize, SysidError> {
            self.names
                .iter()
                .position(|n| n == name)
                .ok_or_else(|| SysidError::UnknownColumn {
                    what,
                    name: name.clone(),
                    available: self.names.join(", "),
                })
        };
        let ii: Vec<usize> = inputs
            .iter()
            .map(|n| find("input", n))
            .collect::<Result<_, _>>()?;
        let oi: Vec<usize> = match outputs {
            Some(list) => list
                .iter()
                .map(|n| find("output", n))
                .collect::<Result<_, _>>()?,
            None => (0..self.names.len()).filter(|c| !ii.contains(c)).collect(),
        };
        if ii.is_empty() {
            return Err(SysidError::MissingInputs);
        }
        if oi.is_empty() {
            return Err(SysidError::MissingOutputs);
        }
        let pick = |idx: &[usize]| -> Vec<Vec<f64>> {
            self.rows
                .iter()
                .map(|r| idx.iter().map(|&c| r[c]).collect())
                .collect()
        };
        IdData::from_times(
            &self.times,
            ii.iter().map(|&c| self.names[c].clone()).collect(),
            pick(&ii),
            oi.iter().map(|&c| self.names[c].clone()).collect(),
            pick(&oi),
        )
    }
}

/// Read a CSV file and select its inputs and outputs by name (see [`CsvTable::select`]).
pub fn load_csv(
    path: &Path,
    inputs: &[String],
    outputs: Option<&[String]>,
) -> Result<IdData, SysidError> {
    let text = std::fs::read_to_string(path).map_err(|source| SysidError::Io {
        path: path.display().to_string(),
        source,
    })?;
    parse_csv(&text)?.select(inputs, outputs)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn good_file_selects_columns() {
        let text = "# comment\nt, \"F\", y1, y2\n0.0, 1, 2, 3\n0.1, 4, 5, 6\n\n0.2, 7, 8, 9\n";
        let d = parse_csv(text)
            .unwrap()
            .select(&names(&["F"]), None)
            .unwrap();
        assert_eq!(d.output_names, names(&["y1", "y2"]));
        assert_eq!(d.inputs, vec![vec![1.0], vec![4.0], vec![7.0]]);
        assert_eq!(d.outputs[2], vec![8.0, 9.0]);
        assert!((d.dt - 0.1).abs() < 1e-15);
        let d = parse_csv(text)
            .unwrap()
            .select(&names(&["y2"]), Some(&names(&["F"])))
            .unwrap();
        assert_eq!(d.outputs, vec![vec![1.0], vec![4.0], vec![7.0]]);
    }

    #[test]
    fn bad_files_are_errors() {
        // Ragged row: line 3 has 2 fields for 3 columns.
        let e = parse_csv("t,a,b\n0,1,2\n1,2\n").unwrap_err();
        assert!(matches!(e, SysidError::Csv { line: 3, .. }), "{e}");
        // NaN.
        let e = parse_csv("t,a,b\n0,1,2\n1,NaN,2\n").unwrap_err();
        assert!(
            matches!(e, SysidError::Csv { line: 3, .. }) && e.to_string().contains("`a`"),
            "{e}"
        );
        // Not a number.
        assert!(matches!(
            parse_csv("t,a\n0,x\n"),
            Err(SysidError::Csv { line: 2, .. })
        ));
        // First column not t.
        assert!(matches!(
            parse_csv("time,a\n0,1\n"),
            Err(SysidError::Csv { line: 1, .. })
        ));
        // Unknown column names.
        let tab = parse_csv("t,a,b\n0,1,2\n1,2,3\n").unwrap();
        let e = tab.select(&names(&["F"]), None).unwrap_err();
        assert!(
            matches!(&e, SysidError::UnknownColumn { name, .. } if name == "F"),
            "{e}"
        );
        let e = tab
            .select(&names(&["a"]), Some(&names(&["c"])))
            .unwrap_err();
        assert!(
            matches!(&e, SysidError::UnknownColumn { what: "output", .. }),
            "{e}"
        );
        // Non-uniform time.
        let tab = parse_csv("t,a,b\n0,1,2\n1,2,3\n2.5,2,3\n").unwrap();
        assert!(matches!(
            tab.select(&names(&["a"]), None),
            Err(SysidError::NonUniformTime { row: 2, .. })
        ));
    }
}
