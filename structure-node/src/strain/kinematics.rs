//! Kinematics of the strain-based beam: nodal h-vectors (position and the three frame vectors)
//! propagated from the clamped root by the exact exponential of each constant-strain element,
//! and the Jacobians of every node and quadrature point with respect to the strains
//! (ref: shared/reference/strain-beam.md "Kinematics", "Jacobians").
//!
//! Jacobians are kept as *spatial twists* about the body origin, T = [δθ; δv₀] with
//! δv₀ = δp − δθ × p: the rigid motion of everything downstream of an element's tip caused by a
//! change of that element's strain. A point q downstream of element k's tip then moves as
//! δp_q = δv₀ + δθ × p_q, δθ_q = δθ — this is J_pε and J_θε (the small-rotation vector
//! δθ = ½·Σ_i w_i × δw_i, equal to the notes' δθ_x = δw_yᵀw_z, … expressed in the body frame).
//! Generalised forces follow by duality with spatial wrenches W = [m + p × f; f].

use nalgebra::{Matrix3, Matrix4x3, SMatrix, Vector3, Vector6};

use super::exponential::{element_exp, propagate_with_derivatives};
use super::model::StrainBeam;

/// Six-by-four matrix: the spatial twists of a pose per unit change of one element's four strains.
pub type Twists = SMatrix<f64, 6, 4>;

/// Gauss–Legendre points on [0, 1] and weights (3 points: exact for degree 5).
pub const GAUSS: [(f64, f64); 3] = [
    (0.112_701_665_379_258_31, 5.0 / 18.0),
    (0.5, 8.0 / 18.0),
    (0.887_298_334_620_741_7, 5.0 / 18.0),
];
/// Quadrature points per element.
pub const NG: usize = GAUSS.len();

/// A position and frame (columns: local axes in body components), body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub position: Vector3<f64>,
    pub frame: Matrix3<f64>,
}

impl Pose {
    /// h as a 4×3 matrix with rows pᵀ, w_xᵀ, w_yᵀ, w_zᵀ.
    fn h(&self) -> Matrix4x3<f64> {
        let mut h = Matrix4x3::zeros();
        h.row_mut(0).copy_from(&self.position.transpose());
        for i in 0..3 {
            h.row_mut(i + 1)
                .copy_from(&self.frame.column(i).transpose());
        }
        h
    }

    fn from_h(h: &Matrix4x3<f64>) -> Self {
        let position = h.row(0).transpose();
        let frame = Matrix3::from_columns(&[
            h.row(1).transpose(),
            h.row(2).transpose(),
            h.row(3).transpose(),
        ]);
        Pose { position, frame }
    }

    /// Spatial twist [δθ; δp − δθ × p] of a variation δh of this pose.
    fn twist_of(&self, dh: &Matrix4x3<f64>) -> Vector6<f64> {
        let dp = dh.row(0).transpose();
        let mut dtheta = Vector3::zeros();
        for i in 0..3 {
            let w = self.frame.column(i);
            let dw = dh.row(i + 1).transpose();
            dtheta += w.cross(&dw);
        }
        dtheta *= 0.5;
        let v0 = dp - dtheta.cross(&self.position);
        Vector6::new(dtheta.x, dtheta.y, dtheta.z, v0.x, v0.y, v0.z)
    }
}

/// Velocity of the point at `p` and angular velocity, from a spatial twist: v = v₀ + ω × p.
pub fn point_motion(t: &Vector6<f64>, p: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let w = Vector3::new(t[0], t[1], t[2]);
    let v0 = Vector3::new(t[3], t[4], t[5]);
    (v0 + w.cross(p), w)
}

/// Spatial wrench about the origin of a force f and moment m applied at p: [m + p × f; f].
pub fn spatial_wrench(p: &Vector3<f64>, f: &Vector3<f64>, m: &Vector3<f64>) -> Vector6<f64> {
    let mo = m + p.cross(f);
    Vector6::new(mo.x, mo.y, mo.z, f.x, f.y, f.z)
}

/// The configuration for one strain vector, with all Jacobians.
#[derive(Debug, Clone)]
pub struct Kinematics {
    /// Pose of every node (node 0 = the clamped root; node e+1 = tip of element e).
    pub nodes: Vec<Pose>,
    /// Start pose of every element (its parent's tip turned by the kink).
    pub starts: Vec<Pose>,
    /// S_e: twists of element e's tip per unit strain of element e.
    pub tip_twists: Vec<Twists>,
    /// Quadrature points (NG per element, element-major).
    pub points: Vec<Pose>,
    /// G_q: twists of each quadrature point per unit strain of its own element.
    pub point_twists: Vec<Twists>,
}

fn strain_of(eps: &[f64], e: usize) -> [f64; 4] {
    [eps[4 * e], eps[4 * e + 1], eps[4 * e + 2], eps[4 * e + 3]]
}

