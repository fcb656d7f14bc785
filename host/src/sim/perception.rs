//! What the robots sense in one step, and one robot's step from it: its
//! controller fed its own state, its neighbours, its obstacles and the
//! target, then (after the control law, computed for several robots at
//! once) the safety filter.

use super::grid::Grid;
use super::sensing::Sensing;
use super::target::WorldVector;
use super::world::{sensed_vector, WorldObstacle};
use super::{Memory, RobotController};
use flocktune_firmware::control::lanes::Lanes;
use flocktune_firmware::control::math::Real;
use flocktune_firmware::control::safety::sampled::Recall;
use flocktune_firmware::control::safety::{Outcome, SafetyFilter};
use flocktune_firmware::{AgentState, Control, ObstacleShape, Status, Vector};

/// How many candidates the range test of a scan takes at once.
const SCAN_LANES: usize = 8;

/// What the controllers of one step counted, summed over robots.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Tally {
    /// Commands the safety filter changed, and those it found no safe one for.
    pub(super) filtered: (u64, u64),
    /// Neighbours and obstacles dropped for capacity.
    pub(super) dropped: (u64, u64),
    /// Outputs zeroed for non-finite input or overflow.
    pub(super) zeroed: u64,
}

impl core::ops::Add for Tally {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            filtered: (self.filtered.0 + o.filtered.0, self.filtered.1 + o.filtered.1),
            dropped: (self.dropped.0 + o.dropped.0, self.dropped.1 + o.dropped.1),
            zeroed: self.zeroed + o.zeroed,
        }
    }
}

/// What the robots sense this step, borrowed from the simulation.
pub(super) struct Perception<'a, const D: usize> {
    pub(super) sensed: &'a [AgentState<D>],
    /// By robot: sensed by none (a silent dead robot); empty: none is hidden.
    pub(super) hidden: &'a [bool],
    /// Whether every broadcast state is finite (in f32).
    pub(super) sensed_finite: bool,
    /// Velocities, by robot.
    pub(super) p: &'a [WorldVector<D>],
    /// The accelerations the actuators applied, by robot, where robots
    /// send them with their states (rule S15).
    pub(super) applied: Option<&'a [WorldVector<D>]>,
    /// Each robot's fate (rules F1 and F3; empty: none fails).
    pub(super) fates: &'a [super::faults::Fate],
    /// The cell list of the positions (which it keeps in slot order).
    pub(super) grid: &'a Grid<D>,
    pub(super) obstacles: &'a [WorldObstacle<D>],
    pub(super) obstacle_range: f64,
    pub(super) sensing: &'a Sensing,
    /// (r + the noise's reach)^2.
    pub(super) reach2: f64,
    /// The step whose state the robots act on.
    pub(super) observed: u32,
    pub(super) target: (WorldVector<D>, WorldVector<D>),
}

