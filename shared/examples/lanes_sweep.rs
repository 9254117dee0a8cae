//! Restarts in lanes, centrally: for each width, the auction's twin on the quality bench's
//! instances, with what a round would cost the swarm (robots woken, the most lanes one robot
//! bids in) and the ratio to the bench's references (read from its results.csv).
//!
//! Run: `cargo run --release -p rata-core --example lanes_sweep -- \
//!        RESULTS.csv [FAMILIES=swarm,contested] [SIZES=250,500,1000,2000] [WIDTHS=1,2,4] [COUNT=20]`
//! Prints a line per family, size and width: rounds, robots woken and the most bids one
//! robot computes per round (means), restarts, ratios (least, and how many reach 0.99),
//! seconds.

use rata_proto::bidding::Stages;
use rata_proto::coalition::{Roster, Slot};
use rata_proto::lanes::{Lanes, delegates};
use rata_solvers::generate::{Family, instance};
use std::collections::HashMap;
use std::time::Instant;

/// Reference min ln P by (family, robots, instance), from a quality bench's results.csv.
fn references(path: &str) -> HashMap<(String, u32, usize), f64> {
    let text = std::fs::read_to_string(path).expect("results.csv");
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).expect(name);
    let (f, n, k, r) = (
        col("family"),
        col("robots"),
        col("instance"),
        col("reference_min_log_success"),
    );
    lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .map(|c| {
            let key = (
                c[f].to_string(),
                c[n].parse().unwrap(),
                c[k].parse().unwrap(),
            );
            (key, c[r].parse().unwrap())
        })
        .collect()
}

/// One run of the twin in `width` lanes: its allocation, rounds, robots woken (a delegate
/// per class asked), the most bids one robot computes (summed over rounds), restarts.
fn run(roster: &Roster, width: usize) -> (Vec<Slot>, u64, u64, u64, u32) {
    let start = vec![Slot::Out; roster.num_robots()];
    let mut lanes = Lanes::new(roster, start, Stages::RESTARTS, width);
    let (mut rounds, mut woken, mut busiest) = (0, 0, 0);
    loop {
        let planned = lanes.plan(roster);
        if planned.is_empty() {
            break;
        }
        rounds += 1;
        let delegate = delegates(roster, &lanes.board(0).slots);
        let mut per_robot: HashMap<u32, u64> = HashMap::new();
        for &i in planned.iter().flat_map(|l| &l.bidders) {
            let d = delegate[roster.class_of[i as usize] as usize];
            *per_robot.entry(d).or_default() += 1;
        }
        woken += per_robot.len() as u64;
        busiest += per_robot.values().max().copied().unwrap_or(0);
        let bids = lanes.bids_of(roster, &planned);
        lanes.close(roster, &planned, &bids);
    }
    (lanes.allocation(), rounds, woken, busiest, lanes.restarts())
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |k: usize, d: &str| args.get(k).cloned().unwrap_or_else(|| d.to_string());
    let refs = references(&arg(0, "docs/bench/2026-12-22-quality/results.csv"));
    let list =
        |k: usize, d: &str| -> Vec<String> { arg(k, d).split(',').map(str::to_string).collect() };
    let count: usize = arg(4, "20").parse().unwrap();
    for family in list(1, "swarm,contested") {
        let fam: Family = family.parse().expect("a family");
        for size in list(2, "250,500,1000,2000") {
            let n: u32 = size.parse().unwrap();
            for width in list(3, "1,2,4") {
                let width: usize = width.parse().unwrap();
                let t = Instant::now();
                let (mut rounds, mut woken, mut busiest, mut restarts) = (0, 0, 0, 0);
                let (mut least, mut at_099, mut most) = (1.0f64, 0, 0);
                for k in 0..count {
                    let sc = instance(fam, 1, k, n);
                    let roster = Roster::prior(&sc);
                    let (slots, r, w, b, s) = run(&roster, width);
                    let x = rata_proto::coalition::to_assignment(&roster, &slots);
                    let ls = rata_proto::success::assignment_log_success(&sc, &x);
                    let v = rata_proto::objective::min_log(&ls);
                    let reference = refs[&(family.clone(), n, k)];
                    let ratio = (v - reference).exp().min(1.0);
                    least = least.min(ratio);
                    most = most.max(r);
                    at_099 += usize::from(ratio >= 0.99);
                    (rounds, woken, busiest, restarts) =
                        (rounds + r, woken + w, busiest + b, restarts + s as u64);
                }
                let per = |x: u64| x as f64 / rounds as f64;
                println!(
                    "{family} {n} lanes {width}: rounds {:.0} (most {most}) woken {:.1} \
                     busiest {:.2} restarts {:.0} least {least:.4} at 0.99 {at_099}/{count} \
                     ({:.1} s)",
                    rounds as f64 / count as f64,
                    per(woken),
                    per(busiest),
                    restarts as f64 / count as f64,
                    t.elapsed().as_secs_f64()
                );
            }
        }
    }
}
