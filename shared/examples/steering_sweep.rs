//! What steering the restarts by the certificate saves, centrally (the auction's twin: the
//! same rounds as the auction): per instance of a suite file, or of a generated family at a
//! size, the rounds of one search, of restarts unsteered and steered, and their min success.
//!
//! cargo run --release -p rata-core --example steering_sweep -- scenarios/iros2021-numerical.json
//! cargo run --release -p rata-core --example steering_sweep -- wide:1000:10
use rata_proto::coalition::{Roster, Slot};
use rata_proto::lanes::LANES;
use rata_proto::model::Scenario;
use rata_proto::objective::min_log;
use rata_proto::success::assignment_log_success;
use rata_solvers::generate::{Family, instance};
use rata_solvers::{Cancel, certificate, greedy};

fn row(sc: &Scenario) {
    let roster = Roster::prior(sc);
    let start = vec![Slot::Out; roster.num_robots()];
    let never = Cancel::never();
    let c = certificate::certificate(sc, &never).expect("never cancelled");
    let steering = c.steering(&start);
    let run = |stages, steer: Option<&_>| {
        let a = greedy::run_in_lanes(&roster, start.clone(), stages, LANES, steer, &never).unwrap();
        let x = greedy::to_assignment(&roster, &a.slots);
        (a.rounds, min_log(&assignment_log_success(sc, &x)))
    };
    let one = run(greedy::Stages::ALL, None);
    let free = run(greedy::Stages::RESTARTS, None);
    let steered = run(greedy::Stages::RESTARTS, Some(&steering));
    println!(
        "{},{},{:.6},{},{},{},{:.6},{:.6},{:.6},{}",
        sc.name,
        sc.num_robots(),
        c.ceiling,
        c.certifies(c.first_search),
        one.0,
        free.0,
        one.1,
        free.1,
        steered.1,
        steered.0
    );
}

fn main() {
    println!(
        "instance,robots,ceiling,first_certified,rounds_one,rounds_unsteered,one,unsteered,steered,rounds_steered"
    );
    for arg in std::env::args().skip(1) {
        match arg.split(':').collect::<Vec<_>>()[..] {
            [family, robots, count] => {
                let family: Family = family.parse().expect("a family");
                let robots = robots.parse().expect("robots");
                for i in 0..count.parse().expect("a count") {
                    row(&instance(family, 1, i, robots));
                }
            }
            _ => {
                let suite = rata_solvers::scenario::load_suite(std::path::Path::new(&arg));
                suite
                    .expect("a suite")
                    .iter()
                    .for_each(|i| row(&i.scenario));
            }
        }
    }
}
