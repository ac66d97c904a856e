//! Static aeroelastic trim before step 0 (`[trim]` in the case): fixed-point iterations in the
//! Gauss–Seidel order, each node answering with its steady response — the lifting surfaces'
//! steady loads on the current geometry (without the propellers' particles unless
//! `slipstream = true`: the slipstream is periodic, not steady), the propellers' steady hub
//! loads, the beam's static equilibrium under all of them and gravity. The loads are
//! under-relaxed between iterations; the trim has converged when no beam node moves more than
//! the tolerance. Every trim query and reply is recorded on the `<role>/trim/...` channels at
//! t0, and the node states the trim leaves are where step 0 starts.

use super::{Interrupted, Run};
use anyhow::{anyhow, bail, Result};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use schemas::keys::Verb;
use schemas::v1;
use std::collections::BTreeMap;

/// How far apart two beam states are: the largest distance between a node's two positions,
/// and the largest angle between its two orientations (rad), each with its node.
struct Change {
    distance: (f64, usize),
    angle: (f64, usize),
}

fn change(a: &v1::BeamState, b: &v1::BeamState) -> Change {
    fn largest(d: impl Iterator<Item = f64>) -> (f64, usize) {
        d.enumerate().fold(
            (0.0, 0),
            |best, (i, d)| if d > best.0 { (d, i) } else { best },
        )
    }
    let unit = |q: &[f64]| UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
    Change {
        distance: largest(
            a.position
                .chunks_exact(3)
                .zip(b.position.chunks_exact(3))
                .map(|(p, q)| {
                    (Vector3::from_column_slice(p) - Vector3::from_column_slice(q)).norm()
                }),
        ),
        angle: largest(
            a.orientation
                .chunks_exact(4)
                .zip(b.orientation.chunks_exact(4))
                .map(|(p, q)| unit(p).angle_to(&unit(q))),
        ),
    }
}

/// `prev + ω·(new − prev)` entry by entry where both load sets have the same layout
/// (source, nodes, frame, kind); an entry without a match is taken as it is.
fn relax(new: &mut [v1::NodalLoads], prev: &[v1::NodalLoads], omega: f64) {
    for l in new.iter_mut() {
        let Some(p) = prev.iter().find(|p| {
            p.source == l.source
                && p.node == l.node
                && p.frame == l.frame
                && p.kind == l.kind
                && p.force.len() == l.force.len()
                && p.moment.len() == l.moment.len()
        }) else {
            continue;
        };
        for (x, x0) in l.force.iter_mut().zip(&p.force) {
            *x = x0 + omega * (*x - x0);
        }
        for (x, x0) in l.moment.iter_mut().zip(&p.moment) {
            *x = x0 + omega * (*x - x0);
        }
    }
}

