//! `model = "ll-vvp"`: lifting-line blades, a viscous vortex-particle wake and the rotor's
//! inertial and gyroscopic loads (paper §2.3–2.5, §2.7).
//!
//! One structural step from t_k to t_k + dt is `substeps` propeller sub-steps of h = dt/substeps
//! (paper §2.7: half the structural step by default). Each sub-step at τ:
//! 1. blade positions at the azimuth ψ(τ) = Ω·(τ − t0); the hub moves with its velocity;
//! 2. the air velocity at the blades: free stream + particles + the aero lattice and wake
//!    (as particles) + the bound vortices of the blades;
//! 3. section loads and Γ = ½·c·V·c_l (eq. 2);
//! 4. shedding (eq. 12) as the lines of the newest wake sheet between the blade and its
//!    previous position carried by the air: shed vorticity (Γ_old − Γ_new) along the old line,
//!    trailing vorticity (Γ_{j−1} − Γ_j) from each lifting-line node to its old position along
//!    the helix the node swept (`HelicalArc`), each line cut into pieces of length
//!    ≤ σ/overlap so that σ/h ≥ overlap (eq. 9), α = Γ·Δl (`shedding.rs`);
//! 5. convection (eq. 11) and stretching (eq. 10, classical (α·∇)u) by explicit Euler, viscous
//!    diffusion by core spreading σ² ← σ² + 2νh, optionally (`relaxation` > 0) a relaxation of
//!    α towards the direction of the propellers' own vorticity (`wake.rs`);
//! 6. particles beyond the cut-off are removed; blown-up particles stop the run (`wake.rs`).
//!
//! The settings are `config.rs`'s [`LlVvpConfig`].
//!
//! Viscous scheme: core spreading, because at the propeller's Reynolds numbers
//! (ν = 1.46e-5 m²/s) and wake residence times (≈ 0.1 s) σ grows by 0.02 %, so diffusion is
//! immaterial and core spreading costs O(N) where particle strength exchange needs another
//! neighbour sum per sub-step; its known inconsistency at large times (no remeshing) does not
//! arise over such short residence times.
//!
//! The hub loads returned for the step are the aerodynamic loads averaged over its sub-steps
//! plus the inertial loads at t_k.

use crate::blade::geometry::BladeGeometry;
use crate::blade::polar::Polar;
use crate::blade::section::{section_loads, SectionLoads};
use crate::error::{config_err, PropellerError};
use crate::files::CaseFiles;
use crate::hub_loads::HubResult;
use crate::inertia::{inertial_loads, RotorMasses};
use crate::kinematics::{HubMotion, Mount, NodeMotion, Reference, V3};
use crate::rotor::{BladePose, Rotor};
use crate::vpm::direct::{induced_direct_about, induced_direct_soa};
use crate::vpm::kernel::SoaSources;
use crate::vpm::particles::Particles;
use crate::vpm::segments::Segments;
use crate::vpm::tree::Tree;
use crate::vpm::Induced;
use schemas::v1;
use serde::{Deserialize, Serialize};

mod config;
mod shedding;
mod wake;

pub use config::{LlVvpConfig, LlVvpPropeller, MIN_OVERLAP};

/// What changes during a run, per rotor.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct RotorState {
    /// Bound circulation of each blade's segments at the last sub-step.
    pub gamma: Vec<Vec<f64>>,
    /// The lifting-line nodes' previous positions, carried by the air; empty before the first sub-step.
    pub old_line: Vec<Vec<[f64; 3]>>,
    /// Section loads of the last sub-step, blade-major (for drivers).
    #[serde(skip)]
    pub sections: Vec<SectionLoads>,
}

/// The whole run state (bit-exact through JSON).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct LlVvpState {
    pub particles: Particles,
    pub rotors: Vec<RotorState>,
    pub warned_re: Vec<bool>,
    pub warned_alpha: Vec<bool>,
    pub warned_overlap: bool,
    /// How long the rotors ran before t0 during a trim, s: the azimuth is Ω·(τ − t0 + this).
    #[serde(default)]
    pub clock_offset: f64,
}

