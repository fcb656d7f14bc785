//! Plane geometry for the figures: views, edges, obstacle outlines.

use flocktune_shared::scenario::Obstacle;

/// The largest magnitude a figure's axis reaches: values beyond it (only a
/// run gone astray has them) are drawn at the edge.
pub const PLOT_LIMIT: f64 = 1e12;

/// A value as drawn: within [`PLOT_LIMIT`] in magnitude.
pub fn on_chart(v: f64) -> f64 {
    v.clamp(-PLOT_LIMIT, PLOT_LIMIT)
}

/// A point's x and y as drawn.
pub fn xy(p: &[f64; 3]) -> (f64, f64) {
    (on_chart(p[0]), on_chart(p[1]))
}

/// An axis-aligned view of the x-y plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Lower x.
    pub x0: f64,
    /// Upper x.
    pub x1: f64,
    /// Lower y.
    pub y0: f64,
    /// Upper y.
    pub y1: f64,
}

impl View {
    /// The smallest view holding `points` (finite ones only), padded by
    /// `pad` of its size and widened to the aspect ratio `w / h` so that
    /// one unit is as long on both axes.
    pub fn around(points: impl Iterator<Item = (f64, f64)>, pad: f64, (w, h): (u32, u32)) -> Self {
        let (mut x0, mut x1, mut y0, mut y1) =
            (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        let clamp = |v: f64| v.clamp(-PLOT_LIMIT, PLOT_LIMIT);
        for (x, y) in
            points.filter(|(x, y)| x.is_finite() && y.is_finite()).map(|(x, y)| (clamp(x), clamp(y)))
        {
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
        if x0 > x1 {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let (mut half_w, mut half_h) = (((x1 - x0) / 2.0).max(1.0), ((y1 - y0) / 2.0).max(1.0));
        half_w *= 1.0 + pad;
        half_h *= 1.0 + pad;
        let aspect = f64::from(w) / f64::from(h);
        if half_w / half_h < aspect {
            half_w = half_h * aspect;
        } else {
            half_h = half_w / aspect;
        }
        Self { x0: cx - half_w, x1: cx + half_w, y0: cy - half_h, y1: cy + half_h }
    }

    /// The part of the line through `p` along `dir` inside the view
    /// (Liang-Barsky), if any.
    pub fn clip_line(&self, p: (f64, f64), dir: (f64, f64)) -> Option<[(f64, f64); 2]> {
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for (start, d, min, max) in [(p.0, dir.0, self.x0, self.x1), (p.1, dir.1, self.y0, self.y1)] {
            if d.abs() < 1e-12 {
                if start < min || start > max {
                    return None;
                }
            } else {
                let (a, b) = ((min - start) / d, (max - start) / d);
                lo = lo.max(a.min(b));
                hi = hi.min(a.max(b));
            }
        }
        (lo < hi && lo.is_finite() && hi.is_finite())
            .then_some([(p.0 + lo * dir.0, p.1 + lo * dir.1), (p.0 + hi * dir.0, p.1 + hi * dir.1)])
    }
}

/// An obstacle as drawn in the x-y plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outline {
    /// A disc (a sphere's silhouette in 3-D).
    Disc {
        /// Centre.
        centre: (f64, f64),
        /// Radius.
        radius: f64,
    },
    /// A wall's trace: the segment inside the view.
    Segment([(f64, f64); 2]),
}

/// The outline of `o` inside `view`; `None` for a wall parallel to the
/// x-y plane (a floor or ceiling, which has no trace) or outside the view.
pub fn outline(o: &Obstacle, view: &View) -> Option<Outline> {
    let xy = |p: &[f32]| (f64::from(p[0]), f64::from(p[1]));
    match o {
        Obstacle::Sphere { centre, radius } => {
            Some(Outline::Disc { centre: xy(centre), radius: f64::from(*radius) })
        }
        Obstacle::Wall { point, normal } => {
            let (nx, ny) = xy(normal);
            if nx.hypot(ny) < 1e-9 {
                return None;
            }
            view.clip_line(xy(point), (-ny, nx)).map(Outline::Segment)
        }
    }
}

/// Pairs of points closer than `r` in space (the r-disk graph's edges), by
/// a sweep along x: O(n log n + |E|) for points spread out.
pub fn edges(points: &[[f64; 3]], r: f64) -> Vec<(usize, usize)> {
    let mut order: Vec<usize> =
        (0..points.len()).filter(|&i| points[i].iter().all(|c| c.is_finite())).collect();
    order.sort_by(|&a, &b| points[a][0].total_cmp(&points[b][0]));
    let mut out = Vec::new();
    for (k, &i) in order.iter().enumerate() {
        for &j in &order[k + 1..] {
            let d = [points[j][0] - points[i][0], points[j][1] - points[i][1], points[j][2] - points[i][2]];
            if d[0] >= r {
                break;
            }
            if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r * r {
                out.push((i.min(j), i.max(j)));
            }
        }
    }
    out.sort_unstable();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edges_are_the_pairs_within_r() {
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.5, 0.0], [5.0, 5.0, 0.0], [1.0, 1.0, 0.0]];
        assert_eq!(edges(&p, 1.2), vec![(0, 1), (1, 4), (2, 4)]);
        assert_eq!(edges(&p, 1.6), vec![(0, 1), (0, 2), (0, 4), (1, 4), (2, 4)]);
        // In 3-D a pair that is close in the x-y plane may be far apart.
        let lifted = [[0.0, 0.0, 0.0], [1.0, 0.0, 5.0]];
        assert!(edges(&lifted, 1.2).is_empty());
    }

    #[test]
    fn view_keeps_aspect_and_holds_every_point() {
        let v = View::around([(0.0, 0.0), (100.0, 10.0)].into_iter(), 0.1, (1000, 500));
        assert!(((v.x1 - v.x0) / (v.y1 - v.y0) - 2.0).abs() < 1e-12, "{v:?}");
        // Half-widths 50 x 1.1 = 55 along x; 55 / 2 along y for the 2:1 figure.
        let expected = [-5.0, 105.0, -22.5, 32.5];
        for (got, want) in [v.x0, v.x1, v.y0, v.y1].into_iter().zip(expected) {
            assert!((got - want).abs() < 1e-9, "{v:?}");
        }
        // A tall cloud widens along x instead.
        let t = View::around([(0.0, 0.0), (10.0, 100.0)].into_iter(), 0.0, (1000, 500));
        assert!(
            ((t.x1 - t.x0) / (t.y1 - t.y0) - 2.0).abs() < 1e-12 && (t.y1 - t.y0 - 100.0).abs() < 1e-9,
            "{t:?}"
        );
    }

    #[test]
    fn a_wall_is_clipped_to_the_view() {
        let v = View { x0: 0.0, x1: 10.0, y0: 0.0, y1: 10.0 };
        assert_eq!(v.clip_line((5.0, 5.0), (0.0, 1.0)), Some([(5.0, 0.0), (5.0, 10.0)]));
        assert_eq!(v.clip_line((20.0, 5.0), (0.0, 1.0)), None);
        let s = v.clip_line((0.0, 0.0), (1.0, 1.0)).unwrap();
        assert!((s[0].0 - 0.0).abs() < 1e-12 && (s[1].1 - 10.0).abs() < 1e-12);
    }
}