impl<const D: usize> Perception<'_, D> {
    /// Feeds robot `i` (in slot `slot` of the grid) its own state, its
    /// neighbours and its obstacles; returns the target's state as it
    /// senses it (inlined into each build of the step that calls it).
    #[inline(always)]
    pub(super) fn sense(
        &self,
        i: usize,
        slot: usize,
        ctl: &mut RobotController<D>,
        memory: Option<&mut Memory<D>>,
    ) -> AgentState<D> {
        // Rule S15: j's applied acceleration as it sent it (none from a
        // robot dead by the step sensed: it runs no controller). A world
        // whose robots send none takes the plain path, its loop over the
        // candidates as it was before S15.
        match self.applied {
            None => self.sense_offering(i, slot, ctl, memory, |ctl, _, state| {
                ctl.sense_neighbour(state);
                None
            }),
            Some(applied) => {
                let k = self.observed;
                self.sense_offering(i, slot, ctl, memory, |ctl, j, state| {
                    if self.fates.get(j).is_some_and(|f| f.dead_at(k)) {
                        ctl.sense_neighbour(state);
                        None
                    } else {
                        let sent = sensed_vector(&applied[j]);
                        ctl.sense_neighbour_sending(state, sent);
                        Some(sent)
                    }
                })
            }
        }
    }

    /// [`Perception::sense`], with `offer` giving the controller robot j's
    /// sensed state and saying what j sent with it (rule S15), which the
    /// robot remembers with the state (S13).
    #[inline(always)]
    fn sense_offering(
        &self,
        i: usize,
        slot: usize,
        ctl: &mut RobotController<D>,
        mut memory: Option<&mut Memory<D>>,
        offer: impl Fn(&mut RobotController<D>, usize, AgentState<D>) -> Option<Vector<D>>,
    ) -> AgentState<D> {
        let (sensing, k) = (self.sensing, self.observed);
        // Rule S13: the robot remembers each message it hears (a full memory
        // drops it: it remembers as many neighbours as a frame carries).
        let mut hear = |j: usize, state: AgentState<D>, sent: Option<Vector<D>>| {
            if let Some(m) = memory.as_deref_mut() {
                let _ = m.hear(j as u32, state, sent, k);
            }
        };
        // Its own state as it broadcasts it.
        ctl.begin(self.sensed[slot]);
        // The controller decides who is within r, in f32, as on the robot.
        // Positions read in slot order: those of a cell side by side.
        let at = self.grid.sorted_positions();
        let order = self.grid.order();
        // Rule F2: silent dead robots are sensed by none.
        let hidden = |slot: usize| !self.hidden.is_empty() && self.hidden[order[slot] as usize];
        if sensing.perturbs() {
            let qi = at[slot];
            self.grid.for_each_candidate_of_slot(slot, |slot| {
                let j = order[slot] as usize;
                // Beyond r + reach no draw can bring it in range (to 6 sigma).
                if (at[slot] - qi).norm_squared() < self.reach2 && !sensing.lost(i, k, j) && !hidden(slot) {
                    let (q, p) = sensing.neighbour(i, k, j, &at[slot], &self.p[j]);
                    let state = AgentState { q: sensed_vector(&q), p: sensed_vector(&p) };
                    let sent = offer(ctl, j, state);
                    hear(j, state, sent);
                }
            });
        } else if self.sensed_finite {
            // Out-of-range candidates pruned by the controller's own test,
            // SCAN_LANES consecutive slots at a time.
            let own = slot;
            if let Some(runs) = self.grid.candidate_runs_of_slot(own) {
                for run in runs {
                    for start in run.clone().step_by(SCAN_LANES) {
                        let group = start..(start + SCAN_LANES).min(run.end);
                        let mut q = [Lanes::<SCAN_LANES>::ZERO; D];
                        for (k, s) in group.clone().enumerate() {
                            for (c, qc) in q.iter_mut().enumerate() {
                                qc.0[k] = self.sensed[s].q[c];
                            }
                        }
                        let far = ctl.out_of_range_lanes(&q);
                        // The lanes in range, listed without a branch per lane.
                        let (mut near, mut count) = ([0usize; SCAN_LANES], 0);
                        for (k, &out) in far.iter().enumerate().take(group.len()) {
                            near[count] = k;
                            count += usize::from(!out);
                        }
                        for &k in &near[..count] {
                            let slot = group.start + k;
                            if slot != own && !hidden(slot) {
                                let other = self.sensed[slot];
                                let sent = offer(ctl, order[slot] as usize, other);
                                hear(order[slot] as usize, other, sent);
                            }
                        }
                    }
                }
            } else {
                self.grid.for_each_candidate_of_slot(slot, |slot| {
                    let other = self.sensed[slot];
                    if !ctl.out_of_range(&other.q) && !hidden(slot) {
                        let sent = offer(ctl, order[slot] as usize, other);
                        hear(order[slot] as usize, other, sent);
                    }
                });
            }
        } else {
            self.grid.for_each_candidate_of_slot(slot, |slot| {
                if !hidden(slot) {
                    let sent = offer(ctl, order[slot] as usize, self.sensed[slot]);
                    hear(order[slot] as usize, self.sensed[slot], sent);
                }
            });
        }
        for shape in self.obstacle_shapes(i, slot) {
            ctl.sense_obstacle(&shape);
        }
        let (qt, pt) = if sensing.perturbs() {
            sensing.target(i, k, &self.target.0, &self.target.1)
        } else {
            self.target
        };
        AgentState { q: sensed_vector(&qt), p: sensed_vector(&pt) }
    }

    /// The obstacles robot `i` (in slot `slot`) senses, as it senses them:
    /// those near it (every one under position noise, whose draw may bring
    /// one in range).
    pub(super) fn obstacle_shapes(
        &self,
        i: usize,
        slot: usize,
    ) -> impl Iterator<Item = ObstacleShape<D>> + Clone + '_ {
        let qi = self.grid.sorted_positions()[slot];
        let noisy = self.sensing.model().position_noise > 0.0;
        self.obstacles.iter().enumerate().filter_map(move |(k, ob)| {
            if noisy {
                Some(ob.displaced(&self.sensing.obstacle::<D>(i, self.observed, k)))
            } else {
                (ob.clearance(&qi).abs() < self.obstacle_range).then_some(ob.sensed)
            }
        })
    }
}

/// What a robot keeps from period to period under sampled barriers: its
/// own commands (rules S7, S9) and its neighbours' last messages (S13).
pub(super) struct Own<'a, const D: usize> {
    pub(super) recall: Option<&'a Recall<D>>,
    pub(super) memory: Option<&'a mut Memory<D>>,
}

/// The rest of one robot's step once its control law gave `out` (from
/// what [`Perception::sense`] fed `ctl`): the safety filter on `ctl`, and
/// the robot's command, whether it saturated, and what it counts towards
/// the step's tally.
#[inline]
pub(super) fn filter_robot<const D: usize>(
    world: &Perception<'_, D>,
    safety: Option<&SafetyFilter>,
    own: Own<'_, D>,
    ctl: &mut RobotController<D>,
    mut out: Control<D>,
) -> (WorldVector<D>, bool, Tally) {
    let Own { recall, mut memory } = own;
    let mut tally = Tally::default();
    let period = world.observed;
    if let Some(m) = memory.as_deref_mut() {
        m.forget(period);
    }
    let unheard = memory.as_deref().into_iter().flat_map(|m| m.unheard(period));
    if let Some(outcome) = safety.and_then(|filter| filter.apply_remembering(ctl, &mut out, recall, unheard))
    {
        tally.filtered =
            (u64::from(outcome != Outcome::Unchanged), u64::from(outcome == Outcome::Infeasible));
    }
    tally.zeroed = u64::from(out.status != Status::Ok);
    tally.dropped = (u64::from(out.dropped_neighbours), u64::from(out.dropped_obstacles));
    (out.u.cast::<f64>(), out.saturated, tally)
}
