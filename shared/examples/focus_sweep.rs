//! Focused exchange rounds against rounds that ask everyone, centrally (the auction's twin,
//! robot by robot, with restarts in 8 lanes), for robots of their own beliefs: per scenario,
//! seed and focus, the robots, the rounds, the exchange rounds, the robots asked in them, the restarts
//! and the min ln P_m reached. Robots sample their traits and beliefs as `rata run
//! --knowledge measured --obs-noise 1 --seed SEED`.
//!
//! Run: `cargo run --release -p rata-core --example focus_sweep -- SCENARIOS SEEDS [FOCI]`
//! with SCENARIOS comma-separated files, SEEDS how many (0, 1, ...), and FOCI
//! comma-separated `auction`, `off` or MIN:BIDS:SLICES (default `off,auction`). One CSV row
//! per run on stdout.

use rata_proto::bidding::{Phase, Stages};
use rata_proto::coalition::{Board, Roster, Slot};
use rata_proto::focus::Focus;
use rata_proto::knowledge::Knowledge;
use rata_proto::lanes::{LANES, Lanes};

fn focus_of(name: &str) -> Focus {
    match name {
        "auction" => Focus::AUCTION,
        "off" => Focus::OFF,
        _ => {
            let v: Vec<usize> = name
                .split(':')
                .map(|x| x.parse().expect("a number"))
                .collect();
            let [min, bids, slices] = v[..] else {
                panic!("a focus is auction, off or MIN:BIDS:SLICES, got {name}")
            };
            Focus { min, bids, slices }
        }
    }
}

fn measured_roster(sc: &rata_proto::model::Scenario, seed: u64) -> Roster {
    let knowledge = Knowledge::Measured { obs_noise: 1.0 };
    let robots = rata_core::study::runner::robots(sc, knowledge, seed);
    Roster::new(sc, robots.into_iter().map(|(belief, _)| belief).collect())
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scenarios = args.first().expect("SCENARIOS");
    let seeds: u64 = args.get(1).expect("SEEDS").parse().expect("a count");
    let foci = args.get(2).map_or("off,auction", String::as_str);
    println!(
        "scenario,robots,seed,focus,rounds,exchange_rounds,asked,restarts,min_log_success,seconds"
    );
    for path in scenarios.split(',') {
        let sc = rata_solvers::scenario::load(std::path::Path::new(path))
            .expect("a scenario")
            .scenario;
        for seed in 0..seeds {
            let roster = measured_roster(&sc, seed);
            for name in foci.split(',') {
                let out = vec![Slot::Out; roster.num_robots()];
                let lanes = Lanes::new(&roster, out, Stages::RESTARTS, LANES);
                let mut lanes = lanes.with_focus(focus_of(name));
                let (mut rounds, mut exchange, mut asked) = (0, 0, 0);
                let started = std::time::Instant::now();
                loop {
                    let planned = lanes.plan(&roster);
                    if planned.is_empty() {
                        break;
                    }
                    rounds += 1;
                    let bids = lanes.bids_of(&roster, &planned);
                    lanes.close(&roster, &planned, &bids);
                    let of_exchange = planned.iter().filter(|l| l.phase != Phase::Growth);
                    let asked_here: usize = of_exchange.map(|l| l.bidders.len()).sum();
                    exchange += usize::from(asked_here > 0);
                    asked += asked_here;
                }
                let seconds = started.elapsed().as_secs_f64();
                let board = Board::compute(&roster, lanes.allocation());
                let min = board.task_log_success.iter().copied().fold(0.0, f64::min);
                println!(
                    "{},{},{seed},{name},{rounds},{exchange},{asked},{},{min:e},{seconds:.3}",
                    sc.name,
                    roster.num_robots(),
                    lanes.restarts()
                );
            }
        }
    }
}
