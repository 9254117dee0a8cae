//! A mission's events, as the auctioneer takes them: once every robot has confirmed an
//! allocation the swarm holds, and each event (robots lost, robots asked to leave, the
//! tasks revised) damages the allocation, which a warm search repairs from the board as
//! it stands; every robot then confirms the repair, and the swarm holds again.

use super::{
    Announcement, Auctioneer, Belief, Bidders, Dropped, Lanes, Roster, Scenario, Slot, State, Wake,
};
use crate::coalition::Board;
use crate::objective::{Leximin, min_log};
use crate::restarts::{Certificate, Steering};
use std::time::Instant;

/// A mission repair's stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum RepairStage {
    /// One search from the damaged allocation.
    Warm,
    /// Restarts after it, steered by the situation's certificate.
    Restarts,
}

impl Auctioneer {
    /// Every robot has confirmed the allocation out now, and the mission waits for its next
    /// event (only with `AuctioneerConfig::mission`): nothing of the last repair is left,
    /// not even its certificate's word.
    pub fn settled(&self) -> bool {
        self.holding() && !self.certificate_due
    }

    /// Every robot has confirmed the allocation out now (a repair's warm one, perhaps, with
    /// its certificate still due).
    pub fn holding(&self) -> bool {
        matches!(self.state, State::Holding)
    }

    /// Every robot's slot in the allocation as it stands.
    pub fn slots(&self) -> &[Slot] {
        &self.slots
    }

    /// The tasks and beliefs in force, once the start is out.
    pub fn roster(&self) -> Option<&Roster> {
        self.roster.as_ref()
    }

    /// Robots dropped so far, and why, in the order they were.
    pub fn dropped(&self) -> &[super::Dropped] {
        &self.dropped
    }

    /// Messages sent and received so far.
    pub fn messages(&self) -> (u64, u64) {
        (self.messages_sent, self.messages_received)
    }

    /// Rounds so far, finals included.
    pub fn rounds(&self) -> u32 {
        self.rounds
    }

    /// A repair's warm search is followed by restarts where the new situation's
    /// certificate (`steer_repair`) says they can gain: with steered restarts.
    pub fn steers_repairs(&self) -> bool {
        self.config.steered && self.config.stages.restarts
    }

    /// The swarm holds a repair's warm allocation, and waits for the situation's
    /// certificate to say whether restarts follow.
    pub fn awaits_repair_certificate(&self) -> bool {
        self.holding() && self.certificate_due
    }

    /// The certificate of the situation the last event made (None: none could be had),
    /// given once the swarm holds the repair's warm allocation (`awaits_repair_certificate`):
    /// the repair never waits for it before every robot has confirmed that allocation.
    /// Where it certifies it, or none came, the repair is over; otherwise restarts run
    /// from it, and every robot confirms their allocation in turn.
    pub fn steer_repair(&mut self, now: Instant, certificate: Option<Certificate>) {
        if !self.awaits_repair_certificate() {
            return;
        }
        self.certificate_due = false;
        let roster = self.roster.as_ref().expect("a repair after the start");
        let held = min_log(&Board::compute(roster, self.slots.clone()).task_log_success);
        if certificate.as_ref().is_some_and(|c| c.certifies(held)) {
            return;
        }
        // Restarts from the allocation the robots hold: every robot hears of them (they
        // confirm again at the end), and moves as little as it can from where it is.
        self.repairs = 0;
        self.final_lost_member = false;
        self.acks.iter_mut().for_each(|a| *a = None);
        self.repair_from = Some(self.slots.clone());
        self.improving_held = true;
        self.restart_repair(now, certificate);
    }

    /// An event is taken: restarts follow its repair's warm search if the stages have them
    /// (steered by its certificate, where repairs are).
    fn prepare_event_repair(&mut self) {
        self.repair_restarts = self.config.stages.restarts;
    }