impl Kinematics {
    /// Propagate h from the root: h(s) = e^{K(ε_e)·s}·h(start) along each element.
    pub fn evaluate(beam: &StrainBeam, eps: &[f64]) -> Self {
        let ne = beam.element_count();
        let mut nodes = Vec::with_capacity(ne + 1);
        nodes.push(Pose {
            position: beam.root_position,
            frame: beam.root_frame,
        });
        let mut starts = Vec::with_capacity(ne);
        let mut tip_twists = Vec::with_capacity(ne);
        let mut points = Vec::with_capacity(ne * NG);
        let mut point_twists = Vec::with_capacity(ne * NG);
        for (e, el) in beam.elements.iter().enumerate() {
            let start = match el.parent {
                None => Pose {
                    position: beam.root_position,
                    frame: el.kink,
                },
                Some(p) => {
                    let tip = nodes[p + 1];
                    Pose {
                        position: tip.position,
                        frame: tip.frame * el.kink,
                    }
                }
            };
            let h0 = start.h();
            let strain = strain_of(eps, e);
            let (h, d) = propagate_with_derivatives(&strain, el.length, &h0);
            let tip = Pose::from_h(&h);
            let mut s = Twists::zeros();
            for (i, di) in d.iter().enumerate() {
                s.set_column(i, &tip.twist_of(di));
            }
            for (xi, _) in GAUSS {
                let (h, d) = propagate_with_derivatives(&strain, xi * el.length, &h0);
                let pose = Pose::from_h(&h);
                let mut g = Twists::zeros();
                for (i, di) in d.iter().enumerate() {
                    g.set_column(i, &pose.twist_of(di));
                }
                points.push(pose);
                point_twists.push(g);
            }
            nodes.push(tip);
            starts.push(start);
            tip_twists.push(s);
        }
        Kinematics {
            nodes,
            starts,
            tip_twists,
            points,
            point_twists,
        }
    }

    /// Node poses only (cheaper: no derivatives).
    pub fn node_poses(beam: &StrainBeam, eps: &[f64]) -> Vec<Pose> {
        let mut nodes = Vec::with_capacity(beam.node_count());
        nodes.push(Pose {
            position: beam.root_position,
            frame: beam.root_frame,
        });
        for (e, el) in beam.elements.iter().enumerate() {
            let start = match el.parent {
                None => Pose {
                    position: beam.root_position,
                    frame: el.kink,
                },
                Some(p) => Pose {
                    position: nodes[p + 1].position,
                    frame: nodes[p + 1].frame * el.kink,
                },
            };
            let exp = element_exp(&strain_of(eps, e), el.length);
            nodes.push(Pose::from_h(&(exp * start.h())));
        }
        nodes
    }

    /// Spatial twists of every node and quadrature point for generalised velocities ε̇:
    /// T_tip(e) = T_start(e) + S_e·ε̇_e, T_q = T_start(e) + G_q·ε̇_e (J_hε·ε̇ in twist form).
    pub fn twists(
        &self,
        beam: &StrainBeam,
        rate: &[f64],
    ) -> (Vec<Vector6<f64>>, Vec<Vector6<f64>>) {
        let ne = beam.element_count();
        let mut node_t = vec![Vector6::zeros(); ne + 1];
        let mut point_t = Vec::with_capacity(ne * NG);
        for (e, el) in beam.elements.iter().enumerate() {
            let t0 = match el.parent {
                None => Vector6::zeros(),
                Some(p) => node_t[p + 1],
            };
            let r = nalgebra::Vector4::new(
                rate[4 * e],
                rate[4 * e + 1],
                rate[4 * e + 2],
                rate[4 * e + 3],
            );
            node_t[e + 1] = t0 + self.tip_twists[e] * r;
            for g in 0..NG {
                point_t.push(t0 + self.point_twists[NG * e + g] * r);
            }
        }
        (node_t, point_t)
    }

