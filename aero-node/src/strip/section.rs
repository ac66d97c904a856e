//! One strip: the piece of a lifting surface over one beam element.

use crate::beam::{BeamGeometry, BeamMotion, SectionMotion};
use crate::error::{AeroError, Result};
use crate::polar::SectionPolar;
use crate::surface::{section_frame, SectionFrame, Surface};
use nalgebra::Vector3;

/// Undeformed description of a strip between beam nodes `a` and `b`.
#[derive(Debug, Clone, PartialEq)]
pub struct StripSection {
    pub a: usize,
    pub b: usize,
    /// Mean chord, m.
    pub chord: f64,
    /// Elastic-axis position, fraction of chord from the LE.
    pub elastic_axis: f64,
    /// Undeformed frame of the strip (from the element direction and the mean twist).
    pub frame: SectionFrame,
}

/// Result of evaluating one strip.
#[derive(Debug, Clone, PartialEq)]
pub struct StripSectionResult {
    /// Angle of attack at the ¾-chord point, rad.
    pub alpha: f64,
    pub cl: f64,
    pub cd: f64,
    pub cm: f64,
    /// Dynamic pressure ½ρ|V⊥|², Pa.
    pub dynamic_pressure: f64,
    /// Strip width normal to the chord, m, and chord, m.
    pub width: f64,
    pub chord: f64,
    /// Total force and moment (about the quarter-chord point `q`), body frame.
    pub force: Vector3<f64>,
    pub moment: Vector3<f64>,
    /// Quarter-chord point and elastic-axis midpoint, current.
    pub quarter_chord: Vector3<f64>,
    pub axis_point: Vector3<f64>,
    /// Current lift direction (normal to V⊥ and the span).
    pub lift_dir: Vector3<f64>,
    pub clamped: bool,
}

impl StripSection {
    /// Strips of a surface, one per consecutive node pair.
    pub fn build_all(s: &Surface, g: &BeamGeometry) -> Result<Vec<Self>> {
        let mut out = vec![];
        for k in 0..s.strip_count() {
            let (a, b) = (s.nodes[k], s.nodes[k + 1]);
            let d = g.position[b] - g.position[a];
            let twist = 0.5 * (s.twist[k] + s.twist[k + 1]);
            let frame = section_frame(&d, twist)
                .map_err(|e| AeroError::Config(format!("surface `{}`: {e}", s.name)))?;
            out.push(StripSection {
                a,
                b,
                chord: 0.5 * (s.chord[k] + s.chord[k + 1]),
                elastic_axis: 0.5 * (s.elastic_axis[k] + s.elastic_axis[k + 1]),
                frame,
            });
        }
        Ok(out)
    }

    /// Quasi-steady loads on the strip for beam motion `m`; `onflow(p)` is the air velocity
    /// (free stream plus gust) at body point p.
    pub fn evaluate(
        &self,
        g: &BeamGeometry,
        m: &BeamMotion,
        polar: &SectionPolar,
        rho: f64,
        onflow: &dyn Fn(&Vector3<f64>) -> Vector3<f64>,
    ) -> StripSectionResult {
        let sm = SectionMotion::between(g, m, self.a, self.b, 0.5);
        let c_hat = sm.direction(&self.frame.chord);
        let e_hat = sm.direction(&self.frame.span);
        let n_hat = sm.direction(&self.frame.normal);
        let c = self.chord;
        let p = sm.x; // elastic-axis midpoint (beam nodes lie on the elastic axis)
        let p34 = p + c_hat * ((0.75 - self.elastic_axis) * c);
        let q14 = p + c_hat * ((0.25 - self.elastic_axis) * c);
        // Relative air velocity at ¾ chord: onflow minus the section's own motion.
        let v = onflow(&p34) - sm.point_velocity(&p34);
        let v_perp = v - e_hat * v.dot(&e_hat);
        let speed = v_perp.norm();
        let alpha = v_perp.dot(&n_hat).atan2(v_perp.dot(&c_hat));
        let co = polar.at(alpha);
        let width = (m.position[self.b] - m.position[self.a])
            .cross(&c_hat)
            .norm();
        let q = 0.5 * rho * speed * speed;
        let (d_hat, l_hat) = if speed > 0.0 {
            let d = v_perp / speed;
            (d, d.cross(&e_hat))
        } else {
            (c_hat, n_hat)
        };
        let force = (l_hat * co.cl + d_hat * co.cd) * (q * c * width);
        let moment = e_hat * (q * c * c * width * co.cm);
        StripSectionResult {
            alpha,
            cl: co.cl,
            cd: co.cd,
            cm: co.cm,
            dynamic_pressure: q,
            width,
            chord: c,
            force,
            moment,
            quarter_chord: q14,
            axis_point: p,
            lift_dir: l_hat,
            clamped: co.clamped,
        }
    }
}

impl StripSectionResult {
    /// The share of each end node: F/2 and ½[M + (Q − x_m) × F] (moment about the node).
    pub fn node_share(&self) -> (Vector3<f64>, Vector3<f64>) {
        let f = self.force * 0.5;
        let m = (self.moment + (self.quarter_chord - self.axis_point).cross(&self.force)) * 0.5;
        (f, m)
    }
}
