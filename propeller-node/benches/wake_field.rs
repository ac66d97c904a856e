//! The propeller's wake sums on a field taken from a recording of a coupled run: the wake
//! particles after step K − 1 (the propeller's step reply) and the lattice and wake aero-node
//! sent for step K (the propeller's step request), summed at the particles as one sub-step's
//! convection does with relaxation on (`ll_vvp/wake.rs`: the particles' own field, then the
//! lattice's), by the tree at the case's θ; and the direct kernel alone.
//!
//!   SLIPSTREAM_BENCH_RECORDING=runs/.../recording.mcap [SLIPSTREAM_BENCH_STEP=400] \
//!   [SLIPSTREAM_BENCH_THETA=0.5] cargo bench -p propeller-node --bench wake_field \
//!   [--features vpm-stats]
//!
//! Prints each sum's fastest and median wall time of REPS and its mean CPU time (all threads:
//! steadier than the wall on a shared machine), the tree's error against the direct sum
//! (relative RMS; the direct sums are cached in the temporary directory per recording and
//! step), and the direct kernel's time per pair on one thread. With `--features vpm-stats` also
//! the tree's work: direct blocks and pairs by distance, local and point expansions, and the
//! leaves' radii. Without a recording it says so and stops (the synthetic field is
//! `xhale_step`'s).

use propeller_node::lattice::lattice_particles;
use propeller_node::vpm::direct::induced_direct;
use propeller_node::vpm::kernel::{p2p_leaf_f32, Soa, SoaSources};
use propeller_node::vpm::tree::Tree;
use propeller_node::vpm::{relative_rms, Induced, Sources};
use recordings::reader::MessageStream;
use schemas::v1;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[path = "support/case.rs"]
mod case;
#[path = "support/wire.rs"]
mod wire;
use wire::{particle_field, Field};

const REPS: usize = 7;

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The particles after step `k − 1` and the vorticity of step `k`'s request.
fn read(path: &Path, k: u64) -> (Field, v1::LiftingSurfaceVorticity) {
    let mut s = MessageStream::open(path, |t| {
        t == "propeller/step/request" || t == "propeller/step/reply"
    })
    .unwrap_or_else(|e| panic!("{e}"));
    let mut particles = None;
    while let Some(m) = s.next_message().expect("read") {
        if s.topic(&m) == "propeller/step/reply" {
            let r: v1::StepReply = prost::Message::decode(m.data.as_slice()).expect("reply");
            if r.step + 1 == k {
                let p = r
                    .outputs
                    .and_then(|o| o.particles)
                    .expect("reply particles");
                particles = Some(particle_field(&p));
            }
        } else {
            let r: v1::StepRequest = prost::Message::decode(m.data.as_slice()).expect("request");
            if r.step == k {
                let v = r
                    .inputs
                    .and_then(|i| i.vorticity)
                    .expect("request vorticity");
                let p = particles.expect("the reply of step k − 1 comes before step k");
                return (p, v);
            }
        }
    }
    panic!(
        "{}: no propeller step {k} (and reply {})",
        path.display(),
        k.saturating_sub(1)
    );
}

/// This process's CPU time (all threads, user + system), ms, from /proc/self/stat (0 where
/// there is none).
fn cpu_ms() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // After the command's ")": the state, then numbers from ppid (field 4) on; utime and stime
    // are fields 14 and 15, in clock ticks of 10 ms.
    let rest = s.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = rest
        .split_whitespace()
        .skip(1)
        .filter_map(|v| v.parse().ok())
        .collect();
    f.get(10)
        .zip(f.get(11))
        .map_or(0.0, |(u, s)| (u + s) * 10.0)
}