impl Run<'_> {
    /// Trim to the static aeroelastic equilibrium, if the case asks for it.
    pub(super) fn trim(&mut self) -> Result<()> {
        let Some(settings) = self.case.case.trim.clone() else {
            return Ok(());
        };
        for role in self.roles() {
            let d = &self.nodes[role].description;
            if !d.capabilities.as_ref().is_some_and(|c| c.can_trim) {
                bail!(
                    "{}: [trim] asks for a static trim, but the {role} node's model `{}` cannot trim: \
                     remove [trim] or give the {role} node a model that can",
                    self.case.path.display(),
                    d.model
                );
            }
        }
        let started = std::time::Instant::now();
        let run = &self.case.case.run;
        let (t0, dt) = (run.t0, run.dt);
        let request = |run_id: &str, k: u32, inputs: v1::Exchange| v1::StepRequest {
            run_id: run_id.to_string(),
            step: k as u64,
            t: t0,
            dt,
            iteration: k,
            inputs: Some(inputs),
        };
        let initial = self
            .coupling
            .beam
            .clone()
            .ok_or_else(|| anyhow!("trim: the structure has given no initial beam_state"))?;
        let mut relaxed: Option<Vec<v1::NodalLoads>> = None;
        let mut moves = Vec::new();
        let mut converged = false;
        for k in 0..settings.max_iterations {
            if let Some(sig) = runtime::signals::received() {
                return Err(Interrupted(
                    format!("interrupted by {sig} at trim iteration {k}, before step 0"),
                    t0,
                )
                .into());
            }
            if self.nodes.contains_key("aero") {
                let mut inputs = self.aero_inputs();
                if !settings.slipstream {
                    inputs.particles = None;
                }
                let req = request(&self.run_id, k, inputs);
                self.coupling.aero = self.call_node("aero", Verb::Trim, req)?;
            }
            if self.nodes.contains_key("propeller") {
                let req = request(&self.run_id, k, self.propeller_inputs());
                self.coupling.propeller = self.call_node("propeller", Verb::Trim, req)?;
            }
            let mut inputs = self.structure_inputs(0);
            if let Some(prev) = &relaxed {
                relax(&mut inputs.loads, prev, settings.relaxation);
            }
            relaxed = Some(inputs.loads.clone());
            let out = self.call_node("structure", Verb::Trim, request(&self.run_id, k, inputs))?;
            let next = out.beam_state.ok_or_else(|| {
                anyhow!("the structure node's reply to trim iteration {k} has no beam_state")
            })?;
            let c = change(self.coupling.beam.as_ref().unwrap_or(&initial), &next);
            moves.push((c.distance.0, c.angle.0));
            eprintln!(
                "slipstream: trim iteration {k}: largest move {:.3e} m (node {}), turn {:.3e} rad (node {})",
                c.distance.0, c.distance.1, c.angle.0, c.angle.1
            );
            self.coupling.beam = Some(next);
            if c.distance.0 <= settings.tolerance_m && c.angle.0 <= settings.tolerance_rad {
                converged = true;
                break;
            }
        }
        let total = change(&initial, self.coupling.beam.as_ref().unwrap_or(&initial));
        let (deflection, node) = total.distance;
        let mut meta = BTreeMap::new();
        let wall = started.elapsed().as_secs_f64();
        meta.insert("iterations".into(), moves.len().to_string());
        meta.insert("wall_s".into(), format!("{wall:.3}"));
        meta.insert("converged".into(), converged.to_string());
        meta.insert("tolerance_m".into(), format!("{:e}", settings.tolerance_m));
        meta.insert(
            "tolerance_rad".into(),
            format!("{:e}", settings.tolerance_rad),
        );
        meta.insert("relaxation".into(), settings.relaxation.to_string());
        let column = |f: fn(&(f64, f64)) -> f64| {
            let v: Vec<String> = moves.iter().map(|m| format!("{:.6e}", f(m))).collect();
            v.join(" ")
        };
        meta.insert("moves_m".into(), column(|m| m.0));
        meta.insert("turns_rad".into(), column(|m| m.1));
        meta.insert("largest_deflection_m".into(), format!("{deflection:.6e}"));
        meta.insert("largest_deflection_node".into(), node.to_string());
        meta.insert(
            "largest_rotation_rad".into(),
            format!("{:.6e}", total.angle.0),
        );
        meta.insert("largest_rotation_node".into(), total.angle.1.to_string());
        self.recorder.metadata(recordings::TRIM_METADATA, meta)?;
        self.recorder.flush()?;
        if !converged {
            let last = moves.last().copied().unwrap_or((f64::NAN, f64::NAN));
            bail!(
                "{}: [trim] did not converge in {} iterations: the last one moved a beam node by \
                 {:.3e} m and turned one by {:.3e} rad (tolerances {:e} m, {:e} rad); raise \
                 max_iterations or lower relaxation",
                self.case.path.display(),
                settings.max_iterations,
                last.0,
                last.1,
                settings.tolerance_m,
                settings.tolerance_rad
            );
        }
        eprintln!(
            "slipstream: trimmed in {} iterations ({wall:.1} s): largest deflection {deflection:.4} m (node {node}), \
             largest rotation {:.4} rad (node {})",
            moves.len(),
            total.angle.0,
            total.angle.1
        );
        Ok(())
    }
}