    /// A mission repair's allocation, relabeled within classes to move the fewest robots
    /// from where the event left them (the same coalitions, so the same success).
    pub(super) fn settle_repair(&mut self) {
        let Some(roster) = &self.roster else {
            return;
        };
        if let Some(warm) = self.repair_warm.take() {
            let value_of = |slots: &[Slot]| Board::compute(roster, slots.to_vec()).task_log_success;
            let value = |slots: &[Slot]| Leximin::new(&value_of(slots));
            // Robots dropped since the warm search ended are gone in both.
            let gone = |s: &Slot, now: &Slot| if *now == Slot::Gone { Slot::Gone } else { *s };
            let warm: Vec<Slot> = warm
                .iter()
                .zip(&self.slots)
                .map(|(s, n)| gone(s, n))
                .collect();
            // Restarts after the swarm held an allocation cost every robot that moves a
            // second trip: they replace it only where they raise the min success.
            let keep = if std::mem::take(&mut self.improving_held) {
                min_log(&value_of(&warm)) >= min_log(&value_of(&self.slots))
            } else {
                value(&warm) > value(&self.slots)
            };
            if keep {
                self.slots = warm;
            }
        }
        if let Some(from) = self.repair_from.take() {
            self.slots = crate::stability::fewest_moves(roster, &from, &self.slots);
        }
    }

    /// A search has ended with `slots`: true if it was a repair's warm search and the
    /// repair goes on at once (unsteered restarts). A steered repair's warm allocation is
    /// confirmed first; its certificate then decides (`steer_repair`).
    pub(super) fn after_warm_search(&mut self, now: Instant) -> bool {
        if self.repair_stage != Some(RepairStage::Warm) {
            return false;
        }
        if !self.repair_restarts {
            return false; // The warm search alone (a robot lost between events).
        }
        if self.steers_repairs() {
            // The robots confirm the warm allocation first, and the swarm holds it while
            // the certificate decides; it comes when it comes, so only then is looked at.
            self.certificate_due = true;
            return false;
        }
        // Robots of their own beliefs: no certificate, the budgets and the kick limit stop
        // the restarts.
        self.restart_repair(now, None);
        true
    }

    /// Restarts from the allocation as it stands, steered by `certificate` where there is
    /// one.
    fn restart_repair(&mut self, now: Instant, certificate: Option<Certificate>) {
        self.repair_stage = Some(RepairStage::Restarts);
        let roster = self.roster.as_ref().expect("a repair after the start");
        // Kicks of the warm search's allocation, the best so far: a repair never starts a
        // search from scratch, and ends once certified or at the restarts' stops. The
        // allocation it ends with keeps the robots where they can stay (`settle_repair`).
        let (stages, width) = (self.config.stages, self.config.lanes);
        let mut lanes = Lanes::after(roster, self.slots.clone(), stages, width);
        if let Some(certificate) = certificate {
            lanes.steer(&Steering {
                certificate,
                one_search: false,
            });
        }
        self.repair_warm = Some(self.slots.clone());
        self.lanes = Some(lanes);
        self.start_round(now);
    }

    /// Robots known gone (killed: their processes will never answer), all at once: they
    /// leave the allocation, and one repair follows. False (nothing done) unless settled.
    pub fn lose(&mut self, now: Instant, robots: &[u32], reason: &str) -> bool {
        if !self.settled() {
            return false;
        }
        let n = self.num_robots();
        for &r in robots.iter().filter(|&&r| (r as usize) < n) {
            self.drop_robot(r as usize, reason.to_string());
        }
        self.prepare_event_repair();
        self.mission_repair(now);
        true
    }

    /// Asks robots to leave: each says goodbye, and once all have (or the bid timeout has
    /// passed) the allocation is repaired without them. False unless settled.
    pub fn release(&mut self, now: Instant, robots: &[u32]) -> bool {
        if !self.settled() {
            return false;
        }
        let mut waiting: Vec<u32> = robots
            .iter()
            .copied()
            .filter(|&r| (r as usize) < self.num_robots() && self.slots[r as usize] != Slot::Gone)
            .collect();
        waiting.sort_unstable();
        waiting.dedup();
        self.prepare_event_repair();
        if waiting.is_empty() {
            self.mission_repair(now);
            return true;
        }
        let robots = Bidders::new(&waiting, self.num_robots());
        self.outbox
            .push_back((Announcement::Leave { robots }, Wake::All));
        self.state = State::Releasing {
            waiting,
            deadline: now + self.config.bid_timeout,
        };
        true
    }

