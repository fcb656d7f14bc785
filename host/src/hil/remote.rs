//! Robots 0..K of a simulated flock controlled over QEMU links.
//!
//! [`HilRemote`] builds each HIL robot's sense frame from its simulated
//! twin's sensing ([`flocktune_firmware::link::wire::sense_frame`]), exchanges it
//! over the robot's link and returns the robot's command. A robot whose
//! exchange failed is marked failed: from then on it is driven by its
//! native controller (the same code the image runs), and the failure is
//! reported.

use super::link::{Fault, HilError, Pending, QemuLink};
use crate::sim::{Remote, SensedRobot};
use flocktune_firmware::link::wire;
use flocktune_firmware::Vector;
use flocktune_shared::frame::{ControlStatus, HostFrame};
use serde::{Serialize, Serializer};
use std::time::Duration;

fn display<S: Serializer>(e: &HilError, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(e)
}

/// A robot whose link failed.
#[derive(Clone, Debug, Serialize)]
pub struct Failure {
    /// The robot.
    pub robot: usize,
    /// The control step at which its link failed.
    pub step: u32,
    /// Why.
    #[serde(rename = "reason", serialize_with = "display")]
    pub error: HilError,
}

/// Counters of a HIL run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct HilStats {
    /// Sense frames sent (first attempts).
    pub frames_sent: u64,
    /// Exchanges that failed after every retry.
    pub frames_failed: u64,
    /// Retries made.
    pub retries: u64,
    /// Mean host-side round trip of successful exchanges, microseconds.
    pub mean_round_trip_us: f64,
    /// Sense frames that carried at least one obstacle.
    pub frames_with_obstacles: u64,
    /// Sense frames that carried the accelerations neighbours sent (rule
    /// S15: some kept neighbour sent one).
    pub frames_with_accelerations: u64,
    /// Neighbours the firmware reported dropped (buffer full), summed over replies.
    pub dropped_neighbours: u64,
    /// Obstacles the firmware reported dropped, summed over replies.
    pub dropped_obstacles: u64,
    /// Replies whose command the robot's safety filter moved to the
    /// nearest safe one (status `Filtered`; braking replies are counted
    /// in `braking_by_mcu` only).
    pub filtered_by_mcu: u64,
    /// Replies for which the robot's safety filter found no safe command
    /// and braked (status `Braking`).
    pub braking_by_mcu: u64,
    /// Robots whose link failed, and when.
    pub failed_robots: Vec<Failure>,
}

/// Robots 0..K controlled over QEMU links.
pub struct HilRemote {
    links: Vec<Option<QemuLink>>,
    deadline: Duration,
    retries: u32,
    seq: u32,
    total_round_trip: Duration,
    ok: u64,
    /// The counters so far.
    pub stats: HilStats,
    /// A fault to inject, for tests: (robot, step, fault).
    pub inject: Option<(usize, u32, Fault)>,
}

impl HilRemote {
    /// Links for robots 0..links.len().
    pub fn new(links: Vec<QemuLink>, deadline: Duration, retries: u32) -> Self {
        Self {
            links: links.into_iter().map(Some).collect(),
            deadline,
            retries,
            seq: 0,
            total_round_trip: Duration::ZERO,
            ok: 0,
            stats: HilStats::default(),
            inject: None,
        }
    }

    /// Kills robot `robot`'s QEMU process (for fault tests).
    pub fn kill(&mut self, robot: usize) {
        if let Some(Some(link)) = self.links.get_mut(robot) {
            link.kill();
        }
    }
}

impl Remote for HilRemote {
    fn handles(&self, robot: usize) -> bool {
        robot < self.links.len()
    }

    fn control<const D: usize>(&mut self, sensed: SensedRobot<'_, D>) -> Option<Vector<D>> {
        self.control_all(vec![sensed]).pop().flatten()
    }

    /// Sends every live robot its frame first, then reads the answers in
    /// robot order: the robots compute at the same time, so a step costs
    /// about one round trip, not one per robot.
    fn control_all<const D: usize>(&mut self, mut robots: Vec<SensedRobot<'_, D>>) -> Vec<Option<Vector<D>>> {
        let sent: Vec<_> = robots.iter_mut().map(|sensed| self.send(sensed)).collect();
        robots.iter().zip(sent).map(|(sensed, sent)| self.answer(sensed.robot, sensed.step, sent?)).collect()
    }
}

impl HilRemote {
    /// Sends robot `sensed.robot` its sense frame (`None` if its link has
    /// failed before); the send's outcome.
    fn send<const D: usize>(&mut self, sensed: &mut SensedRobot<'_, D>) -> Option<Result<Pending, HilError>> {
        let (robot, step) = (sensed.robot, sensed.step);
        let link = self.links.get_mut(robot)?.as_mut()?;
        self.seq = self.seq.wrapping_add(1).max(1);
        let frame = wire::host_sense_frame(self.seq, sensed.controller, sensed.target, sensed.obstacles);
        let fault = self.inject.filter(|(r, s, _)| *r == robot && *s == step).map(|(_, _, f)| f);
        self.stats.frames_sent += 1;
        self.stats.frames_with_obstacles += u64::from(!sensed.obstacles.is_empty());
        self.stats.frames_with_accelerations += u64::from(matches!(frame, HostFrame::SenseSending(_)));
        Some(link.send_frame(&frame, fault))
    }

    /// Waits for robot `robot`'s answer to the frame sent at `step`, counts
    /// it, and marks the robot failed if its exchange failed.
    fn answer<const D: usize>(
        &mut self,
        robot: usize,
        step: u32,
        sent: Result<Pending, HilError>,
    ) -> Option<Vector<D>> {
        let link = self.links.get_mut(robot)?.as_mut()?;
        match sent.and_then(|pending| link.finish(pending, self.deadline, self.retries)) {
            Ok(x) => {
                self.stats.retries += u64::from(x.attempts - 1);
                self.ok += 1;
                self.total_round_trip += x.round_trip;
                self.stats.mean_round_trip_us = self.total_round_trip.as_secs_f64() * 1e6 / self.ok as f64;
                self.stats.dropped_neighbours += u64::from(x.reply.dropped_neighbours);
                self.stats.dropped_obstacles += u64::from(x.reply.dropped_obstacles);
                self.stats.filtered_by_mcu += u64::from(x.reply.status == ControlStatus::Filtered);
                self.stats.braking_by_mcu += u64::from(x.reply.status == ControlStatus::Braking);
                Some(wire::control_u::<D>(&x.reply))
            }
            Err(error) => {
                self.stats.frames_failed += 1;
                if let HilError::Timeout { attempts } = error {
                    self.stats.retries += u64::from(attempts - 1);
                }
                self.stats.failed_robots.push(Failure { robot, step, error });
                self.links[robot] = None;
                None
            }
        }
    }
}
