//! `DIR/report.md` of a study, with its SVG plots under `DIR/plots/`.

use super::{history, kept_history, History, RunOutcome, StudyFile, StudyOptions};
use anyhow::{anyhow, Context, Result};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One identified mode of a run.
#[derive(Debug, Clone, Copy)]
pub struct IdMode {
    pub frequency_hz: f64,
    pub damping_ratio: f64,
    pub eigenvalue: (f64, f64),
    /// Norm of the mode's column of C·E (how strongly the outputs see it), when given.
    pub output_norm: Option<f64>,
}

/// Modes whose output norm is below this fraction of the run's largest are left out of the
/// least damping (the flutter line): weakly observed, their damping is the least certain. In
/// the quick matrix of 2026-12-21 this dropped an 18.7 Hz mode (2 % of the largest norm,
/// ζ = −0.0095) that alone made u13.5-6000.aero-gyro look unstable while its tip's mode had
/// ζ = +0.086, and a 52 Hz mode (0.3 %); every other mode there was above 8 %.
pub const OBSERVED: f64 = 0.05;

/// Modes from `slipstream identify --json`, and the fit of each identified output
/// (100·(1 − NRMSE), %, in output order; empty where the file has none).
pub fn modes(path: &Path) -> Result<(Vec<IdMode>, Vec<f64>)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let arr = v["modes"]
        .as_array()
        .ok_or_else(|| anyhow!("{}: no `modes`", path.display()))?;
    let modes = arr
        .iter()
        .filter_map(|m| {
            Some(IdMode {
                frequency_hz: m["frequency_hz"].as_f64()?,
                damping_ratio: m["damping_ratio"].as_f64()?,
                eigenvalue: (m["eigenvalue"][0].as_f64()?, m["eigenvalue"][1].as_f64()?),
                output_norm: m["output_norm"].as_f64(),
            })
        })
        .collect();
    let fits = v["identification"]["fits"]
        .as_array()
        .map(|a| a.iter().filter_map(|f| f["fit_percent"].as_f64()).collect())
        .unwrap_or_default();
    Ok((modes, fits))
}

/// A fit in %: one decimal, or in exponent form where a diverging model put it far below 0.
fn fit_text(f: f64) -> String {
    if f.abs() < 1e4 {
        format!("{f:.1}")
    } else {
        format!("{f:.1e}")
    }
}

/// Where the least damping ratio crosses zero, going up in speed: linear interpolation between
/// the last stable and the first unstable speed. `points` are (speed, least damping ratio).
pub fn flutter_speed(points: &[(f64, f64)]) -> Option<f64> {
    let mut p = points.to_vec();
    p.sort_by(|a, b| a.0.total_cmp(&b.0));
    p.windows(2).find_map(|w| {
        let ((u0, z0), (u1, z1)) = (w[0], w[1]);
        (z0 > 0.0 && z1 <= 0.0).then(|| u0 + (u1 - u0) * z0 / (z0 - z1))
    })
}

/// Where the first mode's symmetric/antisymmetric pair goes unstable: [`flutter_speed`] of the
/// less damped of the two at each speed. `points` are (speed, ζ symmetric, ζ antisymmetric),
/// each from its part's decrement ([`history::decay`]). With a mirror node this is the report's
/// flutter speed: the decrements of the two parts are each one mode, where near ζ = 0 the
/// identification's least damping can miss the sign (2026-12-25, 14.5 m/s: +0.0009 identified
/// against −0.0031 symmetric).
pub fn pair_flutter_speed(points: &[(f64, f64, f64)]) -> Option<f64> {
    let less: Vec<(f64, f64)> = points.iter().map(|&(u, s, a)| (u, s.min(a))).collect();
    flutter_speed(&less)
}

/// The least damping ratio of the modes the outputs see at least [`OBSERVED`] as strongly as
/// the most observed one (all modes where the norms are not given).
pub fn least_damping(modes: &[IdMode]) -> Option<f64> {
    let largest = modes
        .iter()
        .filter_map(|m| m.output_norm)
        .fold(0.0f64, f64::max);
    modes
        .iter()
        .filter(|m| m.output_norm.is_none_or(|n| n >= OBSERVED * largest))
        .map(|m| m.damping_ratio)
        .min_by(|a, b| a.total_cmp(b))
}

struct RunData<'a> {
    o: &'a RunOutcome,
    hist: Option<History>,
    /// Extrema of the tip's vertical displacement after the perturbation ([`tip_extrema`]).
    tip: Vec<(f64, f64, bool)>,
    /// Extrema of the symmetric and antisymmetric tip motion, with a mirror node
    /// ([`History::symmetric_antisymmetric`]).
    sym: Vec<(f64, f64, bool)>,
    anti: Vec<(f64, f64, bool)>,
    modes: Vec<IdMode>,
    /// The identified model's fit to each output, % ([`modes`]).
    fits: Vec<f64>,
    err: Option<String>,
}

