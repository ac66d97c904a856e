//! Particle–particle velocity + gradient: direct O(N²) (rayon) against the Barnes–Hut tree.
//! Prints times, interactions per second (wall and per CPU-second), the tree's error against
//! direct, and the time ratios between sizes. Sizes from `VPM_BENCH_N=2000,5000` if set.
//! For N ≥ 5·10⁴ the direct sum is timed on a subset of targets and scaled (stated in the output).
//!
//! Two fields (`VPM_BENCH_FIELD=cylinder` or `wake` for one of them; both by default):
//! - `cylinder`: N particles in a fixed cylinder, spacing and core shrinking as N grows (the
//!   density grows; edge effects make the pairs within the Gaussian cores per particle rise);
//! - `wake`: a wake that lengthens at fixed spacing and core, as a propeller's does while it
//!   sheds (the same radius; the spacing of the cylinder at N = 10⁴): N grows with the length,
//!   and the work per particle of any method should not, so its growth is the method's own.

use propeller_node::vpm::direct::induced_direct;
use propeller_node::vpm::tree::Tree;
use propeller_node::vpm::{Induced, Sources};
use std::time::Instant;

struct Field {
    x: Vec<[f64; 3]>,
    a: Vec<[f64; 3]>,
    s: Vec<f64>,
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    /// R = 0.14 m, L = 1 m, σ = 1.3·h with h = (V/N)^⅓.
    Cylinder,
    /// R = 0.14 m, h fixed at the cylinder's for N = 10⁴, L = N·h³/(πR²), σ = 1.3·h.
    Wake,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Cylinder => "cylinder (fixed volume, density grows with N)",
            Kind::Wake => "wake (fixed spacing and core, length grows with N)",
        }
    }
}

/// A wake-like field: particles in a cylinder of radius 0.14 m with swirling strengths,
/// core σ = 1.3·h with h the mean spacing; see [`Kind`] for length and spacing.
fn field(n: usize, kind: Kind) -> Field {
    let mut seed: u64 = 0x9E3779B97F4A7C15;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let area = std::f64::consts::PI * 0.14f64.powi(2);
    let (h, length) = match kind {
        Kind::Cylinder => ((area / n as f64).cbrt(), 1.0),
        Kind::Wake => {
            let h = (area / 1e4).cbrt();
            (h, n as f64 * h.powi(3) / area)
        }
    };
    let mut f = Field {
        x: vec![],
        a: vec![],
        s: vec![],
    };
    for _ in 0..n {
        let r = 0.14 * rnd().sqrt();
        let th = 2.0 * std::f64::consts::PI * rnd();
        let x = length * rnd();
        let g = 1e-4 * (0.5 + rnd()) * (0.02 / h).powi(3).min(1.0);
        f.x.push([x, r * th.cos(), r * th.sin()]);
        f.a.push([0.1 * g * (rnd() - 0.5), -g * th.sin(), g * th.cos()]);
        f.s.push(1.3 * h);
    }
    f
}

fn peak_gflops() -> (f64, f64, String, usize) {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    // The first line of /proc/cpuinfo starting with `key`, its value.
    let field = |key: &str| {
        info.lines()
            .find(|l| l.starts_with(key))
            .and_then(|l| l.split(':').nth(1))
            .map(|v| v.trim().to_string())
    };
    let mhz = field("cpu MHz")
        .and_then(|v| v.parse::<f64>().ok())
        .unwrap_or(0.0);
    let model = field("model name").unwrap_or_else(|| "?".into());
    // AMD's Zen 4 (family 25, as Zen 3) runs a 512-bit instruction on its 256-bit units in two
    // halves: four f64 lanes per FMA unit and cycle with AVX-512 as with AVX2 (Zen 5, family 26,
    // has 512-bit units).
    let amd_256 = field("vendor_id").as_deref() == Some("AuthenticAMD")
        && field("cpu family")
            .and_then(|f| f.parse::<u32>().ok())
            .is_some_and(|f| f <= 25);
    let avx512 = info.contains("avx512f") && !amd_256;
    let lanes = if avx512 { 8 } else { 4 };
    let flops_per_cycle = (2 * lanes * 2) as f64; // 2 FMA units × lanes × 2
    let cores = rayon::current_num_threads() as f64;
    (mhz * 1e-3 * flops_per_cycle * cores, mhz, model, lanes)
}

/// Flops of one interaction as written in `vpm::kernel` (an FMA counts 2): the near path
/// (ρ ≤ 8.5: exp, Chebyshev erfcx, kernel factors, cross product, 12 accumulations) and the far
/// path (q = 1: 1/r³ and the accumulations).
const FLOPS_NEAR: f64 = 157.0;
const FLOPS_FAR: f64 = 61.0;

/// Fraction of source–target pairs within 8.5σ (sampled over 200 targets).
fn near_fraction(f: &Field) -> f64 {
    let n = f.x.len();
    let m = 200.min(n);
    let mut near = 0usize;
    for i in 0..m {
        let t = f.x[i * (n / m)];
        for p in 0..n {
            let d2: f64 = (0..3).map(|k| (t[k] - f.x[p][k]).powi(2)).sum();
            if d2 <= (8.5 * f.s[p]).powi(2) {
                near += 1;
            }
        }
    }
    near as f64 / (m * n) as f64
}

