//! Lifting-line section loads (paper §2.3): effective angle of attack and Reynolds number from
//! the total velocity in the section plane, c_l, c_d, c_m from the polar, and the bound
//! circulation Γ = ½·c·V·c_l (paper eq. 2).

use super::geometry::Station;
use super::polar::{Coefficients, Polar};
use crate::kinematics::V3;

/// Loads of one section per unit span, body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionLoads {
    /// Effective angle of attack α = β − φ, rad.
    pub alpha: f64,
    /// Inflow angle φ = atan2(U_p, U_t), rad.
    pub phi: f64,
    /// Speed in the section plane, m/s.
    pub speed: f64,
    pub re: f64,
    pub coef: Coefficients,
    /// Bound circulation Γ = ½·c·V·c_l (eq. 2), m²/s; the bound vortex is Γ·s·e_r.
    pub gamma: f64,
    /// Force and moment per unit span, N/m and N·m/m.
    pub force: V3,
    pub moment: V3,
}

/// Section loads for the air velocity relative to the section `v_rel`.
///
/// Hub axis x_h (thrust), radial e_r, e_θ = x_h × e_r, spin sign s (the section moves along
/// s·e_θ). Tangential inflow U_t = −v_rel·(s e_θ), axial inflow U_p = −v_rel·x_h. Lift is
/// normal to the in-plane velocity, L' = ½ρV²c·c_l along s·(d̂ × e_r); drag D' = ½ρV²c·c_d
/// along d̂ = V_sec/|V_sec|; pitching moment M' = ½ρV²c²·c_m about s·e_r (nose up).
#[allow(clippy::too_many_arguments)]
pub fn section_loads(
    v_rel: &V3,
    x_h: &V3,
    e_r: &V3,
    s: f64,
    st: &Station,
    polar: &Polar,
    rho: f64,
    nu: f64,
) -> SectionLoads {
    let e_t = x_h.cross(e_r);
    let u_t = -v_rel.dot(&(s * e_t));
    let u_p = -v_rel.dot(x_h);
    let speed = (u_t * u_t + u_p * u_p).sqrt();
    let phi = u_p.atan2(u_t);
    let alpha = st.beta - phi;
    let re = speed * st.chord / nu;
    let coef = polar.eval(alpha, re);
    if speed < 1e-12 {
        return SectionLoads {
            alpha,
            phi,
            speed,
            re,
            coef,
            gamma: 0.0,
            force: V3::zeros(),
            moment: V3::zeros(),
        };
    }
    let q = 0.5 * rho * speed * speed;
    let v_sec = -u_t * s * e_t - u_p * x_h;
    let d_hat = v_sec / speed;
    let l_hat = s * d_hat.cross(e_r);
    SectionLoads {
        alpha,
        phi,
        speed,
        re,
        coef,
        gamma: 0.5 * st.chord * speed * coef.cl,
        force: q * st.chord * (coef.cl * l_hat + coef.cd * d_hat),
        moment: q * st.chord * st.chord * coef.cm * s * e_r,
    }
}
