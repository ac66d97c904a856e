//! Lifting-surface geometry on the beam: sections at the beam nodes and strips between them.
//!
//! Section frame (undeformed): the chord direction ĉ is body +x projected normal to the local
//! span tangent and rotated by the twist θ about the span axis ê; the normal is n̂ = ĉ × ê.
//! ê is oriented so that n̂ points up (n̂·z > 0), or to starboard (n̂·y > 0) for a vertical
//! surface, so both wings of a symmetric aircraft get the same sign conventions: positive twist
//! is nose up, and a positive angle of attack means air coming from the n̂ side of the chord.

use crate::beam::BeamGeometry;
use crate::config::SurfaceConfig;
use crate::error::{AeroError, Result};
use crate::polar::SectionPolar;
use nalgebra::{Rotation3, Unit, Vector3};

/// Orthonormal section axes: chord ĉ (LE → TE), span ê, normal n̂ = ĉ × ê.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionFrame {
    pub chord: Vector3<f64>,
    pub span: Vector3<f64>,
    pub normal: Vector3<f64>,
}

/// Section frame from a span tangent and a twist (rad, nose up positive).
pub fn section_frame(tangent: &Vector3<f64>, twist: f64) -> Result<SectionFrame> {
    let t = tangent.normalize();
    let x = Vector3::x();
    let c = x - t * x.dot(&t);
    if c.norm() < 1e-9 {
        return Err(AeroError::Config(
            "a surface's span runs along the free stream (body x): no chord direction".into(),
        ));
    }
    let c = c.normalize();
    let mut e = t;
    let n = c.cross(&e);
    let flip = if n.z.abs() > 1e-9 {
        n.z < 0.0
    } else {
        n.y < 0.0
    };
    if flip {
        e = -e;
    }
    let rot = Rotation3::from_axis_angle(&Unit::new_unchecked(e), twist);
    let chord = rot * c;
    Ok(SectionFrame {
        chord,
        span: e,
        normal: chord.cross(&e),
    })
}

/// A surface resolved against the beam geometry.
#[derive(Debug, Clone)]
pub struct Surface {
    pub name: String,
    /// Beam node of each section.
    pub nodes: Vec<usize>,
    pub chord: Vec<f64>,
    pub elastic_axis: Vec<f64>,
    /// Twist, rad.
    pub twist: Vec<f64>,
    /// Undeformed section frame at each node.
    pub frames: Vec<SectionFrame>,
    pub polar: SectionPolar,
    pub chordwise_panels: usize,
    pub spanwise_panels: usize,
    /// Camber line z/c at x/c samples (flat when empty).
    pub camber: Vec<(f64, f64)>,
}

impl Surface {
    /// Resolve a surface config: node indices against the beam, per-node values, frames, polar.
    pub fn resolve(
        cfg: &SurfaceConfig,
        geom: &BeamGeometry,
        file_text: &dyn Fn(&str) -> Result<String>,
    ) -> Result<Self> {
        let n_beam = geom.position.len();
        let name = &cfg.name;
        for (k, &i) in cfg.nodes.iter().enumerate() {
            if i >= n_beam {
                return Err(AeroError::Config(format!(
                    "surface `{name}`: nodes[{k}] = {i} does not exist (the beam has {n_beam} nodes, 0..{})",
                    n_beam.saturating_sub(1)
                )));
            }
        }
        for w in cfg.nodes.windows(2) {
            if (geom.position[w[1]] - geom.position[w[0]]).norm() < 1e-12 {
                return Err(AeroError::Config(format!(
                    "surface `{name}`: nodes {} and {} coincide (zero-width strip)",
                    w[0], w[1]
                )));
            }
        }
        let n = cfg.nodes.len();
        let chord = cfg.chord.resolve(n, name, "chord")?;
        if let Some(i) = chord.iter().position(|c| *c <= 0.0) {
            return Err(AeroError::Config(format!(
                "surface `{name}`: chord at node {} is {} (must be > 0)",
                cfg.nodes[i], chord[i]
            )));
        }
        let elastic_axis = cfg.elastic_axis.resolve(n, name, "elastic_axis")?;
        let twist: Vec<f64> = cfg
            .twist_deg
            .resolve(n, name, "twist_deg")?
            .iter()
            .map(|d| d.to_radians())
            .collect();
        let mut frames = Vec::with_capacity(n);
        // k indexes the neighbours k ± 1 as well as `twist`.
        #[allow(clippy::needless_range_loop)]
        for k in 0..n {
            let p = |j: usize| geom.position[cfg.nodes[j]];
            let tangent = if k == 0 {
                p(1) - p(0)
            } else if k == n - 1 {
                p(n - 1) - p(n - 2)
            } else {
                (p(k + 1) - p(k)).normalize() + (p(k) - p(k - 1)).normalize()
            };
            frames.push(
                section_frame(&tangent, twist[k])
                    .map_err(|e| AeroError::Config(format!("surface `{name}`: {e}")))?,
            );
        }
        let polar = SectionPolar::from_surface(cfg, file_text)?;
        let camber = match &cfg.camber_file {
            None => vec![],
            Some(f) => parse_camber(f, &file_text(f)?)?,
        };
        Ok(Surface {
            name: name.clone(),
            nodes: cfg.nodes.clone(),
            chord,
            elastic_axis,
            twist,
            frames,
            polar,
            chordwise_panels: cfg.chordwise_panels,
            spanwise_panels: cfg.spanwise_panels,
            camber,
        })
    }

    /// Number of strips (beam elements) of the surface.
    pub fn strip_count(&self) -> usize {
        self.nodes.len() - 1
    }

    /// Camber z/c at x/c (linear interpolation, zero when flat).
    pub fn camber_at(&self, xc: f64) -> f64 {
        let c = &self.camber;
        if c.is_empty() {
            return 0.0;
        }
        if xc <= c[0].0 {
            return c[0].1;
        }
        if xc >= c[c.len() - 1].0 {
            return c[c.len() - 1].1;
        }
        let i = c.partition_point(|p| p.0 <= xc);
        let (a, b) = (c[i - 1], c[i]);
        a.1 + (xc - a.0) / (b.0 - a.0) * (b.1 - a.1)
    }
}

/// Parse a camber-line CSV with columns `x_c,z_c` (header required).
pub fn parse_camber(file: &str, text: &str) -> Result<Vec<(f64, f64)>> {
    let mut out: Vec<(f64, f64)> = vec![];
    for (ln, line) in text.lines().enumerate().skip(1) {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(|s| s.trim()).collect();
        let parse = |i: usize| -> Result<f64> {
            f.get(i)
                .and_then(|s| s.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .ok_or_else(|| AeroError::Polar {
                    file: file.into(),
                    line: ln + 1,
                    message: format!("column {i} is missing or not a finite number"),
                })
        };
        let (x, z) = (parse(0)?, parse(1)?);
        if let Some(last) = out.last() {
            if x <= last.0 {
                return Err(AeroError::Polar {
                    file: file.into(),
                    line: ln + 1,
                    message: "x_c must increase strictly".into(),
                });
            }
        }
        out.push((x, z));
    }
    if out.len() < 2 {
        return Err(AeroError::Polar {
            file: file.into(),
            line: 1,
            message: "a camber line needs at least two rows".into(),
        });
    }
    Ok(out)
}
