//! The time-stepping wake of one surface (Katz & Plotkin §13.8; paper §2.2).
//!
//! Each step a new row of rings is shed from the trailing edge: its leading vertices are the
//! current trailing-edge ring vertices, its trailing vertices the previous ones, convected with
//! the onflow (free stream plus atmospheric perturbation, paper §2.2; the induced velocity too
//! when free-wake roll-up is on). The newest row carries the current trailing-edge circulation
//! (Kutta condition, solved implicitly with the bound rings); older rows keep the circulation
//! they were shed with. Rows beyond the wake length are dropped.
//!
//! Induced velocity: every wake ring by its four segments, or, with a far-field ratio θ > 0, a
//! tree of ring blocks whose far members are lumped into one vortex-ring dipole
//! u = (1/4π)·[3(μ·r̂)r̂ − μ]/|r|³, μ = Σ Γ_k·A_k (Saffman, *Vortex Dynamics*, §3.3).

use super::induced::{ring_velocity, segment_velocity};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Wake of one surface: `rows` rows of `cols` rings, vertices row-major from the trailing edge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceWake {
    pub cols: usize,
    pub rows: usize,
    /// Vertices [(rows + 1)·(cols + 1)]; row 0 is the trailing edge.
    pub vertices: Vec<[f64; 3]>,
    /// Ring circulations [rows·cols].
    pub gamma: Vec<f64>,
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

impl SurfaceWake {
    /// A wake with no rings, whose leading vertex row is the trailing edge `te`.
    pub fn empty(te: &[Vector3<f64>]) -> Self {
        SurfaceWake {
            cols: te.len() - 1,
            rows: 0,
            vertices: te.iter().map(|p| [p.x, p.y, p.z]).collect(),
            gamma: vec![],
        }
    }

    /// A straight frozen wake of `rows` rows, row r at te + r·step, with the circulation of each
    /// column equal to `gamma_te[j]` (the steady Kutta condition).
    pub fn straight(
        te: &[Vector3<f64>],
        step: &Vector3<f64>,
        rows: usize,
        gamma_te: &[f64],
    ) -> Self {
        let cols = te.len() - 1;
        let mut vertices = Vec::with_capacity((rows + 1) * (cols + 1));
        for r in 0..=rows {
            for p in te {
                let q = p + step * r as f64;
                vertices.push([q.x, q.y, q.z]);
            }
        }
        let mut gamma = Vec::with_capacity(rows * cols);
        for _ in 0..rows {
            gamma.extend_from_slice(gamma_te);
        }
        SurfaceWake {
            cols,
            rows,
            vertices,
            gamma,
        }
    }

    /// Vertex (r, j).
    #[inline]
    pub fn vertex(&self, r: usize, j: usize) -> Vector3<f64> {
        v3(&self.vertices[r * (self.cols + 1) + j])
    }

    /// Corners of wake ring (r, j), ordered like the bound rings.
    #[inline]
    pub fn ring(&self, r: usize, j: usize) -> [Vector3<f64>; 4] {
        [
            self.vertex(r, j),
            self.vertex(r, j + 1),
            self.vertex(r + 1, j + 1),
            self.vertex(r + 1, j),
        ]
    }

    /// Move every vertex by `velocity(p)·dt`.
    pub fn convect(&mut self, dt: f64, velocity: &(dyn Fn(&Vector3<f64>) -> Vector3<f64> + Sync)) {
        use rayon::prelude::*;
        self.vertices.par_iter_mut().for_each(|p| {
            let v = velocity(&v3(p));
            p[0] += v.x * dt;
            p[1] += v.y * dt;
            p[2] += v.z * dt;
        });
    }

    /// Shed a new row in front: its leading vertices are the trailing edge `te`, its
    /// circulation zero until the Kutta condition sets it; keep at most `max_rows` rows.
    pub fn shed(&mut self, te: &[Vector3<f64>], max_rows: usize) {
        let mut v: Vec<[f64; 3]> = te.iter().map(|p| [p.x, p.y, p.z]).collect();
        v.extend_from_slice(&self.vertices);
        self.vertices = v;
        let mut g = vec![0.0; self.cols];
        g.extend_from_slice(&self.gamma);
        self.gamma = g;
        self.rows += 1;
        if self.rows > max_rows {
            self.rows = max_rows;
            self.vertices.truncate((max_rows + 1) * (self.cols + 1));
            self.gamma.truncate(max_rows * self.cols);
        }
    }

    /// Set the newest row's circulation (Kutta condition).
    pub fn set_first_row(&mut self, gamma_te: &[f64]) {
        if self.rows > 0 {
            self.gamma[..self.cols].copy_from_slice(gamma_te);
        }
    }
}

/// One straight vortex segment with its circulation.
#[derive(Debug, Clone, Copy)]
pub struct Segment {
    pub a: Vector3<f64>,
    pub b: Vector3<f64>,
    pub gamma: f64,
}

/// Unique segments of a ring grid with `rows × cols` rings (vertex accessor `vx`), each with
/// the net circulation of the rings on its two sides; zero-strength segments are dropped.
pub fn grid_segments(
    rows: usize,
    cols: usize,
    vx: &dyn Fn(usize, usize) -> Vector3<f64>,
    gamma: &dyn Fn(usize, usize) -> f64,
) -> Vec<Segment> {
    let g = |r: isize, j: isize| -> f64 {
        if r < 0 || j < 0 || r >= rows as isize || j >= cols as isize {
            0.0
        } else {
            gamma(r as usize, j as usize)
        }
    };
    let mut out = Vec::with_capacity(2 * (rows + 1) * (cols + 1));
    // Spanwise segments at vertex row r, from column j to j+1.
    for r in 0..=rows {
        for j in 0..cols {
            let s = g(r as isize, j as isize) - g(r as isize - 1, j as isize);
            if s != 0.0 {
                out.push(Segment {
                    a: vx(r, j),
                    b: vx(r, j + 1),
                    gamma: s,
                });
            }
        }
    }
    // Chordwise segments at vertex column j, from row r to r+1.
    for j in 0..=cols {
        for r in 0..rows {
            let s = g(r as isize, j as isize - 1) - g(r as isize, j as isize);
            if s != 0.0 {
                out.push(Segment {
                    a: vx(r, j),
                    b: vx(r + 1, j),
                    gamma: s,
                });
            }
        }
    }
    out
}

/// A block of wake rings for the tree code.
#[derive(Debug, Clone)]
struct Block {
    centre: Vector3<f64>,
    radius: f64,
    moment: Vector3<f64>,
    /// Children block indices, or the ring range (surface-local r0..r1, c0..c1) of a leaf.
    children: Option<(usize, usize)>,
    rings: (usize, usize, usize, usize),
}

/// Everything needed to evaluate the wake's induced velocity at many points.
pub struct WakeField<'a> {
    wakes: &'a [SurfaceWake],
    /// Skip the newest row (its circulation is still an unknown of the solve).
    skip_first: bool,
    core: f64,
    theta: f64,
    segments: Vec<Segment>,
    /// Tree per surface (root index into `blocks`).
    roots: Vec<Option<usize>>,
    blocks: Vec<Block>,
}