impl RunData<'_> {
    fn least_damping(&self) -> Option<f64> {
        least_damping(&self.modes)
    }

    /// ζ of the symmetric and of the antisymmetric tip motion, from their decrements.
    fn pair_damping(&self) -> Option<(f64, f64)> {
        Some((history::decay(&self.sym)?.1, history::decay(&self.anti)?.1))
    }
}

/// The propeller node replay of a run, from its JSON report: "bit for bit (N steps)", the
/// number of differing values, or why it did not run.
fn replay_verdict(path: &Path) -> String {
    let Some(v) = std::fs::read(path)
        .ok()
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
    else {
        return "not checked".into();
    };
    if let Some(e) = v["error"].as_str() {
        let last = e.lines().last().unwrap_or(e).replace('|', "/");
        return format!("failed: {last}");
    }
    match (v["steps"].as_u64(), v["differing_values"].as_u64()) {
        (Some(n), Some(0)) => format!("bit for bit ({n} steps)"),
        (Some(n), Some(d)) => format!("{d} values differ ({n} steps)"),
        _ => "-".into(),
    }
}

/// A number in a table: fixed for ordinary magnitudes, exponent otherwise.
fn num(x: f64) -> String {
    if x == 0.0 || (1e-3..1e5).contains(&x.abs()) {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9 * hi.abs().max(1.0)).max(1e-12);
    (lo - pad, hi + pad)
}

