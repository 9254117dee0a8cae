//! What a mission repair's restarts gain, centrally (the auction's twin: the same rounds as
//! the auction): a scenario's steered auction, a fraction of its robots lost at random per
//! seed, the warm search from the damaged allocation, then the restarts after it
//! (`Lanes::after`: the certificate's allocation first, then kicks of the best, steered by
//! the new situation's certificate). Per seed, a CSV row of ratios to the certificate's
//! ceiling: the certificate's first search (from scratch) and its allocation; the warm
//! search's rounds and ratio; the restarts' rounds, the best after 25, 50, 100 and 200 of
//! them and at their end; the twin from scratch on the robots left and its rounds; and the
//! end's and the twin's min ln P_m (where the ceiling proves nothing, ratios to it are 0).
//!
//! cargo run --release -p rata-core --example repair_sweep -- scenarios/swarm-1000x5x3.toml 0.1 20
use rand::SeedableRng;
use rand::seq::index::sample;
use rata_proto::coalition::{Board, Roster, Slot};
use rata_proto::lanes::{LANES, Lanes};
use rata_proto::objective::min_log;
use rata_solvers::{Cancel, certificate, greedy};

fn value(roster: &Roster, slots: &[Slot]) -> f64 {
    min_log(&Board::compute(roster, slots.to_vec()).task_log_success)
}

fn run(roster: &Roster, lanes: &mut Lanes, mut each: impl FnMut(u32, &[Slot])) -> u32 {
    let mut rounds = 0;
    loop {
        let planned = lanes.plan(roster);
        if planned.is_empty() {
            return rounds;
        }
        rounds += 1;
        let bids = lanes.bids_of(roster, &planned);
        lanes.close(roster, &planned, &bids);
        each(rounds, &lanes.allocation());
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let sc = rata_solvers::scenario::load(std::path::Path::new(&args[0]))
        .expect("a scenario")
        .scenario;
    let fraction: f64 = args[1].parse().expect("a fraction");
    let seeds: u64 = args[2].parse().expect("seeds");
    let roster = Roster::prior(&sc);
    let n = roster.num_robots();
    let never = Cancel::never();
    let stages = greedy::Stages::RESTARTS;
    let start = vec![Slot::Out; n];
    let first = greedy::twin(&sc, &roster, start, (stages, LANES), &never).unwrap();
    println!(
        "first_search,bound_alloc,seed,warm_rounds,warm,restart_rounds,at25,at50,at100,at200,end,scratch,scratch_rounds,end_ln,scratch_ln"
    );
    for seed in 0..seeds {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let mut damaged = first.slots.clone();
        for i in sample(&mut rng, n, (fraction * n as f64).round() as usize) {
            damaged[i] = Slot::Gone;
        }
        let (situation, _) = rata_core::mission::believed_situation(&sc, &roster, &damaged);
        let c = certificate::certificate(&situation, &never).expect("never cancelled");
        let ratio = |v: f64| (v - c.ceiling).exp();
        let mut lanes = Lanes::new(&roster, damaged.clone(), stages, LANES);
        lanes.repair(&roster, &damaged);
        let warm_rounds = run(&roster, &mut lanes, |_, _| {});
        let warm = lanes.allocation();
        let mut after = Lanes::after(&roster, warm.clone(), stages, LANES);
        after.steer(&c.steering(&warm));
        let mut at = [f64::NAN; 4];
        let marks = [25, 50, 100, 200];
        let rounds = run(&roster, &mut after, |r, best| {
            if let Some(k) = marks.iter().position(|&m| m == r) {
                at[k] = ratio(value(&roster, best));
            }
        });
        let end_ln = value(&roster, &after.allocation());
        let end = ratio(end_ln);
        // The twin from scratch: every robot left out, the lost ones gone.
        let out = damaged.iter().map(|s| match s {
            Slot::Gone => Slot::Gone,
            _ => Slot::Out,
        });
        let out: Vec<Slot> = out.collect();
        let scratch = greedy::twin(&situation, &roster, out, (stages, LANES), &never);
        let scratch = scratch.unwrap();
        let alloc = c.allocation.as_ref().map_or(f64::NAN, |x| {
            let x = rata_proto::model::Assignment::from_rows(x).unwrap();
            ratio(min_log(&rata_proto::success::assignment_log_success(
                &situation, &x,
            )))
        });
        print!("{:.4},{alloc:.4},", ratio(c.first_search));
        print!(
            "{seed},{warm_rounds},{:.4},{rounds},{:.4},{:.4},{:.4},{:.4},{end:.4},{:.4},{},",
            ratio(value(&roster, &warm)),
            at[0],
            at[1],
            at[2],
            at[3],
            ratio(value(&roster, &scratch.slots)),
            scratch.rounds
        );
        println!("{end_ln:.4},{:.4}", value(&roster, &scratch.slots));
    }
}