/// Dipole moment of a ring: μ = −Γ·½(C − A) × (B − D) (the ring's circulation runs
/// A → B → C → D, clockwise about n).
#[inline]
fn ring_moment(c: &[Vector3<f64>; 4], gamma: f64) -> Vector3<f64> {
    -(c[2] - c[0]).cross(&(c[1] - c[3])) * (0.5 * gamma)
}

/// Far-field velocity of a vortex-ring dipole μ at `x`, seen from `p`.
#[inline]
pub fn dipole_velocity(p: &Vector3<f64>, x: &Vector3<f64>, mu: &Vector3<f64>) -> Vector3<f64> {
    let r = p - x;
    let d2 = r.norm_squared();
    if d2 == 0.0 {
        return Vector3::zeros();
    }
    let d = d2.sqrt();
    let rh = r / d;
    (rh * (3.0 * mu.dot(&rh)) - mu) / (4.0 * std::f64::consts::PI * d2 * d)
}

const LEAF_RINGS: usize = 4;

impl<'a> WakeField<'a> {
    /// Prepare the wakes for evaluation.
    pub fn new(wakes: &'a [SurfaceWake], skip_first: bool, core: f64, theta: f64) -> Self {
        let mut f = WakeField {
            wakes,
            skip_first,
            core,
            theta,
            segments: vec![],
            roots: vec![],
            blocks: vec![],
        };
        let r_first = if skip_first { 1 } else { 0 };
        for w in wakes {
            if theta > 0.0 {
                let root = if w.rows > r_first && w.cols > 0 {
                    Some(f.build(w, r_first, w.rows, 0, w.cols))
                } else {
                    None
                };
                f.roots.push(root);
            } else {
                let cols = w.cols;
                let segs = grid_segments(w.rows, cols, &|r, j| w.vertex(r, j), &|r, j| {
                    if r < r_first {
                        0.0
                    } else {
                        w.gamma[r * cols + j]
                    }
                });
                f.segments.extend(segs);
            }
        }
        f
    }