/// Fastest and median wall time of REPS runs of `f`, and the mean CPU time per run, ms.
fn time<R>(mut f: impl FnMut() -> R) -> (f64, f64, f64) {
    let c0 = cpu_ms();
    let mut t: Vec<f64> = (0..REPS)
        .map(|_| {
            let s = Instant::now();
            std::hint::black_box(f());
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    let cpu = (cpu_ms() - c0) / REPS as f64;
    t.sort_by(f64::total_cmp);
    (t[0], t[REPS / 2], cpu)
}

/// The direct sums of the particles' own field and of the lattice's at the particles, from the
/// cache `file` if it holds them (12 f64 per target and sum), else computed and cached.
fn direct(
    file: &Path,
    x: &[[f64; 3]],
    own: Sources<'_>,
    lat: Sources<'_>,
) -> (Vec<Induced>, Vec<Induced>) {
    let n = x.len();
    if let Ok(b) = std::fs::read(file) {
        if b.len() == 2 * n * 12 * 8 {
            let v: Vec<f64> = b
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect();
            let un = |w: &[f64]| -> Vec<Induced> {
                w.chunks_exact(12)
                    .map(|c| Induced {
                        u: [c[0], c[1], c[2]],
                        grad: [[c[3], c[4], c[5]], [c[6], c[7], c[8]], [c[9], c[10], c[11]]],
                    })
                    .collect()
            };
            return (un(&v[..12 * n]), un(&v[12 * n..]));
        }
    }
    let (d_own, d_lat) = (induced_direct(x, own), induced_direct(x, lat));
    let mut b = Vec::with_capacity(2 * n * 12 * 8);
    for d in d_own.iter().chain(&d_lat) {
        for v in d.u.iter().chain(d.grad.iter().flatten()) {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    if let Err(e) = std::fs::write(file, b) {
        eprintln!(
            "wake_field: cannot cache the direct sums in {}: {e}",
            file.display()
        );
    }
    (d_own, d_lat)
}

/// The tree's work for the sum over `src` at `x` (`--features vpm-stats`).
#[cfg(feature = "vpm-stats")]
fn work(name: &str, src: Sources<'_>, x: &[[f64; 3]], theta: f64) {
    use propeller_node::vpm::stats;
    let tree = Tree::build(src, theta);
    stats::take();
    std::hint::black_box(tree.induced(x));
    let c = stats::take();
    let pairs =
        (c.far_blocks + c.near_blocks) as f64 * propeller_node::vpm::kernel::LANES_F32 as f64;
    let pct = |w: u64| 100.0 * w as f64 / pairs;
    let mut r = tree.leaf_radii();
    r.sort_by(f64::total_cmp);
    let q = |f: f64| r[((r.len() - 1) as f64 * f) as usize];
    println!(
        "{name}: direct blocks {} without and {} with a pair within 7σ; {pairs:.3e} pairs, within 7σ {:.1} %, 9σ {:.1} %, 12σ {:.1} %, 15σ {:.1} %; {} local-expansion cells, {} point-expanded (cell, target) pairs, {} target groups; source leaves' radii 10/50/90 % {:.3}/{:.3}/{:.3} m",
        c.far_blocks,
        c.near_blocks,
        pct(c.within[0]),
        pct(c.within[1]),
        pct(c.within[2]),
        pct(c.within[3]),
        c.m2l,
        c.m2p,
        c.groups,
        q(0.1),
        q(0.5),
        q(0.9)
    );
}

fn main() {
    let Some(path) = std::env::var_os("SLIPSTREAM_BENCH_RECORDING").map(PathBuf::from) else {
        println!("wake_field: set SLIPSTREAM_BENCH_RECORDING to a coupled ll-vvp run's recording.mcap (skipped)");
        return;
    };
    let k: u64 = env_or("SLIPSTREAM_BENCH_STEP", 400);
    let theta: f64 = env_or("SLIPSTREAM_BENCH_THETA", case::setting("theta"));
    let sigma = case::setting("lattice_core");
    let t = Instant::now();
    let ((x, a, sg), vort) = read(&path, k);
    let lat = lattice_particles(&vort, sigma).expect("lattice");
    println!(
        "{}: step {k}: {} particles, {} lattice particles (read in {:.1} s)",
        path.display(),
        x.len(),
        lat.len(),
        t.elapsed().as_secs_f64()
    );
    let own = Sources {
        x: &x,
        alpha: &a,
        sigma: &sg,
    };
    let (f_own, m_own, c_own) = time(|| Tree::build(own, theta).induced(&x));
    let (f_lat, m_lat, c_lat) = time(|| Tree::build(lat.sources(), theta).induced(&x));
    println!(
        "tree θ = {theta}, of {REPS}: own field fastest {f_own:.1} ms, median {m_own:.1} ms, CPU {c_own:.0} ms; lattice's fastest {f_lat:.1} ms, median {m_lat:.1} ms, CPU {c_lat:.0} ms"
    );
    let (bf_own, _, bc_own) = time(|| Tree::build(own, theta));
    let (bf_lat, _, bc_lat) = time(|| Tree::build(lat.sources(), theta));
    println!(
        "of which building the trees: own fastest {bf_own:.1} ms, CPU {bc_own:.0} ms; lattice's fastest {bf_lat:.1} ms, CPU {bc_lat:.0} ms"
    );
    #[cfg(feature = "vpm-stats")]
    {
        work("own", own, &x, theta);
        work("lattice", lat.sources(), &x, theta);
    }
    let id = path
        .canonicalize()
        .unwrap_or(path.clone())
        .display()
        .to_string()
        .bytes()
        .fold(0u64, |h, b| h.wrapping_mul(31).wrapping_add(b as u64));
    let cache = std::env::temp_dir().join(format!("wake_field_direct_{id:016x}_{k}.bin"));
    let (d_own, d_lat) = direct(&cache, &x, own, lat.sources());
    let tree_own = Tree::build(own, theta).induced(&x);
    let tree_lat = Tree::build(lat.sources(), theta).induced(&x);
    let (eu, eg) = relative_rms(&d_own, &tree_own);
    let (lu, lg) = relative_rms(&d_lat, &tree_lat);
    println!(
        "tree against direct (relative RMS): own u {eu:.2e} ∇u {eg:.2e}; lattice's u {lu:.2e} ∇u {lg:.2e}"
    );
    // The direct kernel alone, one thread: 64 particles against 8192 as they lie (the first
    // ones of the field, about the first's position) and the same 8192 moved 1 m away (every
    // block takes the singular branch).
    let soa = SoaSources::new(own);
    let c = x[0];
    let n = 8192.min(x.len());
    let m = 64.min(x.len());
    for (name, shift) in [("as they lie", 0.0), ("1 m away", 1.0)] {
        let mut buf = Soa::<f32>::with_capacity(n);
        buf.push_relative(&soa, 0..n, &[c[0] - shift, c[1], c[2]]);
        let mut out = vec![Induced::default(); m];
        let (fast, med, _) = time(|| p2p_leaf_f32(&x[..m], &c, &buf, 0..n, &mut out));
        println!(
            "direct kernel, one thread, {m} targets × {n} sources {name}: fastest {:.2} ns per pair, median {:.2}",
            fast * 1e6 / (m * n) as f64,
            med * 1e6 / (m * n) as f64
        );
    }
}
