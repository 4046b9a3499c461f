//! The bar chart of total scores per scenario (Figure 7.18), as a PNG.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::error::Error;

use super::analysis::Report;

static FONT: Once = Once::new();

/// There are no system fonts: the chart's text uses the DejaVu Sans shipped in `assets/fonts`.
fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/fonts/DejaVuSans.ttf"));
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .unwrap_or_else(|_| panic!("the shipped DejaVuSans.ttf is a valid font"));
    });
}

fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::runtime(format!("{}: cannot draw the chart: {e}", path.display()))
}

/// Draw the total scores of every scenario of `report` as bar charts, two panels a row, like
/// Figure 7.18, with the expected score under H0 (n (t_c - 1) / 2) as a dashed line: one bar a
/// condition of the report, in report order.
pub fn plot_scores(report: &Report, path: &Path) -> Result<(), Error> {
    register_font();
    let n = report.scenarios.len().max(1);
    let rows = n.div_ceil(2);
    let (w, h) = (1000u32, 340 * rows as u32 + 20);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    let panels = root.margin(10, 10, 10, 10).split_evenly((rows, 2));
    for (k, (panel, s)) in panels.iter().zip(&report.scenarios).enumerate() {
        let bars = s.conditions.len() as u32;
        let top = s.scores.iter().cloned().fold(0.0, f64::max);
        let ymax = ((top / 2.0).floor() + 2.0) * 2.0; // headroom for the legend
        let letter = (b'a' + (k % 26) as u8) as char;
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("({letter}) {}", s.title), ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(50)
            .build_cartesian_2d((0u32..bars - 1).into_segmented(), 0.0..ymax)
            .map_err(|e| plot_error(path, e))?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .light_line_style(WHITE)
            .x_desc("Motion condition")
            .y_desc("Scores")
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 17))
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) | SegmentValue::Exact(i) => {
                    s.conditions.get(*i as usize).map(|c| c.symbol().to_string()).unwrap_or_default()
                }
                SegmentValue::Last => String::new(),
            })
            .y_labels(((ymax / 2.0) as usize + 1).min(12))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        let fill = RGBColor(70, 110, 170);
        chart
            .draw_series(s.conditions.iter().enumerate().map(|(i, c)| {
                let i = i as u32;
                let mut bar = Rectangle::new(
                    [(SegmentValue::Exact(i), 0.0), (SegmentValue::Exact(i + 1), s.score(*c))],
                    fill.filled(),
                );
                bar.set_margin(0, 0, 22, 22);
                bar
            }))
            .map_err(|e| plot_error(path, e))?;
        let expected = s.n as f64 * (s.conditions.len() as f64 - 1.0) / 2.0;
        chart
            .draw_series(DashedLineSeries::new(
                [(SegmentValue::Exact(0), expected), (SegmentValue::Last, expected)],
                6,
                4,
                BLACK.stroke_width(1),
            ))
            .map_err(|e| plot_error(path, e))?
            .label(format!("expected under H0 ({expected})"))
            // Dashed in the legend as on the chart.
            .legend(|(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new([(0, 0), (7, 0)], BLACK.stroke_width(1))
                    + PathElement::new([(12, 0), (19, 0)], BLACK.stroke_width(1))
            });
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 13))
            .background_style(WHITE.mix(0.85))
            .border_style(WHITE)
            .draw()
            .map_err(|e| plot_error(path, e))?;
    }
    root.present().map_err(|e| plot_error(path, e))?;
    Ok(())
}
