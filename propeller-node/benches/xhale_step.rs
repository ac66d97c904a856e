//! One structural step (two propeller sub-steps) of the five X-HALE propellers with about 10⁴
//! wake particles and a synthetic X-HALE-sized lattice + wake from aero-node.

use propeller_node::component::Factory;
use propeller_node::isolated::single_node_beam;
use schemas::component::ComponentFactory;
use schemas::v1;
use std::time::Instant;

#[path = "support/case.rs"]
mod case;
#[path = "support/wire.rs"]
mod wire;

const GEOM: &str = include_str!("../../cases/propellers/apc11x55e_standin_geometry.csv");
const POLAR: &str = include_str!("../../cases/propellers/naca4412_re1.5e6_polar.csv");

/// A beam along y with nodes at y = −2 … 2 (5 nodes, 1 m apart).
fn beam() -> v1::BeamState {
    let mut b = single_node_beam();
    let n = 5;
    b.node_count = n;
    b.position = (0..n).flat_map(|i| [0.0, i as f64 - 2.0, 0.0]).collect();
    b.orientation = (0..n).flat_map(|_| [1.0, 0.0, 0.0, 0.0]).collect();
    for v in [
        &mut b.velocity,
        &mut b.acceleration,
        &mut b.angular_velocity,
        &mut b.angular_acceleration,
    ] {
        *v = vec![0.0; 3 * n as usize];
    }
    b.parent = (0..n as i32).map(|i| i - 1).collect();
    b.undeformed_position = b.position.clone();
    b.undeformed_orientation = b.orientation.clone();
    b
}

/// A wing of 8 m × 0.2 m, 4 × 80 rings, and 40 wake rows of 0.028 m (one step at 14 m/s).
fn lattice() -> v1::LiftingSurfaceVorticity {
    let (rows, cols, wrows) = (4usize, 80usize, 40usize);
    let grid = |nr: usize, x0: f64, dx: f64| -> Vec<f64> {
        (0..=nr)
            .flat_map(|i| {
                (0..=cols).flat_map(move |j| {
                    [x0 + i as f64 * dx, -4.0 + 8.0 * j as f64 / cols as f64, 0.0]
                })
            })
            .collect()
    };
    let gam = |nr: usize| -> Vec<f64> {
        (0..nr * cols)
            .map(|k| {
                let y = -4.0 + 8.0 * ((k % cols) as f64 + 0.5) / cols as f64;
                0.8 * (1.0 - (y / 4.0).powi(2)).sqrt()
            })
            .collect()
    };
    v1::LiftingSurfaceVorticity {
        frame: v1::Frame::Body as i32,
        surfaces: vec![v1::SurfaceVorticity {
            name: "wing".into(),
            rows: rows as u32,
            cols: cols as u32,
            vertex: grid(rows, -0.05, 0.05),
            gamma: gam(rows),
            wake_rows: wrows as u32,
            wake_vertex: grid(wrows, 0.15, 0.028),
            wake_gamma: gam(wrows),
            core_radius: 0.01,
        }],
        freestream: vec![14.0, 0.0, 0.0],
    }
}

