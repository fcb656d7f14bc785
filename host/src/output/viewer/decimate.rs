//! Which recorded steps and robots a viewer page keeps: every one while the
//! run is small, else frames evenly spaced over the run (the first and the
//! last always) and, beyond a robot cap, robots evenly spaced by index (the
//! robots on firmware images always).

use crate::limits::{MAX_VIEW_FRAMES, MAX_VIEW_ROBOTS, MAX_VIEW_VALUES, MIN_VIEW_FRAMES};
use serde::Serialize;

// The default robot cap leaves room for the fewest frames of a 3-D run.
const _: () = assert!(MAX_VIEW_ROBOTS * 3 * MIN_VIEW_FRAMES <= MAX_VIEW_VALUES);
const _: () = assert!(MAX_VIEW_FRAMES >= MIN_VIEW_FRAMES);

/// The bounds a viewer page is kept within ([`crate::limits`] by default).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ViewLimits {
    /// Most frames.
    pub max_frames: usize,
    /// Most coordinate values (frames x robots x dimension).
    pub max_values: usize,
    /// Most robots drawn.
    pub max_robots: usize,
    /// Fewest frames the robot cap leaves room for.
    pub min_frames: usize,
}

impl Default for ViewLimits {
    fn default() -> Self {
        Self {
            max_frames: MAX_VIEW_FRAMES,
            max_values: MAX_VIEW_VALUES,
            max_robots: MAX_VIEW_ROBOTS,
            min_frames: MIN_VIEW_FRAMES,
        }
    }
}

/// What a page keeps of a run.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Decimation {
    /// Steps the run recorded (rows of `metrics.csv`).
    pub recorded_frames: usize,
    /// The kept ones, as indices into the recorded steps, increasing.
    pub frames: Vec<usize>,
    /// Robots the run had.
    pub agents: usize,
    /// The kept ones, by index, increasing.
    pub robots: Vec<usize>,
}

impl Decimation {
    /// Whether anything was left out.
    pub fn thinned(&self) -> bool {
        self.frames.len() < self.recorded_frames || self.robots.len() < self.agents
    }

    /// What was kept, in words (shown on the page and printed by `view`).
    pub fn words(&self) -> String {
        let frames = if self.frames.len() < self.recorded_frames {
            format!(
                "{} of {} recorded steps (evenly spaced, first and last kept)",
                self.frames.len(),
                self.recorded_frames
            )
        } else {
            format!("all {} recorded steps", self.recorded_frames)
        };
        let robots = if self.robots.len() < self.agents {
            format!("{} of {} robots (evenly spaced by index)", self.robots.len(), self.agents)
        } else {
            format!("all {} robots", self.agents)
        };
        format!("{frames}, {robots}")
    }
}

/// `count` indices evenly spaced over `0..len`, the first and the last
/// among them (all of them when `count >= len`).
pub fn spread(len: usize, count: usize) -> Vec<usize> {
    if count >= len {
        return (0..len).collect();
    }
    match count {
        0 => Vec::new(),
        1 => vec![0],
        // (len - 1) / (count - 1) >= 1: each index is above the one before.
        _ => (0..count).map(|j| (j as u128 * (len as u128 - 1) / (count as u128 - 1)) as usize).collect(),
    }
}

/// What a page keeps of a run of `recorded` steps of `agents` robots in
/// `dimension` dimensions, robots `always` kept whatever the cap.
pub fn decimate(
    recorded: usize,
    agents: usize,
    dimension: usize,
    always: &[usize],
    limits: &ViewLimits,
) -> Decimation {
    let dimension = dimension.max(1);
    // The robot cap leaves room for min_frames frames within max_values.
    let cap = limits.max_robots.min(limits.max_values / (dimension * limits.min_frames.max(1))).max(1);
    let robots = if agents <= cap {
        (0..agents).collect()
    } else {
        let mut r = spread(agents, cap);
        r.extend(always.iter().copied().filter(|&i| i < agents));
        r.sort_unstable();
        r.dedup();
        r
    };
    let per_frame = (robots.len() * dimension).max(1);
    let by_values = (limits.max_values / per_frame).max(2);
    let count = recorded.min(limits.max_frames.max(2)).min(by_values);
    Decimation { recorded_frames: recorded, frames: spread(recorded, count), agents, robots }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_keeps_first_and_last_and_increases() {
        assert_eq!(spread(5, 10), [0, 1, 2, 3, 4]);
        assert_eq!(spread(10, 4), [0, 3, 6, 9]);
        assert_eq!(spread(7, 1), [0]);
        assert!(spread(0, 3).is_empty());
        for (len, count) in [(2_001, 2_000), (1_000_001, 2_000), (3, 2), (100, 99)] {
            let s = spread(len, count);
            assert_eq!(s.len(), count);
            assert_eq!((s[0], s[count - 1]), (0, len - 1));
            assert!(s.windows(2).all(|w| w[0] < w[1]), "{len} {count}");
        }
    }

    #[test]
    fn a_small_run_is_kept_whole() {
        let d = decimate(301, 20, 2, &[], &ViewLimits::default());
        assert_eq!(d.frames, (0..301).collect::<Vec<_>>());
        assert_eq!(d.robots.len(), 20);
        assert!(!d.thinned());
        assert_eq!(d.words(), "all 301 recorded steps, all 20 robots");
    }

    #[test]
    fn many_steps_are_thinned_to_the_frame_limit() {
        let d = decimate(10_001, 20, 3, &[], &ViewLimits::default());
        assert_eq!(d.frames.len(), MAX_VIEW_FRAMES);
        assert_eq!((d.frames[0], *d.frames.last().unwrap()), (0, 10_000));
        assert!(d.thinned());
        assert!(
            d.words().starts_with(&format!("{MAX_VIEW_FRAMES} of 10001 recorded steps")),
            "{}",
            d.words()
        );
    }

    #[test]
    fn many_robots_thin_frames_to_the_value_limit_then_robots_to_the_cap() {
        let limits = ViewLimits::default();
        // 10,000 robots in 3-D: 30,000 values a frame, 133 frames.
        let d = decimate(5_000, 10_000, 3, &[], &limits);
        assert_eq!(d.robots.len(), 10_000);
        assert_eq!(d.frames.len(), MAX_VIEW_VALUES / 30_000);
        assert!(d.frames.len() * d.robots.len() * 3 <= MAX_VIEW_VALUES);
        // A million robots: the cap, robots 0 and 999,999 and the HIL robots kept.
        let d = decimate(5_000, 1_000_000, 3, &[1, 2, 7], &limits);
        assert!(d.robots.len() <= MAX_VIEW_ROBOTS + 3);
        assert!(d.robots.len() >= MAX_VIEW_ROBOTS);
        assert_eq!((d.robots[0], *d.robots.last().unwrap()), (0, 999_999));
        assert!([1, 2, 7].iter().all(|i| d.robots.contains(i)));
        assert!(d.frames.len() >= MIN_VIEW_FRAMES);
        assert!(d.frames.len() * d.robots.len() * 3 <= MAX_VIEW_VALUES);
        assert!(d.words().contains("of 1000000 robots"), "{}", d.words());
    }

    #[test]
    fn tight_limits_still_keep_the_first_and_last_step() {
        let limits = ViewLimits { max_frames: 1, max_values: 1, max_robots: 1, min_frames: 1 };
        let d = decimate(50, 4, 2, &[], &limits);
        assert_eq!(d.frames, [0, 49]);
        assert_eq!(d.robots, [0]);
        let d = decimate(1, 4, 2, &[], &limits);
        assert_eq!(d.frames, [0]);
    }
}
