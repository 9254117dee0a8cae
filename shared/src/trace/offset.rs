//! A robot's clock against the auctioneer's, NTP-style, from the run's own round trips:
//! each bid is a round trip (the broadcast out, the robot woken; its bid out, the
//! auctioneer's receipt) whose two legs are timed on opposite clocks. With the robot's
//! offset `o`, `woken - broadcast = o + d1` and `received - sent = d2 - o`; so
//! `o = ((woken - broadcast) - (received - sent)) / 2`, off by at most half the round trip
//! `d1 + d2` (the robot's own work between the legs is not in it). The bid with the
//! shortest round trip gives the estimate, as NTP's minimum-delay filter does. The final
//! allocation and its acknowledgement are a round trip too: a robot that computes no bids
//! (not its class's delegate) has those.

use super::chrome::RobotTrack;
use super::record::{Kind, Record, sent};
use std::collections::HashMap;

/// Per round a robot bid in, or final allocation it acknowledged: when its wait returned,
/// and when it sent the answer (its clock).
pub fn bid_legs(records: &[Record]) -> HashMap<u32, (u64, u64)> {
    let mut woken: HashMap<u32, u64> = HashMap::new();
    let mut computed: Vec<(u32, u64)> = Vec::new();
    let mut legs = HashMap::new();
    for r in records {
        match r.kind {
            Kind::Compute => computed.push((r.round, r.start_ns)),
            Kind::Handle if r.c == sent::ACK => computed.push((r.round, r.start_ns)),
            // A drain is recorded when it ends: the computations since are inside it.
            Kind::Drain => {
                for (round, at) in computed.drain(..) {
                    if at >= r.start_ns {
                        woken.insert(round, r.start_ns);
                    }
                }
            }
            Kind::Send if r.c == sent::BID || r.c == sent::ACK => {
                if let Some(&w) = woken.get(&r.round) {
                    legs.insert(r.round, (w, r.start_ns));
                }
            }
            _ => {}
        }
    }
    legs
}

/// The robot's offset (its clock minus the auctioneer's) and its uncertainty, in ns; none
/// without a bid timed on both sides.
pub fn estimate(auctioneer: &[Record], robot: &RobotTrack) -> Option<(i64, u64)> {
    let mut broadcast = HashMap::new();
    let mut received = HashMap::new();
    for r in auctioneer {
        match r.kind {
            // A final allocation resent to late robots: its first sending counts.
            Kind::Broadcast if r.c == sent::ROUND || r.c == sent::FINAL => {
                broadcast.entry(r.round).or_insert(r.start_ns as i128);
            }
            Kind::BidReceived | Kind::AckReceived if r.a == robot.robot => {
                received.insert(r.round, r.start_ns as i128);
            }
            _ => {}
        }
    }
    bid_legs(&robot.records)
        .into_iter()
        .filter_map(|(round, (woken, sent))| {
            let out = woken as i128 - broadcast.get(&round)?;
            let back = received.get(&round)? - sent as i128;
            Some(((out - back) / 2, (out + back).max(0) / 2))
        })
        .min_by_key(|&(_, half_trip)| half_trip)
        .map(|(o, u)| (o as i64, u as u64))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(kind: Kind, start_ns: u64, end_ns: u64, round: u32, a: u32, c: u16) -> Record {
        Record {
            round,
            a,
            c,
            ..Record::new(kind, start_ns, end_ns)
        }
    }

    /// Robot `robot`'s track on another host.
    fn track(robot: u32, records: Vec<Record>) -> RobotTrack {
        RobotTrack {
            robot,
            species: "s".into(),
            pid: 9,
            records,
            lost: 0,
            same_clock: false,
        }
    }

    /// A robot whose clock runs 5 ms ahead of the auctioneer's; its legs take 30 and
    /// 50 ns in one round and 10 and 12 ns in the other.
    #[test]
    fn a_skewed_clock_is_found_within_half_the_shortest_round_trip() {
        let skew = 5_000_000u64;
        let robot = track(
            4,
            vec![
                rec(Kind::Decode, skew + 1_030, skew + 1_040, 1, 0, 0),
                rec(Kind::Compute, skew + 1_040, skew + 1_060, 1, 20, 0),
                rec(Kind::Drain, skew + 1_030, skew + 1_065, 1, 1, 0),
                rec(Kind::Send, skew + 1_070, skew + 1_075, 1, 0, sent::BID),
                rec(Kind::Compute, skew + 2_020, skew + 2_030, 2, 10, 0),
                rec(Kind::Drain, skew + 2_010, skew + 2_032, 2, 1, 0),
                rec(Kind::Send, skew + 2_040, skew + 2_041, 2, 0, sent::BID),
            ],
        );
        let auctioneer = vec![
            rec(Kind::Broadcast, 1_000, 1_002, 1, 1, sent::ROUND),
            rec(Kind::BidReceived, 1_120, 1_120, 1, 4, 0),
            rec(Kind::Broadcast, 2_000, 2_001, 2, 1, sent::ROUND),
            rec(Kind::BidReceived, 2_052, 2_052, 2, 4, 0),
        ];
        let (offset, uncertainty) = estimate(&auctioneer, &robot).unwrap();
        // Round 2: out 10 ns + skew, back 12 ns - skew: offset skew - 1 ns, trip 22 ns.
        assert_eq!(uncertainty, 11);
        assert_eq!(offset, skew as i64 - 1);
        assert!((offset - skew as i64).unsigned_abs() <= uncertainty);
    }

    /// A robot that computes no bids acknowledges the final allocation: that round trip
    /// (the first sending of the final, not its resend) gives its estimate.
    #[test]
    fn a_robot_that_only_acknowledges_is_estimated_from_the_final() {
        let skew = 3_000_000u64;
        let robot = track(
            7,
            vec![
                rec(Kind::Handle, skew + 5_030, skew + 5_040, 9, 0, sent::ACK),
                rec(Kind::Drain, skew + 5_020, skew + 5_045, 9, 1, 0),
                rec(Kind::Send, skew + 5_050, skew + 5_052, 9, 0, sent::ACK),
            ],
        );
        let auctioneer = vec![
            rec(Kind::Broadcast, 5_000, 5_003, 9, 15, sent::FINAL),
            rec(Kind::Broadcast, 6_000, 6_003, 9, 1, sent::FINAL),
            rec(Kind::AckReceived, 5_080, 5_080, 9, 7, 0),
        ];
        // Out 20 ns + skew, back 30 ns - skew: offset skew - 5 ns, trip 50 ns.
        assert_eq!(estimate(&auctioneer, &robot), Some((skew as i64 - 5, 25)));
    }
}