/// CPU seconds of this process (all threads), from /proc/self/stat (0 where unavailable): the
/// machine is shared, so the rate per CPU-second is reported beside the wall-clock one.
fn cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let rest = s.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn main() {
    let (peak, mhz, model, lanes) = peak_gflops();
    println!(
        "machine: {model}, {} rayon threads, kernel ISA {}; peak = {} cores × {:.2} GHz × 2 FMA units × {} f64 lanes × 2 = {peak:.0} GFLOP/s",
        rayon::current_num_threads(),
        propeller_node::vpm::kernel::simd_level(),
        rayon::current_num_threads(),
        mhz * 1e-3,
        lanes
    );
    let sizes: Vec<usize> = std::env::var("VPM_BENCH_N")
        .ok()
        .map(|v| v.split(',').filter_map(|s| s.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![2_000, 5_000, 10_000, 50_000, 200_000]);
    let kinds = match std::env::var("VPM_BENCH_FIELD").as_deref() {
        Ok("cylinder") => vec![Kind::Cylinder],
        Ok("wake") => vec![Kind::Wake],
        _ => vec![Kind::Cylinder, Kind::Wake],
    };
    for kind in kinds {
        println!("\nfield: {}", kind.name());
        run(&sizes, kind, peak);
    }
    println!("* direct timed on 2000 targets and scaled by N/2000 (all N sources).");
    println!("GFLOP/s at {FLOPS_NEAR} flops per near (ρ ≤ 8.5) and {FLOPS_FAR} per far interaction, for this field's mix.");
}

fn run(sizes: &[usize], kind: Kind, peak: f64) {
    let thetas = [propeller_node::config::defaults::theta(), 0.5];
    println!(
        "{:>7} {:>11} {:>9} {:>7} {:>7} {:>6} {:>10} {:>10} {:>10} {:>9}",
        "N",
        "direct s",
        "Mint/s",
        "GFLOP/s",
        "% peak",
        "theta",
        "tree s",
        "err u",
        "err grad",
        "speed-up"
    );
    let mut tree_times = Vec::new();
    for &n in sizes {
        let f = field(n, kind);
        let src = Sources {
            x: &f.x,
            alpha: &f.a,
            sigma: &f.s,
        };
        // Direct on a subset of targets when N is large, scaled to all N targets.
        let m = if n <= 10_000 { n } else { 2_000 };
        let stride = n / m;
        let sub: Vec<[f64; 3]> = (0..m).map(|i| f.x[i * stride]).collect();
        let c0 = cpu_seconds();
        let t = Instant::now();
        let d = induced_direct(&sub, src);
        let td = t.elapsed().as_secs_f64() * (n as f64 / m as f64);
        let cpu = (cpu_seconds() - c0) * (n as f64 / m as f64);
        let ips = (n as f64) * (n as f64) / td;
        let fnear = near_fraction(&f);
        let gflops = ips * (fnear * FLOPS_NEAR + (1.0 - fnear) * FLOPS_FAR) * 1e-9;
        for &theta in &thetas {
            // Median of three tree runs (build + evaluation at all N targets).
            let mut runs = Vec::new();
            let mut all = Vec::new();
            for _ in 0..if n >= 50_000 { 1 } else { 3 } {
                let t = Instant::now();
                let tree = Tree::build(src, theta);
                all = tree.induced(&f.x);
                runs.push(t.elapsed().as_secs_f64());
            }
            runs.sort_by(f64::total_cmp);
            let tt = runs[runs.len() / 2];
            if theta == thetas[0] {
                tree_times.push((n, tt));
            }
            let tsub: Vec<Induced> = (0..m).map(|i| all[i * stride]).collect();
            let (eu, eg) = propeller_node::vpm::relative_rms(&d, &tsub);
            println!(
                "{n:7} {td:11.4}{} {:9.1} {gflops:7.1} {:7.1} {theta:6.2} {tt:10.4} {eu:10.2e} {eg:10.2e} {:9.2}",
                if m < n { "*" } else { " " },
                ips / 1e6,
                100.0 * gflops / peak,
                td / tt
            );
        }
        println!(
            "        (pairs within 8.5σ: {:.1} %; direct {cpu:.2} CPU-s: {:.1} Mint per CPU-s, {:.1} GFLOP/s per core = {:.1} % of one core's peak)",
            100.0 * fnear,
            (n * n) as f64 / cpu / 1e6,
            (n * n) as f64 / cpu * (fnear * FLOPS_NEAR + (1.0 - fnear) * FLOPS_FAR) * 1e-9,
            100.0 * (n * n) as f64 / cpu * (fnear * FLOPS_NEAR + (1.0 - fnear) * FLOPS_FAR) * 1e-9
                / (peak / rayon::current_num_threads() as f64)
        );
    }
    for w in tree_times.windows(2) {
        let ((n0, t0), (n1, t1)) = (w[0], w[1]);
        let r = n1 as f64 / n0 as f64;
        println!(
            "tree time ratio N {n0} → {n1} (×{r:.1}): {:.2}  (N log N: {:.2}, N²: {:.1})",
            t1 / t0,
            r * (n1 as f64).ln() / (n0 as f64).ln(),
            r * r
        );
    }
}
