//! The experiment's figures (PNG, plotters): lines over training with the seeds' spread as
//! a band, bars with error bars, and the fault and scaling panels. Each takes plain data,
//! so the report's figures are drawn from the result files alone.

use super::faults::FaultsResult;
use super::scaling::ScalingResult;
use crate::learn::train::curves::{COLOURS, format_steps};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

fn draw_error<E: std::error::Error + Send + Sync>(
    path: &Path,
) -> impl Fn(DrawingAreaErrorKind<E>) -> anyhow::Error + '_ {
    move |e| anyhow::anyhow!("cannot draw {}: {e}", path.display())
}

fn canvas(path: &Path, size: (u32, u32)) -> anyhow::Result<Area<'_>> {
    crate::render::register_font();
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(draw_error(path))?;
    Ok(root)
}

type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The series' labels in a box at `at`.
fn series_labels<'b>(chart: &mut Chart<'b, 'b>, at: SeriesLabelPosition, font: u32, path: &Path) -> anyhow::Result<()> {
    chart
        .configure_series_labels()
        .position(at)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", font))
        .draw()
        .map_err(draw_error(path))
}

/// One line of a figure over training: the label and, per seed, its (step, value) points.
pub struct Line {
    pub label: String,
    pub seeds: Vec<Vec<(f64, f64)>>,
}

/// Mean over seeds at each step every seed reached, with the seeds' min..max.
fn mean_band(seeds: &[Vec<(f64, f64)>]) -> Vec<(f64, f64, f64, f64)> {
    let Some(first) = seeds.first() else { return vec![] };
    let mut out = vec![];
    for &(step, _) in first {
        let at: Vec<f64> = seeds
            .iter()
            .filter_map(|s| s.iter().find(|p| p.0 == step).map(|p| p.1))
            .filter(|v| v.is_finite())
            .collect();
        if at.len() == seeds.len() {
            let mean = at.iter().sum::<f64>() / at.len() as f64;
            let lo = at.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = at.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            out.push((step, mean, lo, hi));
        }
    }
    out
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(hi.abs().max(lo.abs()).max(1e-9) * 0.05);
    (lo - pad, hi + pad)
}

/// Lines over agent decisions (means over seeds, bands from min to max); `false` when no
/// line has a point, and then no file is written.
pub fn lines(path: &Path, title: &str, y_label: &str, lines: &[Line]) -> anyhow::Result<bool> {
    let bands: Vec<_> = lines.iter().map(|l| mean_band(&l.seeds)).collect();
    if bands.iter().all(|b| b.is_empty()) {
        return Ok(false);
    }
    let err = draw_error(path);
    let root = canvas(path, (900, 520))?;
    let x_max = bands.iter().flatten().map(|p| p.0).fold(1.0, f64::max);
    let (lo, hi) = range(bands.iter().flatten().flat_map(|p| [p.2, p.3]));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..x_max, lo..hi)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc("agent decisions")
        .y_desc(y_label)
        .x_label_formatter(&|x| format_steps(*x))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(&err)?;
    for (k, (line, band)) in lines.iter().zip(&bands).enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        if line.seeds.len() > 1 {
            let outline: Vec<(f64, f64)> =
                band.iter().map(|p| (p.0, p.3)).chain(band.iter().rev().map(|p| (p.0, p.2))).collect();
            chart.draw_series(std::iter::once(Polygon::new(outline, colour.mix(0.18).filled()))).map_err(&err)?;
        }
        let n = line.seeds.len();
        let label =
            if n > 1 { format!("{} (mean of {n} seeds, band: min–max)", line.label) } else { line.label.clone() };
        chart
            .draw_series(LineSeries::new(band.iter().map(|p| (p.0, p.1)), colour.stroke_width(3)))
            .map_err(&err)?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(3)));
        if band.len() == 1 {
            chart.draw_series(band.iter().map(|p| Circle::new((p.0, p.1), 4, colour.filled()))).map_err(&err)?;
        }
    }
    series_labels(&mut chart, SeriesLabelPosition::LowerRight, 14, path)?;
    root.present().map_err(&err)?;
    Ok(true)
}

