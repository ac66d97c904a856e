//! Shedding (paper eq. 12): the newest wake sheet between each blade's lifting line and where
//! the air has carried the previous one, as particles of α = Γ·Δl spaced ≤ σ/overlap.

use super::LlVvp;
use crate::kinematics::V3;
use crate::rotor::BladePose;
use crate::vpm::particles::Particles;

/// The path of a trailing vortex line over one sub-step: from a lifting-line node `from` (now)
/// back to where the air has carried the node of the sub-step before (`to`), as the helix the
/// node swept, not its chord. Cylindrical coordinates about the hub axis (axial x, radius r,
/// azimuth) are interpolated linearly, so the arc keeps the radius and the azimuth the blade turned
/// through; the chord would enclose only sin Δψ/Δψ of the swept sector, and the wake would carry
/// that fraction of the blade's thrust as impulse (6.5 % less at Δψ = 36°, the X-HALE sub-step).
struct HelicalArc {
    hub: V3,
    axis: V3,
    x: [f64; 2],
    r: [f64; 2],
    /// Unit radial direction at `from` and the one a quarter turn ahead about `axis`.
    e: [V3; 2],
    /// Azimuth from `from` to `to` about `axis`, rad, in (−π, π].
    phi: f64,
}

impl HelicalArc {
    fn new(hub: V3, axis: V3, from: V3, to: V3) -> HelicalArc {
        let split = |p: V3| {
            let v = p - hub;
            let x = v.dot(&axis);
            (x, v - x * axis)
        };
        let (x0, v0) = split(from);
        let (x1, v1) = split(to);
        let r0 = v0.norm();
        let e0 = if r0 > 0.0 { v0 / r0 } else { V3::zeros() };
        let e1 = axis.cross(&e0);
        let phi = if r0 > 0.0 && v1.norm() > 0.0 {
            v1.dot(&e1).atan2(v1.dot(&e0))
        } else {
            0.0
        };
        HelicalArc {
            hub,
            axis,
            x: [x0, x1],
            r: [r0, v1.norm()],
            e: [e0, e1],
            phi,
        }
    }

    /// The point at fraction s ∈ [0, 1] of the way from `from` to `to`.
    fn at(&self, s: f64) -> V3 {
        let x = self.x[0] + s * (self.x[1] - self.x[0]);
        let r = self.r[0] + s * (self.r[1] - self.r[0]);
        let (sn, cs) = (s * self.phi).sin_cos();
        self.hub + x * self.axis + r * (cs * self.e[0] + sn * self.e[1])
    }

    /// Length of the arc (as the 16-piece polygon: within 1e-4 for |φ| ≤ π/2).
    fn length(&self) -> f64 {
        (0..16)
            .map(|q| (self.at((q + 1) as f64 / 16.0) - self.at(q as f64 / 16.0)).norm())
            .sum()
    }
}

fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