    /// The mission's tasks change to `scenario`'s (the same species and traits): robots at
    /// task `m` go to `task_map[m]` (None: the task is gone, and they are out). The revised
    /// roster goes out, every robot confirms it, and a repair follows. False unless settled.
    pub fn revise(&mut self, now: Instant, scenario: Scenario, task_map: &[Option<usize>]) -> bool {
        if !self.settled() {
            return false;
        }
        assert_eq!(scenario.num_traits(), self.scenario.num_traits(), "traits");
        assert_eq!(
            scenario.num_species(),
            self.scenario.num_species(),
            "species"
        );
        self.prepare_event_repair();
        let old = self.roster.as_ref().expect("settled after the start");
        let beliefs = (0..self.num_robots()).map(|i| old.belief(i).clone());
        let roster = Roster::new(&scenario, beliefs.collect());
        self.slots
            .iter_mut()
            .for_each(|s| *s = s.remapped(task_map));
        self.scenario = scenario;
        self.send_revision(now, roster);
        true
    }

    /// The roster now goes out, and every robot confirms it before the repair.
    fn send_revision(&mut self, now: Instant, roster: Roster) {
        let stages = self.config.stages;
        self.lanes = Some(Lanes::new(&roster, self.slots.clone(), stages, 1));
        self.roster = Some(roster.clone());
        self.ready.iter_mut().for_each(|r| *r = false);
        self.outbox
            .push_back((Announcement::Revise { roster }, Wake::All));
        // Every robot decodes the new roster: as long as a start may take.
        self.state = State::Revising {
            deadline: now + self.config.register_timeout,
        };
    }

    /// Robots `from..` join later (`admit`): they take no part until then (Gone on every
    /// board, never waited for). Call before the start.
    pub fn reserve(&mut self, from: usize) {
        self.reserved = self.num_robots().saturating_sub(from);
        for slot in self.slots.iter_mut().skip(from) {
            *slot = Slot::Gone;
        }
    }

    /// Robots (reserved ones) join: their registrations are taken until the register
    /// timeout; then the roster with them goes out, every robot confirms it, and a repair
    /// follows. The driver starts their processes. False unless settled.
    pub fn admit(&mut self, now: Instant, robots: &[u32]) -> bool {
        let waiting = match self.admission(now, robots, true) {
            Ok(waiting) => waiting,
            Err(taken) => return taken,
        };
        // Asked for now: one that never registers leaves the swarm short of what was asked.
        self.reserved = self.reserved.saturating_sub(waiting.len());
        self.wait_for_registrations(now, waiting);
        true
    }

    /// Robots observe their own traits once more (noise of standard deviation `noise`):
    /// each registers again with its updated belief, until the register timeout; then the
    /// roster with those beliefs goes out, every robot confirms it, and a repair follows.
    /// False unless settled.
    pub fn observe(&mut self, now: Instant, robots: &[u32], noise: f64) -> bool {
        let waiting = match self.admission(now, robots, false) {
            Ok(waiting) => waiting,
            Err(taken) => return taken,
        };
        self.observations += 1;
        let observe = Announcement::Observe {
            robots: Bidders::new(&waiting, self.num_robots()),
            noise,
            index: self.observations,
        };
        self.outbox
            .push_back((observe, Wake::Only(waiting.clone())));
        self.wait_for_registrations(now, waiting);
        true
    }

    /// The event's robots to wait for (those `gone` or not, as it asks). Err(false): not
    /// settled, nothing done; Err(true): none to wait for, the repair started at once.
    fn admission(&mut self, now: Instant, robots: &[u32], gone: bool) -> Result<Vec<u32>, bool> {
        if !self.settled() {
            return Err(false);
        }
        self.prepare_event_repair();
        let n = self.num_robots();
        let waiting: Vec<u32> = robots
            .iter()
            .copied()
            .filter(|&r| (r as usize) < n && (self.slots[r as usize] == Slot::Gone) == gone)
            .collect();
        if waiting.is_empty() {
            self.mission_repair(now);
            return Err(true);
        }
        Ok(waiting)
    }

