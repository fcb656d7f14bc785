//! Distributions over a verification's trials: one histogram per gain set,
//! overlaid, with an optional reference line (the contact distance).

use super::{DrawResult, Figure, FONT_FAMILY, PALETTE, REFERENCE_COLOUR};
use plotters::coord::Shift;
use plotters::prelude::*;

/// One gain set's values.
pub struct HistogramSeries<'a> {
    /// Legend label.
    pub label: &'a str,
    /// One value per trial (non-finite ones are left out).
    pub values: Vec<f64>,
}

/// A histogram of each series over shared bins.
pub struct HistogramChart<'a> {
    /// Caption.
    pub title: String,
    /// The x axis's description.
    pub x_desc: &'a str,
    /// The series.
    pub series: Vec<HistogramSeries<'a>>,
    /// A vertical line at this x, with its label.
    pub reference: Option<(f64, String)>,
    /// Bin log10 of the values (floored at 1e-12) instead of the values:
    /// for figures spanning orders of magnitude.
    pub log: bool,
}

/// The smallest value a log-binned histogram shows.
const LOG_FLOOR: f64 = 1e-12;

/// Bins of the histograms.
const BINS: usize = 30;

impl HistogramChart<'_> {
    /// Where `v` goes on the x axis.
    fn x(&self, v: f64) -> f64 {
        if self.log {
            v.max(LOG_FLOOR).log10()
        } else {
            v
        }
    }

    fn x_range(&self) -> (f64, f64) {
        let finite = self
            .series
            .iter()
            .flat_map(|s| s.values.iter().copied())
            .filter(|v| v.is_finite())
            .map(|v| self.x(v));
        let reference = self.reference.iter().map(|(x, _)| self.x(*x));
        let (mut lo, mut hi) = finite
            .chain(reference)
            .map(|v| v.clamp(-super::geometry::PLOT_LIMIT, super::geometry::PLOT_LIMIT))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
        if lo > hi {
            (lo, hi) = (0.0, 1.0);
        }
        let pad = ((hi - lo) * 0.05).max(1e-6);
        (lo - pad, hi + pad)
    }

    fn counts(&self, series: &HistogramSeries<'_>, lo: f64, width: f64) -> [u32; BINS] {
        let mut c = [0u32; BINS];
        for v in series.values.iter().filter(|v| v.is_finite()).map(|v| self.x(*v)) {
            let k = ((v - lo) / width).floor().clamp(0.0, (BINS - 1) as f64) as usize;
            c[k] += 1;
        }
        c
    }
}

impl Figure for HistogramChart<'_> {
    fn size(&self) -> (u32, u32) {
        super::charts::CHART_SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let (lo, hi) = self.x_range();
        let width = (hi - lo) / BINS as f64;
        let counts: Vec<[u32; BINS]> = self.series.iter().map(|s| self.counts(s, lo, width)).collect();
        let top = counts.iter().flat_map(|c| c.iter()).copied().max().unwrap_or(1).max(1);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT_FAMILY, 24))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(lo..hi, 0f64..f64::from(top) * 1.1)?;
        chart.configure_mesh().x_desc(self.x_desc).y_desc("trials").label_style((FONT_FAMILY, 16)).draw()?;
        for (k, (series, c)) in self.series.iter().zip(&counts).enumerate() {
            let colour = PALETTE[k % PALETTE.len()];
            let bars = c.iter().enumerate().filter(|(_, n)| **n > 0).map(move |(b, n)| {
                let x0 = lo + b as f64 * width;
                Rectangle::new([(x0, 0.0), (x0 + width, f64::from(*n))], colour.mix(0.45).filled())
            });
            chart
                .draw_series(bars)?
                .label(format!("{} ({} trials)", series.label, series.values.len()))
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 20, y + 6)], colour.mix(0.45).filled())
                });
        }
        if let Some((x, label)) = &self.reference {
            let x = &self.x(*x);
            chart
                .draw_series(LineSeries::new(
                    [(*x, 0.0), (*x, f64::from(top) * 1.1)],
                    REFERENCE_COLOUR.stroke_width(2),
                ))?
                .label(label.as_str())
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], REFERENCE_COLOUR.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .label_font((FONT_FAMILY, 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
    }
}
