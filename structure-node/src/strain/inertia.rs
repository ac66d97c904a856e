//! Inertia of the strain-based beam: the generalised mass M_FF = Σ J_qᵀ·M_q·J_q over the
//! quadrature points of the distributed mass and the lumped masses, the inertial generalised
//! forces with their velocity-dependent (centrifugal, gyroscopic, J̇_hε·ε̇) parts, and the
//! kinetic energy (ref: shared/reference/strain-beam.md "Equations of motion").
//!
//! Each mass point is a rigid body about a reference point p with mass m, CG offset c and
//! inertia J_O about p (body axes): M_q = [[m·I, −m·c̃], [m·c̃, J_O]] on [v_p; ω]
//! (ref: shared/reference/xhale.md §4–5). Its inertial load about p is
//! f = m·(a + α × c + ω × (ω × c)),  m_p = J_O·α + ω × (J_O·ω) + m·c × a.
//! M_FF is assembled by the composite-rigid-body recursion over the element tree.

use nalgebra::{DMatrix, Matrix3, Matrix6, Vector3, Vector6};

use super::kinematics::{point_motion, spatial_wrench, Kinematics, Pose, GAUSS, NG};
use super::model::{skew, StrainBeam};

/// A rigid mass point in the body frame for the current configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassPoint {
    pub m: f64,
    /// CG offset from the reference point, body frame.
    pub c: Vector3<f64>,
    /// Inertia about the reference point, body axes.
    pub j: Matrix3<f64>,
}

impl MassPoint {
    fn zero() -> Self {
        MassPoint {
            m: 0.0,
            c: Vector3::zeros(),
            j: Matrix3::zeros(),
        }
    }

    /// Spatial inertia about the origin: Xᵀ·M_q·X, X = [[−p̃, I], [I, 0]] mapping [ω; v₀] → [v_p; ω].
    pub fn spatial(&self, p: &Vector3<f64>) -> Matrix6<f64> {
        let mut mq = Matrix6::zeros();
        let mc = skew(&self.c) * self.m;
        mq.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * self.m));
        mq.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-mc));
        mq.fixed_view_mut::<3, 3>(3, 0).copy_from(&mc);
        mq.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.j);
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(p)));
        x.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&Matrix3::identity());
        x.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&Matrix3::identity());
        x.transpose() * mq * x
    }

    /// Inertial load [moment about the origin; force] for the spatial twist `t` and spatial
    /// acceleration `acc` (= dt/dt) of the point's frame.
    pub fn inertial_wrench(
        &self,
        p: &Vector3<f64>,
        t: &Vector6<f64>,
        acc: &Vector6<f64>,
    ) -> Vector6<f64> {
        if self.m == 0.0 && self.j == Matrix3::zeros() {
            return Vector6::zeros();
        }
        let (v, w) = point_motion(t, p);
        let alpha = Vector3::new(acc[0], acc[1], acc[2]);
        let a = Vector3::new(acc[3], acc[4], acc[5]) + alpha.cross(p) + w.cross(&v);
        let f = (a + alpha.cross(&self.c) + w.cross(&w.cross(&self.c))) * self.m;
        let jw = self.j * w;
        let mp = self.j * alpha + w.cross(&jw) + self.c.cross(&a) * self.m;
        spatial_wrench(p, &f, &mp)
    }

    /// Gravity load [moment about the origin; force]: f = m·g at the CG.
    pub fn gravity_wrench(&self, p: &Vector3<f64>, g: &Vector3<f64>) -> Vector6<f64> {
        let f = g * self.m;
        spatial_wrench(p, &f, &self.c.cross(&f))
    }

    /// Kinetic energy ½·[v; ω]ᵀ·M_q·[v; ω].
    pub fn kinetic_energy(&self, p: &Vector3<f64>, t: &Vector6<f64>) -> f64 {
        let (v, w) = point_motion(t, p);
        // ½m|v|² + m·v·(ω × c) + ½ωᵀJω
        0.5 * self.m * v.norm_squared()
            + self.m * v.dot(&w.cross(&self.c))
            + 0.5 * w.dot(&(self.j * w))
    }
}

/// The mass points of a configuration: NG per element and one (summed) per node.
#[derive(Debug, Clone)]
pub struct MassPoints {
    pub points: Vec<MassPoint>,
    pub nodes: Vec<MassPoint>,
}

impl MassPoints {
    /// Rotate the section and lumped inertia of every point to the body frame of `kin`.
    pub fn new(beam: &StrainBeam, kin: &Kinematics) -> Self {
        let mut points = Vec::with_capacity(kin.points.len());
        for (e, el) in beam.elements.iter().enumerate() {
            for (g, (_, wg)) in GAUSS.iter().enumerate() {
                let pose: &Pose = &kin.points[NG * e + g];
                let w = wg * el.length;
                let c = pose.frame;
                points.push(MassPoint {
                    m: el.mass.m * w,
                    c: c * el.mass.cg,
                    j: c * el.mass.inertia * c.transpose() * w,
                });
            }
        }
        let mut nodes = vec![MassPoint::zero(); beam.node_count()];
        for nm in &beam.node_masses {
            let c = kin.nodes[nm.node].frame;
            let acc = &mut nodes[nm.node];
            // Sum about the node: first moments add, inertias about the node add.
            let mc = acc.c * acc.m + c * nm.offset * nm.mass;
            acc.m += nm.mass;
            acc.c = if acc.m > 0.0 {
                mc / acc.m
            } else {
                Vector3::zeros()
            };
            acc.j += c * nm.inertia * c.transpose();
        }
        MassPoints { points, nodes }
    }

