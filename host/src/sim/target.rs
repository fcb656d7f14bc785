//! The target's path (the gamma-agent), evaluated in f64.

use flocktune_shared::scenario::{Point, TargetPath};
use nalgebra::SVector;

/// A vector of the simulated world, in f64.
pub type WorldVector<const D: usize> = SVector<f64, D>;

/// Converts a validated scenario point to a world vector.
pub fn world_point<const D: usize>(p: &Point) -> WorldVector<D> {
    WorldVector::<D>::from_fn(|k, _| f64::from(p[k]))
}

/// The target's position at time `t` (`docs/equations.md`, rule T1 for the sine path).
pub fn target_position<const D: usize>(path: &TargetPath, t: f64) -> WorldVector<D> {
    match path {
        TargetPath::Sine { origin, speed, amplitude, omega } => {
            let mut q = world_point::<D>(origin);
            q[0] += f64::from(*speed) * t;
            q[1] -= f64::from(*amplitude) * (f64::from(*omega) * t).sin();
            q
        }
        TargetPath::Line { start, velocity } => world_point::<D>(start) + world_point::<D>(velocity) * t,
        TargetPath::Circle { centre, radius, omega, phase } => {
            let angle = f64::from(*omega) * t + f64::from(*phase);
            let mut q = world_point::<D>(centre);
            q[0] += f64::from(*radius) * angle.cos();
            q[1] += f64::from(*radius) * angle.sin();
            q
        }
        TargetPath::Waypoints { points, speed } => {
            let mut remaining = (f64::from(*speed) * t).max(0.0);
            let mut here = world_point::<D>(&points[0]);
            for next in points.iter().skip(1) {
                let next = world_point::<D>(next);
                let length = (next - here).norm();
                if remaining <= length && length > 0.0 {
                    return here + (next - here) * (remaining / length);
                }
                remaining -= length;
                here = next;
            }
            here
        }
    }
}

/// The target's velocity at time `t`: the backward difference
/// (q_t(t) - q_t(t - dt)) / dt (`docs/equations.md`, rule T2), also at t = 0.
pub fn target_velocity<const D: usize>(path: &TargetPath, t: f64, dt: f64) -> WorldVector<D> {
    (target_position::<D>(path, t) - target_position::<D>(path, t - dt)) / dt
}

#[cfg(test)]
mod tests {
    use super::*;
    use flocktune_shared::scenario::Scenario;

    fn pt(c: &[f32]) -> Point {
        Point::from_slice(c).unwrap()
    }

    #[test]
    fn paper_sine() {
        let s = Scenario::paper_free();
        let q = target_position::<2>(&s.target, 0.0);
        assert_eq!(q, WorldVector::<2>::new(100.0, 135.0));
        let q = target_position::<2>(&s.target, 8.0);
        assert!((q - WorldVector::<2>::new(380.0, 135.0 - 35.0 * 8f64.sin())).norm() < 1e-9);
        // Backward difference at t = 0: (q(0) - q(-dt)) / dt.
        let p = target_velocity::<2>(&s.target, 0.0, 0.02);
        assert!((p.x - 35.0).abs() < 1e-9);
        assert!((p.y - (-35.0 * (0.02f64).sin() / 0.02)).abs() < 1e-9);
    }

    #[test]
    fn waypoints_walk_at_constant_speed_and_hold() {
        let path = TargetPath::Waypoints {
            points: [pt(&[0.0, 0.0]), pt(&[10.0, 0.0]), pt(&[10.0, 10.0])].into_iter().collect(),
            speed: 2.0,
        };
        assert_eq!(target_position::<2>(&path, 2.5), WorldVector::<2>::new(5.0, 0.0));
        assert_eq!(target_position::<2>(&path, 7.5), WorldVector::<2>::new(10.0, 5.0));
        assert_eq!(target_position::<2>(&path, 100.0), WorldVector::<2>::new(10.0, 10.0));
    }

    #[test]
    fn line_and_circle() {
        let line = TargetPath::Line { start: pt(&[1.0, 2.0, 3.0]), velocity: pt(&[1.0, 0.0, -1.0]) };
        assert_eq!(target_position::<3>(&line, 2.0), WorldVector::<3>::new(3.0, 2.0, 1.0));
        let circle = TargetPath::Circle { centre: pt(&[0.0, 0.0]), radius: 5.0, omega: 1.0, phase: 0.0 };
        let q = target_position::<2>(&circle, std::f64::consts::FRAC_PI_2);
        assert!((q - WorldVector::<2>::new(0.0, 5.0)).norm() < 1e-12);
    }
}
