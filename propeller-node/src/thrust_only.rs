//! `model = "thrust-only"`: each propeller is a follower thrust along its hub axis from a
//! tabulated C_T(J), and optionally the torque reaction from C_P(J).
//!
//! T = ρ·n²·D⁴·C_T(J), P = ρ·n³·D⁵·C_P(J), Q = P/(2πn), J = V/(nD), n = RPM/60
//! (`shared/reference/propeller.md` §2, JSBSim convention), with V the axial inflow: the
//! component of the air's velocity relative to the hub, (V∞ − v_hub), along −axis.

use crate::config::{defaults, Spin};
use crate::error::{config_err, PropellerError};
use crate::files::CaseFiles;
use crate::hub_loads::HubResult;
use crate::kinematics::{Mount, NodeMotion, Reference, V3};
use crate::table::Table1;
use serde::{Deserialize, Serialize};

/// `[nodes.propeller.config]` of `model = "thrust-only"`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ThrustOnlyConfig {
    /// The propellers, each at a beam node.
    pub propellers: Vec<ThrustOnlyPropeller>,
}

/// One propeller of the thrust-only model.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ThrustOnlyPropeller {
    /// Name, used in outputs and messages.
    pub name: String,
    /// Beam node the hub is attached to.
    pub node: u32,
    /// Offset from the node to the hub centre, m, undeformed body frame.
    #[serde(default = "defaults::offset")]
    pub offset: [f64; 3],
    /// Thrust direction, undeformed body frame (normalised; default forward, [-1, 0, 0]).
    #[serde(default = "defaults::axis")]
    pub axis: [f64; 3],
    /// Rotational speed, rev/min (> 0).
    pub rpm: f64,
    /// Diameter, m.
    pub diameter: f64,
    /// Sense of rotation seen from behind, looking along the thrust: "cw" or "ccw".
    #[serde(default = "defaults::spin")]
    pub spin: Spin,
    /// Inline C_T(J) table, `[[J, CT], ...]`.
    #[serde(default)]
    pub ct_table: Option<Vec<[f64; 2]>>,
    /// CSV file with columns `J` and `CT` (or J and C_T as the first two columns).
    #[serde(default)]
    pub ct_file: Option<String>,
    /// Inline C_P(J) table, `[[J, CP], ...]` (optional: no torque without it).
    #[serde(default)]
    pub cp_table: Option<Vec<[f64; 2]>>,
    /// CSV file with columns `J` and `CP`.
    #[serde(default)]
    pub cp_file: Option<String>,
    /// Apply the torque reaction −Q·(spin axis) to the node (needs a C_P table).
    #[serde(default = "defaults::torque")]
    pub torque: bool,
}

/// One configured propeller.
#[derive(Debug, Clone)]
struct Prop {
    name: String,
    mount: Mount,
    /// Revolutions per second.
    n: f64,
    diameter: f64,
    spin: f64,
    ct: Table1,
    cp: Option<Table1>,
    torque: bool,
}

/// The state that changes during a run (the warn-once flags).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct ThrustOnlyState {
    pub ct_clamp_warned: Vec<bool>,
    pub cp_clamp_warned: Vec<bool>,
}

/// The thrust-only model, configured.
#[derive(Debug, Clone)]
pub struct ThrustOnly {
    props: Vec<Prop>,
    reference: Reference,
    rho: f64,
    freestream: V3,
    pub state: ThrustOnlyState,
}

fn table_of(
    inline: &Option<Vec<[f64; 2]>>,
    file: &Option<String>,
    files: &CaseFiles,
    y_names: &[&str],
    what: &str,
) -> Result<Option<Table1>, PropellerError> {
    match (inline, file) {
        (Some(_), Some(_)) => Err(config_err(format!(
            "{what}: give either the table or the file, not both"
        ))),
        (Some(t), None) => Ok(Some(Table1::from_pairs(t, what)?)),
        (None, Some(path)) => Ok(Some(Table1::from_csv(files, path, &["j"], y_names)?)),
        (None, None) => Ok(None),
    }
}

