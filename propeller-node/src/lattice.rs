//! aero-node's lifting-surface vorticity (`LiftingSurfaceVorticity`) as source particles.
//!
//! Ring (i, j) of a surface (i chordwise, outer; j spanwise) has corners v(i,j), v(i,j+1),
//! v(i+1,j+1), v(i+1,j) and its circulation Γ_ij runs in that order. Shared edges are merged:
//! the spanwise edge v(i,j)→v(i,j+1) carries Γ_ij − Γ_(i−1)j and the chordwise edge
//! v(i,j)→v(i+1,j) carries Γ_i(j−1) − Γ_ij. Each edge becomes particles α = Γ·Δl of pieces no
//! longer than the particle core, with core max(core_radius, piece length), so that the
//! lattice's velocity and gradient on the wake come from the same (tree) sum as the particles'.

use crate::error::PropellerError;
use crate::vpm::particles::Particles;
use schemas::component::check_finite;
use schemas::v1;

fn grid_edges(
    rows: usize,
    cols: usize,
    v: &[f64],
    g: &[f64],
    core: f64,
    piece: f64,
    out: &mut Particles,
) {
    let vx = |i: usize, j: usize| {
        let k = 3 * (i * (cols + 1) + j);
        [v[k], v[k + 1], v[k + 2]]
    };
    let gam = |i: isize, j: isize| {
        if i < 0 || j < 0 || i as usize >= rows || j as usize >= cols {
            0.0
        } else {
            g[i as usize * cols + j as usize]
        }
    };
    let mut edge = |a: [f64; 3], b: [f64; 3], gm: f64| {
        if gm == 0.0 {
            return;
        }
        let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if len == 0.0 {
            return;
        }
        let n = ((len / piece).ceil() as usize).clamp(1, 1000);
        let s = core.max(len / n as f64);
        for q in 0..n {
            let t = (q as f64 + 0.5) / n as f64;
            out.push(
                [a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2]],
                [
                    gm * d[0] / n as f64,
                    gm * d[1] / n as f64,
                    gm * d[2] / n as f64,
                ],
                s,
                u32::MAX,
            );
        }
    };
    for i in 0..=rows {
        for j in 0..cols {
            let (ii, jj) = (i as isize, j as isize);
            edge(vx(i, j), vx(i, j + 1), gam(ii, jj) - gam(ii - 1, jj));
        }
    }
    for i in 0..rows {
        for j in 0..=cols {
            let (ii, jj) = (i as isize, j as isize);
            edge(vx(i, j), vx(i + 1, j), gam(ii, jj - 1) - gam(ii, jj));
        }
    }
}

/// Source particles of every surface's lattice and wake; `piece` is the largest piece length.
pub fn lattice_particles(
    v: &v1::LiftingSurfaceVorticity,
    piece: f64,
) -> Result<Particles, PropellerError> {
    let mut out = Particles::default();
    for s in &v.surfaces {
        let (r, c) = (s.rows as usize, s.cols as usize);
        let bad =
            |what: &str| PropellerError::Input(format!("vorticity surface `{}`: {what}", s.name));
        for (name, arr) in [
            ("vertex", &s.vertex),
            ("gamma", &s.gamma),
            ("wake_vertex", &s.wake_vertex),
            ("wake_gamma", &s.wake_gamma),
        ] {
            check_finite(&format!("vorticity.{}.{name}", s.name), arr)
                .map_err(|e| PropellerError::Input(e.to_string()))?;
        }
        if s.vertex.len() != 3 * (r + 1) * (c + 1) || s.gamma.len() != r * c {
            return Err(bad("vertex/gamma sizes do not match rows × cols"));
        }
        grid_edges(r, c, &s.vertex, &s.gamma, s.core_radius, piece, &mut out);
        let wr = s.wake_rows as usize;
        if wr > 0 {
            if s.wake_vertex.len() != 3 * (wr + 1) * (c + 1) || s.wake_gamma.len() != wr * c {
                return Err(bad(
                    "wake_vertex/wake_gamma sizes do not match wake_rows × cols",
                ));
            }
            grid_edges(
                wr,
                c,
                &s.wake_vertex,
                &s.wake_gamma,
                s.core_radius,
                piece,
                &mut out,
            );
        }
    }
    Ok(out)
}