fn main() {
    // The tree's opening angle of the coupled X-HALE case (cases/xhale-coupled.toml, the run
    // this step stands for); SLIPSTREAM_BENCH_THETA overrides it.
    let theta = std::env::var("SLIPSTREAM_BENCH_THETA")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| case::setting("theta"));
    // The case's relaxation of the particle strengths (it sums the particles' own field apart);
    // SLIPSTREAM_BENCH_RELAXATION overrides it (0: one sum over all sources).
    let relaxation = std::env::var("SLIPSTREAM_BENCH_RELAXATION")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| case::setting("relaxation"));
    let mut cfg = format!(
        "substeps = 2\ncore_radius = 0.0195\ncutoff_x = 0.6\ntheta = {theta}\nrelaxation = {relaxation}\n"
    );
    for (i, y) in [-2.0, -1.0, 0.0, 1.0, 2.0].iter().enumerate() {
        cfg += &format!(
            "[[propellers]]\nname = \"P{i}\"\nnode = {i}\noffset = [-0.2574, 0.0, -0.023]\naxis = [-1.0, 0.0, 0.0]\nrpm = 6000.0\nspin = \"{}\"\ndiameter = 0.2794\nsegments = 4\ngeometry_file = \"g.csv\"\npolar_file = \"p.csv\"\nmass = 0.023\npolar_inertia = 1.4914e-4\n",
            if *y < 0.0 { "ccw" } else { "cw" }
        );
    }
    let req = v1::ConfigureRequest {
        model: "ll-vvp".into(),
        config_toml: cfg,
        files: vec![
            v1::CaseFile {
                path: "g.csv".into(),
                content: GEOM.as_bytes().to_vec(),
            },
            v1::CaseFile {
                path: "p.csv".into(),
                content: POLAR.as_bytes().to_vec(),
            },
        ],
        dt: 2e-3,
        freestream: vec![14.0, 0.0, 0.0],
        air_density: 1.225,
        initial_inputs: Some(v1::Exchange {
            beam_state: Some(beam()),
            ..Default::default()
        }),
        ..Default::default()
    };
    let mut c = Factory.configure(&req).expect("configure");
    let dt = 2e-3; // structural step; propeller sub-step 1e-3 s = T_P/10 at 6000 RPM
    let lat = lattice();
    let request = |k: u64| v1::StepRequest {
        step: k,
        t: k as f64 * dt,
        dt,
        inputs: Some(v1::Exchange {
            beam_state: Some(beam()),
            vorticity: Some(lat.clone()),
            ..Default::default()
        }),
        ..Default::default()
    };
    let metric = |out: &schemas::component::StepOutput, name: &str| {
        out.metrics
            .iter()
            .find(|m| m.0 == name)
            .map_or(0.0, |m| m.1)
    };
    // The wake grows from the blades until it holds about 10⁴ particles.
    let mut k = 0u64;
    let mut last;
    loop {
        let t = Instant::now();
        let out = c.step(&request(k)).expect("step");
        let el = t.elapsed().as_secs_f64();
        last = metric(&out, "particles");
        if k.is_multiple_of(5) {
            println!(
                "step {k:3}: {last:6} particles, {:6} lattice particles, {:.1} ms",
                metric(&out, "lattice_particles"),
                el * 1e3
            );
        }
        k += 1;
        if last >= 10_000.0 || k > 200 {
            break;
        }
    }
    // The next step, from the same state REPS times: the fastest and the median of the same
    // work (a shared machine only ever adds time), and whether every repetition gave the same
    // hub loads (the step is deterministic).
    const REPS: usize = 15;
    let saved = c.save_state().expect("save state");
    let mut times = Vec::new();
    let mut first: Option<Vec<u8>> = None;
    let mut same = true;
    let mut last_out = None;
    for _ in 0..REPS {
        c.restore_state(&saved).expect("restore state");
        let t = Instant::now();
        let out = c.step(&request(k)).expect("step");
        times.push(t.elapsed().as_secs_f64());
        let loads = prost::Message::encode_to_vec(&v1::Exchange {
            loads: out.outputs.loads.clone(),
            ..Default::default()
        });
        same &= first.get_or_insert_with(|| loads.clone()) == &loads;
        last_out = Some(out.outputs);
    }
    let out = last_out.expect("REPS > 0");
    let field = out.particles;
    let hubs = out.hub_loads.map_or(Vec::new(), |h| h.hubs);
    println!(
        "step {k}: thrust {} N, torque {} N·m",
        hubs.iter()
            .map(|h| format!("{}={:.9}", h.name, h.thrust))
            .collect::<Vec<_>>()
            .join(" "),
        hubs.iter()
            .map(|h| format!("{:.9}", h.torque))
            .collect::<Vec<_>>()
            .join(" ")
    );
    // The tree's error on the wake: the last step's particles and the lattice as sources, the
    // particles as targets, tree at the default θ against the direct sum (velocity and gradient).
    if let Some(p) = field {
        use propeller_node::vpm::direct::{
            induced_direct, induced_direct_about, induced_direct_soa,
        };
        use propeller_node::vpm::{tree::Tree, Sources};
        let latp = propeller_node::lattice::lattice_particles(&lat, 0.0195).expect("lattice");
        let n = p.count as usize;
        let (mut x, mut a, mut sg) = wire::particle_field(&p);
        x.extend_from_slice(&latp.x);
        a.extend_from_slice(&latp.alpha);
        sg.extend_from_slice(&latp.sigma);
        let src = Sources {
            x: &x,
            alpha: &a,
            sigma: &sg,
        };
        let targets = &x[..n];
        let t0 = Instant::now();
        let tree = Tree::build(src, theta);
        let tb = t0.elapsed().as_secs_f64();
        let tv = tree.induced(targets);
        let tt = t0.elapsed().as_secs_f64();
        // The same sum 25 times more: the fastest and the median, steadier figures on a shared
        // machine than one run.
        let mut reps: Vec<f64> = (0..25)
            .map(|_| {
                let t = Instant::now();
                std::hint::black_box(Tree::build(src, theta).induced(targets));
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        reps.sort_by(f64::total_cmp);
        let t1 = Instant::now();
        let d = induced_direct(targets, src);
        let td = t1.elapsed().as_secs_f64();
        let (eu, eg) = propeller_node::vpm::relative_rms(&d, &tv);
        println!(
            "wake sum ({n} particle targets, {} sources): tree θ = {theta} {:.1} ms (build {:.1} ms; of 25 more: fastest {:.1}, median {:.1} ms), direct {:.1} ms; tree error vs direct: u {:.2e}, ∇u {:.2e} (relative RMS)",
            x.len(),
            tt * 1e3,
            tb * 1e3,
            reps[0],
            reps[12],
            td * 1e3,
            eu,
            eg
        );
        // The blade points' sum (a sub-step's air at the blades): 18 points along the two
        // blades of each hub against every source, in f64 and in f32 about each hub, alternated
        // 25 times.
        let soa = propeller_node::vpm::kernel::SoaSources::new(src);
        let hubs: Vec<[f64; 3]> = (0..5).map(|i| [-0.2574, i as f64 - 2.0, -0.023]).collect();
        let points: Vec<Vec<[f64; 3]>> = hubs
            .iter()
            .map(|h| {
                (0..18)
                    .map(|j| {
                        let r = 0.015 * (j % 9 + 1) as f64 * if j < 9 { 1.0 } else { -1.0 };
                        [h[0], h[1] + 0.8 * r, h[2] + 0.6 * r]
                    })
                    .collect()
            })
            .collect();
        let flat: Vec<[f64; 3]> = points.iter().flatten().copied().collect();
        let groups: Vec<(&[[f64; 3]], [f64; 3])> = points
            .iter()
            .zip(&hubs)
            .map(|(p, h)| (p.as_slice(), *h))
            .collect();
        let (mut t64, mut t32) = (Vec::new(), Vec::new());
        for _ in 0..25 {
            let t = Instant::now();
            std::hint::black_box(induced_direct_soa(&flat, &soa));
            t64.push(t.elapsed().as_secs_f64() * 1e3);
            let t = Instant::now();
            std::hint::black_box(induced_direct_about(&groups, &soa));
            t32.push(t.elapsed().as_secs_f64() * 1e3);
        }
        t64.sort_by(f64::total_cmp);
        t32.sort_by(f64::total_cmp);
        let f64s = induced_direct_soa(&flat, &soa);
        let f32s: Vec<_> = induced_direct_about(&groups, &soa).concat();
        let (du, dg) = propeller_node::vpm::relative_rms(&f64s, &f32s);
        println!(
            "blade points ({} targets, {} sources): direct f64 fastest {:.2}, median {:.2} ms; f32 about each hub fastest {:.2}, median {:.2} ms; difference u {du:.1e}, ∇u {dg:.1e} (relative RMS)",
            flat.len(),
            soa.len(),
            t64[0],
            t64[12],
            t32[0],
            t32[12]
        );
    }
    times.sort_by(f64::total_cmp);
    println!(
        "five X-HALE propellers, {last} particles, relaxation {relaxation}: one structural step (2 sub-steps) from the same state {REPS} times: fastest {:.1} ms, median {:.1} ms (goal < 100 ms on 2 cores); hub loads the same every time: {}",
        times[0] * 1e3,
        times[REPS / 2] * 1e3,
        if same { "yes" } else { "NO" }
    );
}