/// One bar: its height, error (± this much; 0 for none) and colour index.
pub struct Bar {
    pub value: f64,
    pub error: f64,
    pub colour: usize,
}

/// Bars side by side under one label on the x axis.
pub struct Group {
    pub label: String,
    pub bars: Vec<Bar>,
}

/// Groups of bars with error bars and their values written above them; `legend` names
/// the colours.
pub fn bars(path: &Path, title: &str, y_label: &str, groups: &[Group], legend: &[(&str, usize)]) -> anyhow::Result<()> {
    anyhow::ensure!(groups.iter().any(|g| !g.bars.is_empty()), "no bars to draw in {}", path.display());
    let err = draw_error(path);
    let n = groups.len();
    let width = (160 + 110 * groups.iter().map(|g| g.bars.len().max(1) as u32).sum::<u32>()).max(640);
    let root = canvas(path, (width, 520))?;
    let top = groups.iter().flat_map(|g| g.bars.iter().map(|b| b.value + b.error)).fold(1e-9, f64::max) * 1.18;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.6..(n as f64 - 0.4), 0.0..top)
        .map_err(&err)?;
    let labels: Vec<String> = groups.iter().map(|g| g.label.clone()).collect();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                labels.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc(y_label)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(&err)?;
    for (i, g) in groups.iter().enumerate() {
        let slot = 0.8 / g.bars.len().max(1) as f64;
        for (k, b) in g.bars.iter().enumerate() {
            let left = i as f64 - 0.4 + k as f64 * slot;
            let x = left + slot / 2.0;
            let colour = COLOURS[b.colour % COLOURS.len()];
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(left + slot * 0.06, 0.0), (left + slot * 0.94, b.value)],
                    colour.mix(0.8).filled(),
                )))
                .map_err(&err)?;
            if b.error > 0.0 {
                let (lo, hi) = ((b.value - b.error).max(0.0), b.value + b.error);
                let tick = slot * 0.15;
                chart
                    .draw_series(
                        [[(x, lo), (x, hi)], [(x - tick, lo), (x + tick, lo)], [(x - tick, hi), (x + tick, hi)]]
                            .into_iter()
                            .map(|seg| PathElement::new(seg, BLACK.stroke_width(2))),
                    )
                    .map_err(&err)?;
            }
            chart
                .draw_series(std::iter::once(Text::new(
                    format_value(b.value),
                    (left + slot * 0.1, b.value + b.error + top * 0.02),
                    ("sans-serif", 14),
                )))
                .map_err(&err)?;
        }
    }
    for &(name, colour) in legend {
        let c = COLOURS[colour % COLOURS.len()];
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(&err)?
            .label(name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], c.mix(0.8).filled()));
    }
    if !legend.is_empty() {
        series_labels(&mut chart, SeriesLabelPosition::UpperLeft, 14, path)?;
    }
    root.present().map_err(&err)?;
    Ok(())
}

fn format_value(v: f64) -> String {
    if v.abs() >= 100.0 { format!("{v:.0}") } else { format!("{v:.1}") }
}

