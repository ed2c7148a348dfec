//! PNG line plots (plotters' bitmap backend with a bundled font: no system font lookup).

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

/// DejaVu Sans Mono (Bitstream Vera licence, `lab/assets/DejaVu-LICENSE.txt`).
const FONT: &[u8] = include_bytes!("../../assets/DejaVuSansMono.ttf");

/// Registers the bundled font as plotters' `sans-serif` (once per process). The workspace
/// builds plotters with `ab_glyph` and no system font lookup, so anything else drawing with
/// plotters in the same build, such as criterion's plots in `lab/benches/`, needs it too.
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bundled font is a valid TrueType file; a failure would only lose the labels.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One line.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// Draw markers instead of a line.
    pub markers: bool,
}

impl Series {
    /// A line.
    #[must_use]
    pub fn line(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Series { label: label.into(), color, points, markers: false }
    }
}

/// One panel of a figure.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Title.
    pub title: String,
    /// Axis labels.
    pub x_label: String,
    /// Y label.
    pub y_label: String,
    /// Lines.
    pub series: Vec<Series>,
    /// Shaded x intervals (start, end).
    pub shade: Vec<(f64, f64)>,
    /// A shaded y band (low, high), e.g. a nominal force band, with its legend label.
    pub band: Option<(f64, f64, String)>,
}

/// Width of the legend strip to the right of each panel's data, px.
const LEGEND_WIDTH: u32 = 250;

/// Palette.
pub const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(90, 90, 90),
];

fn range(series: &[Series], f: impl Fn(&(f64, f64)) -> f64) -> (f64, f64) {
    let (lo, hi) = series
        .iter()
        .flat_map(|s| s.points.iter())
        .map(f)
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

/// Draws `panels` stacked vertically into a PNG of `width` x (`panel_height` x panels).
///
/// # Errors
/// When the file cannot be written.
pub fn draw(path: &Path, panels: &[Panel], width: u32, panel_height: u32) -> anyhow::Result<()> {
    register_font();
    let rows = panels.len().max(1);
    let height = panel_height * u32::try_from(rows).unwrap_or(1);
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
    let areas = root.split_evenly((rows, 1));
    for (full, panel) in areas.iter().zip(panels) {
        // The legend goes in a strip right of the data, never over it.
        let (area, legend) = full.split_horizontally(width.saturating_sub(LEGEND_WIDTH));
        let (x0, x1) = range(&panel.series, |p| p.0);
        let (mut y0, mut y1) = range(&panel.series, |p| p.1);
        if let Some((lo, hi, _)) = &panel.band {
            y0 = y0.min(*lo - 0.5);
            y1 = y1.max(*hi + 0.5);
        }
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label.as_str())
            .y_desc(panel.y_label.as_str())
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        for &(a, b) in &panel.shade {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(a, y0), (b, y1)],
                    RGBColor(220, 220, 220).filled(),
                )))
                .map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        let band_color = RGBColor(200, 230, 200);
        if let Some((lo, hi, _)) = &panel.band {
            chart
                .draw_series(std::iter::once(Rectangle::new([(x0, *lo), (x1, *hi)], band_color.filled())))
                .map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        for s in &panel.series {
            let color = s.color;
            if s.markers {
                chart.draw_series(s.points.iter().map(|&p| Circle::new(p, 3, color.filled())))
            } else {
                chart.draw_series(LineSeries::new(s.points.iter().copied(), color.stroke_width(2)))
            }
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        // The legend: one entry per series (and the band), top to bottom.
        let mut y = 40;
        let font = ("sans-serif", 13).into_font();
        let mut entry = |label: &str, color: RGBColor, thick: u32| -> anyhow::Result<()> {
            legend
                .draw(&PathElement::new(vec![(8, y), (32, y)], color.stroke_width(thick)))
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            legend
                .draw(&Text::new(label.to_string(), (38, y - 7), font.clone()))
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            y += 20;
            Ok(())
        };
        for s in &panel.series {
            entry(&s.label, s.color, 2)?;
        }
        if let Some((_, _, label)) = &panel.band {
            entry(label, band_color, 8)?;
        }
    }
    root.present().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(())
}
