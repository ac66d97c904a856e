//! Reading the structure's part of a case file for the standalone drivers, and the modal
//! report they print.
//!
//! Only `[nodes.structure]` (`model`, `config`) and `[environment].gravity` are read; every other
//! table belongs to the coordinator or the other nodes and is tolerated.

use crate::config::{BeamModel, ConfigError, StructureConfig};
use crate::linear::{LinearBeam, LinearError, Mode};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Why a case could not be used.
#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    /// The file cannot be read.
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    /// The file is not valid TOML or lacks `[nodes.structure]`.
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    /// The structure config is refused.
    #[error("{path}: [nodes.structure.config]: {source}")]
    Config { path: String, source: ConfigError },
    /// The linear model failed.
    #[error("{path}: {source}")]
    Linear { path: String, source: LinearError },
}

#[derive(Deserialize)]
struct CaseTop {
    #[serde(default)]
    environment: Option<Environment>,
    nodes: Nodes,
}

#[derive(Deserialize)]
struct Environment {
    #[serde(default)]
    gravity: Option<[f64; 3]>,
}

#[derive(Deserialize)]
struct Nodes {
    structure: StructureNode,
}

#[derive(Deserialize)]
struct StructureNode {
    model: String,
    config: toml::Value,
}

/// The structure's part of a case.
#[derive(Debug, Clone)]
pub struct StructureCase {
    /// `[nodes.structure].model`.
    pub model: String,
    /// `[nodes.structure.config]`, parsed.
    pub config: StructureConfig,
    /// `[environment].gravity`, body frame, m/s² (zero when absent).
    pub gravity: [f64; 3],
}

impl StructureCase {
    /// Parse case text; `path` is used in messages.
    pub fn from_str(text: &str, path: &str) -> Result<Self, CaseError> {
        let top: CaseTop = toml::from_str(text).map_err(|e| CaseError::Parse {
            path: path.into(),
            message: e.to_string(),
        })?;
        let config_text =
            toml::to_string(&top.nodes.structure.config).map_err(|e| CaseError::Parse {
                path: path.into(),
                message: format!("[nodes.structure.config]: {e}"),
            })?;
        let config =
            StructureConfig::from_toml_str(&config_text).map_err(|source| CaseError::Config {
                path: path.into(),
                source,
            })?;
        Ok(StructureCase {
            model: top.nodes.structure.model,
            config,
            gravity: top.environment.and_then(|e| e.gravity).unwrap_or([0.0; 3]),
        })
    }

    /// Read and parse a case file.
    pub fn load(path: &Path) -> Result<Self, CaseError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| CaseError::Io {
            path: p.clone(),
            source,
        })?;
        Self::from_str(&text, &p)
    }

    /// The linear finite-element model of the case's beam.
    pub fn linear_beam(&self, path: &str) -> Result<LinearBeam, CaseError> {
        let model =
            BeamModel::from_config(&self.config.beam).map_err(|source| CaseError::Config {
                path: path.into(),
                source,
            })?;
        LinearBeam::new(model, self.config.linear).map_err(|source| CaseError::Linear {
            path: path.into(),
            source,
        })
    }
}

/// One mode in the JSON report.
#[derive(Debug, Serialize)]
pub struct ModeReport {
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Circular frequency, rad/s.
    pub omega_rad_s: f64,
    /// "bending" (out-of-plane), "torsion", "in-plane" or "extension": the dominant strain energy.
    #[serde(rename = "type")]
    pub mode_type: String,
    /// Strain-energy fractions.
    pub energy: EnergyReport,
    /// Mass-normalised shape (φᵀMφ = 1), per node, body frame.
    pub shape: ShapeReport,
}

/// Strain-energy fractions of a mode.
#[derive(Debug, Serialize)]
pub struct EnergyReport {
    pub extension: f64,
    pub torsion: f64,
    pub bending: f64,
    pub in_plane: f64,
}

/// Nodal displacements (m per unit modal coordinate) and rotations (rad).
#[derive(Debug, Serialize)]
pub struct ShapeReport {
    pub displacement: Vec<[f64; 3]>,
    pub rotation: Vec<[f64; 3]>,
}

