//! The sampled world a safety filter's barriers are derived for (rules S5
//! to S13 of `docs/robot-model.md`): what the firmware's filter is built
//! from and what a version-5 or -6 gain blob carries when its robots run the
//! sampled barriers instead of the continuous ones.

use postcard::experimental::max_size::MaxSize;
use serde::{Deserialize, Serialize};

use crate::conditions::UpdateRule;
use crate::robot::Disturbance;

/// The world a filter is derived for: the controller period, the update
/// rule that moves the robots, the sensing disturbances (a blob's
/// certificate conditions, or a simulation's own), what the robot counts
/// on its neighbours to do and how far it senses.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct World {
    /// The controller period dt.
    pub dt: f32,
    /// The update rule.
    pub update: UpdateRule,
    /// The sensing delay, noise and loss.
    pub disturbance: Disturbance,
    /// Whether neighbours share each pair's constraint.
    pub cooperation: Cooperation,
    /// The distance within which the robot senses whatever it may run into
    /// (its neighbours' range r, or the obstacles' r' where nearer): with
    /// it, the robot keeps its speed one it can stop from within that
    /// distance (rule S12); none: not kept.
    pub sight: Option<f32>,
}

/// What a robot counts on its neighbours to do (rules S5 and S11).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, MaxSize)]
#[serde(rename_all = "kebab-case")]
pub enum Cooperation {
    /// Every neighbour runs this filter: each robot of a pair takes half of
    /// the pair's least relative command, the pair brakes at twice the
    /// braking of one (rule S5).
    Shared,
    /// No neighbour is counted on (rule S11): the robot takes the whole of
    /// each pair's constraint, braking alone, against a neighbour that may
    /// brake to rest within its acceleration limit (a dead robot) and
    /// accelerate towards the robot at up to `neighbour_accel`, which must
    /// be below the robot's braking.
    Alone {
        /// The most a neighbour is taken to accelerate towards the robot.
        neighbour_accel: f32,
    },
    /// Every neighbour runs this filter and shares each pair's constraint
    /// as under `Shared`, and a command is taken only if, whatever a
    /// neighbour commands over the coming period, both robots braking to
    /// rest from the next sample on stay apart; else the robot brakes to
    /// rest (rule S14, for the exact motion).
    Braking,
    /// `Braking`, every robot sending the acceleration its actuators apply
    /// with its state (rule S15): the check bounds what a neighbour does
    /// from the velocity it settles at as sent, not from any acceleration
    /// within the limit.
    BrakingWithAccelerations,
}

impl Cooperation {
    /// The most a neighbour accelerates towards the robot, for robots of
    /// acceleration limit `max_accel`: `max_accel` where it shares the
    /// constraint (its own half included), else the bound.
    pub const fn neighbour_accel(&self, max_accel: f32) -> f32 {
        match *self {
            Self::Shared | Self::Braking | Self::BrakingWithAccelerations => max_accel,
            Self::Alone { neighbour_accel } => neighbour_accel,
        }
    }

    /// Whether commands are checked against braking to rest (rule S14).
    pub const fn braking_checked(&self) -> bool {
        matches!(self, Self::Braking | Self::BrakingWithAccelerations)
    }

    /// Whether every robot sends its applied acceleration with its state (rule S15).
    pub const fn sends_accelerations(&self) -> bool {
        matches!(self, Self::BrakingWithAccelerations)
    }
}

/// Reads a record's world in a build without the `sampled-barriers`
/// feature: none, or the error that this build does not read one (its
/// decoder, and the checks of what it names, left out).
#[cfg(not(feature = "sampled-barriers"))]
pub fn unread_world<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<World>, D::Error> {
    struct NoWorld;
    impl<'de> serde::de::Visitor<'de> for NoWorld {
        type Value = Option<World>;
        fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            f.write_str("no sampled world")
        }
        fn visit_none<E: serde::de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_some<D2: serde::Deserializer<'de>>(self, _: D2) -> Result<Self::Value, D2::Error> {
            Err(serde::de::Error::custom("sampled barriers, which this build does not read"))
        }
    }
    d.deserialize_option(NoWorld)
}

impl World {
    /// Whether a robot in this world loses messages, and so keeps its
    /// neighbours' last ones (rule S13).
    pub fn loses_messages(&self) -> bool {
        self.disturbance.loss > 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn postcard_bytes() {
        let w = World {
            dt: 0.02,
            update: UpdateRule::Exact,
            disturbance: Disturbance::NONE,
            cooperation: Cooperation::Alone { neighbour_accel: 1.0 },
            sight: Some(7.8),
        };
        let bytes = postcard::to_allocvec(&w).unwrap();
        // dt, update (variant 2), the disturbance (two floats, a varint,
        // a float), cooperation (variant 1, a float), sight (some, a float).
        assert_eq!(bytes.len(), 4 + 1 + (4 + 4 + 1 + 4) + (1 + 4) + (1 + 4));
        assert_eq!(postcard::from_bytes::<World>(&bytes).unwrap(), w);
    }
}
