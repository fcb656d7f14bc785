//! The run as an animated GIF (optional: it costs more than the still figures).
//!
//! Frames are drawn into an RGB buffer and mapped to one global palette of
//! the 256 colours most frequent in the first and last frames (the figures
//! use few colours: the series palette, greys, and anti-aliased blends);
//! any other colour takes its nearest palette entry. This is many times
//! cheaper than quantising every frame on its own.

use super::charts::draw_obstacles;
use super::geometry::{edges, xy, View};
use super::{register_font, FigureError, FONT_FAMILY, PALETTE};
use crate::output::rundata::RunData;
use plotters::prelude::*;
use std::collections::HashMap;
use std::path::Path;

/// Width and height of the animation.
pub const GIF_SIZE: (u32, u32) = (800, 650);
/// Most frames drawn; longer runs are sampled evenly.
pub const MAX_FRAMES: usize = 120;
/// Delay between frames, in hundredths of a second.
pub const FRAME_DELAY: u16 = 8;

fn draw_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> FigureError {
    FigureError::Draw(e.to_string())
}

/// Draws step index `s` of `run`, its robots at `positions`, into `rgb`
/// (GIF_SIZE, 3 bytes a pixel).
fn draw_frame(
    run: &RunData,
    view: &View,
    s: usize,
    positions: &[[f64; 3]],
    rgb: &mut [u8],
) -> Result<(), FigureError> {
    let root = BitMapBackend::with_buffer(rgb, GIF_SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(draw_error)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{}: k = {}", run.summary.scenario, run.metrics[s].step), (FONT_FAMILY, 22))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(view.x0..view.x1, view.y0..view.y1)
        .map_err(draw_error)?;
    chart.configure_mesh().label_style((FONT_FAMILY, 14)).draw().map_err(draw_error)?;
    draw_obstacles(&mut chart, run, view).map_err(draw_error)?;
    let points: Vec<(f64, f64)> = positions.iter().map(xy).collect();
    let c = PALETTE[0];
    let r = f64::from(run.scenario.params.r);
    let lines = edges(positions, r)
        .into_iter()
        .map(|(i, j)| PathElement::new(vec![points[i], points[j]], c.mix(0.5)));
    chart.draw_series(lines).map_err(draw_error)?;
    chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, c.filled()))).map_err(draw_error)?;
    let target = TriangleMarker::new(xy(&run.metrics[s].target), 9, PALETTE[1].filled());
    chart.draw_series(std::iter::once(target)).map_err(draw_error)?;
    let com = Cross::new(xy(&run.metrics[s].com), 7, PALETTE[4].stroke_width(3));
    chart.draw_series(std::iter::once(com)).map_err(draw_error)?;
    root.present().map_err(draw_error)
}

/// The 256 colours most frequent in `frames` (ties by colour, so the
/// palette is deterministic), padded with black.
fn palette_of(frames: &[&[u8]]) -> Vec<[u8; 3]> {
    let mut counts: HashMap<[u8; 3], usize> = HashMap::new();
    for f in frames {
        for p in f.chunks_exact(3) {
            *counts.entry([p[0], p[1], p[2]]).or_default() += 1;
        }
    }
    let mut colours: Vec<([u8; 3], usize)> = counts.into_iter().collect();
    colours.sort_unstable_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let mut palette: Vec<[u8; 3]> = colours.into_iter().take(256).map(|(c, _)| c).collect();
    palette.resize(256, [0, 0, 0]);
    palette
}

/// Maps RGB pixels to palette indices, remembering each colour's nearest entry.
struct Mapper<'a> {
    palette: &'a [[u8; 3]],
    cache: HashMap<[u8; 3], u8>,
}

impl Mapper<'_> {
    fn index(&mut self, c: [u8; 3]) -> u8 {
        let palette = self.palette;
        *self.cache.entry(c).or_insert_with(|| {
            let d = |p: &[u8; 3]| (0..3).map(|k| (i32::from(p[k]) - i32::from(c[k])).pow(2)).sum::<i32>();
            // The palette has exactly 256 entries, so every index fits a u8.
            (0..palette.len()).min_by_key(|&k| d(&palette[k])).unwrap_or(0) as u8
        })
    }
}