impl LlVvp {
    /// The newest wake sheet between each blade's lifting line and its old line (eq. 12): shed
    /// vorticity (Γ_old − Γ) along the old line, trailing (Γ_{j−1} − Γ_j) from node to old node.
    pub(super) fn sheet(
        &self,
        poses: &[BladePose],
        lines: &[Vec<Vec<[f64; 3]>>],
        old: &[Vec<Vec<[f64; 3]>>],
        gamma_old: &[Vec<Vec<f64>>],
        gamma: &[Vec<Vec<f64>>],
        min_overlap: &mut f64,
    ) -> Particles {
        let sigma = self.cfg.core_radius;
        let hmax = sigma / self.cfg.overlap;
        let mut new = Particles::default();
        // Across the sheet the trailing lines are a segment apart: σ/Δr counts too.
        for rot in &self.rotors {
            for st in &rot.stations {
                *min_overlap = min_overlap.min(sigma / (st.r_b - st.r_a));
            }
        }
        let put = |a: [f64; 3],
                   b: [f64; 3],
                   g: f64,
                   owner: u32,
                   new: &mut Particles,
                   min_overlap: &mut f64| {
            let d = sub(&b, &a);
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if len == 0.0 || g == 0.0 {
                return;
            }
            let n = ((len / hmax).ceil() as usize).clamp(1, 200);
            let hh = len / n as f64;
            *min_overlap = min_overlap.min(sigma / hh);
            for q in 0..n {
                let s = (q as f64 + 0.5) / n as f64;
                new.push(
                    [a[0] + s * d[0], a[1] + s * d[1], a[2] + s * d[2]],
                    [
                        g * d[0] / n as f64,
                        g * d[1] / n as f64,
                        g * d[2] / n as f64,
                    ],
                    sigma,
                    owner,
                );
            }
        };
        for (ri, (rot, pose)) in self.rotors.iter().zip(poses).enumerate() {
            let owner = ri as u32;
            let ns = rot.stations.len();
            let put_arc =
                |a: [f64; 3], b: [f64; 3], g: f64, new: &mut Particles, min_overlap: &mut f64| {
                    if g == 0.0 {
                        return;
                    }
                    let arc = HelicalArc::new(pose.hub, pose.x_h, V3::from(a), V3::from(b));
                    let length = arc.length();
                    if length == 0.0 {
                        return;
                    }
                    let n = ((length / hmax).ceil() as usize).clamp(1, 200);
                    for q in 0..n {
                        let (p0, p1) = (
                            arc.at(q as f64 / n as f64),
                            arc.at((q + 1) as f64 / n as f64),
                        );
                        let d = p1 - p0;
                        *min_overlap = min_overlap.min(sigma / d.norm());
                        let x = arc.at((q as f64 + 0.5) / n as f64);
                        new.push([x.x, x.y, x.z], [g * d.x, g * d.y, g * d.z], sigma, owner);
                    }
                };
            for b in 0..rot.blades {
                let g = &gamma[ri][b];
                for k in 0..ns {
                    put(
                        old[ri][b][k],
                        old[ri][b][k + 1],
                        rot.spin * (gamma_old[ri][b][k] - g[k]),
                        owner,
                        &mut new,
                        min_overlap,
                    );
                }
                for j in 0..=ns {
                    let gl = if j > 0 { g[j - 1] } else { 0.0 };
                    let gr = if j < ns { g[j] } else { 0.0 };
                    put_arc(
                        lines[ri][b][j],
                        old[ri][b][j],
                        rot.spin * (gl - gr),
                        &mut new,
                        min_overlap,
                    );
                }
            }
        }
        new
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A helix of radius r turning φ about the axis while advancing Δx has length √((r·φ)² + Δx²)
    /// and keeps its radius; the arc ends exactly at both nodes. A sign slip in the azimuth would
    /// turn the long way round (length ≈ r·(2π − φ)) or leave the end off `to`.
    #[test]
    fn helical_arc_follows_the_swept_helix() {
        let hub = V3::new(0.3, -1.0, 0.2);
        let axis = V3::new(-1.0, 0.0, 0.0);
        let (y, z) = (V3::new(0.0, 1.0, 0.0), V3::new(0.0, 0.0, 1.0));
        let (r, phi, dx) = (0.14, 0.6283, 0.0136);
        for sign in [1.0_f64, -1.0] {
            let from = hub + r * y;
            let to = hub + dx * axis + r * ((sign * phi).cos() * y + (sign * phi).sin() * z);
            let arc = HelicalArc::new(hub, axis, from, to);
            assert!((arc.at(0.0) - from).norm() < 1e-15 && (arc.at(1.0) - to).norm() < 1e-15);
            let mid = arc.at(0.5) - hub;
            let radial = mid - mid.dot(&axis) * axis;
            assert!(
                (radial.norm() - r).abs() < 1e-15,
                "radius {}",
                radial.norm()
            );
            let exact = ((r * phi).powi(2) + dx * dx).sqrt();
            assert!(
                (arc.length() / exact - 1.0).abs() < 1e-4,
                "length {} against {exact}",
                arc.length()
            );
        }
    }
}
