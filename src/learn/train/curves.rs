//! Training curves as one PNG: a panel per metric of `metrics.csv`, one line per run, over
//! agent steps — what TensorBoard shows an ML-Agents user, without a server. `train`
//! draws its own run's curves at the end; `lifters plot` overlays several runs.

use super::metrics::{Column, MetricsRow};
use plotters::prelude::*;
use std::path::Path;

/// A panel of the figure: its title and the metric it plots.
type Panel = (&'static str, Column);

const PANELS: &[Panel] = &[
    ("mean episode return", |r| r.mean_reward),
    ("extrinsic reward per agent step", |r| r.reward_per_step),
    ("bricks per lifter per 5 min", |r| r.bricks_per_lifter_5min),
    ("policy loss", |r| r.policy_loss),
    ("value loss", |r| r.value_loss),
    ("entropy", |r| r.entropy),
    ("GAIL loss", |r| r.gail_loss),
    ("GAIL grad mag loss", |r| r.gail_grad_mag_loss),
    ("BC loss", |r| r.bc_loss),
    ("learning rate", |r| r.learning_rate),
];

/// Line colours, dark enough on white; runs beyond these reuse them.
pub const COLOURS: &[RGBColor] = &[
    RGBColor(200, 30, 50),
    RGBColor(30, 90, 200),
    RGBColor(30, 140, 60),
    RGBColor(230, 120, 0),
    RGBColor(130, 50, 160),
    RGBColor(40, 40, 40),
];

const COLUMNS: usize = 2;
const PANEL_SIZE: (u32, u32) = (560, 260);

/// One run's name and rows.
pub struct Curves<'a> {
    pub name: &'a str,
    pub rows: &'a [MetricsRow],
}

/// The finite (step, value) points of one metric of one run.
fn points(rows: &[MetricsRow], metric: Column) -> Vec<(f64, f64)> {
    rows.iter().map(|r| (r.step as f64, metric(r))).filter(|p| p.1.is_finite()).collect()
}

/// Writes the panels that have at least one finite value in some run; a metric no run
/// recorded (GAIL without GAIL, say) gets no panel.
pub fn write_curves(path: &Path, runs: &[Curves<'_>]) -> anyhow::Result<()> {
    anyhow::ensure!(!runs.is_empty(), "no runs to plot");
    anyhow::ensure!(runs.iter().any(|r| !r.rows.is_empty()), "the runs have no metrics rows yet");
    crate::render::register_font();
    let panels: Vec<_> = PANELS.iter().filter(|(_, m)| runs.iter().any(|r| !points(r.rows, *m).is_empty())).collect();
    let rows_of_panels = panels.len().div_ceil(COLUMNS).max(1);
    let size = (PANEL_SIZE.0 * COLUMNS as u32, PANEL_SIZE.1 * rows_of_panels as u32);
    let err = |e: DrawingAreaErrorKind<_>| anyhow::anyhow!("cannot draw {}: {e}", path.display());
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let max_step = runs.iter().flat_map(|r| r.rows.iter().map(|x| x.step)).max().unwrap_or(1).max(1) as f64;
    for (panel, (area, (title, metric))) in
        root.split_evenly((rows_of_panels, COLUMNS)).into_iter().zip(panels).enumerate()
    {
        let series: Vec<_> = runs.iter().map(|r| points(r.rows, *metric)).collect();
        let (lo, hi) =
            series.iter().flatten().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
        // A flat line still needs a visible range.
        let pad = ((hi - lo) * 0.05).max(hi.abs().max(1e-9) * 0.05);
        let mut chart = ChartBuilder::on(&area)
            .caption(*title, ("sans-serif", 17))
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..max_step, (lo - pad)..(hi + pad))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_labels(5)
            .y_labels(5)
            .x_label_formatter(&|x| format_steps(*x))
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(err)?;
        for (k, (run, pts)) in runs.iter().zip(series).enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), colour.stroke_width(2)))
                .map_err(err)?
                .label(run.name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2)));
            if pts.len() == 1 {
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, colour.filled()))).map_err(err)?;
            }
        }
        // One legend, on the first panel, is enough: every panel uses the same colours.
        if runs.len() > 1 && panel == 0 {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()
                .map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// 2500000 → "2.5M", 64000 → "64k", 1200 → "1.2k".
pub fn format_steps(x: f64) -> String {
    match x.abs() {
        a if a >= 1e6 => format!("{:.1}M", x / 1e6),
        a if a >= 1e4 => format!("{:.0}k", x / 1e3),
        a if a >= 1e3 => format!("{:.1}k", x / 1e3),
        _ => format!("{x:.0}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: u64, reward: f64) -> MetricsRow {
        MetricsRow {
            step,
            mean_reward: reward,
            reward_per_step: reward / 100.0,
            policy_loss: 0.1,
            value_loss: 0.2,
            entropy: 1.3,
            gail_loss: f64::NAN,
            gail_grad_mag_loss: f64::NAN,
            bc_loss: f64::NAN,
            learning_rate: 3e-4,
            ..MetricsRow::default()
        }
    }

    #[test]
    fn curves_draw_a_png_with_a_panel_per_recorded_metric() {
        let dir = std::env::temp_dir().join(format!("lifters-curves-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let a: Vec<_> = (1..=5).map(|k| row(k * 1000, k as f64)).collect();
        let b: Vec<_> = (1..=3).map(|k| row(k * 1000, f64::NAN)).collect();
        let path = dir.join("c.png");
        write_curves(&path, &[Curves { name: "a", rows: &a }, Curves { name: "b", rows: &b }]).unwrap();
        let png = std::fs::read(&path).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        // The IHDR chunk: width and height, big-endian, at bytes 16..24.
        let size =
            (u32::from_be_bytes(png[16..20].try_into().unwrap()), u32::from_be_bytes(png[20..24].try_into().unwrap()));
        // mean return, reward per step, bricks, policy loss, value loss, entropy, learning
        // rate: 7 panels (no GAIL or BC) in rows of 2.
        assert_eq!(size, (PANEL_SIZE.0 * 2, PANEL_SIZE.1 * 4));
        let e = write_curves(&path, &[Curves { name: "empty", rows: &[] }]).unwrap_err().to_string();
        assert!(e.contains("no metrics rows"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
