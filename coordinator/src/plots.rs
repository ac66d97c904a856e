//! SVG figures of `slipstream identify --plots DIR`: the stabilisation diagram, the root locus of the
//! identified poles, the MAC matrix against the reference modes and the fits of the identified outputs
//! (POD coefficients). Drawn with plotters' SVG backend (text is left to the SVG viewer's fonts).

use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use recordings::sysid::modal::{Pole, PoleStatus};
use recordings::sysid::{Mode, StabilisationDiagram};
use std::path::Path;

const SIZE: (u32, u32) = (900, 600);

/// A legend entry of the root locus: label, colour and which verdicts it draws.
type PoleGroup = (&'static str, RGBColor, fn(PoleStatus) -> bool);

fn err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> anyhow::Error + '_ {
    move |e| anyhow!("drawing {}: {e}", path.display())
}

/// Axis range with a margin, never empty.
fn range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = (hi - lo).max(1e-12 * hi.abs().max(1.0));
    if span <= 1e-300 {
        return (lo - 1.0, hi + 1.0);
    }
    (lo - pad * span, hi + pad * span)
}

/// Stabilisation diagram: every physical pole at every order (frequency vs order), marked by its
/// stability against the previous order; the reported modes as vertical lines.
pub fn stabilisation(path: &Path, diagram: &StabilisationDiagram, modes: &[Mode]) -> Result<()> {
    let e = err(path);
    let root = SVGBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let fmax = diagram
        .orders
        .iter()
        .flat_map(|o| o.poles.iter().map(|p| p.frequency_hz))
        .chain(modes.iter().map(|m| m.frequency_hz))
        .fold(0.0_f64, f64::max)
        .max(1e-6)
        * 1.05;
    let (olo, ohi) = (
        diagram.orders.first().map_or(0, |o| o.order) as f64 - 1.0,
        diagram.orders.last().map_or(1, |o| o.order) as f64 + 1.0,
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "Stabilisation diagram (horizon {}): {} stable mode(s)",
                diagram.horizon,
                modes.len()
            ),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..fmax, olo..ohi)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("Frequency (Hz)")
        .y_desc("Model order")
        .draw()
        .map_err(&e)?;
    for m in modes {
        chart
            .draw_series(LineSeries::new(
                [(m.frequency_hz, olo), (m.frequency_hz, ohi)],
                RGBColor(150, 150, 150).stroke_width(1),
            ))
            .map_err(&e)?;
    }
    let pts = |f: &dyn Fn(&recordings::sysid::StabilityPole) -> bool| -> Vec<(f64, f64)> {
        diagram
            .orders
            .iter()
            .flat_map(|o| {
                o.poles
                    .iter()
                    .filter(|p| f(p))
                    .map(move |p| (p.frequency_hz, o.order as f64))
            })
            .collect()
    };
    let stable = pts(&|p| p.stable);
    let damping = pts(&|p| p.stable_damping && !p.stable);
    let freq = pts(&|p| p.stable_frequency && !p.stable_damping);
    let new = pts(&|p| !p.stable_frequency);
    chart
        .draw_series(
            new.iter()
                .map(|&c| Circle::new(c, 3, RGBColor(200, 40, 40).stroke_width(1))),
        )
        .map_err(&e)?
        .label("new pole")
        .legend(|c| Circle::new(c, 3, RGBColor(200, 40, 40).stroke_width(1)));
    chart
        .draw_series(
            freq.iter()
                .map(|&c| Cross::new(c, 4, RGBColor(230, 140, 0).stroke_width(1))),
        )
        .map_err(&e)?
        .label("stable frequency")
        .legend(|c| Cross::new(c, 4, RGBColor(230, 140, 0).stroke_width(1)));
    chart
        .draw_series(
            damping
                .iter()
                .map(|&c| TriangleMarker::new(c, 4, RGBColor(40, 140, 40).filled())),
        )
        .map_err(&e)?
        .label("stable frequency and damping")
        .legend(|c| TriangleMarker::new(c, 4, RGBColor(40, 140, 40).filled()));
    chart
        .draw_series(
            stable
                .iter()
                .map(|&c| Circle::new(c, 4, RGBColor(20, 60, 200).filled())),
        )
        .map_err(&e)?
        .label("stable frequency, damping and shape")
        .legend(|c| Circle::new(c, 4, RGBColor(20, 60, 200).filled()));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}

