//! Vortex-ring lattice built from the beam (paper §2.6): each surface is rigid chordwise; its
//! spanwise stations follow the beam elements, and each station's camber line is written from
//! section coordinates into body coordinates with the station's current position and rotation.
//!
//! Ring grid (Katz & Plotkin, *Low-Speed Aerodynamics*, §12.3): uniform chordwise panels, the
//! ring vertices shifted a quarter panel aft of the geometric panels (x/c = (i + ¼)/M), the
//! collocation points at the panels' ¾-chord (x/c = (i + ¾)/M) midway between stations.
//! Ring (i, j) has corners A = (i, j), B = (i, j+1), C = (i+1, j+1), D = (i+1, j) (vertex row i
//! chordwise, column j spanwise) and normal n = (C − A) × (B − D)/|…|.

use crate::beam::{BeamGeometry, BeamMotion, SectionMotion};
use crate::surface::Surface;
use nalgebra::Vector3;

/// A spanwise station of a surface: where it sits on the beam and its undeformed section.
#[derive(Debug, Clone)]
pub struct Station {
    /// Beam nodes of the element the station lies on and its fraction from `a` to `b`.
    pub a: usize,
    pub b: usize,
    pub w: f64,
    pub chord: f64,
    pub elastic_axis: f64,
    /// Undeformed chord direction, normal and span axis (section convention).
    pub chord_dir0: Vector3<f64>,
    pub normal0: Vector3<f64>,
    pub span0: Vector3<f64>,
}

/// The static description of one surface's lattice.
#[derive(Debug, Clone)]
pub struct SurfaceLattice {
    pub name: String,
    /// Chordwise rows M and spanwise columns N.
    pub m: usize,
    pub n: usize,
    pub stations: Vec<Station>,
    /// Undeformed ring vertices relative to their station's axis point, [(M+1)·(N+1)].
    pub vertex_offset0: Vec<Vector3<f64>>,
    /// Undeformed collocation offsets at both bounding stations, [M·N] each (left, right).
    pub colloc_offset0: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// Offset of the local quarter-chord point of each station.
    pub quarter_offset0: Vec<Vector3<f64>>,
}

/// Current geometry and velocities of one surface's lattice, body frame.
#[derive(Debug, Clone, Default)]
pub struct LatticeState {
    pub vertices: Vec<Vector3<f64>>,
    pub vertex_velocity: Vec<Vector3<f64>>,
    pub colloc: Vec<Vector3<f64>>,
    pub colloc_velocity: Vec<Vector3<f64>>,
    pub normal: Vec<Vector3<f64>>,
    pub area: Vec<f64>,
    /// Current station axis points, chord directions, normals and span axes.
    pub station_point: Vec<Vector3<f64>>,
    pub station_chord: Vec<Vector3<f64>>,
    pub station_normal: Vec<Vector3<f64>>,
    pub station_span: Vec<Vector3<f64>>,
    pub station_quarter: Vec<Vector3<f64>>,
    pub station_quarter_velocity: Vec<Vector3<f64>>,
}

impl SurfaceLattice {
    /// Build the lattice of a resolved surface on the undeformed beam.
    pub fn build(s: &Surface, g: &BeamGeometry) -> Self {
        let sp = s.spanwise_panels;
        let n_el = s.strip_count();
        let n = n_el * sp;
        let m = s.chordwise_panels;
        let mut stations = Vec::with_capacity(n + 1);
        for j in 0..=n {
            let e = (j / sp).min(n_el - 1);
            let w = (j - e * sp) as f64 / sp as f64;
            let lerp = |v: &[f64]| v[e] * (1.0 - w) + v[e + 1] * w;
            let fa = &s.frames[e];
            let fb = &s.frames[e + 1];
            let c0 = (fa.chord * (1.0 - w) + fb.chord * w).normalize();
            let e0 = (fa.span * (1.0 - w) + fb.span * w).normalize();
            // Re-orthogonalise the normal against the interpolated chord and span.
            let n0 = c0.cross(&e0).normalize();
            stations.push(Station {
                a: s.nodes[e],
                b: s.nodes[e + 1],
                w,
                chord: lerp(&s.chord),
                elastic_axis: lerp(&s.elastic_axis),
                chord_dir0: c0,
                normal0: n0,
                span0: e0,
            });
        }
        let section_point = |st: &Station, xc: f64| -> Vector3<f64> {
            let zc = s.camber_at(xc.min(1.0));
            st.chord_dir0 * ((xc - st.elastic_axis) * st.chord) + st.normal0 * (zc * st.chord)
        };
        let mut vertex_offset0 = Vec::with_capacity((m + 1) * (n + 1));
        for i in 0..=m {
            let xc = (i as f64 + 0.25) / m as f64;
            for st in &stations {
                vertex_offset0.push(section_point(st, xc));
            }
        }
        let mut colloc_offset0 = Vec::with_capacity(m * n);
        for i in 0..m {
            let xc = (i as f64 + 0.75) / m as f64;
            for j in 0..n {
                colloc_offset0.push((
                    section_point(&stations[j], xc),
                    section_point(&stations[j + 1], xc),
                ));
            }
        }
        let quarter_offset0 = stations.iter().map(|st| section_point(st, 0.25)).collect();
        let _ = g;
        SurfaceLattice {
            name: s.name.clone(),
            m,
            n,
            stations,
            vertex_offset0,
            colloc_offset0,
            quarter_offset0,
        }
    }

