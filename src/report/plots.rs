//! PNG plots of tuning runs (plotters, bitmap backend, with the font shipped in `assets/` so that no
//! system font is needed): the best-so-far curve per sampler run and parameter importance.

use std::path::Path;
use std::sync::Once;

use image::RgbImage;
use plotters::prelude::*;
use plotters::style::FontStyle;

use super::overlay::save_png;
use crate::error::{Error, Result};

const FONT: &str = "grasptune-sans";
const SIZE: (u32, u32) = (900, 560);

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSansMono.ttf");
        plotters::style::register_font(FONT, FontStyle::Normal, bytes)
            .unwrap_or_else(|_| panic!("the shipped font parses"));
    });
}

fn plot_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::format(path, format!("cannot draw plot: {e}"))
}

/// Running best of `values` (`maximize` = higher is better); NaN entries (pruned, failed) keep the
/// previous best.
pub(crate) fn best_so_far(values: &[f64], maximize: bool) -> Vec<f64> {
    let mut best = f64::NAN;
    values
        .iter()
        .map(|&v| {
            if !v.is_nan() && (best.is_nan() || (maximize && v > best) || (!maximize && v < best)) {
                best = v;
            }
            best
        })
        .collect()
}

/// Draws the best-so-far curves of several runs (name, objective value per trial in trial order).
pub(crate) fn best_so_far_plot(
    path: &Path,
    title: &str,
    runs: &[(String, Vec<f64>)],
    maximize: bool,
    y_label: &str,
) -> Result<()> {
    register_font();
    let curves: Vec<(String, Vec<f64>)> = runs.iter().map(|(n, v)| (n.clone(), best_so_far(v, maximize))).collect();
    let n = curves.iter().map(|(_, c)| c.len()).max().unwrap_or(0).max(1);
    let finite = curves.iter().flat_map(|(_, c)| c.iter().copied()).filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let (lo, hi) = if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) };
    let pad = ((hi - lo) * 0.08).max(1e-3);
    let mut buf = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 22))
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(1f64..n as f64, (lo - pad)..(hi + pad))
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc("trial")
            .y_desc(y_label)
            .x_label_formatter(&|x| format!("{x:.0}")) // trials are counted, not measured
            .label_style((FONT, 14))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        for (i, (name, c)) in curves.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba().stroke_width(2);
            // A step: the best so far holds until the trial that improves on it.
            let mut steps: Vec<(f64, f64)> = Vec::new();
            for (t, &v) in c.iter().enumerate().filter(|(_, v)| v.is_finite()) {
                if let Some(&(_, held)) = steps.last() {
                    steps.push((t as f64 + 1.0, held));
                }
                steps.push((t as f64 + 1.0, v));
            }
            chart
                .draw_series(LineSeries::new(steps, color))
                .map_err(|e| plot_err(path, e))?
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], Palette99::pick(i).stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(if maximize { SeriesLabelPosition::LowerRight } else { SeriesLabelPosition::UpperRight })
            .draw()
            .map_err(|e| plot_err(path, e))?;
        root.present().map_err(|e| plot_err(path, e))?;
    }
    save_buffer(path, buf)
}

/// Draws a horizontal bar chart of parameter importances (name, share), largest on top.
pub(crate) fn importance_plot(path: &Path, title: &str, items: &[(String, f64)]) -> Result<()> {
    register_font();
    let mut items: Vec<(String, f64)> = items.iter().filter(|(_, v)| v.is_finite()).cloned().collect();
    items.sort_by(|a, b| b.1.total_cmp(&a.1));
    let n = items.len().max(1);
    let max = items.iter().map(|(_, v)| *v).fold(0.0f64, f64::max).max(1e-9);
    let mut buf = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 22))
            .margin(14)
            .x_label_area_size(40)
            .y_label_area_size(10)
            .build_cartesian_2d(0f64..max * 1.7, 0f64..n as f64)
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .disable_y_axis()
            .x_desc("share of explained variance")
            .label_style((FONT, 14))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        chart
            .draw_series(items.iter().enumerate().map(|(i, (_, v))| {
                let y = (n - 1 - i) as f64;
                Rectangle::new([(0.0, y + 0.15), (*v, y + 0.85)], BLUE.mix(0.7).filled())
            }))
            .map_err(|e| plot_err(path, e))?;
        // Names beside their bars: a categorical axis would need one tick per bar centre.
        chart
            .draw_series(items.iter().enumerate().map(|(i, (name, v))| {
                let y = (n - 1 - i) as f64 + 0.5;
                Text::new(format!("{name} {v:.2}"), (*v + max * 0.02, y + 0.2), (FONT, 14).into_font())
            }))
            .map_err(|e| plot_err(path, e))?;
        root.present().map_err(|e| plot_err(path, e))?;
    }
    save_buffer(path, buf)
}

fn save_buffer(path: &Path, buf: Vec<u8>) -> Result<()> {
    let img = RgbImage::from_raw(SIZE.0, SIZE.1, buf).expect("buffer matches the plot size");
    save_png(&img, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn best_so_far_skips_nan_and_follows_the_direction() {
        assert_eq!(best_so_far(&[0.2, f64::NAN, 0.5, 0.3], true), vec![0.2, 0.2, 0.5, 0.5]);
        assert_eq!(best_so_far(&[3.0, 1.0, 2.0], false), vec![3.0, 1.0, 1.0]);
        assert!(best_so_far(&[f64::NAN], true)[0].is_nan());
    }

    #[test]
    fn plots_are_written_as_png() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("best.png");
        let runs = vec![("tpe".to_string(), vec![0.1, 0.5, f64::NAN, 0.7]), ("random".to_string(), vec![0.2, 0.3])];
        best_so_far_plot(&p, "nugget", &runs, true, "top-1 success").unwrap();
        let img = image::open(&p).unwrap();
        assert_eq!((img.width(), img.height()), SIZE);
        let q = dir.path().join("imp.png");
        importance_plot(&q, "importance", &[("edge_threshold".into(), 0.6), ("cup_radius".into(), 0.4)]).unwrap();
        assert!(q.exists());
    }
}
