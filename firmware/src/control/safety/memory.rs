//! What a robot remembers of its neighbours between their messages (rule
//! S13 of `docs/robot-model.md`): the last state heard from each and the
//! period it was heard in, so that a neighbour whose message is lost still
//! gives a constraint, its state aged by the periods since as a longer
//! delay (the sampled barriers' prediction of rule S7 over the delay and
//! the age together), with the acceleration it sent with that state where
//! robots send them (rule S15: as old as the state, so the braking check
//! bounds it over the longer horizon alike).
//!
//! Memory of a fixed size, kept by the robot from period to period; a
//! neighbour not heard for more than [`MEMORY_PERIODS`] periods is
//! forgotten.

use crate::{AgentState, Vector};

/// The most periods a neighbour's last state is remembered after its last
/// message: beyond them its prediction's margins (rule S7, growing with
/// the square of the age) leave the constraint too wide to help.
pub const MEMORY_PERIODS: u32 = 8;

/// One neighbour's last message.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Heard<const D: usize> {
    /// Who sent it.
    pub id: u32,
    /// The state it carried, as sensed.
    pub state: AgentState<D>,
    /// The acceleration it sent with the state (rule S15), if it sent one.
    pub sent: Option<Vector<D>>,
    /// The period it was heard in.
    pub period: u32,
}

/// A neighbour remembered but not heard this period
/// ([`NeighbourMemory::unheard`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unheard<'a, const D: usize> {
    /// Its last state, as sensed.
    pub state: &'a AgentState<D>,
    /// The acceleration it sent with that state (rule S15), if it sent one.
    pub sent: Option<&'a Vector<D>>,
    /// Periods since it was heard (1 to [`MEMORY_PERIODS`]).
    pub age: u32,
}

/// The last messages of up to `N` neighbours.
#[derive(Clone, Debug, PartialEq)]
pub struct NeighbourMemory<const D: usize, const N: usize> {
    heard: heapless::Vec<Heard<D>, N>,
}

impl<const D: usize, const N: usize> Default for NeighbourMemory<D, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const D: usize, const N: usize> NeighbourMemory<D, N> {
    /// A robot that has heard no one.
    pub const fn new() -> Self {
        Self { heard: heapless::Vec::new() }
    }

    /// Records `state` heard from `id` in `period`, with the acceleration
    /// it `sent` with it (rule S15) if any, over what was heard of it
    /// before. A neighbour not yet remembered takes a free place, else that
    /// of the one heard longest ago before `period`; where every place
    /// holds a neighbour heard in `period`, the message is handed back.
    pub fn hear(
        &mut self,
        id: u32,
        state: AgentState<D>,
        sent: Option<Vector<D>>,
        period: u32,
    ) -> Result<(), Heard<D>> {
        let message = Heard { id, state, sent, period };
        if let Some(known) = self.heard.iter_mut().find(|h| h.id == id) {
            *known = message;
            return Ok(());
        }
        let Err(message) = self.heard.push(message) else { return Ok(()) };
        let oldest = self.heard.iter_mut().filter(|h| h.period < period).min_by_key(|h| h.period);
        match oldest {
            Some(slot) => {
                *slot = message;
                Ok(())
            }
            None => Err(message),
        }
    }

    /// Forgets every neighbour last heard more than [`MEMORY_PERIODS`]
    /// periods before `period`.
    pub fn forget(&mut self, period: u32) {
        self.heard.retain(|h| period.saturating_sub(h.period) <= MEMORY_PERIODS);
    }

    /// The neighbours remembered but not heard in `period`, each with its
    /// last state, what it sent with it and its age in periods (1 to
    /// [`MEMORY_PERIODS`]; older ones not yet forgotten are left out).
    pub fn unheard(&self, period: u32) -> impl Iterator<Item = Unheard<'_, D>> + Clone + '_ {
        self.heard.iter().filter_map(move |h| {
            let age = period.checked_sub(h.period)?;
            (1..=MEMORY_PERIODS).contains(&age).then_some(Unheard {
                state: &h.state,
                sent: h.sent.as_ref(),
                age,
            })
        })
    }

    /// How many neighbours it remembers.
    pub fn len(&self) -> usize {
        self.heard.len()
    }

    /// Whether it remembers none.
    pub fn is_empty(&self) -> bool {
        self.heard.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vector;

    fn at(x: f32) -> AgentState<2> {
        AgentState { q: Vector::<2>::new(x, 0.0), p: Vector::<2>::zeros() }
    }

    #[test]
    fn a_lost_message_leaves_the_last_state_aged() {
        let mut m = NeighbourMemory::<2, 2>::new();
        // What a neighbour sent is kept with its state (rule S15).
        let sent = Vector::<2>::new(3.0, -4.0);
        m.hear(7, at(1.0), Some(sent), 10).unwrap();
        m.hear(9, at(2.0), Some(sent), 10).unwrap();
        assert_eq!(m.unheard(10).count(), 0);
        // Period 11: 9 heard again, 7 lost.
        m.hear(9, at(2.5), None, 11).unwrap();
        {
            let mut unheard = m.unheard(11);
            assert_eq!(unheard.next(), Some(Unheard { state: &at(1.0), sent: Some(&sent), age: 1 }));
            assert_eq!(unheard.next(), None);
        }
        // Full: a third neighbour takes the place of the one heard longest ago.
        m.hear(3, at(4.0), None, 12).unwrap();
        {
            // 9's last message sent nothing: nothing of the earlier one is kept.
            let mut unheard = m.unheard(12).map(|u| (u.state.q.x, u.sent, u.age));
            assert_eq!((unheard.next(), unheard.next()), (Some((2.5, None, 1)), None));
        }
        // Every place heard this period: the message is handed back.
        m.hear(9, at(3.0), None, 12).unwrap();
        let back = m.hear(5, at(5.0), None, 12).unwrap_err();
        assert_eq!((back.id, back.period), (5, 12));
        // Forgotten after MEMORY_PERIODS.
        m.forget(12 + MEMORY_PERIODS);
        assert_eq!(m.len(), 2);
        assert_eq!(m.unheard(12 + MEMORY_PERIODS).count(), 2);
        m.forget(13 + MEMORY_PERIODS);
        assert!(m.is_empty());
    }
}
