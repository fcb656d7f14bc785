//! The simulated world: obstacles in both precisions, and how robots sense them.

use super::target::{world_point, WorldVector};
use flocktune_firmware::{ObstacleShape, Vector};
use flocktune_shared::scenario::Obstacle;

/// An obstacle as the host sees it (f64) and as a robot senses it (f32).
#[derive(Clone, Copy, Debug)]
pub struct WorldObstacle<const D: usize> {
    kind: Kind<D>,
    /// The shape handed to the firmware controller.
    pub sensed: ObstacleShape<D>,
}

#[derive(Clone, Copy, Debug)]
enum Kind<const D: usize> {
    Sphere { centre: WorldVector<D>, radius: f64 },
    Wall { point: WorldVector<D>, unit_normal: WorldVector<D> },
}

impl<const D: usize> WorldObstacle<D> {
    /// From a validated scenario obstacle.
    pub fn new(obstacle: &Obstacle) -> Self {
        match obstacle {
            Obstacle::Sphere { centre, radius } => {
                let centre = world_point::<D>(centre);
                Self {
                    kind: Kind::Sphere { centre, radius: f64::from(*radius) },
                    sensed: ObstacleShape::Sphere { centre: centre.cast::<f32>(), radius: *radius },
                }
            }
            Obstacle::Wall { point, normal } => {
                let point = world_point::<D>(point);
                let unit_normal = world_point::<D>(normal).normalize();
                Self {
                    kind: Kind::Wall { point, unit_normal },
                    sensed: ObstacleShape::Wall {
                        point: point.cast::<f32>(),
                        normal: unit_normal.cast::<f32>(),
                    },
                }
            }
        }
    }

    /// The shape as a robot senses it when its measurement is off by
    /// `offset` (a sphere's centre or a wall's point moved; rule D1).
    pub fn displaced(&self, offset: &WorldVector<D>) -> ObstacleShape<D> {
        match &self.kind {
            Kind::Sphere { centre, radius } => {
                ObstacleShape::Sphere { centre: (centre + offset).cast::<f32>(), radius: *radius as f32 }
            }
            Kind::Wall { point, unit_normal } => ObstacleShape::Wall {
                point: (point + offset).cast::<f32>(),
                normal: unit_normal.cast::<f32>(),
            },
        }
    }

    /// Signed distance from `q` to the surface: positive outside a sphere or
    /// on the normal's side of a wall, negative inside.
    pub fn clearance(&self, q: &WorldVector<D>) -> f64 {
        match &self.kind {
            Kind::Sphere { centre, radius } => (q - centre).norm() - radius,
            Kind::Wall { point, unit_normal } => unit_normal.dot(&(q - point)),
        }
    }
}

/// Converts a world vector to the firmware's f32 vector.
#[inline]
pub fn sensed_vector<const D: usize>(v: &WorldVector<D>) -> Vector<D> {
    v.cast::<f32>()
}
