//! Quasi-steady strip theory on the beam (model `"strip"`).
//!
//! Each beam element of a surface carries one strip. The angle of attack is taken from the
//! relative air velocity at the three-quarter-chord point, so the section rotation, the plunge
//! velocity and the pitch-rate term (½ − a)·b·θ̇/U all enter (quasi-steady thin-aerofoil theory,
//! Theodorsen's C(k) = 1; Bisplinghoff, Ashley & Halfman §5-6):
//!   α = atan2(V⊥·n̂, V⊥·ĉ),  V = U∞ + w_gust − v(¾c),  V⊥ = V − (V·ê)ê.
//! Section loads per unit span, with q = ½ρ|V⊥|²:
//!   L' = q·c·c_l(α) along ê × … (normal to V⊥ and ê),  D' = q·c·c_d(α) along V⊥,
//!   M' = q·c²·c_m(α) about ê at the quarter chord.
//! A strip's force F and moment M (at the quarter-chord point Q) are split to its two end
//! nodes: F/2 each, and M_a = M_b = ½[M + (Q − x_m) × F] with x_m the strip's elastic-axis
//! midpoint, so the total force and the total moment about any point are preserved.

mod section;

pub use section::{StripSection, StripSectionResult};

use crate::beam::{BeamGeometry, BeamMotion};
use crate::config::{AeroConfig, GustConfig};
use crate::error::Result;
use crate::nodal::NodalLoadSet;
use crate::surface::Surface;
use nalgebra::Vector3;

/// The strip model: surfaces resolved on the beam, and the flow.
#[derive(Debug, Clone)]
pub struct StripModel {
    pub geometry: BeamGeometry,
    pub surfaces: Vec<Surface>,
    /// Strips of each surface.
    pub strips: Vec<Vec<StripSection>>,
    pub freestream: Vector3<f64>,
    pub air_density: f64,
    pub gust: Option<GustConfig>,
}

/// Loads and section data of one evaluation.
#[derive(Debug, Clone)]
pub struct StripResult {
    pub loads: NodalLoadSet,
    /// Section results per surface, per strip.
    pub sections: Vec<Vec<StripSectionResult>>,
    /// Whether any strip of each surface reached an α outside its polar (clamped).
    pub clamped: Vec<bool>,
}

impl StripModel {
    /// Build from a config, the undeformed beam and the flow.
    pub fn new(
        cfg: &AeroConfig,
        geometry: BeamGeometry,
        freestream: Vector3<f64>,
        air_density: f64,
        file_text: &dyn Fn(&str) -> Result<String>,
    ) -> Result<Self> {
        let mut surfaces = vec![];
        let mut strips = vec![];
        for s in &cfg.surfaces {
            let surf = Surface::resolve(s, &geometry, file_text)?;
            strips.push(StripSection::build_all(&surf, &geometry)?);
            surfaces.push(surf);
        }
        Ok(StripModel {
            geometry,
            surfaces,
            strips,
            freestream,
            air_density,
            gust: cfg.gust.clone(),
        })
    }

    /// Evaluate the loads for the beam motion `m` at time `t` since the start (for the gust).
    pub fn evaluate(&self, m: &BeamMotion, t: f64) -> StripResult {
        let mut loads = NodalLoadSet::zeros(self.geometry.position.len());
        let mut sections = Vec::with_capacity(self.surfaces.len());
        let mut clamped = vec![false; self.surfaces.len()];
        let u = self.freestream.norm();
        for (k, (surf, strips)) in self.surfaces.iter().zip(&self.strips).enumerate() {
            let mut res = Vec::with_capacity(strips.len());
            for st in strips {
                let onflow = |p: &Vector3<f64>| {
                    let g = self
                        .gust
                        .as_ref()
                        .map(|g| Vector3::from(g.velocity([p.x, p.y, p.z], t, u)))
                        .unwrap_or_else(Vector3::zeros);
                    self.freestream + g
                };
                let r = st.evaluate(&self.geometry, m, &surf.polar, self.air_density, &onflow);
                clamped[k] |= r.clamped;
                let (fa, ma) = r.node_share();
                loads.add(st.a, fa, ma);
                loads.add(st.b, fa, ma);
                res.push(r);
            }
            sections.push(res);
        }
        StripResult {
            loads,
            sections,
            clamped,
        }
    }
}
