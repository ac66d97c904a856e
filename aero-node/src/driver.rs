//! Standalone drivers' case reading: the aero node's table plus a driver-only table giving the
//! beam geometry and a prescribed rigid motion (in a coupled run the structure supplies both).
//!
//! ```toml
//! [run]                       # read by the drivers: dt, and steps or t_end (t0 = 0)
//! dt = 0.00179
//! t_end = 0.5
//! [environment]               # free stream (body frame) and density
//! freestream = [14.0, 0.0, 0.0]
//! air_density = 1.225
//! [nodes.aero]
//! model = "uvlm"
//! [nodes.aero.config]         # AeroConfig, shipped to the node as TOML
//! ...
//! [aero_driver]               # drivers only (DriverConfig)
//! beam_nodes = [[0, 0, 0], [0, 0.1, 0], ...]
//! motion = { kind = "pitch", amplitude_deg = 1.0, frequency_hz = 2.0 }
//! ```

use crate::beam::{BeamGeometry, BeamMotion};
use crate::error::{AeroError, Result};
use nalgebra::{UnitQuaternion, Vector3};
use serde::Deserialize;
use std::collections::HashMap;
use std::path::Path;

/// The driver-only table `[aero_driver]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverConfig {
    /// Undeformed beam node positions, body frame, m (identity orientations).
    pub beam_nodes: Vec<[f64; 3]>,
    /// Prescribed rigid motion of the whole beam for `unsteady`.
    #[serde(default)]
    pub motion: Motion,
}

/// A prescribed rigid motion about the body origin.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Motion {
    /// `none`, `plunge` (z = A·sin 2πft, amplitude in m) or `pitch` (θ = A·sin 2πft about +y,
    /// nose up, amplitude in degrees).
    #[serde(default)]
    pub kind: MotionKind,
    #[serde(default)]
    pub amplitude: f64,
    #[serde(default)]
    pub amplitude_deg: f64,
    #[serde(default)]
    pub frequency_hz: f64,
}

/// Kind of prescribed motion.
#[derive(Debug, Clone, Copy, Deserialize, Default, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum MotionKind {
    #[default]
    None,
    Plunge,
    Pitch,
}

/// Everything a driver needs from a case file.
pub struct DriverCase {
    pub model: String,
    pub config_toml: String,
    pub files: HashMap<String, Vec<u8>>,
    pub freestream: Vector3<f64>,
    pub air_density: f64,
    pub dt: f64,
    pub steps: u64,
    pub driver: DriverConfig,
    pub geometry: BeamGeometry,
}

fn collect_files(v: &toml::Value, dir: &Path, out: &mut HashMap<String, Vec<u8>>) -> Result<()> {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                if let (true, toml::Value::String(p)) = (k.ends_with("_file"), x) {
                    let path = dir.join(p);
                    let bytes = std::fs::read(&path).map_err(|e| {
                        AeroError::Config(format!(
                            "cannot read `{}` (key `{k}`): {e}",
                            path.display()
                        ))
                    })?;
                    out.insert(p.clone(), bytes);
                } else {
                    collect_files(x, dir, out)?;
                }
            }
        }
        toml::Value::Array(a) => {
            for x in a {
                collect_files(x, dir, out)?;
            }
        }
        _ => {}
    }
    Ok(())
}

fn num(t: &toml::Value, path: &[&str]) -> Option<f64> {
    let mut v = t;
    for p in path {
        v = v.get(p)?;
    }
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

impl DriverCase {
    /// Read a case file for the standalone drivers.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            AeroError::Config(format!("cannot read case `{}`: {e}", path.display()))
        })?;
        let v: toml::Value = toml::from_str(&text)
            .map_err(|e| AeroError::Config(format!("case `{}`: {e}", path.display())))?;
        let aero = v
            .get("nodes")
            .and_then(|n| n.get("aero"))
            .ok_or_else(|| AeroError::Config("case has no [nodes.aero] table".into()))?;
        let model = aero
            .get("model")
            .and_then(|m| m.as_str())
            .ok_or_else(|| AeroError::Config("[nodes.aero] has no `model`".into()))?
            .to_string();
        let cfg = aero
            .get("config")
            .ok_or_else(|| AeroError::Config("case has no [nodes.aero.config] table".into()))?;
        let config_toml = toml::to_string(cfg).map_err(|e| AeroError::Config(e.to_string()))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let mut files = HashMap::new();
        collect_files(cfg, dir, &mut files)?;
        let env = if v.get("environment").is_some() {
            "environment"
        } else {
            "flow"
        };
        let fs = v
            .get(env)
            .and_then(|f| f.get("freestream"))
            .and_then(|a| a.as_array())
            .ok_or_else(|| {
                AeroError::Config("case has no [environment] freestream = [u, v, w]".into())
            })?;
        let fsv: Vec<f64> = fs
            .iter()
            .filter_map(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)))
            .collect();
        if fsv.len() != 3 {
            return Err(AeroError::Config(
                "[environment] freestream must have 3 numbers".into(),
            ));
        }
        let air_density = num(&v, &[env, "air_density"])
            .ok_or_else(|| AeroError::Config("case has no [environment] air_density".into()))?;
        let dt = num(&v, &["run", "dt"]).unwrap_or(0.0);
        let steps = match (num(&v, &["run", "steps"]), num(&v, &["run", "t_end"])) {
            (Some(n), _) => n as u64,
            (None, Some(te)) if dt > 0.0 => (te / dt).round() as u64,
            _ => 0,
        };
        let driver: DriverConfig = v
            .get("aero_driver")
            .ok_or_else(|| {
                AeroError::Config(
                    "case has no [aero_driver] table (beam_nodes for the standalone drivers)"
                        .into(),
                )
            })?
            .clone()
            .try_into()
            .map_err(|e: toml::de::Error| AeroError::Config(format!("[aero_driver]: {e}")))?;
        let pts: Vec<Vector3<f64>> = driver
            .beam_nodes
            .iter()
            .map(|p| Vector3::new(p[0], p[1], p[2]))
            .collect();
        Ok(DriverCase {
            model,
            config_toml,
            files,
            freestream: Vector3::new(fsv[0], fsv[1], fsv[2]),
            air_density,
            dt,
            steps,
            geometry: BeamGeometry::from_points(&pts),
            driver,
        })
    }
}

impl Motion {
    /// Beam motion at time t.
    pub fn at(&self, g: &BeamGeometry, t: f64) -> BeamMotion {
        let w = 2.0 * std::f64::consts::PI * self.frequency_hz;
        let (s, c) = (w * t).sin_cos();
        let mut m = BeamMotion::at_rest(g);
        match self.kind {
            MotionKind::None => {}
            MotionKind::Plunge => {
                for i in 0..m.len() {
                    m.position[i].z += self.amplitude * s;
                    m.velocity[i].z = self.amplitude * w * c;
                }
            }
            MotionKind::Pitch => {
                let a = self.amplitude_deg.to_radians();
                let q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), a * s);
                let om = Vector3::new(0.0, a * w * c, 0.0);
                for i in 0..m.len() {
                    m.position[i] = q * g.position[i];
                    m.orientation[i] = q * g.orientation[i];
                    m.velocity[i] = om.cross(&m.position[i]);
                    m.angular_velocity[i] = om;
                }
            }
        }
        m
    }
}