/// Root locus: the continuous poles λ_c = ln(λ_d)/Δt of the identified model in the s-plane (real part
/// vs imaginary part / 2π), by filter verdict; the reported modes circled.
pub fn root_locus(path: &Path, poles: &[Pole], modes: &[Mode]) -> Result<()> {
    let e = err(path);
    let root = SVGBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let two_pi = 2.0 * std::f64::consts::PI;
    let (xlo, xhi) = range(
        poles
            .iter()
            .map(|p| p.continuous.0)
            .chain([0.0])
            .filter(|x| x.abs() < 1e6),
        0.1,
    );
    let (ylo, yhi) = range(
        poles
            .iter()
            .map(|p| p.continuous.1 / two_pi)
            .chain([0.0])
            .filter(|x| x.abs() < 1e6),
        0.1,
    );
    let drawn = poles
        .iter()
        .filter(|p| p.continuous.0.is_finite() && p.continuous.1.is_finite())
        .count();
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "Root locus: {} of the {} poles of the identified model (λ_d = 0 has no λ_c)",
                drawn,
                poles.len()
            ),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(xlo..xhi, ylo..yhi)
        .map_err(&e)?;
    chart
        .configure_mesh()
        .x_desc("Re λ (1/s)")
        .y_desc("Im λ / 2π (Hz)")
        .draw()
        .map_err(&e)?;
    chart
        .draw_series(LineSeries::new(
            [(0.0, ylo), (0.0, yhi)],
            BLACK.stroke_width(1),
        ))
        .map_err(&e)?;
    // The Im < 0 member of a pair is drawn with its partner's verdict.
    let verdict = |p: &Pole| -> PoleStatus {
        if p.status != PoleStatus::Conjugate {
            return p.status;
        }
        poles
            .iter()
            .filter(|q| q.status != PoleStatus::Conjugate)
            .min_by(|a, b| {
                let d = |q: &Pole| (q.discrete.0 - p.discrete.0).hypot(q.discrete.1 + p.discrete.1);
                d(a).total_cmp(&d(b))
            })
            .map_or(PoleStatus::Physical, |q| q.status)
    };
    let groups: [PoleGroup; 3] = [
        ("physical", RGBColor(20, 60, 200), |s| {
            s == PoleStatus::Physical
        }),
        ("unpaired (real)", RGBColor(120, 120, 120), |s| {
            s == PoleStatus::Unpaired
        }),
        (
            "rejected by ζ or frequency limits",
            RGBColor(200, 40, 40),
            |s| {
                matches!(
                    s,
                    PoleStatus::NonPositiveDamping
                        | PoleStatus::OverDamped
                        | PoleStatus::OutOfBand
                        | PoleStatus::Unconfirmed
                )
            },
        ),
    ];
    for (label, colour, keep) in groups {
        let pts: Vec<(f64, f64)> = poles
            .iter()
            .filter(|p| keep(verdict(p)))
            .map(|p| (p.continuous.0, p.continuous.1 / two_pi))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        chart
            .draw_series(
                pts.iter()
                    .map(|&c| Cross::new(c, 5, colour.stroke_width(2))),
            )
            .map_err(&e)?
            .label(label)
            .legend(move |c| Cross::new(c, 5, colour.stroke_width(2)));
    }
    chart
        .draw_series(modes.iter().flat_map(|m| {
            [1.0, -1.0].map(|s| {
                Circle::new(
                    (m.eigenvalue.0, s * m.eigenvalue.1 / two_pi),
                    8,
                    RGBColor(40, 140, 40).stroke_width(2),
                )
            })
        }))
        .map_err(&e)?
        .label("reported modes")
        .legend(|c| Circle::new(c, 6, RGBColor(40, 140, 40).stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::MiddleLeft)
        .draw()
        .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}