    fn build(&mut self, w: &SurfaceWake, r0: usize, r1: usize, c0: usize, c1: usize) -> usize {
        let mut moment = Vector3::zeros();
        let mut wsum = 0.0;
        let mut centre_w = Vector3::zeros();
        let mut centre_g = Vector3::zeros();
        let count = ((r1 - r0) * (c1 - c0)) as f64;
        for r in r0..r1 {
            for j in c0..c1 {
                let c = w.ring(r, j);
                let mu = ring_moment(&c, w.gamma[r * w.cols + j]);
                let cen = (c[0] + c[1] + c[2] + c[3]) * 0.25;
                moment += mu;
                let wt = mu.norm();
                wsum += wt;
                centre_w += cen * wt;
                centre_g += cen;
            }
        }
        let centre = if wsum > 0.0 {
            centre_w / wsum
        } else {
            centre_g / count
        };
        let mut radius: f64 = 0.0;
        for r in r0..=r1 {
            for j in c0..=c1 {
                radius = radius.max((w.vertex(r, j) - centre).norm());
            }
        }
        let idx = self.blocks.len();
        self.blocks.push(Block {
            centre,
            radius,
            moment,
            children: None,
            rings: (r0, r1, c0, c1),
        });
        if (r1 - r0) * (c1 - c0) > LEAF_RINGS {
            let (a, b) = if r1 - r0 >= c1 - c0 {
                let rm = (r0 + r1) / 2;
                (self.build(w, r0, rm, c0, c1), self.build(w, rm, r1, c0, c1))
            } else {
                let cm = (c0 + c1) / 2;
                (self.build(w, r0, r1, c0, cm), self.build(w, r0, r1, cm, c1))
            };
            self.blocks[idx].children = Some((a, b));
        }
        idx
    }

    /// Induced velocity at `p`.
    pub fn velocity(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        if self.theta <= 0.0 {
            for s in &self.segments {
                v += segment_velocity(p, &s.a, &s.b, self.core) * s.gamma;
            }
            return v;
        }
        let mut stack: Vec<usize> = Vec::with_capacity(64);
        for (w, root) in self.wakes.iter().zip(&self.roots) {
            let Some(root) = root else { continue };
            stack.push(*root);
            while let Some(k) = stack.pop() {
                let b = &self.blocks[k];
                let d = (p - b.centre).norm();
                if b.radius < self.theta * d {
                    v += dipole_velocity(p, &b.centre, &b.moment);
                } else if let Some((c1, c2)) = b.children {
                    stack.push(c1);
                    stack.push(c2);
                } else {
                    let (r0, r1, c0, c1) = b.rings;
                    for r in r0..r1 {
                        for j in c0..c1 {
                            let g = w.gamma[r * w.cols + j];
                            if g != 0.0 {
                                v += ring_velocity(p, &w.ring(r, j), self.core) * g;
                            }
                        }
                    }
                }
            }
        }
        let _ = self.skip_first;
        v
    }
}
