//! The run as an animated GIF (optional: it costs far more than the still figures).

use super::charts::draw_obstacles;
use super::geometry::{edges, View};
use super::{register_font, FigureError, FONT_FAMILY, PALETTE};
use crate::rundata::RunData;
use plotters::prelude::*;
use std::path::Path;

/// Width and height of the animation.
pub const GIF_SIZE: (u32, u32) = (800, 650);
/// Most frames drawn; longer runs are sampled evenly.
pub const MAX_FRAMES: usize = 120;

/// Writes `path`: one frame per sampled step with the robots, their r-disk
/// edges, the obstacles and the target; 3-D runs in the x-y plane. Written
/// to a temporary file and renamed into place.
pub fn write_gif(run: &RunData, path: &Path) -> Result<(), FigureError> {
    if run.positions.len() != run.metrics.len() || run.positions.is_empty() {
        return Err(FigureError::Missing(format!("{} has no trajectories.csv", run.dir.display())));
    }
    register_font();
    let tmp = crate::files::temporary_path(path)
        .map_err(|source| FigureError::Write { path: path.to_owned(), source })?;
    let result = draw_frames(run, &tmp).and_then(|()| {
        std::fs::rename(&tmp, path).map_err(|source| FigureError::Write { path: path.to_owned(), source })
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn draw_frames(run: &RunData, tmp: &Path) -> Result<(), FigureError> {
    let draw = |e: DrawingAreaErrorKind<_>| FigureError::Draw(e.to_string());
    let xy = |p: &[f64; 3]| (p[0], p[1]);
    let (w, h) = GIF_SIZE;
    let all = run.positions.iter().flatten().map(xy).chain(run.metrics.iter().map(|m| xy(&m.target)));
    let view = View::around(all, 0.05, (w - 80, h - 100));
    let stride = run.metrics.len().div_ceil(MAX_FRAMES).max(1);
    let r = f64::from(run.scenario.params.r);
    let root = BitMapBackend::gif(tmp, GIF_SIZE, 80)
        .map_err(|e| FigureError::Draw(e.to_string()))?
        .into_drawing_area();
    let frames: Vec<usize> = (0..run.metrics.len()).step_by(stride).chain([run.metrics.len() - 1]).collect();
    let mut last = None;
    for s in frames {
        if last == Some(s) {
            continue;
        }
        last = Some(s);
        root.fill(&WHITE).map_err(draw)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{}: k = {}", run.summary.scenario, run.metrics[s].step), (FONT_FAMILY, 22))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(48)
            .build_cartesian_2d(view.x0..view.x1, view.y0..view.y1)
            .map_err(draw)?;
        chart.configure_mesh().label_style((FONT_FAMILY, 14)).draw().map_err(draw)?;
        draw_obstacles(&mut chart, run, &view).map_err(draw)?;
        let points: Vec<(f64, f64)> = run.positions[s].iter().map(xy).collect();
        let c = PALETTE[0];
        chart
            .draw_series(
                edges(&run.positions[s], r)
                    .into_iter()
                    .map(|(i, j)| PathElement::new(vec![points[i], points[j]], c.mix(0.5))),
            )
            .map_err(draw)?;
        chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, c.filled()))).map_err(draw)?;
        let t = xy(&run.metrics[s].target);
        chart.draw_series(std::iter::once(TriangleMarker::new(t, 9, PALETTE[1].filled()))).map_err(draw)?;
        chart
            .draw_series(std::iter::once(Cross::new(xy(&run.metrics[s].com), 7, PALETTE[4].stroke_width(3))))
            .map_err(draw)?;
        root.present().map_err(draw)?;
    }
    Ok(())
}