    /// Index of vertex (i, j).
    #[inline]
    pub fn v(&self, i: usize, j: usize) -> usize {
        i * (self.n + 1) + j
    }

    /// Number of rings.
    pub fn panels(&self) -> usize {
        self.m * self.n
    }

    /// Corners of ring (i, j) from a vertex array.
    #[inline]
    pub fn ring(&self, verts: &[Vector3<f64>], i: usize, j: usize) -> [Vector3<f64>; 4] {
        [
            verts[self.v(i, j)],
            verts[self.v(i, j + 1)],
            verts[self.v(i + 1, j + 1)],
            verts[self.v(i + 1, j)],
        ]
    }

    /// The lattice at beam motion `mo`.
    pub fn state(&self, g: &BeamGeometry, mo: &BeamMotion) -> LatticeState {
        let motions: Vec<SectionMotion> = self
            .stations
            .iter()
            .map(|st| SectionMotion::between(g, mo, st.a, st.b, st.w))
            .collect();
        let ns = self.n + 1;
        let mut out = LatticeState {
            vertices: Vec::with_capacity(self.vertex_offset0.len()),
            vertex_velocity: Vec::with_capacity(self.vertex_offset0.len()),
            ..Default::default()
        };
        for (k, off) in self.vertex_offset0.iter().enumerate() {
            let sm = &motions[k % ns];
            let p = sm.x + sm.rotation * off;
            out.vertices.push(p);
            out.vertex_velocity.push(sm.point_velocity(&p));
        }
        for (k, (l, r)) in self.colloc_offset0.iter().enumerate() {
            let j = k % self.n;
            let (ml, mr) = (&motions[j], &motions[j + 1]);
            let pl = ml.x + ml.rotation * l;
            let pr = mr.x + mr.rotation * r;
            out.colloc.push((pl + pr) * 0.5);
            out.colloc_velocity
                .push((ml.point_velocity(&pl) + mr.point_velocity(&pr)) * 0.5);
        }
        for i in 0..self.m {
            for j in 0..self.n {
                let c = self.ring(&out.vertices, i, j);
                let nv = (c[2] - c[0]).cross(&(c[1] - c[3]));
                let norm = nv.norm();
                out.area.push(0.5 * norm);
                out.normal
                    .push(if norm > 0.0 { nv / norm } else { Vector3::z() });
            }
        }
        for (st, sm) in self.stations.iter().zip(&motions) {
            out.station_point.push(sm.x);
            out.station_chord.push(sm.rotation * st.chord_dir0);
            out.station_normal.push(sm.rotation * st.normal0);
            out.station_span.push(sm.rotation * st.span0);
        }
        for (k, off) in self.quarter_offset0.iter().enumerate() {
            let sm = &motions[k];
            let p = sm.x + sm.rotation * off;
            out.station_quarter.push(p);
            out.station_quarter_velocity.push(sm.point_velocity(&p));
        }
        out
    }

    /// Trailing-edge ring vertices (vertex row M) of a state.
    pub fn trailing_edge(&self, st: &LatticeState) -> Vec<Vector3<f64>> {
        (0..=self.n)
            .map(|j| st.vertices[self.v(self.m, j)])
            .collect()
    }
}