impl ThrustOnly {
    /// Build the model; `rho` and `freestream` come from the configure request.
    pub fn new(
        cfg: &ThrustOnlyConfig,
        files: &CaseFiles,
        reference: Reference,
        rho: f64,
        freestream: V3,
    ) -> Result<ThrustOnly, PropellerError> {
        if cfg.propellers.is_empty() {
            return Err(config_err("`propellers` is empty"));
        }
        if !(rho.is_finite() && rho > 0.0) {
            return Err(config_err(format!("air density {rho} must be positive")));
        }
        let mut props = Vec::new();
        for p in &cfg.propellers {
            let what = |s: &str| format!("propeller `{}`: {s}", p.name);
            if !(p.rpm.is_finite() && p.rpm > 0.0) {
                return Err(config_err(what(&format!(
                    "rpm = {} must be positive (reverse the `spin` to turn the other way)",
                    p.rpm
                ))));
            }
            if !(p.diameter.is_finite() && p.diameter > 0.0) {
                return Err(config_err(what(&format!(
                    "diameter = {} must be positive",
                    p.diameter
                ))));
            }
            let mount = Mount::new(&p.name, p.node, p.offset, p.axis, &reference)?;
            let ct = table_of(&p.ct_table, &p.ct_file, files, &["ct", "c_t"], &what("C_T"))?
                .ok_or_else(|| config_err(what("needs `ct_table` or `ct_file`")))?;
            let cp = table_of(&p.cp_table, &p.cp_file, files, &["cp", "c_p"], &what("C_P"))?;
            if p.torque && cp.is_none() {
                tracing::info!("propeller `{}`: no C_P table, no torque reaction", p.name);
            }
            props.push(Prop {
                name: p.name.clone(),
                mount,
                n: p.rpm / 60.0,
                diameter: p.diameter,
                spin: p.spin.sign(),
                ct,
                cp,
                torque: p.torque,
            });
        }
        let k = props.len();
        Ok(ThrustOnly {
            props,
            reference,
            rho,
            freestream,
            state: ThrustOnlyState {
                ct_clamp_warned: vec![false; k],
                cp_clamp_warned: vec![false; k],
            },
        })
    }

    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// Distinct attachment nodes, in order of first appearance (one `NodalLoads` entry each).
    pub fn loaded_nodes(&self) -> Vec<usize> {
        let mut v: Vec<usize> = Vec::new();
        for p in &self.props {
            if !v.contains(&p.mount.node) {
                v.push(p.mount.node);
            }
        }
        v
    }

    pub fn propeller_count(&self) -> usize {
        self.props.len()
    }

    /// Hub loads at time `t` for the node motion `nodes`; clamp warnings go to `warnings`.
    pub fn evaluate(
        &mut self,
        t: f64,
        nodes: &[NodeMotion],
        warnings: &mut Vec<String>,
    ) -> Result<Vec<HubResult>, PropellerError> {
        if nodes.len() != self.reference.node_count() {
            return Err(PropellerError::Input(format!(
                "beam_state has {} nodes, the configured beam {}",
                nodes.len(),
                self.reference.node_count()
            )));
        }
        let mut out = Vec::with_capacity(self.props.len());
        for (k, p) in self.props.iter().enumerate() {
            let hm = p.mount.motion(nodes, &self.reference);
            // Axial inflow: air velocity relative to the hub, along −axis.
            let v_rel = self.freestream - hm.velocity;
            let v_axial = -v_rel.dot(&hm.axis);
            let nd = p.n * p.diameter;
            let j = v_axial / nd;
            let (ct, clamped) = p.ct.eval(j);
            if clamped && !self.state.ct_clamp_warned[k] {
                self.state.ct_clamp_warned[k] = true;
                let (lo, hi) = p.ct.range();
                warnings.push(format!(
                    "propeller `{}`: J = {j:.4} outside the C_T table [{lo}, {hi}], clamped (warned once)",
                    p.name
                ));
            }
            let thrust = self.rho * p.n * p.n * p.diameter.powi(4) * ct;
            let torque = match &p.cp {
                Some(cp_table) => {
                    let (cp, clamped) = cp_table.eval(j);
                    if clamped && !self.state.cp_clamp_warned[k] {
                        self.state.cp_clamp_warned[k] = true;
                        let (lo, hi) = cp_table.range();
                        warnings.push(format!(
                            "propeller `{}`: J = {j:.4} outside the C_P table [{lo}, {hi}], clamped (warned once)",
                            p.name
                        ));
                    }
                    // Q = P/(2πn), P = ρ n³ D⁵ C_P.
                    self.rho * p.n * p.n * p.diameter.powi(5) * cp / (2.0 * std::f64::consts::PI)
                }
                None => 0.0,
            };
            let force = thrust * hm.axis;
            // Reaction of the aerodynamic torque on the airframe, opposite to the spin vector.
            let torque_moment = if p.torque {
                -torque * p.spin * hm.axis
            } else {
                V3::zeros()
            };
            let moment = hm.arm.cross(&force) + torque_moment;
            let azimuth =
                (2.0 * std::f64::consts::PI * p.n * t).rem_euclid(2.0 * std::f64::consts::PI);
            out.push(HubResult {
                name: p.name.clone(),
                node: p.mount.node,
                aero_force: force,
                aero_moment: moment,
                inertial_force: V3::zeros(),
                inertial_moment: V3::zeros(),
                thrust,
                torque,
                side_force: 0.0,
                normal_force: 0.0,
                pitch_moment: 0.0,
                yaw_moment: 0.0,
                rpm: p.n * 60.0,
                azimuth,
                advance_ratio: j,
            });
        }
        Ok(out)
    }
}
