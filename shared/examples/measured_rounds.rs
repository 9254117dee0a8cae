//! The auction's twin with measured knowledge (every robot its own belief), round by round:
//! for each exchange round, the robots asked, those with an improving bid, the bids and the
//! awards, then the rounds, the robots asked over the exchange and the sorted task values.
//! Robots sample their traits and beliefs as `rata run --knowledge measured --seed SEED`.
//!
//! Run: `cargo run --release -p rata-core --example measured_rounds -- SCENARIO [SEED=0]
//!        [OBS_NOISE=1]`

use rata_core::bidding::{Phase, Stages};
use rata_core::coalition::{Board, Roster, Slot};
use rata_core::knowledge::{Knowledge, robot_seed, sample_robot};
use rata_core::lanes::{LANES, Lanes};
use std::collections::BTreeSet;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args.first().expect("a scenario file");
    let sc = rata_core::scenario::load(std::path::Path::new(path))
        .expect("a scenario")
        .scenario;
    let seed: u64 = args.get(1).map_or(0, |s| s.parse().expect("a seed"));
    let obs_noise: f64 = args.get(2).map_or(1.0, |s| s.parse().expect("a noise"));
    let knowledge = Knowledge::Measured { obs_noise };
    let species = rata_core::swarm::species_of(&sc);
    let beliefs = species.iter().enumerate().map(|(i, &s)| {
        let seed = robot_seed(seed, i as u32);
        sample_robot(&sc.species[s as usize], s, knowledge, seed).0
    });
    let roster = Roster::new(&sc, beliefs.collect());
    let out = vec![Slot::Out; roster.num_robots()];
    let mut lanes = Lanes::new(&roster, out, Stages::RESTARTS, LANES);
    let (mut rounds, mut exchange, mut asked) = (0, 0, 0);
    let started = std::time::Instant::now();
    loop {
        let planned = lanes.plan(&roster);
        if planned.is_empty() {
            break;
        }
        rounds += 1;
        let bids = lanes.bids_of(&roster, &planned);
        let made = lanes.close(&roster, &planned, &bids);
        if planned[0].phase == Phase::Growth {
            continue;
        }
        exchange += 1;
        asked += planned.iter().map(|l| l.bidders.len()).sum::<usize>();
        let bidding: BTreeSet<u32> = bids.iter().flatten().map(|b| b.robot).collect();
        let offered: usize = bids.iter().map(Vec::len).sum();
        let awards: usize = made.iter().sum();
        let first = planned[0].bidders.len();
        let of = planned[0].representatives;
        println!(
            "round {rounds}: {} lanes, {first} of {of} asked in the first, {} with a bid, \
             {offered} bids, {awards} awards",
            planned.len(),
            bidding.len()
        );
    }
    let board = Board::compute(&roster, lanes.allocation());
    let mut values = board.task_log_success.clone();
    values.sort_by(f64::total_cmp);
    println!(
        "{rounds} rounds ({exchange} of exchange, {asked} robots asked in them), {} restarts, \
         {:.2} s; task ln P ascending {values:?}",
        lanes.restarts(),
        started.elapsed().as_secs_f64()
    );
}