    fn wait_for_registrations(&mut self, now: Instant, waiting: Vec<u32>) {
        self.state = State::Admitting {
            waiting,
            joined: Vec::new(),
            deadline: now + self.config.register_timeout,
        };
    }

    /// Robots that join or observe are being waited for (their beliefs not yet in).
    pub fn admitting(&self) -> bool {
        matches!(self.state, State::Admitting { .. })
    }

    /// A robot being admitted that has not registered yet.
    pub(super) fn is_joining(&self, robot: usize) -> bool {
        let robot = robot as u32;
        matches!(&self.state, State::Admitting { waiting, .. } if waiting.contains(&robot))
    }

    /// A joining robot's registration: taken if its belief fits; the roster goes out once
    /// every joining robot has registered.
    pub(super) fn register_joining(&mut self, now: Instant, robot: usize, belief: Belief) {
        if !self.belief_fits(robot, &belief) {
            return self.rejected.invalid += 1;
        }
        self.beliefs[robot] = Some(belief);
        let State::Admitting {
            waiting, joined, ..
        } = &mut self.state
        else {
            unreachable!("joining while admitting")
        };
        waiting.retain(|&w| w as usize != robot);
        joined.push(robot as u32);
        if waiting.is_empty() {
            self.finish_admission(now);
        }
    }

    /// A joining (or observing) robot's process ended before it registered.
    pub(super) fn joining_lost(&mut self, now: Instant, robot: u32, reason: &str) {
        let State::Admitting { waiting, .. } = &mut self.state else {
            return;
        };
        waiting.retain(|&w| w != robot);
        let done = waiting.is_empty();
        self.not_admitted(robot, reason.to_string());
        if done {
            self.finish_admission(now);
        }
    }

    /// A robot being admitted will not be: one joining never took part, one observing
    /// (in the swarm) is dropped from it.
    pub(super) fn not_admitted(&mut self, robot: u32, reason: String) {
        if self.slots[robot as usize] != Slot::Gone {
            return self.drop_robot(robot as usize, reason);
        }
        self.dropped.push(Dropped {
            robot,
            reason,
            had_joined: false,
        });
    }

    /// The robots that registered take part (out of every coalition, for the repair to
    /// place): the roster with their beliefs goes out. With none, the repair follows at once.
    pub(super) fn finish_admission(&mut self, now: Instant) {
        let State::Admitting { joined, .. } = std::mem::replace(&mut self.state, State::Holding)
        else {
            return;
        };
        if joined.is_empty() {
            return self.mission_repair(now);
        }
        let old = self.roster.as_ref().expect("admitted after the start");
        let belief = |i: usize| match &self.beliefs[i] {
            Some(b) if joined.contains(&(i as u32)) => b.clone(),
            _ => old.belief(i).clone(),
        };
        let beliefs = (0..self.num_robots()).map(belief).collect();
        let roster = Roster::new(&self.scenario, beliefs);
        // Robots that join come in out of every coalition; robots that observed stay put.
        for &r in &joined {
            if self.slots[r as usize] == Slot::Gone {
                self.slots[r as usize] = Slot::Out;
                self.joined += 1;
            }
        }
        self.send_revision(now, roster);
    }

    /// The mission is over: robots are dismissed. False (nothing done) unless settled.
    pub fn end_mission(&mut self, now: Instant) -> bool {
        if !self.settled() {
            return false;
        }
        self.dismiss(now);
        true
    }

    /// A warm search from the allocation as it stands (one search, never cut by the
    /// budget: the repair moves what the damage asks for, not the whole swarm), ending in
    /// an allocation every robot confirms.
    pub(super) fn mission_repair(&mut self, now: Instant) {
        self.repairs = 0;
        self.final_lost_member = false;
        self.acks.iter_mut().for_each(|a| *a = None);
        self.repair_stage = Some(RepairStage::Warm);
        self.repair_from = Some(self.slots.clone());
        let roster = self.roster.as_ref().expect("a repair after the start");
        let mut lanes = Lanes::new(roster, self.slots.clone(), self.config.stages, 1);
        lanes.repair(roster, &self.slots);
        self.lanes = Some(lanes);
        self.start_round(now);
    }
}
