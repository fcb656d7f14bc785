//! Figures of a run, drawn with plotters as PNG and SVG from the files the
//! run wrote ([`crate::output::rundata`]).
//!
//! Text is set in DejaVu Sans, shipped with the crate and registered with
//! plotters' `ab_glyph` backend, so figures render the same on a machine
//! without system fonts.
//!
//! - [`charts::FitnessChart`]: best and mean F per generation (the paper's Fig. 2(a));
//! - [`charts::ComErrorChart`]: CoM tracking error against iteration (Fig. 2(b), 2(c));
//! - [`charts::ConvergenceChart`]: best feasible F against strings simulated, several optimisations;
//! - [`charts::SnapshotChart`]: robots, r-disk edges, obstacles, target and CoM paths (Fig. 3);
//! - [`charts::DistanceChart`]: minimum pair distance and obstacle clearance against time;
//! - [`histogram::HistogramChart`]: a figure's distribution over verification trials;
//! - [`animation::write_gif`]: the run as an animated GIF.

pub mod animation;
pub mod charts;
mod geometry;
pub mod histogram;

use crate::output::rundata::DataError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// DejaVu Sans (Bitstream Vera licence, `host/assets/DejaVuSans-LICENSE.txt`).
const FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");

/// The font family every figure uses.
pub const FONT_FAMILY: &str = "sans-serif";

/// Series colours, in order (colour-blind-safe: Okabe and Ito's palette).
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(120, 120, 120), // grey
];

/// Colour of obstacles.
pub const OBSTACLE_COLOUR: RGBColor = RGBColor(90, 90, 90);
/// Colour of reference lines (collision distance, obstacle surface).
pub const REFERENCE_COLOUR: RGBColor = RGBColor(200, 0, 0);

/// Why a figure could not be made.
#[derive(Debug)]
#[non_exhaustive]
pub enum FigureError {
    /// The run's files could not be read.
    Data(DataError),
    /// There is nothing to draw (e.g. no trajectories were recorded).
    Missing(String),
    /// plotters failed.
    Draw(String),
    /// The figure could not be written.
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

impl fmt::Display for FigureError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Data(e) => e.fmt(f),
            Self::Missing(what) => write!(f, "nothing to draw: {what}"),
            Self::Draw(e) => write!(f, "drawing failed: {e}"),
            Self::Write { path, source } => write!(f, "cannot write {}: {source}", path.display()),
        }
    }
}

impl std::error::Error for FigureError {}

impl From<DataError> for FigureError {
    fn from(e: DataError) -> Self {
        Self::Data(e)
    }
}

/// The result of drawing onto a backend.
pub type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A figure that can be drawn on any plotters backend.
pub trait Figure {
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws the figure on `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// Registers the shipped font with plotters, once per process.
///
/// # Panics
///
/// If the font compiled into the binary does not parse, which
/// `host/tests/figures.rs` would catch: it is not input.
pub fn register_font() {
    static REGISTERED: OnceLock<()> = OnceLock::new();
    REGISTERED.get_or_init(|| {
        // The font is a compile-time constant: a failure here is a packaging bug.
        plotters::style::register_font(FONT_FAMILY, FontStyle::Normal, FONT)
            .map_err(|_| ())
            .expect("the shipped DejaVu Sans is a valid font");
    });
}

fn draw_error<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> FigureError {
    FigureError::Draw(e.to_string())
}

fn write(path: PathBuf, bytes: &[u8]) -> Result<PathBuf, FigureError> {
    crate::files::write_atomic(&path, bytes)
        .map_err(|source| FigureError::Write { path: path.clone(), source })?;
    Ok(path)
}

/// Draws `figure` to `{stem}.png` and `{stem}.svg`, each written atomically;
/// returns both paths.
pub fn save<F: Figure>(figure: &F, stem: &Path) -> Result<[PathBuf; 2], FigureError> {
    register_font();
    let (w, h) = figure.size();
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        figure.draw(&root).map_err(draw_error)?;
        root.present().map_err(draw_error)?;
    }
    let mut png_bytes = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut png_bytes, w, h);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Best);
        let mut writer = encoder.write_header().map_err(|e| FigureError::Draw(format!("PNG: {e}")))?;
        writer.write_image_data(&rgb).map_err(|e| FigureError::Draw(format!("PNG: {e}")))?;
    }
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        figure.draw(&root).map_err(draw_error)?;
        root.present().map_err(draw_error)?;
    }
    Ok([write(stem.with_extension("png"), &png_bytes)?, write(stem.with_extension("svg"), svg.as_bytes())?])
}

/// The figure files of a run folder.
#[derive(Clone, Debug, Default)]
pub struct RunFigures {
    /// `com_error.{png,svg}`.
    pub com_error: Vec<PathBuf>,
    /// `snapshots.{png,svg}` (absent without trajectories).
    pub snapshots: Vec<PathBuf>,
    /// `distances.{png,svg}`.
    pub distances: Vec<PathBuf>,
    /// `run.gif`, if asked for.
    pub gif: Option<PathBuf>,
}

impl RunFigures {
    /// Every file written.
    pub fn files(&self) -> impl Iterator<Item = &PathBuf> {
        self.com_error.iter().chain(&self.snapshots).chain(&self.distances).chain(&self.gif)
    }
}

/// Draws a run folder's figures from its files into `dir`: the CoM error,
/// the snapshots (if trajectories were recorded), the distances, and the
/// GIF if `gif`. `dir` is usually `run.dir`; `plot` draws into a copy.
pub fn draw_run(
    run: &crate::output::rundata::RunData,
    dir: &Path,
    gif: bool,
) -> Result<RunFigures, FigureError> {
    let title = if run.scenario.obstacles.is_empty() {
        format!("CoM tracking error, {} robots", run.summary.agents)
    } else {
        format!("CoM tracking error over the obstacle run, {} robots", run.summary.agents)
    };
    let com = charts::ComErrorChart {
        title,
        series: vec![charts::ComSeries {
            label: format!("{} robots", run.summary.agents),
            metrics: &run.metrics,
            dashed: false,
            colour: 0,
        }],
    };
    let mut out =
        RunFigures { com_error: save(&com, &dir.join("com_error"))?.to_vec(), ..RunFigures::default() };
    if let Some(snap) = charts::SnapshotChart::load(run)? {
        out.snapshots = save(&snap, &dir.join("snapshots"))?.to_vec();
    }
    out.distances = save(&charts::DistanceChart { run }, &dir.join("distances"))?.to_vec();
    if gif {
        let path = dir.join("run.gif");
        animation::write_gif(run, &path)?;
        out.gif = Some(path);
    }
    Ok(out)
}