/// Robots' positions at one step.
type Positions = Vec<[f64; 3]>;

/// The view holding every robot and the target over the run, and the
/// robots at the first and last steps (one pass over `trajectories.csv`).
fn survey(run: &RunData) -> Result<(View, Positions, Positions), FigureError> {
    let (w, h) = GIF_SIZE;
    let last = run.metrics.len() - 1;
    let (mut lo, mut hi) = ((f64::INFINITY, f64::INFINITY), (f64::NEG_INFINITY, f64::NEG_INFINITY));
    let mut include = |(x, y): (f64, f64)| {
        if x.is_finite() && y.is_finite() {
            lo = (lo.0.min(x), lo.1.min(y));
            hi = (hi.0.max(x), hi.1.max(y));
        }
    };
    let (mut first, mut end) = (Vec::new(), Vec::new());
    run.for_each_positions(|s, positions| {
        positions.iter().map(xy).for_each(&mut include);
        if s == 0 {
            first = positions.to_vec();
        }
        if s == last {
            end = positions.to_vec();
        }
        Ok::<(), FigureError>(())
    })?;
    run.metrics.iter().map(|m| xy(&m.target)).for_each(&mut include);
    let corners = [lo, hi].into_iter().filter(|(x, y)| x.is_finite() && y.is_finite());
    Ok((View::around(corners, 0.05, (w - 80, h - 100)), first, end))
}

/// Writes `path`: one frame per sampled step with the robots, their r-disk
/// edges, the obstacles, the target (triangle) and the CoM (cross); 3-D
/// runs in the x-y plane. Trajectories are streamed twice (the view, then
/// the frames), so memory does not grow with the steps. Written atomically.
pub fn write_gif(run: &RunData, path: &Path) -> Result<(), FigureError> {
    if !run.has_trajectories {
        return Err(FigureError::Missing(format!("{} has no trajectories.csv", run.dir.display())));
    }
    register_font();
    let (w, h) = GIF_SIZE;
    let (view, first_positions, last_positions) = survey(run)?;
    let last = run.metrics.len() - 1;
    let stride = last.div_ceil(MAX_FRAMES - 1).max(1);
    let sampled = |s: usize| s % stride == 0 || s == last;
    let size = w as usize * h as usize * 3;
    let (mut first, mut end) = (vec![0u8; size], vec![0u8; size]);
    draw_frame(run, &view, 0, &first_positions, &mut first)?;
    draw_frame(run, &view, last, &last_positions, &mut end)?;
    let palette = palette_of(&[&first, &end]);
    let flat: Vec<u8> = palette.iter().flatten().copied().collect();
    let mut mapper = Mapper { palette: &palette, cache: HashMap::new() };
    let gif_error = |e: gif::EncodingError| FigureError::Draw(format!("GIF: {e}"));
    let mut bytes = Vec::new();
    {
        let mut encoder = gif::Encoder::new(&mut bytes, w as u16, h as u16, &flat).map_err(gif_error)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(gif_error)?;
        let mut rgb = vec![0u8; size];
        run.for_each_positions(|s, positions| {
            if !sampled(s) {
                return Ok(());
            }
            // The first and last frames are already drawn (for the palette).
            let pixels = match s {
                0 => &first,
                s if s == last => &end,
                _ => {
                    draw_frame(run, &view, s, positions, &mut rgb)?;
                    &rgb
                }
            };
            let indices: Vec<u8> = pixels.chunks_exact(3).map(|p| mapper.index([p[0], p[1], p[2]])).collect();
            let frame = gif::Frame {
                delay: FRAME_DELAY,
                width: w as u16,
                height: h as u16,
                buffer: std::borrow::Cow::Owned(indices),
                ..gif::Frame::default()
            };
            encoder.write_frame(&frame).map_err(gif_error)
        })?;
    }
    crate::files::write_atomic(path, &bytes)
        .map_err(|source| FigureError::Write { path: path.to_owned(), source })
}
