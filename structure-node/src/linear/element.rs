//! The two-node 3-D Euler–Bernoulli beam element: extension and torsion with linear shape
//! functions, bending in two planes with cubic Hermite functions, the full 4×4 section
//! stiffness (couplings included) and the 6×6 section mass per length with CG offset.
//!
//! Local degrees of freedom, per node: [u_x, u_y, u_z, θ_x, θ_y, θ_z] in the section frame B
//! (x_B along the element). Shear-rigid kinematics: θ_y = −∂u_z/∂s, θ_z = ∂u_y/∂s.
//! Section strains (Su–Cesnik order): ε = [ε_x, κ_x, κ_y, κ_z] = [u_x', θ_x', θ_y', θ_z'].

use nalgebra::{Matrix3, Matrix4, Matrix6, SMatrix, SVector, Vector3};

/// 12×12 element matrix.
pub type Mat12 = SMatrix<f64, 12, 12>;
/// 12-vector of element degrees of freedom.
pub type Vec12 = SVector<f64, 12>;

/// Gauss–Legendre points and weights on [0, 1] (4 points: exact to degree 7).
const GAUSS4: [(f64, f64); 4] = [
    (0.069_431_844_202_973_71, 0.173_927_422_568_726_93),
    (0.330_009_478_207_571_87, 0.326_072_577_431_273_07),
    (0.669_990_521_792_428_1, 0.326_072_577_431_273_07),
    (0.930_568_155_797_026_3, 0.173_927_422_568_726_93),
];

/// Cubic Hermite functions on ξ = s/L ∈ [0, 1] and their first and second s-derivatives:
/// H1 = 1 − 3ξ² + 2ξ³, H2 = L(ξ − 2ξ² + ξ³), H3 = 3ξ² − 2ξ³, H4 = L(ξ³ − ξ²).
fn hermite(xi: f64, l: f64) -> ([f64; 4], [f64; 4], [f64; 4]) {
    let x2 = xi * xi;
    let x3 = x2 * xi;
    let h = [
        1.0 - 3.0 * x2 + 2.0 * x3,
        l * (xi - 2.0 * x2 + x3),
        3.0 * x2 - 2.0 * x3,
        l * (x3 - x2),
    ];
    let d = [
        (-6.0 * xi + 6.0 * x2) / l,
        1.0 - 4.0 * xi + 3.0 * x2,
        (6.0 * xi - 6.0 * x2) / l,
        3.0 * x2 - 2.0 * xi,
    ];
    let dd = [
        (-6.0 + 12.0 * xi) / (l * l),
        (-4.0 + 6.0 * xi) / l,
        (6.0 - 12.0 * xi) / (l * l),
        (6.0 * xi - 2.0) / l,
    ];
    (h, d, dd)
}

/// Strain–displacement matrix B(ξ): ε = B·q_local, 4×12.
pub fn strain_matrix(xi: f64, l: f64) -> SMatrix<f64, 4, 12> {
    let (_, _, dd) = hermite(xi, l);
    let mut b = SMatrix::<f64, 4, 12>::zeros();
    // ε_x = u_x'
    b[(0, 0)] = -1.0 / l;
    b[(0, 6)] = 1.0 / l;
    // κ_x = θ_x'
    b[(1, 3)] = -1.0 / l;
    b[(1, 9)] = 1.0 / l;
    // κ_y = θ_y' = −u_z'', with u_z = H1 w1 − H2 θy1 + H3 w2 − H4 θy2
    b[(2, 2)] = -dd[0];
    b[(2, 4)] = dd[1];
    b[(2, 8)] = -dd[2];
    b[(2, 10)] = dd[3];
    // κ_z = θ_z' = u_y'', with u_y = H1 v1 + H2 θz1 + H3 v2 + H4 θz2
    b[(3, 1)] = dd[0];
    b[(3, 5)] = dd[1];
    b[(3, 7)] = dd[2];
    b[(3, 11)] = dd[3];
    b
}

/// Interpolation N(ξ) of the section motion [u_x, u_y, u_z, θ_x, θ_y, θ_z] = N·q_local, 6×12.
pub fn motion_matrix(xi: f64, l: f64) -> SMatrix<f64, 6, 12> {
    let (h, d, _) = hermite(xi, l);
    let (n1, n2) = (1.0 - xi, xi);
    let mut n = SMatrix::<f64, 6, 12>::zeros();
    n[(0, 0)] = n1;
    n[(0, 6)] = n2;
    n[(1, 1)] = h[0];
    n[(1, 5)] = h[1];
    n[(1, 7)] = h[2];
    n[(1, 11)] = h[3];
    n[(2, 2)] = h[0];
    n[(2, 4)] = -h[1];
    n[(2, 8)] = h[2];
    n[(2, 10)] = -h[3];
    n[(3, 3)] = n1;
    n[(3, 9)] = n2;
    n[(4, 2)] = -d[0];
    n[(4, 4)] = d[1];
    n[(4, 8)] = -d[2];
    n[(4, 10)] = d[3];
    n[(5, 1)] = d[0];
    n[(5, 5)] = d[1];
    n[(5, 7)] = d[2];
    n[(5, 11)] = d[3];
    n
}

