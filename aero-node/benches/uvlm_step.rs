//! One unsteady UVLM step of the X-HALE lattice (cases/xhale-aero.toml, 636 bound panels) with
//! 50, 100, 200 and 400 wake rows: time per step for rigid geometry (LU re-used) and for a
//! deforming step (influence matrix rebuilt and factorised), and the share of the step spent on
//! the wake's induced velocity, with the exact wake (θ = 0) and the tree code (θ = 0.3).
//!
//!   cargo bench -p aero-node --bench uvlm_step

use aero_node::beam::BeamMotion;
use aero_node::component::lookup_text;
use aero_node::config::AeroConfig;
use aero_node::driver::DriverCase;
use aero_node::uvlm::UvlmModel;
use std::path::Path;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/xhale-aero.toml");
    let c = DriverCase::read(&case)?;
    let files = c.files.clone();
    let text = |p: &str| lookup_text(&files, p);
    let base = AeroConfig::from_toml(&c.config_toml)?;
    let rest = BeamMotion::at_rest(&c.geometry);
    let ext = Default::default();
    println!("threads: {}", rayon::current_num_threads());
    let time_step = |rows: usize, theta: f64, deform: bool| -> anyhow::Result<f64> {
        let mut cfg = base.clone();
        cfg.uvlm.wake_rows = rows;
        cfg.uvlm.far_field_ratio = theta;
        let mut m = UvlmModel::new(
            &cfg,
            c.geometry.clone(),
            c.freestream,
            c.air_density,
            c.dt,
            &text,
        )?;
        m.initial(&rest, &ext)?;
        // Warm-up step (factorises the time-stepping matrix).
        m.step(&rest, 0.0, c.dt, &ext)?;
        let mut best = f64::INFINITY;
        for k in 1..3 {
            let mut mo = rest.clone();
            if deform {
                // A small bending deflection changing the geometry every step.
                for (i, p) in mo.position.iter_mut().enumerate() {
                    p.z += 1e-6 * (k * (i % 7 + 1)) as f64;
                }
            }
            let t0 = Instant::now();
            m.step(&mo, k as f64 * c.dt, c.dt, &ext)?;
            best = best.min(t0.elapsed().as_secs_f64());
        }
        Ok(best)
    };
    let panels: usize = base
        .surfaces
        .iter()
        .map(|s| s.chordwise_panels * (s.nodes.len() - 1) * s.spanwise_panels)
        .sum();
    println!(
        "X-HALE lattice: {panels} bound panels, {} surfaces",
        base.surfaces.len()
    );
    println!(
        "{:>6} {:>6} {:>14} {:>14} {:>12}",
        "theta", "rows", "rigid ms/step", "deform ms/step", "wake share"
    );
    for theta in [0.0, 0.3] {
        let t1 = time_step(1, theta, false)?;
        for rows in [50usize, 100, 200, 400] {
            let tr = time_step(rows, theta, false)?;
            let td = time_step(rows, theta, true)?;
            println!(
                "{theta:>6.2} {rows:>6} {:>14.1} {:>14.1} {:>11.0}%",
                tr * 1e3,
                td * 1e3,
                100.0 * (tr - t1).max(0.0) / tr
            );
        }
    }
    println!("(wake share: (t(rows) − t(1 row))/t(rows), rigid geometry)");
    Ok(())
}
