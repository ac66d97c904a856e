//! Particle–particle velocity + gradient: direct O(N²) (rayon) against the Barnes–Hut tree.
//! Prints times, interactions per second, the tree's error against direct, and the crossover.
//! For N ≥ 5·10⁴ the direct sum is timed on a subset of targets and scaled (stated in the output).

use propeller_node::vpm::direct::induced_direct;
use propeller_node::vpm::tree::Tree;
use propeller_node::vpm::{Induced, Sources};
use std::time::Instant;

struct Field {
    x: Vec<[f64; 3]>,
    a: Vec<[f64; 3]>,
    s: Vec<f64>,
}

/// A wake-like field: particles in a cylinder (R = 0.14 m, L = 1 m) with swirling strengths,
/// core σ = 1.3·h with h the mean spacing.
fn field(n: usize) -> Field {
    let mut seed: u64 = 0x9E3779B97F4A7C15;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let vol = std::f64::consts::PI * 0.14f64.powi(2) * 1.0;
    let h = (vol / n as f64).cbrt();
    let mut f = Field {
        x: vec![],
        a: vec![],
        s: vec![],
    };
    for _ in 0..n {
        let r = 0.14 * rnd().sqrt();
        let th = 2.0 * std::f64::consts::PI * rnd();
        let x = rnd();
        let g = 1e-4 * (0.5 + rnd()) * (0.02 / h).powi(3).min(1.0);
        f.x.push([x, r * th.cos(), r * th.sin()]);
        f.a.push([0.1 * g * (rnd() - 0.5), -g * th.sin(), g * th.cos()]);
        f.s.push(1.3 * h);
    }
    f
}

fn rel_err(d: &[Induced], t: &[Induced]) -> (f64, f64) {
    let (mut eu, mut su, mut eg, mut sg) = (0.0, 0.0, 0.0, 0.0);
    for (a, b) in d.iter().zip(t) {
        for i in 0..3 {
            eu += (a.u[i] - b.u[i]).powi(2);
            su += a.u[i].powi(2);
            for l in 0..3 {
                eg += (a.grad[i][l] - b.grad[i][l]).powi(2);
                sg += a.grad[i][l].powi(2);
            }
        }
    }
    ((eu / su).sqrt(), (eg / sg).sqrt())
}

fn peak_gflops() -> (f64, String) {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let mhz = info
        .lines()
        .find(|l| l.starts_with("cpu MHz"))
        .and_then(|l| l.split(':').nth(1))
        .and_then(|v| v.trim().parse::<f64>().ok())
        .unwrap_or(0.0);
    let model = info
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .unwrap_or("?")
        .trim()
        .to_string();
    let avx512 = info.contains("avx512f");
    let flops_per_cycle = if avx512 { 32.0 } else { 16.0 }; // 2 FMA units × lanes × 2
    let cores = rayon::current_num_threads() as f64;
    (mhz * 1e-3 * flops_per_cycle * cores, model)
}

fn main() {
    let (peak, model) = peak_gflops();
    println!(
        "machine: {model}, {} rayon threads, peak ≈ {peak:.0} GFLOP/s (FMA, f64)",
        rayon::current_num_threads()
    );
    println!(
        "{:>7} {:>12} {:>10} {:>6} {:>10} {:>10} {:>10} {:>10}",
        "N", "direct s", "Mint/s", "theta", "tree s", "err u", "err grad", "speed-up"
    );
    for &n in &[2_000usize, 5_000, 10_000, 50_000, 200_000] {
        let f = field(n);
        let src = Sources {
            x: &f.x,
            alpha: &f.a,
            sigma: &f.s,
        };
        // Direct on a subset of targets when N is large, scaled to all N targets.
        let m = if n <= 10_000 { n } else { 2_000 };
        let stride = n / m;
        let sub: Vec<[f64; 3]> = (0..m).map(|i| f.x[i * stride]).collect();
        let t = Instant::now();
        let d = induced_direct(&sub, src);
        let td = t.elapsed().as_secs_f64() * (n as f64 / m as f64);
        let ips = (n as f64) * (n as f64) / td;
        for &theta in &[0.3, 0.12] {
            let t = Instant::now();
            let tree = Tree::build(src, theta);
            let tb = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let all = tree.induced(&f.x);
            let tt = tb + t.elapsed().as_secs_f64();
            let tsub: Vec<Induced> = (0..m).map(|i| all[i * stride]).collect();
            let (eu, eg) = rel_err(&d, &tsub);
            println!(
                "{n:7} {td:12.4}{} {:10.1} {theta:6.2} {tt:10.4} {eu:10.2e} {eg:10.2e} {:10.2}",
                if m < n { "*" } else { " " },
                ips / 1e6,
                td / tt
            );
        }
    }
    println!("* direct timed on 2000 targets and scaled by N/2000 (all N sources).");
    println!("Direct kernel: ≈ 90 flops per interaction (velocity + gradient, erfc fit + exp).");
}