/// Two stacked panels (tip vertical displacement and twist) with one line per series.
fn histories_svg(path: &Path, title: &str, series: &[(String, &History)]) -> Result<()> {
    let e = |x: &dyn std::fmt::Display| anyhow!("drawing {}: {x}", path.display());
    let root = SVGBackend::new(path, (1000, 750)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let panels = root.split_evenly((2, 1));
    let t_range = span(series.iter().flat_map(|(_, h)| h.t.iter().copied()));
    for (k, panel) in panels.iter().enumerate() {
        let value = |h: &History| -> Vec<f64> {
            if k == 0 {
                h.dz.clone()
            } else {
                h.twist_deg.clone()
            }
        };
        let y_range = span(series.iter().flat_map(|(_, h)| value(h)));
        let mut chart = ChartBuilder::on(panel)
            .caption(
                if k == 0 {
                    format!("{title}: tip vertical displacement")
                } else {
                    format!("{title}: tip twist")
                },
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(t_range.0..t_range.1, y_range.0..y_range.1)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(if k == 0 { "Δz (m)" } else { "twist (deg)" })
            .draw()
            .map_err(|x| e(&x))?;
        for (i, (name, h)) in series.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(
                    h.t.iter().copied().zip(value(h)),
                    c.stroke_width(2),
                ))
                .map_err(|x| e(&x))?
                .label(name.clone())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()
            .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// Identified eigenvalues of several runs (Re λ vs Im λ/2π).
fn roots_svg(path: &Path, title: &str, series: &[(String, &[IdMode])]) -> Result<()> {
    let e = |x: &dyn std::fmt::Display| anyhow!("drawing {}: {x}", path.display());
    let root = SVGBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let two_pi = 2.0 * std::f64::consts::PI;
    let xr = span(
        series
            .iter()
            .flat_map(|(_, m)| m.iter().map(|x| x.eigenvalue.0))
            .chain([0.0]),
    );
    let yr = span(
        series
            .iter()
            .flat_map(|(_, m)| m.iter().map(|x| x.eigenvalue.1.abs() / two_pi))
            .chain([0.0]),
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{title}: identified poles"), ("sans-serif", 18))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("Re λ (1/s)")
        .y_desc("Im λ / 2π (Hz)")
        .draw()
        .map_err(|x| e(&x))?;
    chart
        .draw_series(LineSeries::new(
            [(0.0, yr.0), (0.0, yr.1)],
            BLACK.stroke_width(1),
        ))
        .map_err(|x| e(&x))?;
    for (i, (name, m)) in series.iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(m.iter().map(|x| {
                Circle::new(
                    (x.eigenvalue.0, x.eigenvalue.1.abs() / two_pi),
                    5,
                    c.filled(),
                )
            }))
            .map_err(|x| e(&x))?
            .label(name.clone())
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

/// Extrema of the tip's vertical displacement after `t0`: one counts once the response has
/// moved back by 5 % of its range after `t0`, so the blade-passage ripple does not.
fn tip_extrema(h: &History, t0: f64) -> Vec<(f64, f64, bool)> {
    extrema_after(&h.t, &h.dz, t0)
}

/// Extrema of `v` after `t0`, with a hysteresis of 5 % of its range after `t0`.
fn extrema_after(t: &[f64], v: &[f64], t0: f64) -> Vec<(f64, f64, bool)> {
    let t_end = t.last().copied().unwrap_or(t0);
    let delta = 0.05 * History::peak_to_peak(t, v, t0, t_end);
    History::extrema(t, v, t0, delta)
}

/// A zero crossing's speed as the report words it.
fn crossing(u: Option<f64>) -> String {
    u.map_or("not bracketed by these speeds".into(), |u| {
        format!("{u:.2} m/s")
    })
}

/// The items joined by commas, or `empty` when there are none.
fn joined(items: &[String], empty: &str) -> String {
    if items.is_empty() {
        empty.to_string()
    } else {
        items.join(", ")
    }
}

/// Pair two runs' extrema in order, peak with peak and trough with trough, while they are within
/// `max_lag` of each other: (time in `a`, lag of `b` behind `a`, is_peak) for each pair.
fn extremum_lags(
    a: &[(f64, f64, bool)],
    b: &[(f64, f64, bool)],
    max_lag: f64,
) -> Vec<(f64, f64, bool)> {
    a.iter()
        .zip(b)
        .take_while(|(x, y)| x.2 == y.2 && (y.0 - x.0).abs() < max_lag)
        .map(|(x, y)| (x.0, y.0 - x.0, x.2))
        .collect()
}

/// Write the report; returns its path.
pub fn write(
    study_path: &Path,
    study: &StudyFile,
    opts: &StudyOptions,
    outcomes: &[RunOutcome],
) -> Result<PathBuf> {
    let plots = opts.out.join("plots");
    std::fs::create_dir_all(&plots)
        .with_context(|| format!("cannot create {}", plots.display()))?;
    let s = &study.study;
    let data: Vec<RunData> = outcomes
        .iter()
        .map(|o| {
            let hist = kept_history(
                &o.recording(),
                &o.history_json(),
                s.probe_node,
                s.mirror_node,
                o.run.dt,
            );
            let (hist, herr) = match hist {
                Some(Ok(h)) => (Some(h), None),
                Some(Err(e)) => (None, Some(format!("{e:#}"))),
                None => (None, None),
            };
            let ((modes, fits), merr) = match modes(&o.identify_json()) {
                Ok(m) => (m, None),
                Err(e) if o.error.is_none() => ((vec![], vec![]), Some(format!("{e:#}"))),
                Err(_) => ((vec![], vec![]), None),
            };
            let t0 = o.run.perturbation_start.unwrap_or(s.identify.start);
            let tip = hist.as_ref().map_or(vec![], |h| tip_extrema(h, t0));
            let (sym, anti) = hist
                .as_ref()
                .and_then(|h| Some((h, h.symmetric_antisymmetric()?)))
                .map_or((vec![], vec![]), |(h, (zs, za))| {
                    (extrema_after(&h.t, &zs, t0), extrema_after(&h.t, &za, t0))
                });
            RunData {
                o,
                hist,
                tip,
                sym,
                anti,
                modes,
                fits,
                err: o.error.clone().or(herr).or(merr),
            }
        })
        .collect();
    let reference = s
        .reference_modelling
        .clone()
        .unwrap_or_else(|| study.modelling[0].name.clone());
    let full = study
        .modelling
        .last()
        .map(|m| m.name.clone())
        .unwrap_or_default();
    let get = |c: &str, m: &str| {
        data.iter()
            .find(|d| d.o.run.condition.name == c && d.o.run.modelling == m)
    };

    let mut r = String::new();
    writeln!(r, "# Study `{}`\n", study_path.display())?;
    // The binary's commit, not the checkout's HEAD: a study may run while the checkout moves on,
    // and each run's own binary is in the runs table.
    writeln!(
        r,
        "Produced by `slipstream study {} --out {}{}{}`; this report by the slipstream binary of commit `{}` (each run's binary in the runs table).\n",
        study_path.display(),
        opts.out.display(),
        opts.preset
            .as_ref()
            .map(|p| format!(" --preset {p}"))
            .unwrap_or_default(),
        opts.conditions
            .iter()
            .map(|c| format!(" --condition {c}"))
            .chain(opts.modellings.iter().map(|m| format!(" --modelling {m}")))
            .chain(opts.runs.iter().map(|m| format!(" --run {m}")))
            .collect::<String>(),
        crate::COMMIT
    )?;
    if let Some(p) = opts.preset.as_ref().and_then(|p| study.preset.get(p)) {
        writeln!(
            r,
            "Preset `{}`: {}\n",
            opts.preset.as_deref().unwrap_or(""),
            p.description
        )?;
    }
    let id = &s.identify;
    writeln!(
        r,
        "Base case `{}`; probe node {} (histories); identification of every run from t = {} s with {} POD modes at N4SID order {}{}, of the poles with {} < ζ < 0.25{}.\n",
        s.base,
        s.probe_node,
        id.start,
        id.pod,
        id.order,
        if id.decimate > 1 {
            format!(" after decimating by {}", id.decimate)
        } else {
            String::new()
        },
        id.zeta_min,
        id.max_frequency_hz
            .map_or(String::new(), |f| format!(" below {f} Hz"))
    )?;

    writeln!(r, "## Runs\n")?;
    writeln!(
        r,
        "| run | speed (m/s) | RPM | dt (s) | modelling | outcome | simulated (s) | wall (s) | wall per simulated s | recording (MB per simulated s) | propeller node replay | binary |"
    )?;
    writeln!(r, "|---|---|---|---|---|---|---|---|---|---|---|---|")?;
    for d in &data {
        let c = &d.o.run.condition;
        let sim = d.o.run.t_end - d.o.run.t0;
        let size = std::fs::metadata(d.o.recording()).map_or("not kept".into(), |m| {
            format!("{:.1}", m.len() as f64 / 1e6 / sim.max(1e-12))
        });
        writeln!(
            r,
            "| {} | {} | {} | {} | {} | {} | {:.2} | {} | {} | {} | {} | {} |",
            d.o.run.name,
            c.speed,
            c.rpm.map_or("-".into(), |x| format!("{x}")),
            c.dt.map_or("-".into(), |x| format!("{x}")),
            d.o.run.modelling,
            d.err.as_deref().unwrap_or("ok").replace('|', "/"),
            sim,
            d.o.wall_s.map_or("-".into(), |w| format!("{w:.1}")),
            d.o.wall_s
                .map_or("-".into(), |w| format!("{:.1} s", w / sim.max(1e-12))),
            size,
            replay_verdict(&d.o.replay_json()),
            d.o.commit.as_deref().unwrap_or("-")
        )?;
    }

    let trimmed: Vec<_> = data
        .iter()
        .filter_map(|d| {
            d.hist
                .as_ref()
                .and_then(|h| h.trim.as_ref())
                .map(|t| (d, t))
        })
        .collect();
    if !trimmed.is_empty() {
        writeln!(r, "\n## Static aeroelastic trim\n")?;
        writeln!(
            r,
            "Each run starts from the static aeroelastic equilibrium of its case's `[trim]`: fixed-point iterations of the steady UVLM (frozen straight wake), the propellers' steady hub loads and the nonlinear static beam under gravity, until no node moves more than the case's tolerance. Probe node {}.\n",
            s.probe_node
        )?;
        writeln!(
            r,
            "| run | iterations | tip Δz (m) | tip twist (deg) | lift (N) |"
        )?;
        writeln!(r, "|---|---|---|---|---|")?;
        for (d, t) in &trimmed {
            writeln!(
                r,
                "| {} | {} | {} | {} | {} |",
                d.o.run.name,
                t.iterations,
                num(t.dz),
                num(t.twist_deg),
                num(t.lift)
            )?;
        }
    }

    writeln!(r, "\n## Equilibrium before the perturbation\n")?;
    writeln!(
        r,
        "The state each run has reached when its perturbation starts; the drift column (change over the last 0.1 s) and the swing (peak to peak over the last 0.5 s) say how far it is from rest. {}{}{}\n",
        if trimmed.len() == data.iter().filter(|d| d.hist.is_some()).count() {
            "Every run started from its static trim, so the drift is the dynamic start (unsteady wake, the propeller wake developing) and not a settling from the undeformed beam."
        } else {
            "Runs without `[trim]` start from the undeformed beam and their damping brings them towards the static aeroelastic equilibrium."
        },
        {
            let mut phases: Vec<(f64, f64)> = data.iter().filter_map(|d| d.o.run.settling).collect();
            phases.dedup();
            match phases.as_slice() {
                [] => String::new(),
                [(until, beta)] => format!(" The structure was damped with β = {beta} s until {until} s (its `settling` phase) to bring the run into the equilibrium its trim leaves out (the slipstream's load on the wing)."),
                _ => " The runs' structures had settling phases (heavier damping at the start) of their own.".to_string(),
            }
        },
        {
            let gone: Vec<&str> = data
                .iter()
                .filter(|d| d.hist.is_none())
                .map(|d| d.o.run.name.as_str())
                .collect();
            if gone.is_empty() {
                String::new()
            } else {
                format!(
                    " Not in this table or the trim's (their recordings were not kept): {}.",
                    gone.join(", ")
                )
            }
        }
    )?;
    writeln!(
        r,
        "| run | t (s) | tip Δz (m) | drift Δz (m) | swing Δz (m) | tip twist (deg) | lift (N) |"
    )?;
    writeln!(r, "|---|---|---|---|---|---|---|")?;
    for d in &data {
        if let Some(h) = &d.hist {
            let t = d.o.run.perturbation_start.unwrap_or(s.identify.start) - 1e-9;
            let z = History::at(&h.t, &h.dz, t);
            let z_prev = History::at(&h.t, &h.dz, t - 0.1);
            writeln!(
                r,
                "| {} | {:.3} | {} | {} | {:.1e} | {} | {} |",
                d.o.run.name,
                t,
                z.map_or("-".into(), num),
                z.zip(z_prev)
                    .map_or("-".into(), |(a, b)| format!("{:.1e}", a - b)),
                History::peak_to_peak(&h.t, &h.dz, t - 0.5, t),
                History::at(&h.t, &h.twist_deg, t).map_or("-".into(), num),
                History::at(&h.t_aero, &h.lift, t).map_or("-".into(), num),
            )?;
        }
    }

    writeln!(r, "\n## Identified modes\n")?;
    writeln!(
        r,
        "Frequency (Hz) and damping ratio ζ of each identified mode, lowest frequency first; then \
         the fit of the identified model's simulated outputs to the record, 100·(1 − NRMSE) per \
         output. A fit below 0 % (further from the record than its mean) means the model does not \
         describe the record and its modes are doubtful.\n"
    )?;
    for d in &data {
        let mut m = d.modes.clone();
        m.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
        let list: Vec<String> = m
            .iter()
            .map(|x| format!("{:.3} Hz, ζ = {:+.4}", x.frequency_hz, x.damping_ratio))
            .collect();
        let fits = &d.fits;
        let fit = if fits.is_empty() {
            String::new()
        } else {
            let poor = fits.iter().any(|f| f.is_nan() || *f < 0.0);
            format!(
                " (fit {} %{})",
                fits.iter()
                    .map(|f| fit_text(*f))
                    .collect::<Vec<_>>()
                    .join(", "),
                if poor { ": below 0, doubtful" } else { "" }
            )
        };
        writeln!(
            r,
            "- **{}**: {}{fit}",
            d.o.run.name,
            if list.is_empty() {
                "none".to_string()
            } else {
                list.join("; ")
            }
        )?;
    }

    // Flutter speed per modelling and RPM.
    writeln!(r, "\n## Flutter speed\n")?;
    let mut by_rpm: BTreeMap<String, Vec<&super::Condition>> = BTreeMap::new();
    for c in &study.condition {
        by_rpm
            .entry(c.rpm.map_or("-".into(), |x| format!("{x}")))
            .or_default()
            .push(c);
    }
    if let Some(mirror) = s.mirror_node {
        writeln!(r, "From the first mode's pair: at each speed the less damped of the symmetric and the antisymmetric part of the tips' vertical motion (z{0} ± z{mirror})/2, each from its decrement ([below](#decay-of-the-tip-response)), and the speed where it crosses zero (linear interpolation between the last stable and the first unstable speed). Each part is one mode of the pair; near ζ = 0 the identification's least damping (the next list) can have the wrong sign.\n", s.probe_node)?;
        for (rpm, conds) in &by_rpm {
            for m in &study.modelling {
                let pts: Vec<(f64, f64, f64)> = conds
                    .iter()
                    .filter_map(|c| {
                        let (zs, za) = get(&c.name, &m.name)?.pair_damping()?;
                        Some((c.speed, zs, za))
                    })
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                let list: Vec<String> = pts
                    .iter()
                    .map(|(u, zs, za)| format!("{u} m/s: ζ = {:+.4}", zs.min(*za)))
                    .collect();
                writeln!(
                    r,
                    "- RPM {rpm}, **{}**: {} → flutter speed {}",
                    m.name,
                    list.join(", "),
                    crossing(pair_flutter_speed(&pts))
                )?;
            }
        }
        writeln!(r)?;
    }
    writeln!(r, "Least damping ratio of the identified modes at each speed (of the modes whose output norm is at least {:.0} % of the run's largest: weakly observed modes are left out), and the speed where it crosses zero (linear interpolation between the last stable and the first unstable speed).\n", 100.0 * OBSERVED)?;
    for (rpm, conds) in &by_rpm {
        for m in &study.modelling {
            let pts: Vec<(f64, f64)> = conds
                .iter()
                .filter_map(|c| Some((c.speed, get(&c.name, &m.name)?.least_damping()?)))
                .collect();
            let f = flutter_speed(&pts);
            let list: Vec<String> = pts
                .iter()
                .map(|(u, z)| format!("{u} m/s: ζ = {z:+.4}"))
                .collect();
            writeln!(
                r,
                "- RPM {rpm}, **{}**: {} → flutter speed {}",
                m.name,
                list.join(", "),
                crossing(f)
            )?;
        }
    }

    // The mode the tip shows: which modes the identification finds varies from run to run, the
    // one the tip oscillates in is there in every run that finds it.
    writeln!(r, "\nDamping ratio of the tip's mode: the identified mode nearest the frequency of the tip's vertical oscillation after the perturbation (from the time between its extrema, [below](#decay-of-the-tip-response)), if one is within 25 % of it; and where it crosses zero.\n")?;
    for (rpm, conds) in &by_rpm {
        for m in &study.modelling {
            let mut missing = Vec::new();
            let pts: Vec<(f64, f64, f64)> = conds
                .iter()
                .filter_map(|c| {
                    let d = get(&c.name, &m.name)?;
                    let tip_f = history::frequency(&d.tip)?;
                    let mode = d
                        .modes
                        .iter()
                        .filter(|x| (x.frequency_hz / tip_f - 1.0).abs() < 0.25)
                        .min_by(|x, y| {
                            (x.frequency_hz - tip_f)
                                .abs()
                                .total_cmp(&(y.frequency_hz - tip_f).abs())
                        });
                    if mode.is_none() {
                        missing.push(format!("{} m/s (tip {tip_f:.3} Hz)", c.speed));
                    }
                    mode.map(|x| (c.speed, x.frequency_hz, x.damping_ratio))
                })
                .collect();
            if pts.is_empty() && missing.is_empty() {
                continue;
            }
            let zs: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.2)).collect();
            let list: Vec<String> = pts
                .iter()
                .map(|(u, f, z)| format!("{u} m/s: {f:.3} Hz, ζ = {z:+.4}"))
                .collect();
            writeln!(
                r,
                "- RPM {rpm}, **{}**, tip's mode: {}{} → zero crossing {}",
                m.name,
                joined(&list, "none"),
                if missing.is_empty() {
                    String::new()
                } else {
                    format!(" (not identified at {})", missing.join(", "))
                },
                crossing(flutter_speed(&zs))
            )?;
        }
    }

    // The same from the tip's decay, independent of the identification's choice of modes.
    writeln!(r, "\n## Decay of the tip response\n")?;
    writeln!(r, "Frequency and damping ratio of the tip's vertical oscillation after the perturbation from its extrema (each counted once the response has moved back by 5 % of its range; the last one, which the record may cut off, left out): the logarithmic decrement of the half-cycle amplitudes, ζ = δ/√(π² + δ²), fitted over all of them; the first mode dominates the tip's motion. It needs three extrema. Zero crossing interpolated as above.\n")?;
    // Each modelling's decrements at each speed of an RPM, from the extrema `pick` gives:
    // ("speed: f, ζ (n extrema)" list, zero crossing); runs without enough extrema go to `short`.
    type Pick = for<'a, 'b> fn(&'a RunData<'b>) -> &'a [(f64, f64, bool)];
    let decays = |conds: &[&super::Condition], m: &str, pick: Pick, short: &mut Vec<String>| {
        let pts: Vec<(f64, f64, f64, usize)> = conds
            .iter()
            .filter_map(|c| {
                let d = get(&c.name, m)?;
                d.hist.as_ref()?;
                let ex = pick(d);
                let Some((f, z)) = history::decay(ex) else {
                    short.push(format!("{} ({} extrema)", d.o.run.name, ex.len()));
                    return None;
                };
                Some((c.speed, f, z, ex.len()))
            })
            .collect();
        let zs: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.2)).collect();
        let list: Vec<String> = pts
            .iter()
            .map(|(u, f, z, n)| format!("{u} m/s: {f:.3} Hz, ζ = {z:+.4} ({n} extrema)"))
            .collect();
        (!pts.is_empty()).then(|| (list.join(", "), flutter_speed(&zs)))
    };
    let mut short = Vec::new();
    for (rpm, conds) in &by_rpm {
        for m in &study.modelling {
            if let Some((list, u)) = decays(conds, &m.name, |d| &d.tip, &mut short) {
                writeln!(
                    r,
                    "- RPM {rpm}, **{}**: {list} → zero crossing {}",
                    m.name,
                    crossing(u)
                )?;
            }
        }
    }
    if !short.is_empty() {
        writeln!(
            r,
            "- Too few extrema after the perturbation for a decrement: {}.",
            short.join(", ")
        )?;
    }
    if let Some(mirror) = s.mirror_node {
        let p = s.probe_node;
        writeln!(r, "\nThe same for the symmetric part (z{p} + z{mirror})/2 and the antisymmetric part (z{p} − z{mirror})/2 of the vertical motion of the probe and its mirror node {mirror} (the other tip), each from its own extrema. The two wings meet only through the air, so the first mode comes as a nearly degenerate symmetric/antisymmetric pair; a perturbation of one tip excites both, that tip sees their sum and its decrement above mixes them (their beat), while each part here is one mode of the pair.\n")?;
        let mut short = Vec::new();
        for (rpm, conds) in &by_rpm {
            for m in &study.modelling {
                let sym = decays(conds, &m.name, |d| &d.sym, &mut short);
                let anti = decays(conds, &m.name, |d| &d.anti, &mut short);
                let text = |x: Option<(String, Option<f64>)>| {
                    x.map_or("none".to_string(), |(list, u)| {
                        format!("{list} → zero crossing {}", crossing(u))
                    })
                };
                if sym.is_some() || anti.is_some() {
                    writeln!(
                        r,
                        "- RPM {rpm}, **{}**, symmetric: {}; antisymmetric: {}",
                        m.name,
                        text(sym),
                        text(anti)
                    )?;
                }
            }
        }
        if !short.is_empty() {
            writeln!(
                r,
                "- Too few extrema (or no mirror histories) for a decrement: {}.",
                short.join(", ")
            )?;
        }
    }

    // Plots.
    writeln!(r, "\n## Plots\n")?;
    for c in &study.condition {
        let series: Vec<(String, &History)> = study
            .modelling
            .iter()
            .filter_map(|m| Some((m.name.clone(), get(&c.name, &m.name)?.hist.as_ref()?)))
            .collect();
        if !series.is_empty() {
            let f = plots.join(format!("{}-tip.svg", c.name));
            histories_svg(&f, &c.name, &series)?;
            writeln!(r, "![{0} tip histories](plots/{0}-tip.svg)\n", c.name)?;
        }
        let roots: Vec<(String, &[IdMode])> = study
            .modelling
            .iter()
            .filter_map(|m| Some((m.name.clone(), get(&c.name, &m.name)?.modes.as_slice())))
            .collect();
        if roots.iter().any(|(_, m)| !m.is_empty()) {
            let f = plots.join(format!("{}-roots.svg", c.name));
            roots_svg(&f, &c.name, &roots)?;
            writeln!(r, "![{0} root locus](plots/{0}-roots.svg)\n", c.name)?;
        }
    }
    // Same speed, different RPM, in the fullest modelling.
    for (i, a) in study.condition.iter().enumerate() {
        for b in &study.condition[i + 1..] {
            if a.speed == b.speed && a.rpm != b.rpm {
                let series: Vec<(String, &History)> = [a, b]
                    .iter()
                    .filter_map(|c| {
                        Some((
                            format!("{} RPM", c.rpm.unwrap_or(0.0)),
                            get(&c.name, &full)?.hist.as_ref()?,
                        ))
                    })
                    .collect();
                if series.len() == 2 {
                    let name = format!("{}-vs-{}", a.name, b.name);
                    histories_svg(
                        &plots.join(format!("{name}.svg")),
                        &format!("{full}, {} m/s", a.speed),
                        &series,
                    )?;
                    writeln!(r, "![{name}](plots/{name}.svg)\n")?;
                }
            }
        }
    }

    // Findings.
    writeln!(r, "## Findings\n")?;
    if reference != full {
        for c in &study.condition {
            let (Some(a), Some(b)) = (get(&c.name, &reference), get(&c.name, &full)) else {
                continue;
            };
            if a.hist.is_none() || b.hist.is_none() {
                continue;
            }
            // Pair the extrema of tip Δz after the perturbation in order (peak with peak,
            // trough with trough): the lag at each is the time between them ([`tip_extrema`]);
            // pairs stop at the first that are more than a quarter period of the reference's
            // lowest mode apart.
            let t0 = a.o.run.perturbation_start.unwrap_or(s.identify.start);
            let f = a
                .modes
                .iter()
                .map(|m| m.frequency_hz)
                .filter(|f| *f > 0.0)
                .min_by(|x, y| x.total_cmp(y));
            let lags = extremum_lags(&a.tip, &b.tip, f.map_or(0.25, |f| 0.25 / f));
            let shown: Vec<String> = lags
                .iter()
                .map(|(t, lag, peak)| {
                    format!(
                        "{} at {t:.3} s: {:+.0} ms",
                        if *peak { "peak" } else { "trough" },
                        1e3 * lag
                    )
                })
                .collect();
            writeln!(
                r,
                "- {}: lag of `{full}` behind `{reference}` at the extrema of tip Δz after the perturbation at {t0} s: {}.",
                c.name,
                joined(&shown, "no extrema paired")
            )?;
        }
    }
    for c in &study.condition {
        let twist: Vec<String> = study
            .modelling
            .iter()
            .filter_map(|m| {
                let h = get(&c.name, &m.name)?.hist.as_ref()?;
                let t_end = h.t.last().copied()?;
                Some(format!(
                    "{} {:.3}°",
                    m.name,
                    History::peak_to_peak(&h.t, &h.twist_deg, s.identify.start, t_end)
                ))
            })
            .collect();
        let damp: Vec<String> = study
            .modelling
            .iter()
            .filter_map(|m| {
                Some(format!(
                    "{} ζ_min = {:+.4}",
                    m.name,
                    get(&c.name, &m.name)?.least_damping()?
                ))
            })
            .collect();
        writeln!(
            r,
            "- {}: tip twist peak to peak after the perturbation: {}; least damping: {}.",
            c.name,
            joined(&twist, "-"),
            joined(&damp, "-")
        )?;
    }
    let path = opts.out.join("report.md");
    std::fs::write(&path, r).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flutter_speed_interpolates_the_zero_crossing() {
        // ζ = 0.02 at 10, −0.02 at 14: zero at 12.
        let f = flutter_speed(&[(14.0, -0.02), (10.0, 0.02), (8.0, 0.05)]).unwrap();
        assert!((f - 12.0).abs() < 1e-12);
        assert_eq!(flutter_speed(&[(10.0, 0.02), (14.0, 0.01)]), None);
    }

    /// The mirror decrements of the full model's settled boundary at a hundredth
    /// (docs/xhale-study/tiny-pulse-ag-boundary-2026-12-25/report.md): symmetric +0.0932,
    /// −0.0031, −0.0432 and antisymmetric +0.0936, +0.0008, −0.0375 at 13, 14.5 and 15.5 m/s.
    /// The less damped part is the symmetric one at each speed, so the pair goes unstable where
    /// it does, 13 + 1.5·0.0932/(0.0932 + 0.0031) = 14.4517 m/s (by hand), and not where the
    /// antisymmetric part does (14.5 + 0.0008/0.0383 = 14.5209 m/s).
    #[test]
    fn the_pair_goes_unstable_with_its_less_damped_part() {
        let pts = [
            (13.0, 0.0932, 0.0936),
            (14.5, -0.0031, 0.0008),
            (15.5, -0.0432, -0.0375),
        ];
        let f = pair_flutter_speed(&pts).unwrap();
        assert!((f - 14.4517).abs() < 1e-4, "{f}");
        let anti: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.2)).collect();
        assert!((flutter_speed(&anti).unwrap() - 14.5209).abs() < 1e-4);
        // A part that is unstable at every speed is the pair's instability only once the
        // other speeds bracket it: here nothing crosses.
        assert_eq!(
            pair_flutter_speed(&[(13.0, -0.01, 0.02), (14.0, -0.02, 0.01)]),
            None
        );
    }

    /// The modes identified in the quick matrix's u13.5-6000.aero-gyro (2026-12-21): the 18.7 Hz
    /// mode the outputs see at 2 % of the tip's mode is left out of the least damping; without
    /// norms (older identify.json files) every mode counts.
    #[test]
    fn least_damping_leaves_out_weakly_observed_modes() {
        let mode = |f: f64, z: f64, n: Option<f64>| IdMode {
            frequency_hz: f,
            damping_ratio: z,
            eigenvalue: (0.0, 0.0),
            output_norm: n,
        };
        let seen = [
            mode(0.815, 0.0857, Some(0.4412)),
            mode(1.897, 0.1003, Some(0.0764)),
            mode(18.694, -0.0095, Some(0.0090)),
        ];
        assert_eq!(least_damping(&seen), Some(0.0857));
        let unknown: Vec<IdMode> = seen
            .iter()
            .map(|m| IdMode {
                output_norm: None,
                ..*m
            })
            .collect();
        assert_eq!(least_damping(&unknown), Some(-0.0095));
        assert_eq!(least_damping(&[]), None);
    }
}