    /// Generalised force Q = Σ Jᵀ·W from spatial wrenches at the nodes and at the quadrature
    /// points: Q_e = Σ_{q∈e} G_qᵀ·W_q + S_eᵀ·W_c(e), W_c(e) the total wrench downstream of
    /// element e's tip. Wrenches at node 0 (clamped) do no work.
    pub fn generalised_force(
        &self,
        beam: &StrainBeam,
        node_w: &[Vector6<f64>],
        point_w: &[Vector6<f64>],
    ) -> Vec<f64> {
        let ne = beam.element_count();
        let mut q = vec![0.0; 4 * ne];
        // downstream[e]: wrench of everything at or beyond element e's tip.
        let mut downstream: Vec<Vector6<f64>> = (0..ne).map(|e| node_w[e + 1]).collect();
        for e in (0..ne).rev() {
            let mut own = Vector6::zeros();
            let mut qe = self.tip_twists[e].transpose() * downstream[e];
            for g in 0..NG {
                let w = &point_w[NG * e + g];
                qe += self.point_twists[NG * e + g].transpose() * w;
                own += w;
            }
            q[4 * e..4 * e + 4].copy_from_slice(qe.as_slice());
            if let Some(p) = beam.elements[e].parent {
                let add = downstream[e] + own;
                downstream[p] += add;
            }
        }
        q
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::strain::model::{SectionMass, StrainElement};
    use nalgebra::{Matrix4, Rotation3};

    /// A small tree: a 3-element chain with a kinked 2-element branch off node 2.
    pub(crate) fn tree() -> StrainBeam {
        let k = Matrix4::from_diagonal(&nalgebra::Vector4::new(1e6, 10.0, 20.0, 40.0));
        let mass = SectionMass {
            m: 0.7,
            cg: Vector3::new(0.0, 0.03, -0.01),
            inertia: Matrix3::new(0.1, 0.0, 0.0, 0.0, 0.01, 0.002, 0.0, 0.002, 0.05),
        };
        let wing = Rotation3::from_euler_angles(0.1, 0.0, std::f64::consts::FRAC_PI_2).into_inner();
        let kink = Rotation3::from_euler_angles(0.2, -0.3, 0.7).into_inner();
        let mk = |parent: Option<usize>, start: usize, kink: Matrix3<f64>, l: f64| StrainElement {
            parent,
            start_node: start,
            length: l,
            kink,
            stiffness: k,
            mass: mass.clone(),
        };
        let els = vec![
            mk(None, 0, wing, 0.5),
            mk(Some(0), 1, Matrix3::identity(), 0.5),
            mk(Some(1), 2, Matrix3::identity(), 0.4),
            mk(Some(1), 2, kink, 0.3),
            mk(Some(3), 4, Matrix3::identity(), 0.3),
        ];
        StrainBeam::new(Vector3::zeros(), wing, els, Vec::new()).expect("valid tree")
    }

    fn strains(n: usize) -> Vec<f64> {
        (0..4 * n)
            .map(|i| 0.3 * ((i as f64) * 1.37).sin() * if i % 4 == 0 { 0.01 } else { 1.0 })
            .collect()
    }

    #[test]
    fn jacobians_match_central_differences() {
        // ref: shared/reference/strain-beam.md "Jacobians": check J_pε and J_θε (through the
        // node and point twists) against central differences; step 1e-6, tolerance 1e-7.
        let beam = tree();
        let eps = strains(beam.element_count());
        let kin = Kinematics::evaluate(&beam, &eps);
        let h = 1e-6;
        for j in 0..eps.len() {
            let mut unit = vec![0.0; eps.len()];
            unit[j] = 1.0;
            let (node_t, point_t) = kin.twists(&beam, &unit);
            let mut ep = eps.clone();
            let mut em = eps.clone();
            ep[j] += h;
            em[j] -= h;
            let kp = Kinematics::evaluate(&beam, &ep);
            let km = Kinematics::evaluate(&beam, &em);
            let check = |a: &Pose, b: &Pose, c: &Pose, t: &Vector6<f64>, what: &str| {
                let dp = (a.position - b.position) / (2.0 * h);
                // δθ̃ ≈ (C₊ − C₋)·C₀ᵀ/(2h)
                let dr = (a.frame - b.frame) * c.frame.transpose() / (2.0 * h);
                let dth = Vector3::new(dr[(2, 1)], dr[(0, 2)], dr[(1, 0)]);
                let (v, w) = point_motion(t, &c.position);
                assert!((v - dp).norm() < 1e-7, "{what} dof {j}: δp {v} vs {dp}");
                assert!((w - dth).norm() < 1e-7, "{what} dof {j}: δθ {w} vs {dth}");
            };
            for (n, t) in node_t.iter().enumerate() {
                check(&kp.nodes[n], &km.nodes[n], &kin.nodes[n], t, "node");
            }
            for (q, t) in point_t.iter().enumerate() {
                check(&kp.points[q], &km.points[q], &kin.points[q], t, "point");
            }
        }
    }

    #[test]
    fn constant_curvature_bends_into_a_circular_arc() {
        // Analytic: a cantilever of length L with uniform κ_y = κ along x bends into an arc of
        // radius 1/κ: tip at (sin κL/κ, 0, −(1 − cos κL)/κ) (w_x' = −κ_y·w_z). Tolerance 1e-12.
        let mass = SectionMass {
            m: 1.0,
            cg: Vector3::zeros(),
            inertia: Matrix3::identity(),
        };
        let beam =
            StrainBeam::uniform_cantilever(2.0, 8, Matrix3::identity(), Matrix4::identity(), mass)
                .expect("valid");
        let kappa = 0.9;
        let mut eps = vec![0.0; beam.dof()];
        for e in 0..8 {
            eps[4 * e + 2] = kappa;
        }
        let nodes = Kinematics::node_poses(&beam, &eps);
        let tip = nodes[8].position;
        let l = 2.0;
        let expected = Vector3::new(
            (kappa * l).sin() / kappa,
            0.0,
            -(1.0 - (kappa * l).cos()) / kappa,
        );
        assert!((tip - expected).norm() < 1e-12, "{tip} vs {expected}");
        let c = nodes[8].frame;
        assert!((c.transpose() * c - Matrix3::identity()).norm() < 1e-13);
    }
}