/// A panel per variant: every lifter's cell area over time (seed 0 of the first policy).
pub fn faults(path: &Path, r: &FaultsResult) -> anyhow::Result<()> {
    let panels: Vec<_> = r.cells.iter().filter(|c| !c.areas.is_empty()).collect();
    anyhow::ensure!(!panels.is_empty(), "no cell areas were recorded for {}", path.display());
    let err = draw_error(path);
    let root = canvas(path, (900, 300 * panels.len() as u32))?;
    for (area, cell) in root.split_evenly((panels.len(), 1)).into_iter().zip(panels) {
        let t_max = cell.areas.len() as f64 * r.seconds_per_decision;
        let hi = cell.areas.iter().flatten().copied().fold(1.0f32, f32::max) as f64 * 1.1;
        let mut chart = ChartBuilder::on(&area)
            .caption(format!("{} · {}: cell area of each lifter", cell.policy, cell.variant), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..t_max, 0.0..hi)
            .map_err(&err)?;
        chart
            .configure_mesh()
            .x_desc("seconds")
            .y_desc("area (m²)")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(&err)?;
        let lifters = cell.areas[0].len();
        for i in 0..lifters {
            let colour = COLOURS[i % COLOURS.len()];
            let pts =
                cell.areas.iter().enumerate().map(|(t, a)| ((t + 1) as f64 * r.seconds_per_decision, a[i] as f64));
            chart
                .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                .map_err(&err)?
                .label(format!("lifter {i}"))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2)));
        }
        series_labels(&mut chart, SeriesLabelPosition::UpperRight, 12, path)?;
    }
    root.present().map_err(&err)?;
    Ok(())
}

/// Three panels over the lifter count: bricks per lifter per policy, the simulator's
/// agent-steps per second and the trainer's decisions per second.
pub fn scaling(path: &Path, r: &ScalingResult) -> anyhow::Result<()> {
    anyhow::ensure!(!r.rows.is_empty(), "no scaling rows for {}", path.display());
    let err = draw_error(path);
    let root = canvas(path, (900, 900))?;
    let n_max = r.rows.iter().map(|x| x.lifters).max().unwrap_or(1) as f64;
    let x = 0.0..n_max * 1.05;
    type Series = (String, Vec<(f64, f64)>);
    let policies: Vec<Series> = r.rows[0]
        .policies
        .iter()
        .enumerate()
        .map(|(k, p)| {
            (
                p.policy.clone(),
                r.rows
                    .iter()
                    .filter_map(|row| Some((row.lifters as f64, row.policies.get(k)?.bricks_per_lifter.mean)))
                    .collect(),
            )
        })
        .collect();
    let sim: Vec<Series> = vec![(
        format!("simulator, {} factories, random moves", r.factories),
        r.rows.iter().map(|row| (row.lifters as f64, row.simulator_agent_steps_per_s)).collect(),
    )];
    let trainer: Vec<Series> = vec![(
        format!("train {}, {} factories", r.trainer, r.factories),
        r.rows.iter().map(|row| (row.lifters as f64, row.trainer_decisions_per_s)).collect(),
    )];
    let panels = [
        ("bricks per lifter in the eval protocol", "bricks per lifter", policies),
        ("simulator speed", "agent-steps per second", sim),
        ("trainer speed (end to end)", "decisions per second", trainer),
    ];
    for (area, (title, y_label, series)) in root.split_evenly((3, 1)).into_iter().zip(panels) {
        let hi = series.iter().flat_map(|s| s.1.iter().map(|p| p.1)).fold(1e-9, f64::max) * 1.15;
        let mut chart = ChartBuilder::on(&area)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(80)
            .build_cartesian_2d(x.clone(), 0.0..hi)
            .map_err(&err)?;
        chart
            .configure_mesh()
            .x_desc(format!("lifters per factory ({}-N)", r.family))
            .y_desc(y_label)
            .y_label_formatter(&|v| format_steps(*v))
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(&err)?;
        for (k, (name, pts)) in series.into_iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
                .map_err(&err)?
                .label(name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2)));
            chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 4, colour.filled()))).map_err(&err)?;
        }
        series_labels(&mut chart, SeriesLabelPosition::UpperRight, 12, path)?;
    }
    root.present().map_err(&err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_band_is_the_seeds_mean_and_extremes_at_steps_every_seed_reached() {
        let seeds = vec![vec![(1.0, 1.0), (2.0, 4.0), (3.0, 9.0)], vec![(1.0, 3.0), (2.0, 2.0)]];
        assert_eq!(mean_band(&seeds), vec![(1.0, 2.0, 1.0, 3.0), (2.0, 3.0, 2.0, 4.0)]);
    }
}