/// Element stiffness in local coordinates, K_e = ∫₀ᴸ Bᵀ·K_s·B ds (K_s the 4×4 section stiffness).
pub fn local_stiffness(ks: &Matrix4<f64>, l: f64) -> Mat12 {
    let mut k = Mat12::zeros();
    for (xi, w) in GAUSS4 {
        let b = strain_matrix(xi, l);
        k += b.transpose() * ks * b * (w * l);
    }
    k
}

/// Skew matrix ã with ã·b = a × b.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Rigid-body 6×6 mass of a mass m with CG at r and rotational block j about the reference
/// point: [[m·I, −m·r̃], [m·r̃, j]] (ref: shared/reference/xhale.md §1, SHARPy casefiles).
pub fn rigid_mass(m: f64, r: &Vector3<f64>, j: &Matrix3<f64>) -> Matrix6<f64> {
    let mut out = Matrix6::zeros();
    let rt = skew(r) * m;
    out.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Matrix3::identity() * m));
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-rt));
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&rt);
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(j);
    out
}

/// Consistent element mass in local coordinates, M_e = ∫₀ᴸ Nᵀ·M_s·N ds (M_s the 6×6 section
/// mass per length).
pub fn local_consistent_mass(ms: &Matrix6<f64>, l: f64) -> Mat12 {
    let mut m = Mat12::zeros();
    for (xi, w) in GAUSS4 {
        let n = motion_matrix(xi, l);
        m += n.transpose() * ms * n * (w * l);
    }
    m
}

/// Lumped element mass in local coordinates: M_s·L/2 on each node's 6×6 block.
pub fn local_lumped_mass(ms: &Matrix6<f64>, l: f64) -> Mat12 {
    let mut m = Mat12::zeros();
    let half = ms * (0.5 * l);
    m.fixed_view_mut::<6, 6>(0, 0).copy_from(&half);
    m.fixed_view_mut::<6, 6>(6, 6).copy_from(&half);
    m
}

/// Rotation of element DOFs from body to local components, q_local = T·q_body,
/// T = blockdiag(Cᵀ, Cᵀ, Cᵀ, Cᵀ) with C = [x_B y_B z_B].
pub fn transformation(c: &Matrix3<f64>) -> Mat12 {
    let mut t = Mat12::zeros();
    let ct = c.transpose();
    for b in 0..4 {
        t.fixed_view_mut::<3, 3>(3 * b, 3 * b).copy_from(&ct);
    }
    t
}

/// Strain energy of an element split by strain component, ½∫ K_ii·ε_i² ds (couplings left
/// out), in the order [extension, torsion, out-of-plane, in-plane].
pub fn strain_energy_parts(ks: &Matrix4<f64>, l: f64, q_local: &Vec12) -> [f64; 4] {
    let mut e = [0.0; 4];
    for (xi, w) in GAUSS4 {
        let eps = strain_matrix(xi, l) * q_local;
        for i in 0..4 {
            e[i] += 0.5 * ks[(i, i)] * eps[i] * eps[i] * w * l;
        }
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stiffness_matches_the_closed_form_bending_element() {
        // Classical Euler–Bernoulli element: K_vv = EI/L³·[[12, 6L, −12, 6L], ...]
        // (e.g. Przemieniecki, Theory of Matrix Structural Analysis, eq. 5.116).
        let ks = Matrix4::from_diagonal(&nalgebra::Vector4::new(3.0, 5.0, 7.0, 11.0));
        let l = 0.7;
        let k = local_stiffness(&ks, l);
        let ei = 11.0;
        let c = ei / l.powi(3);
        let expect = [
            ((1, 1), 12.0 * c),
            ((1, 5), 6.0 * l * c),
            ((5, 5), 4.0 * l * l * c),
            ((5, 11), 2.0 * l * l * c),
            ((1, 7), -12.0 * c),
        ];
        for ((i, j), v) in expect {
            assert!(
                (k[(i, j)] - v).abs() < 1e-9 * v.abs(),
                "K[{i},{j}] = {} vs {v}",
                k[(i, j)]
            );
        }
        // Out-of-plane plane (θ_y = −w'): K_w,θy = −6EI/L².
        let c = 7.0 / l.powi(3);
        assert!((k[(2, 4)] + 6.0 * l * c).abs() < 1e-9 * 6.0 * l * c);
        assert!((k[(0, 0)] - 3.0 / l).abs() < 1e-12);
        assert!((k[(3, 9)] + 5.0 / l).abs() < 1e-12);
    }

    #[test]
    fn consistent_mass_conserves_the_total_mass() {
        // A rigid translation q = [1,0,0, 0,0,0, 1,0,0, 0,0,0] carries kinetic mass m·L exactly.
        let ms = rigid_mass(0.75, &Vector3::new(0.0, 0.03, 0.0), &Matrix3::identity());
        let l = 0.5;
        let m = local_consistent_mass(&ms, l);
        for dir in 0..3 {
            let mut q = Vec12::zeros();
            q[dir] = 1.0;
            q[6 + dir] = 1.0;
            let mt = (q.transpose() * m * q)[0];
            assert!((mt - 0.75 * l).abs() < 1e-12, "direction {dir}: {mt}");
        }
    }
}
