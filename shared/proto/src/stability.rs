//! Stability: robots of one class (one belief) are interchangeable, so an allocation is
//! its counts of each class at each task; among the allocations of the same counts, the
//! one a repair adopts moves the fewest robots from where they stand. Moving a robot costs
//! a trip; relabeling costs nothing.

use crate::coalition::{Roster, Slot};
use std::collections::HashMap;

/// `to`'s counts of each class at each slot, with as many robots as can be left where
/// `from` has them: per class, every robot whose slot in `from` still has room in `to`
/// stays; the others fill the rest in id order. Robots gone in `to` are gone. The result
/// has `to`'s coalitions, so its success.
pub fn fewest_moves(roster: &Roster, from: &[Slot], to: &[Slot]) -> Vec<Slot> {
    assert_eq!(from.len(), to.len(), "one slot per robot");
    // Room left per (class, slot), from `to`'s counts of the robots taking part.
    let mut room: HashMap<(u32, Slot), usize> = HashMap::new();
    for (i, &slot) in to.iter().enumerate().filter(|(_, s)| **s != Slot::Gone) {
        *room.entry((roster.class_of[i], slot)).or_default() += 1;
    }
    let mut out = vec![Slot::Gone; to.len()];
    // The robots gone in `to` are placed already.
    let mut placed: Vec<bool> = to.iter().map(|s| *s == Slot::Gone).collect();
    for i in 0..from.len() {
        let slot = from[i];
        if placed[i] {
            continue;
        }
        let left = room.get_mut(&(roster.class_of[i], slot));
        if let Some(n) = left.filter(|n| **n > 0) {
            *n -= 1;
            out[i] = slot;
            placed[i] = true;
        }
    }
    // The rest, in id order, to the slots of their class still with room, in `to`'s order.
    let mut open: HashMap<u32, Vec<Slot>> = HashMap::new();
    for (i, &slot) in to
        .iter()
        .enumerate()
        .rev()
        .filter(|(_, s)| **s != Slot::Gone)
    {
        let class = roster.class_of[i];
        if let Some(n) = room.get_mut(&(class, slot)).filter(|n| **n > 0) {
            *n -= 1;
            open.entry(class).or_default().push(slot);
        }
    }
    for i in (0..to.len()).filter(|&i| !placed[i]) {
        let next = open.get_mut(&roster.class_of[i]).and_then(Vec::pop);
        out[i] = next.expect("as many slots of a class as robots");
    }
    out
}

/// Robots whose slot differs between `a` and `b`, gone ones aside.
pub fn moved(a: &[Slot], b: &[Slot]) -> usize {
    let live = |(x, y): &(&Slot, &Slot)| **x != Slot::Gone && **y != Slot::Gone;
    a.iter().zip(b).filter(live).filter(|(x, y)| x != y).count()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::emergency_response;

    #[test]
    fn the_fewest_moves_keep_the_counts_and_move_only_what_they_must() {
        let sc = emergency_response();
        let roster = Roster::prior(&sc);
        let n = roster.num_robots();
        // Robots 0..6 species 1, 6..15 species 2.
        let mut from = vec![Slot::Out; n];
        from[0] = Slot::Task(0);
        from[1] = Slot::Task(0);
        from[6] = Slot::Task(1);
        from[14] = Slot::Gone;
        // The same counts, other robots: two of species 1 at task 0, one of species 2 at 1.
        let mut to = vec![Slot::Out; n];
        to[4] = Slot::Task(0);
        to[5] = Slot::Task(0);
        to[9] = Slot::Task(1);
        to[14] = Slot::Gone;
        let kept = fewest_moves(&roster, &from, &to);
        assert_eq!(kept, from, "the same counts: nobody moves");
        assert_eq!(moved(&from, &to), 6);
        // One more of species 2 at task 1, one fewer of species 1 at task 0.
        to[5] = Slot::Out;
        to[10] = Slot::Task(1);
        let kept = fewest_moves(&roster, &from, &to);
        assert_eq!(moved(&from, &kept), 2, "robot 1 out, robot 13 in");
        assert_eq!(kept[0], Slot::Task(0));
        assert_eq!(kept[1], Slot::Out);
        assert_eq!(kept[6], Slot::Task(1));
        assert_eq!(kept[13], Slot::Task(1));
        assert_eq!(kept[14], Slot::Gone);
        // A robot gone since is gone, wherever it stood.
        to[0] = Slot::Gone;
        to[2] = Slot::Task(0);
        let kept = fewest_moves(&roster, &from, &to);
        assert_eq!(
            (kept[0], kept[1], kept[2]),
            (Slot::Gone, Slot::Task(0), Slot::Out)
        );
    }
}