    /// Total kinetic energy for the node and point twists of a velocity field.
    pub fn kinetic_energy(
        &self,
        kin: &Kinematics,
        node_t: &[Vector6<f64>],
        point_t: &[Vector6<f64>],
    ) -> f64 {
        let mut t = 0.0;
        for (q, mp) in self.points.iter().enumerate() {
            t += mp.kinetic_energy(&kin.points[q].position, &point_t[q]);
        }
        for (n, mp) in self.nodes.iter().enumerate().skip(1) {
            t += mp.kinetic_energy(&kin.nodes[n].position, &node_t[n]);
        }
        t
    }

    /// Inertial wrenches of every node and point.
    pub fn inertial_wrenches(
        &self,
        kin: &Kinematics,
        twists: &(Vec<Vector6<f64>>, Vec<Vector6<f64>>),
        accs: &(Vec<Vector6<f64>>, Vec<Vector6<f64>>),
    ) -> (Vec<Vector6<f64>>, Vec<Vector6<f64>>) {
        let nodes = self
            .nodes
            .iter()
            .enumerate()
            .map(|(n, mp)| mp.inertial_wrench(&kin.nodes[n].position, &twists.0[n], &accs.0[n]))
            .collect();
        let points = self
            .points
            .iter()
            .enumerate()
            .map(|(q, mp)| mp.inertial_wrench(&kin.points[q].position, &twists.1[q], &accs.1[q]))
            .collect();
        (nodes, points)
    }

    /// Generalised mass M_FF by the composite-rigid-body recursion: with I_c(e) the spatial
    /// inertia of everything beyond element e's tip and F_e = Σ_{q∈e} I_q·G_q + I_c(e)·S_e,
    /// M_ee = Σ_{q∈e} G_qᵀ·I_q·G_q + S_eᵀ·I_c(e)·S_e and M_ke = S_kᵀ·F_e for every ancestor k.
    pub fn generalised_mass(&self, beam: &StrainBeam, kin: &Kinematics) -> DMatrix<f64> {
        let ne = beam.element_count();
        let n = 4 * ne;
        let ip: Vec<Matrix6<f64>> = self
            .points
            .iter()
            .enumerate()
            .map(|(q, mp)| mp.spatial(&kin.points[q].position))
            .collect();
        let mut composite: Vec<Matrix6<f64>> = (0..ne)
            .map(|e| self.nodes[e + 1].spatial(&kin.nodes[e + 1].position))
            .collect();
        for e in (0..ne).rev() {
            if let Some(p) = beam.elements[e].parent {
                let mut add = composite[e];
                for g in 0..NG {
                    add += ip[NG * e + g];
                }
                composite[p] += add;
            }
        }
        let mut m = DMatrix::zeros(n, n);
        for e in 0..ne {
            let s = &kin.tip_twists[e];
            let mut f = composite[e] * s;
            let mut mee = s.transpose() * composite[e] * s;
            for g in 0..NG {
                let gq = &kin.point_twists[NG * e + g];
                let ig = ip[NG * e + g] * gq;
                f += ig;
                mee += gq.transpose() * ig;
            }
            m.view_mut((4 * e, 4 * e), (4, 4)).copy_from(&mee);
            for &k in &beam.ancestors[e] {
                let mke = kin.tip_twists[k].transpose() * f;
                m.view_mut((4 * k, 4 * e), (4, 4)).copy_from(&mke);
                m.view_mut((4 * e, 4 * k), (4, 4))
                    .copy_from(&mke.transpose());
            }
        }
        // Symmetrise the diagonal blocks against round-off.
        let mt = m.transpose();
        (m + mt) * 0.5
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::strain::kinematics::tests::tree;
    use crate::strain::model::NodeMass;

    #[test]
    fn generalised_mass_gives_the_kinetic_energy_of_the_points() {
        // Identity ½·ε̇ᵀ·M_FF·ε̇ = Σ_q ½·[v;ω]ᵀM_q[v;ω] (ref: shared/reference/strain-beam.md
        // "M_FF = J_hεᵀ·M·J_hε"); relative tolerance 1e-12.
        let mut beam = tree();
        beam.node_masses.push(NodeMass {
            node: 3,
            mass: 0.4,
            offset: Vector3::new(0.1, -0.05, 0.02),
            inertia: Matrix3::new(0.01, 0.001, 0.0, 0.001, 0.02, 0.0, 0.0, 0.0, 0.03),
        });
        let n = beam.dof();
        let eps: Vec<f64> = (0..n).map(|i| 0.2 * ((i as f64) * 0.7).cos()).collect();
        let rate: Vec<f64> = (0..n).map(|i| ((i as f64) * 2.1).sin()).collect();
        let kin = Kinematics::evaluate(&beam, &eps);
        let mp = MassPoints::new(&beam, &kin);
        let m = mp.generalised_mass(&beam, &kin);
        let r = nalgebra::DVector::from_vec(rate.clone());
        let t_matrix = 0.5 * (r.transpose() * &m * &r)[(0, 0)];
        let tw = kin.twists(&beam, &rate);
        let t_points = mp.kinetic_energy(&kin, &tw.0, &tw.1);
        assert!(
            (t_matrix - t_points).abs() < 1e-12 * t_points,
            "{t_matrix} vs {t_points}"
        );
        // And the inertial force at zero velocity is M_FF·ε̈.
        let zero = vec![0.0; n];
        let tw0 = kin.twists(&beam, &zero);
        let acc = kin.twists(&beam, &rate);
        let w = mp.inertial_wrenches(&kin, &tw0, &acc);
        let q = kin.generalised_force(&beam, &w.0, &w.1);
        let mq = &m * &r;
        for i in 0..n {
            assert!(
                (q[i] - mq[i]).abs() < 1e-12 * mq.amax(),
                "{i}: {} vs {}",
                q[i],
                mq[i]
            );
        }
    }
}