/// MAC matrix: identified modes (rows) against reference modes (columns), shaded 0 (white) to 1 (blue)
/// with the value written in each cell.
pub fn mac_matrix(path: &Path, mac: &[Vec<f64>], ident_hz: &[f64], ref_hz: &[f64]) -> Result<()> {
    let e = err(path);
    let rows = mac.len();
    let cols = ref_hz.len();
    let cell = 60u32;
    let (left, top) = (150u32, 60u32);
    let size = (
        (left + cell * cols.max(1) as u32 + 30).max(400),
        top + cell * rows.max(1) as u32 + 130,
    );
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    root.draw(&Text::new(
        "MAC: identified (rows) vs reference (columns)",
        (10, 15),
        ("sans-serif", 18).into_font(),
    ))
    .map_err(&e)?;
    let font = ("sans-serif", 13).into_font();
    for (i, row) in mac.iter().enumerate() {
        let y = (top + cell * i as u32) as i32;
        root.draw(&Text::new(
            format!(
                "{} Hz",
                fmt_hz(ident_hz.get(i).copied().unwrap_or(f64::NAN))
            ),
            (10, y + cell as i32 / 2 - 6),
            font.clone(),
        ))
        .map_err(&e)?;
        for (j, &v) in row.iter().enumerate().take(cols) {
            let x = (left + cell * j as u32) as i32;
            let v = v.clamp(0.0, 1.0);
            let shade = |c: f64| (255.0 - (255.0 - c) * v).round() as u8;
            let colour = RGBColor(shade(20.0), shade(60.0), shade(200.0));
            root.draw(&Rectangle::new(
                [(x, y), (x + cell as i32, y + cell as i32)],
                colour.filled(),
            ))
            .map_err(&e)?;
            root.draw(&Rectangle::new(
                [(x, y), (x + cell as i32, y + cell as i32)],
                RGBColor(200, 200, 200).stroke_width(1),
            ))
            .map_err(&e)?;
            let text_colour = if v > 0.5 { WHITE } else { BLACK };
            root.draw(&Text::new(
                format!("{v:.3}"),
                (x + 10, y + cell as i32 / 2 - 6),
                font.clone().color(&text_colour),
            ))
            .map_err(&e)?;
        }
    }
    let y = (top + cell * rows as u32 + 10) as i32;
    for (j, f) in ref_hz.iter().enumerate() {
        let x = (left + cell * j as u32) as i32;
        root.draw(&Text::new(
            format!("{}", j + 1),
            (x + cell as i32 / 2 - 4, y),
            font.clone(),
        ))
        .map_err(&e)?;
        root.draw(&Text::new(
            fmt_hz(*f),
            (x + 6, y + 20),
            ("sans-serif", 11).into_font(),
        ))
        .map_err(&e)?;
    }
    root.draw(&Text::new(
        "reference mode (number, Hz)",
        (left as i32, y + 45),
        font.clone(),
    ))
    .map_err(&e)?;
    root.present().map_err(&e)?;
    Ok(())
}

fn fmt_hz(f: f64) -> String {
    if f.abs() >= 100.0 {
        format!("{f:.1}")
    } else {
        format!("{f:.4}")
    }
}

/// Fits of the identified outputs: one panel per output (POD coefficient), measured (black) and
/// simulated by the identified model from its least-squares initial state (red), with the NRMSE.
pub fn fits(
    path: &Path,
    t0: f64,
    dt: f64,
    measured: &[Vec<f64>],
    simulated: &[Vec<f64>],
    names: &[String],
    nrmse: &[f64],
) -> Result<()> {
    let e = err(path);
    let panels = measured.len().max(1);
    let root = SVGBackend::new(path, (900, 220 * panels as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(&e)?;
    let areas: Vec<DrawingArea<SVGBackend, Shift>> = root.split_evenly((panels, 1));
    for (a, area) in areas.iter().enumerate() {
        let Some(y) = measured.get(a) else { break };
        let yhat = simulated.get(a).map(Vec::as_slice).unwrap_or(&[]);
        let n = y.len();
        let t1 = t0 + dt * n.saturating_sub(1) as f64;
        // The axis follows the data; a diverging model (a slightly unstable spurious pole) is clipped
        // to twice the data's span so the data stay readable.
        let (ylo, yhi) = range(y.iter().copied(), 0.5);
        let clip = |v: f64| v.clamp(ylo, yhi);
        let name = names.get(a).map(String::as_str).unwrap_or("output");
        let err_a = nrmse.get(a).copied().unwrap_or(f64::NAN);
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{name}: NRMSE {err_a:.3e}"), ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(70)
            .build_cartesian_2d(t0..t1.max(t0 + dt), ylo..yhi)
            .map_err(&e)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_labels(5)
            .draw()
            .map_err(&e)?;
        chart
            .draw_series(LineSeries::new(
                y.iter().enumerate().map(|(k, v)| (t0 + k as f64 * dt, *v)),
                BLACK.stroke_width(2),
            ))
            .map_err(&e)?
            .label("data")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        chart
            .draw_series(LineSeries::new(
                yhat.iter()
                    .enumerate()
                    .map(|(k, v)| (t0 + k as f64 * dt, clip(*v))),
                RGBColor(220, 30, 30).stroke_width(1),
            ))
            .map_err(&e)?
            .label("model")
            .legend(|(x, y)| {
                PathElement::new([(x, y), (x + 20, y)], RGBColor(220, 30, 30).stroke_width(1))
            });
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(&e)?;
    }
    root.present().map_err(&e)?;
    Ok(())
}