/// The ll-vvp model.
#[derive(Debug, Clone)]
pub struct LlVvp {
    pub cfg: LlVvpConfig,
    pub rotors: Vec<Rotor>,
    reference: Reference,
    rho: f64,
    pub freestream: V3,
    t0: f64,
    pub state: LlVvpState,
}

/// Diagnostics of one step.
#[derive(Debug, Clone, Default)]
pub struct StepDiagnostics {
    pub particles: usize,
    pub shed: usize,
    pub removed: usize,
    pub min_overlap: f64,
    /// Largest particle strength |α| over the step's sub-steps, m³/s: how close the wake is to
    /// `max_strength` (a blow-up shows as its growth over the steps before).
    pub max_alpha: f64,
}

impl LlVvp {
    pub fn new(
        cfg: &LlVvpConfig,
        files: &CaseFiles,
        reference: Reference,
        rho: f64,
        freestream: V3,
        t0: f64,
    ) -> Result<LlVvp, PropellerError> {
        if cfg.propellers.is_empty() {
            return Err(config_err("`propellers` is empty"));
        }
        let pos = |v: f64, what: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(config_err(format!("{what} = {v} must be positive")))
            }
        };
        pos(cfg.core_radius, "core_radius")?;
        pos(cfg.kinematic_viscosity, "kinematic_viscosity")?;
        pos(cfg.theta, "theta")?;
        pos(cfg.max_strength, "max_strength")?;
        pos(cfg.segment_core, "segment_core")?;
        if let Some(c) = cfg.lattice_core {
            pos(c, "lattice_core")?;
        }
        if !(0.0..=1.0).contains(&cfg.relaxation) {
            return Err(config_err(format!(
                "relaxation = {} must be in [0, 1]",
                cfg.relaxation
            )));
        }
        if cfg.substeps == 0 {
            return Err(config_err("substeps must be at least 1"));
        }
        if !(cfg.overlap.is_finite() && cfg.overlap >= MIN_OVERLAP) {
            return Err(config_err(format!(
                "overlap = {} must be ≥ {MIN_OVERLAP} (σ/h > 1 is paper eq. 9; below 1 only as a coarse setting, warned)",
                cfg.overlap
            )));
        }
        let mut rotors = Vec::new();
        for p in &cfg.propellers {
            let what = |s: String| config_err(format!("propeller `{}`: {s}", p.name));
            if !(p.rpm.is_finite() && p.rpm > 0.0) {
                return Err(what(format!(
                    "rpm = {} must be positive (use `spin` for the sense)",
                    p.rpm
                )));
            }
            if !(p.diameter.is_finite() && p.diameter > 0.0) {
                return Err(what(format!("diameter = {} must be positive", p.diameter)));
            }
            if p.blades == 0 || p.segments == 0 {
                return Err(what("blades and segments must be ≥ 1".into()));
            }
            if !(0.0..0.9).contains(&p.hub_fraction) {
                return Err(what(format!(
                    "hub_fraction = {} must be in [0, 0.9)",
                    p.hub_fraction
                )));
            }
            if !(p.mass >= 0.0 && p.polar_inertia >= 0.0) {
                return Err(what("mass and polar_inertia must be ≥ 0".into()));
            }
            let mount = Mount::new(&p.name, p.node, p.offset, p.axis, &reference)?;
            let (y0, z0) = Rotor::hub_axes(&mount.axis);
            let radius = 0.5 * p.diameter;
            let geom = BladeGeometry::from_csv(files, &p.geometry_file, radius)?;
            let stations = geom.stations(
                p.segments as usize,
                p.hub_fraction,
                p.cosine_spacing,
                p.pitch_deg.to_radians(),
            );
            let mut edges: Vec<f64> = stations.iter().map(|s| s.r_a).collect();
            edges.push(stations[stations.len() - 1].r_b);
            let polar = Polar::from_csv(files, &p.polar_file, p.polar_re)?;
            let masses = (p.polar_inertia > 0.0).then(|| {
                let r: Vec<f64> = stations.iter().map(|s| s.r).collect();
                let w: Vec<f64> = stations.iter().map(|s| s.chord * (s.r_b - s.r_a)).collect();
                RotorMasses::from_polar_inertia(&r, &w, p.blades as usize, p.polar_inertia)
            });
            rotors.push(Rotor {
                name: p.name.clone(),
                mount,
                y0,
                z0,
                blades: p.blades as usize,
                stations,
                edges,
                polar,
                omega: p.rpm * std::f64::consts::PI / 30.0,
                spin: p.spin.sign(),
                diameter: p.diameter,
                hub_mass: p.mass,
                masses,
            });
        }
        let k = rotors.len();
        let state = LlVvpState {
            particles: Particles::default(),
            rotors: rotors
                .iter()
                .map(|r| RotorState {
                    gamma: vec![vec![0.0; r.stations.len()]; r.blades],
                    old_line: vec![],
                    sections: vec![],
                })
                .collect(),
            warned_re: vec![false; k],
            warned_alpha: vec![false; k],
            warned_overlap: false,
            clock_offset: 0.0,
        };
        Ok(LlVvp {
            cfg: cfg.clone(),
            rotors,
            reference,
            rho,
            freestream,
            t0,
            state,
        })
    }

    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// Distinct attachment nodes in order of first appearance.
    pub fn loaded_nodes(&self) -> Vec<usize> {
        let mut v: Vec<usize> = Vec::new();
        for r in &self.rotors {
            if !v.contains(&r.mount.node) {
                v.push(r.mount.node);
            }
        }
        v
    }

    fn motions(&self, nodes: &[NodeMotion]) -> Result<Vec<HubMotion>, PropellerError> {
        if nodes.len() != self.reference.node_count() {
            return Err(PropellerError::Input(format!(
                "beam_state has {} nodes, the configured beam {}",
                nodes.len(),
                self.reference.node_count()
            )));
        }
        Ok(self
            .rotors
            .iter()
            .map(|r| r.mount.motion(nodes, &self.reference))
            .collect())
    }

    /// Bound vortices of every blade with the current Γ, at the given poses.
    fn bound_segments(&self, poses: &[BladePose]) -> Segments {
        let mut s = Segments {
            core: self.cfg.segment_core,
            ..Default::default()
        };
        for (ri, (rot, pose)) in self.rotors.iter().zip(poses).enumerate() {
            for b in 0..rot.blades {
                for (k, st) in rot.stations.iter().enumerate() {
                    let a = pose.hub + st.r_a * pose.e_r[b];
                    let e = pose.hub + st.r_b * pose.e_r[b];
                    // Bound vortex Γ·s·e_r: from root to tip when s = +1.
                    let g = self.state.rotors[ri].gamma[b][k] * rot.spin;
                    s.push([a.x, a.y, a.z], [e.x, e.y, e.z], g);
                }
            }
        }
        s
    }

    /// Induced velocity (and gradient) of `src` at `targets`: the tree (opening angle θ) from
    /// `tree_threshold` sources on, else the direct sum.
    fn field(&self, targets: &[[f64; 3]], src: &SoaSources) -> Vec<Induced> {
        match self.tree(src) {
            Some(tree) => tree.induced(targets),
            None => induced_direct_soa(targets, src),
        }
    }

    /// The tree [`Self::field`] sums `src` by: from `tree_threshold` sources on.
    fn tree(&self, src: &SoaSources) -> Option<Tree> {
        (src.len() >= self.cfg.tree_threshold).then(|| Tree::build_soa(src.clone(), self.cfg.theta))
    }

    /// The tree over the lattice's particles that the convection sums them by, where it sums
    /// the lattice apart (relaxation): built once per structural step, the tree each
    /// sub-step's [`Self::field`] would build.
    fn lattice_tree(&self, lattice: &Particles) -> Option<Tree> {
        if self.cfg.relaxation > 0.0 {
            self.tree(&SoaSources::new(lattice.sources()))
        } else {
            None
        }
    }

    /// Hub loads at time `t` for the node motion `nodes` without advancing the wake
    /// (the initial outputs).
    pub fn loads_now(
        &self,
        t: f64,
        nodes: &[NodeMotion],
        lattice: &Particles,
    ) -> Result<Vec<HubResult>, PropellerError> {
        let mut m = self.clone();
        let hms = m.motions(nodes)?;
        let mut w = Vec::new();
        let mut scratch = StepDiagnostics::default();
        let aero = if m.cfg.aerodynamics {
            m.substep(
                t,
                t,
                0.0,
                &hms,
                lattice,
                None,
                false,
                &mut w,
                &mut scratch,
                0,
            )?
        } else {
            vec![(V3::zeros(), V3::zeros()); m.rotors.len()]
        };
        Ok(m.assemble(t, &hms, &aero))
    }

    /// Time origin of the azimuth: t0, less the time the rotors ran during a trim.
    fn origin(&self) -> f64 {
        self.t0 - self.state.clock_offset
    }

    /// Trim iteration `k` (steady hub loads for the static trim): the rotors run one more
    /// structural step `dt` before t0 with the hubs held where `nodes` puts them, so that over
    /// the trim iterations the wake develops as it would in a run that started earlier; the
    /// loads are that step's. The last trim iteration ends at t0 with the azimuth step 0 goes
    /// on from.
    pub fn trim_step(
        &mut self,
        k: u64,
        dt: f64,
        nodes: &[NodeMotion],
        lattice: &Particles,
        warnings: &mut Vec<String>,
    ) -> Result<(Vec<HubResult>, StepDiagnostics), PropellerError> {
        self.state.clock_offset = (k + 1) as f64 * dt;
        self.step(self.t0 - dt, dt, k, nodes, lattice, warnings)
    }

    /// One structural step from `t` by `dt` with node motion `nodes` and the lattice particles.
    pub fn step(
        &mut self,
        t: f64,
        dt: f64,
        step: u64,
        nodes: &[NodeMotion],
        lattice: &Particles,
        warnings: &mut Vec<String>,
    ) -> Result<(Vec<HubResult>, StepDiagnostics), PropellerError> {
        let hms = self.motions(nodes)?;
        let mut diag = StepDiagnostics {
            min_overlap: f64::INFINITY,
            ..Default::default()
        };
        let nsub = self.cfg.substeps as usize;
        let h = dt / nsub as f64;
        let mut aero = vec![(V3::zeros(), V3::zeros()); self.rotors.len()];
        if self.cfg.aerodynamics && dt > 0.0 {
            // The lattice is the same over the step: its tree serves every sub-step.
            let tree = self.lattice_tree(lattice);
            for i in 0..nsub {
                let tau = t + i as f64 * h;
                let a = self.substep(
                    t,
                    tau,
                    h,
                    &hms,
                    lattice,
                    tree.as_ref(),
                    true,
                    warnings,
                    &mut diag,
                    step,
                )?;
                for (acc, x) in aero.iter_mut().zip(a) {
                    acc.0 += x.0 / nsub as f64;
                    acc.1 += x.1 / nsub as f64;
                }
            }
        } else if self.cfg.aerodynamics {
            let mut m = self.clone();
            aero = m.substep(
                t, t, 0.0, &hms, lattice, None, false, warnings, &mut diag, step,
            )?;
        }
        diag.particles = self.state.particles.len();
        if diag.shed > 0 && diag.min_overlap < 1.0 && !self.state.warned_overlap {
            self.state.warned_overlap = true;
            warnings.push(format!("step {step}: shed particles have σ/h = {:.2} < 1 (eq. 9); the spacing along the lines is σ/overlap, across them the segment length: raise the core or add segments (warned once)", diag.min_overlap));
        }
        Ok((self.assemble(t, &hms, &aero), diag))
    }

    /// Particles along the blades' bound vortices (α = s·Γ·Δl, pieces ≤ σ/overlap) for circulations `gamma`.
    fn bound_particles(
        &self,
        poses: &[BladePose],
        gamma: &[Vec<Vec<f64>>],
        sign: f64,
    ) -> Particles {
        let sigma = self.cfg.core_radius;
        let hmax = sigma / self.cfg.overlap;
        let mut out = Particles::default();
        for (ri, (rot, pose)) in self.rotors.iter().zip(poses).enumerate() {
            for (b, gb) in gamma[ri].iter().enumerate().take(rot.blades) {
                for (k, st) in rot.stations.iter().enumerate() {
                    let g = sign * rot.spin * gb[k];
                    let len = st.r_b - st.r_a;
                    let n = ((len / hmax).ceil() as usize).clamp(1, 200);
                    for q in 0..n {
                        let r = st.r_a + (q as f64 + 0.5) / n as f64 * len;
                        let x = pose.hub + r * pose.e_r[b];
                        let a = g * len / n as f64 * pose.e_r[b];
                        out.push([x.x, x.y, x.z], [a.x, a.y, a.z], sigma, ri as u32);
                    }
                }
            }
        }
        out
    }

    /// Section loads of every blade for the air velocities `air` at the targets (control points
    /// then nodes, per blade): forces about each hub, circulations, sections.
    #[allow(clippy::type_complexity)]
    fn blade_loads(
        &self,
        poses: &[BladePose],
        hms: &[HubMotion],
        air: &[V3],
    ) -> (Vec<(V3, V3)>, Vec<Vec<Vec<f64>>>, Vec<Vec<SectionLoads>>) {
        let mut out = Vec::new();
        let mut gammas = Vec::new();
        let mut secs = Vec::new();
        let mut k_t = 0;
        for (ri, (rot, pose)) in self.rotors.iter().zip(poses).enumerate() {
            let hm = &hms[ri];
            let (mut f, mut m) = (V3::zeros(), V3::zeros());
            let mut sections = Vec::new();
            let mut gam = Vec::new();
            for b in 0..rot.blades {
                let mut gb = Vec::new();
                for st in &rot.stations {
                    let p = pose.hub + st.r * pose.e_r[b];
                    let v_rel = air[k_t] - rot.point_velocity(hm, pose, &p, st.r, b);
                    k_t += 1;
                    let sl = section_loads(
                        &v_rel,
                        &pose.x_h,
                        &pose.e_r[b],
                        rot.spin,
                        st,
                        &rot.polar,
                        self.rho,
                        self.cfg.kinematic_viscosity,
                    );
                    let dr = st.r_b - st.r_a;
                    f += sl.force * dr;
                    m += (st.r * pose.e_r[b]).cross(&sl.force) * dr + sl.moment * dr;
                    gb.push(sl.gamma);
                    sections.push(sl);
                }
                k_t += rot.edges.len();
                gam.push(gb);
            }
            out.push((f, m));
            gammas.push(gam);
            secs.push(sections);
        }
        (out, gammas, secs)
    }

    /// Aerodynamic force and moment about the hub centre, per rotor, at τ; sheds and convects
    /// over h when `advance`.
    #[allow(clippy::too_many_arguments)]
    fn substep(
        &mut self,
        t_k: f64,
        tau: f64,
        h: f64,
        hms: &[HubMotion],
        lattice: &Particles,
        lattice_tree: Option<&Tree>,
        advance: bool,
        warnings: &mut Vec<String>,
        diag: &mut StepDiagnostics,
        step: u64,
    ) -> Result<Vec<(V3, V3)>, PropellerError> {
        // 1. Poses; the hub moves on with its velocity from the step's start t_k.
        let poses: Vec<BladePose> = self
            .rotors
            .iter()
            .zip(hms)
            .map(|(r, hm)| {
                r.pose(
                    hm,
                    r.azimuth(tau, self.origin()),
                    &(hm.velocity * (tau - t_k)),
                )
            })
            .collect();
        let gamma_prev: Vec<Vec<Vec<f64>>> =
            self.state.rotors.iter().map(|r| r.gamma.clone()).collect();
        // Sources at the blades: particles + lattice + the bound vortices with the previous Γ.
        let bound_prev = self.bound_particles(&poses, &gamma_prev, 1.0);
        let blade_src = SoaSources::concat(&[
            self.state.particles.sources(),
            lattice.sources(),
            bound_prev.sources(),
        ]);
        // 2. Air velocity at the control points and the lifting-line nodes.
        let mut targets: Vec<[f64; 3]> = Vec::new();
        let mut lines: Vec<Vec<Vec<[f64; 3]>>> = Vec::new();
        for (rot, pose) in self.rotors.iter().zip(&poses) {
            let mut rl = Vec::new();
            for b in 0..rot.blades {
                for st in &rot.stations {
                    let p = pose.hub + st.r * pose.e_r[b];
                    targets.push([p.x, p.y, p.z]);
                }
                let mut line = Vec::new();
                for &r in &rot.edges {
                    let p = pose.hub + r * pose.e_r[b];
                    targets.push([p.x, p.y, p.z]);
                    line.push([p.x, p.y, p.z]);
                }
                rl.push(line);
            }
            lines.push(rl);
        }
        // The few blade points (≈ 20 per blade) by the direct sum (no tree error at the blades),
        // each rotor's in single precision about its hub.
        let mut groups = Vec::with_capacity(poses.len());
        let mut k = 0;
        for (rot, pose) in self.rotors.iter().zip(&poses) {
            let n = rot.blades * (rot.stations.len() + rot.edges.len());
            groups.push((&targets[k..k + n], [pose.hub.x, pose.hub.y, pose.hub.z]));
            k += n;
        }
        let base: Vec<V3> = induced_direct_about(&groups, &blade_src)
            .iter()
            .flatten()
            .map(|i| self.freestream + V3::from(i.u))
            .collect();
        let node_air = |air: &[V3], ri: usize, b: usize, j: usize| {
            let mut k = 0;
            for (q, rot) in self.rotors.iter().enumerate() {
                let per = rot.stations.len() + rot.edges.len();
                if q == ri {
                    return air[k + b * per + rot.stations.len() + j];
                }
                k += rot.blades * per;
            }
            V3::zeros()
        };
        // The old lines: where the air has carried the previous lifting lines (or, at the first
        // sub-step, where the air at the lines was one sub-step ago) with the previous Γ (0 at first).
        let mut old = Vec::new();
        let mut gamma_old = Vec::new();
        for (ri, (rot, pose)) in self.rotors.iter().zip(&poses).enumerate() {
            let st = &self.state.rotors[ri];
            if st.old_line.is_empty() {
                old.push(
                    (0..rot.blades)
                        .map(|b| {
                            rot.edges
                                .iter()
                                .enumerate()
                                .map(|(j, &r)| {
                                    let p = V3::from(lines[ri][b][j]);
                                    let v = rot.point_velocity(&hms[ri], pose, &p, r, b);
                                    let q = p + (node_air(&base, ri, b, j) - v) * h;
                                    [q.x, q.y, q.z]
                                })
                                .collect()
                        })
                        .collect::<Vec<Vec<[f64; 3]>>>(),
                );
                gamma_old.push(vec![vec![0.0; rot.stations.len()]; rot.blades]);
            } else {
                old.push(st.old_line.clone());
                gamma_old.push(gamma_prev[ri].clone());
            }
        }
        // 3. Lifting line with the newest sheet, iterated on Γ (the sheet depends on Γ).
        let mut gamma = gamma_prev.clone();
        let mut air = base.clone();
        let mut min_overlap = diag.min_overlap;
        let iterations = if advance { 4 } else { 1 };
        let mut result = None;
        for _ in 0..iterations {
            if advance {
                let sheet = self.sheet(&poses, &lines, &old, &gamma_old, &gamma, &mut min_overlap);
                let extra = crate::vpm::direct::velocity_direct(&targets, sheet.sources());
                air = base
                    .iter()
                    .zip(&extra)
                    .map(|(a, e)| a + V3::from(*e))
                    .collect();
            }
            let (loads, g, secs) = self.blade_loads(&poses, hms, &air);
            gamma = g;
            result = Some((loads, secs));
        }
        let (out, secs) = result.unwrap_or_default();
        for (ri, (rot, ss)) in self.rotors.iter().zip(&secs).enumerate() {
            for (sl, st) in ss.iter().zip(rot.stations.iter().cycle()) {
                if sl.coef.re_clamped && !self.state.warned_re[ri] {
                    self.state.warned_re[ri] = true;
                    let (lo, hi) = rot.polar.re_range();
                    warnings.push(format!(
                        "propeller `{}`: section at r = {:.4} m runs at Re = {:.3e}, outside the polar's [{lo:.3e}, {hi:.3e}]: clamped (warned once)",
                        rot.name, st.r, sl.re
                    ));
                }
                if sl.coef.alpha_clamped && !self.state.warned_alpha[ri] {
                    self.state.warned_alpha[ri] = true;
                    warnings.push(format!(
                        "propeller `{}`: section at r = {:.4} m at α = {:.1}°, outside the polar: clamped (warned once)",
                        rot.name, st.r, sl.alpha.to_degrees()
                    ));
                }
            }
        }
        for (ri, ss) in secs.into_iter().enumerate() {
            self.state.rotors[ri].sections = ss;
            self.state.rotors[ri].gamma = gamma[ri].clone();
        }
        if !advance {
            return Ok(out);
        }
        // 4. Shedding (eq. 12): the sheet of the final Γ joins the wake.
        let sheet = self.sheet(&poses, &lines, &old, &gamma_old, &gamma, &mut min_overlap);
        diag.min_overlap = min_overlap;
        diag.shed += sheet.len();
        // 5. Convection (eq. 11) and stretching (eq. 10) of every particle, the new ones included
        // (`wake.rs`).
        let mut all = std::mem::take(&mut self.state.particles);
        for i in 0..sheet.len() {
            all.push(sheet.x[i], sheet.alpha[i], sheet.sigma[i], sheet.owner[i]);
        }
        let bound_new = self.bound_particles(&poses, &gamma, 1.0);
        self.convect(&mut all, lattice, lattice_tree, &bound_new, h);
        // The lifting lines move with the air and become the next old lines.
        for (ri, rot) in self.rotors.iter().enumerate() {
            self.state.rotors[ri].old_line = (0..rot.blades)
                .map(|b| {
                    (0..rot.edges.len())
                        .map(|j| {
                            let p = lines[ri][b][j];
                            let u = node_air(&air, ri, b, j);
                            [p[0] + u.x * h, p[1] + u.y * h, p[2] + u.z * h]
                        })
                        .collect()
                })
                .collect();
        }
        // 6. Cut-off and blow-up check (`wake.rs`).
        self.cut_off(&mut all, &poses, diag, step)?;
        self.state.particles = all;
        Ok(out)
    }

    /// Hub results from the aerodynamic loads about each hub and the inertial loads.
    fn assemble(&self, t: f64, hms: &[HubMotion], aero: &[(V3, V3)]) -> Vec<HubResult> {
        self.rotors
            .iter()
            .zip(hms)
            .zip(aero)
            .map(|((rot, hm), (f, m_hub))| {
                let psi = rot.azimuth(t, self.origin());
                let pose = rot.pose(hm, psi, &V3::zeros());
                let spin = rot.spin * rot.omega * pose.x_h;
                let masses = if self.cfg.gyroscopic {
                    rot.masses.as_ref()
                } else {
                    None
                };
                let mass = if self.cfg.hub_mass_loads {
                    rot.hub_mass
                } else {
                    0.0
                };
                let (fi, mi) = inertial_loads(hm, mass, masses, &pose.e_r, &spin);
                let v_rel = self.freestream - hm.velocity;
                let n = rot.omega / (2.0 * std::f64::consts::PI);
                HubResult {
                    name: rot.name.clone(),
                    node: rot.mount.node,
                    aero_force: *f,
                    aero_moment: hm.arm.cross(f) + m_hub,
                    inertial_force: fi,
                    inertial_moment: mi,
                    thrust: f.dot(&pose.x_h),
                    torque: -rot.spin * m_hub.dot(&pose.x_h),
                    side_force: f.dot(&pose.y_h),
                    normal_force: f.dot(&pose.z_h),
                    pitch_moment: m_hub.dot(&pose.y_h),
                    yaw_moment: m_hub.dot(&pose.z_h),
                    rpm: rot.omega * 30.0 / std::f64::consts::PI,
                    azimuth: psi,
                    advance_ratio: -v_rel.dot(&pose.x_h) / (n * rot.diameter),
                }
            })
            .collect()
    }

    /// Velocity induced at `points` by the particles and the blades' bound vortices (no free stream).
    pub fn induced_velocity(
        &self,
        t: f64,
        nodes: &[NodeMotion],
        points: &[[f64; 3]],
    ) -> Result<Vec<V3>, PropellerError> {
        let hms = self.motions(nodes)?;
        let poses = self.poses_at(t, &hms);
        let seg = self.bound_segments(&poses);
        let ind = crate::vpm::direct::velocity_direct(points, self.state.particles.sources());
        Ok(points
            .iter()
            .zip(ind)
            .map(|(p, u)| V3::from(u) + V3::from(seg.velocity(p)))
            .collect())
    }

    /// The blades' poses at time `t` for the hub motions `hms`.
    fn poses_at(&self, t: f64, hms: &[HubMotion]) -> Vec<BladePose> {
        self.rotors
            .iter()
            .zip(hms)
            .map(|(r, hm)| r.pose(hm, r.azimuth(t, self.origin()), &V3::zeros()))
            .collect()
    }

    /// The wake the blades have trailed since the last shedding, at time `t` between sub-steps:
    /// the trailing lines from each lifting-line node to its old line with the current Γ, as the
    /// next sub-step would shed them (no shed vorticity: Γ has not changed yet). The particle
    /// field lacks this piece until then; whoever samples the field near the blades between
    /// sub-steps adds it, as the blades themselves do when they solve for Γ. Empty before the
    /// first sub-step.
    pub fn pending_sheet(&self, t: f64, nodes: &[NodeMotion]) -> Result<Particles, PropellerError> {
        let hms = self.motions(nodes)?;
        Ok(self.pending_sheet_at(&self.poses_at(t, &hms)))
    }

    /// [`Self::pending_sheet`] for the blades at `poses`.
    fn pending_sheet_at(&self, poses: &[BladePose]) -> Particles {
        if self.state.rotors.iter().any(|r| r.old_line.is_empty()) {
            return Particles::default();
        }
        let lines: Vec<Vec<Vec<[f64; 3]>>> = self
            .rotors
            .iter()
            .zip(poses)
            .map(|(rot, pose)| {
                (0..rot.blades)
                    .map(|b| {
                        rot.edges
                            .iter()
                            .map(|&r| {
                                let p = pose.hub + r * pose.e_r[b];
                                [p.x, p.y, p.z]
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect();
        let old: Vec<_> = self
            .state
            .rotors
            .iter()
            .map(|r| r.old_line.clone())
            .collect();
        let gamma: Vec<_> = self.state.rotors.iter().map(|r| r.gamma.clone()).collect();
        let mut overlap = f64::INFINITY;
        self.sheet(poses, &lines, &old, &gamma, &gamma, &mut overlap)
    }

    /// The particle field and the blades' bound vortices (wire form).
    ///
    /// With `pending`, the field also holds the piece the blades trailed since the last shedding
    /// ([`Self::pending_sheet`]), so that its vortex lines run on from the blades' bound
    /// segments without a sub-step's gap at the disc: what the coupled exchange sends. Without,
    /// the particles as the state holds them (the isolated driver's recording).
    pub fn particle_field(
        &self,
        t: f64,
        nodes: &[NodeMotion],
        pending: bool,
    ) -> Result<v1::ParticleField, PropellerError> {
        let hms = self.motions(nodes)?;
        let poses = self.poses_at(t, &hms);
        let seg = self.bound_segments(&poses);
        let sheet = if pending {
            self.pending_sheet_at(&poses)
        } else {
            Particles::default()
        };
        let parts = [&self.state.particles, &sheet];
        Ok(v1::ParticleField {
            frame: v1::Frame::Body as i32,
            count: parts.iter().map(|p| p.len()).sum::<usize>() as u32,
            position: parts
                .iter()
                .flat_map(|p| p.x.iter().flatten())
                .copied()
                .collect(),
            strength: parts
                .iter()
                .flat_map(|p| p.alpha.iter().flatten())
                .copied()
                .collect(),
            sigma: parts.iter().flat_map(|p| p.sigma.iter()).copied().collect(),
            blades: Some(v1::VortexSegments {
                start: seg.a.iter().flatten().copied().collect(),
                end: seg.b.iter().flatten().copied().collect(),
                gamma: seg.gamma.clone(),
                core_radius: seg.core,
            }),
        })
    }
}
