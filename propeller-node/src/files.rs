//! Case files shipped in `ConfigureRequest.files`, and the small CSV reader the tables use.

use crate::error::PropellerError;
use schemas::v1;
use std::collections::BTreeMap;

/// The files the coordinator (or a driver) shipped with the configure request, by the
/// path string written in the case.
#[derive(Debug, Clone, Default)]
pub struct CaseFiles {
    files: BTreeMap<String, Vec<u8>>,
}

impl CaseFiles {
    /// Files of a configure request.
    pub fn from_request(req: &v1::ConfigureRequest) -> Self {
        let files = req
            .files
            .iter()
            .map(|f| (f.path.clone(), f.content.clone()))
            .collect();
        CaseFiles { files }
    }

    /// Add a file (drivers that read the case from disk).
    pub fn insert(&mut self, path: impl Into<String>, content: Vec<u8>) {
        self.files.insert(path.into(), content);
    }

    /// The text of file `path`, or an error naming it.
    pub fn text(&self, path: &str) -> Result<&str, PropellerError> {
        let bytes = self.files.get(path).ok_or_else(|| PropellerError::File {
            path: path.to_string(),
            msg: "not shipped with the configure request (is the key's name ending in `_file`?)"
                .into(),
        })?;
        std::str::from_utf8(bytes).map_err(|e| PropellerError::File {
            path: path.to_string(),
            msg: format!("not UTF-8 text: {e}"),
        })
    }
}

/// A numeric CSV table: optional header row, then rows of numbers.
#[derive(Debug, Clone)]
pub struct Csv {
    /// Column names (lower-cased, trimmed), empty if the file has no header.
    pub header: Vec<String>,
    /// Numeric rows, each with the same number of columns.
    pub rows: Vec<Vec<f64>>,
}

impl Csv {
    /// Parse CSV text. Blank lines and lines starting with `#` are skipped. The first
    /// non-comment line is a header if any of its cells is not a number.
    pub fn parse(text: &str, path: &str) -> Result<Csv, PropellerError> {
        let mut header = Vec::new();
        let mut rows: Vec<Vec<f64>> = Vec::new();
        let mut first = true;
        for (lineno, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            let parsed: Result<Vec<f64>, _> = cells.iter().map(|c| c.parse::<f64>()).collect();
            match parsed {
                Ok(vals) => {
                    if let Some(bad) = vals.iter().position(|v| !v.is_finite()) {
                        return Err(PropellerError::File {
                            path: path.into(),
                            msg: format!("line {}: column {} is not finite", lineno + 1, bad + 1),
                        });
                    }
                    if let Some(r0) = rows.first() {
                        if r0.len() != vals.len() {
                            return Err(PropellerError::File {
                                path: path.into(),
                                msg: format!(
                                    "line {}: {} columns, expected {}",
                                    lineno + 1,
                                    vals.len(),
                                    r0.len()
                                ),
                            });
                        }
                    }
                    rows.push(vals);
                }
                Err(_) if first => {
                    header = cells.iter().map(|c| c.to_lowercase()).collect();
                }
                Err(_) => {
                    return Err(PropellerError::File {
                        path: path.into(),
                        msg: format!("line {}: not a row of numbers: `{line}`", lineno + 1),
                    })
                }
            }
            first = false;
        }
        if rows.is_empty() {
            return Err(PropellerError::File {
                path: path.into(),
                msg: "no data rows".into(),
            });
        }
        Ok(Csv { header, rows })
    }

    /// Index of the first column whose header is one of `names` (case-insensitive).
    pub fn column(&self, names: &[&str]) -> Option<usize> {
        self.header
            .iter()
            .position(|h| names.iter().any(|n| h == &n.to_lowercase()))
    }

    /// The values of column `j`.
    pub fn col(&self, j: usize) -> Vec<f64> {
        self.rows.iter().map(|r| r[j]).collect()
    }
}