/// The modal report of the driver.
#[derive(Debug, Serialize)]
pub struct ModalReport {
    /// Model that computed the modes.
    pub model: String,
    /// Number of beam nodes.
    pub nodes: usize,
    /// Shape normalisation.
    pub normalisation: &'static str,
    /// Modes, ascending in frequency.
    pub modes: Vec<ModeReport>,
}

impl ModalReport {
    /// Build the report of a set of modes.
    pub fn new(model: &str, nodes: usize, modes: &[Mode]) -> Self {
        ModalReport {
            model: model.into(),
            nodes,
            normalisation: "mass (phi^T M phi = 1)",
            modes: modes
                .iter()
                .map(|m| ModeReport {
                    frequency_hz: m.frequency_hz(),
                    omega_rad_s: m.omega,
                    mode_type: m.mode_type().label().into(),
                    energy: EnergyReport {
                        extension: m.energy[0],
                        torsion: m.energy[1],
                        bending: m.energy[2],
                        in_plane: m.energy[3],
                    },
                    shape: ShapeReport {
                        displacement: (0..nodes).map(|i| m.displacement(i)).collect(),
                        rotation: (0..nodes).map(|i| m.rotation(i)).collect(),
                    },
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_modal_report_has_the_driver_json_shape() {
        // The driver's JSON: { "modes": [ { "frequency_hz", "type", "shape": { "displacement",
        // "rotation" } } ], "nodes": n }. Checked on the Patil wing, whose first mode is the first
        // flatwise bending at 0.35696 Hz (ref: shared/reference/benchmarks.md §1.2; 0.5 %),
        // deflecting most at the tip.
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../cases/patil-hale-wing.toml");
        let case = StructureCase::load(&path).expect("loads");
        let beam = case.linear_beam("patil").expect("builds");
        let modes = beam.modes(3).expect("modes");
        let report = ModalReport::new("linear-modal", beam.model.node_count(), &modes);
        let v = serde_json::to_value(&report).expect("serialises");
        assert_eq!(v["nodes"], 33);
        let m0 = &v["modes"][0];
        let f = m0["frequency_hz"].as_f64().expect("frequency");
        assert!((f - 0.35696).abs() < 0.005 * 0.35696, "{f}");
        assert_eq!(m0["type"], "bending");
        let disp = m0["shape"]["displacement"]
            .as_array()
            .expect("displacement");
        assert_eq!(disp.len(), 33);
        assert_eq!(
            m0["shape"]["rotation"].as_array().map(|a| a.len()),
            Some(33)
        );
        let z = |i: usize| disp[i][2].as_f64().unwrap_or(f64::NAN).abs();
        assert!(z(32) > z(16) && z(16) > z(1) && z(0) == 0.0);
    }

    #[test]
    fn other_tables_are_tolerated_and_errors_name_the_file() {
        let text = "[run]\nname = \"x\"\n[nodes.aero]\nmodel = \"strip\"\nwhatever = 1\n\
                    [nodes.structure]\nmodel = \"linear-modal\"\n[nodes.structure.config]\n\
                    [[nodes.structure.config.beam.sections]]\nname = \"s\"\nea = 1.0\ngj = 1.0\n\
                    ei_oop = 1.0\nei_ip = 1.0\n[[nodes.structure.config.beam.masses]]\nname = \"m\"\nm = 1.0\n\
                    [[nodes.structure.config.beam.members]]\nname = \"a\"\nend = [0.0, 1.0, 0.0]\n\
                    elements = 2\nsection = \"s\"\nmass = \"m\"\n";
        let case = StructureCase::from_str(text, "x.toml").expect("parses");
        assert_eq!(case.model, "linear-modal");
        assert_eq!(case.config.modes, 10);
        let bad = text.replace("elements = 2", "elements = 2\ncolour = 3");
        let e = StructureCase::from_str(&bad, "x.toml")
            .expect_err("unknown key")
            .to_string();
        assert!(e.contains("x.toml") && e.contains("colour"), "{e}");
    }
}
