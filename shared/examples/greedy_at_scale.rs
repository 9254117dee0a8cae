//! The auction's rule at swarm scale, centrally (its twin, robot by robot): for each family
//! and size, the rounds, restarts and seconds of one local search (`all`) and of restarts,
//! and each one's min success over the reference's (the exact optimum, or its certified
//! bound: a lower bound on the ratio to the optimum). References are cached in a directory,
//! as they take far longer than the searches.
//!
//! Run: `cargo run --release -p rata-core --example greedy_at_scale -- \
//!        [FAMILIES=swarm,contested] [SIZES=100,250,500,1000,2000] [COUNT=4] [CACHE=/tmp/rata-refs]`
//! Prints one line per instance, then a summary per family and size.

use rata_proto::bidding::Stages;
use rata_proto::coalition::{Roster, Slot};
use rata_solvers::generate::{Family, instance};
use rata_solvers::{Cancel, Options, greedy, reference};
use std::time::Instant;

fn reference_value(cache: &std::path::Path, key: &str, sc: &rata_proto::model::Scenario) -> f64 {
    let file = cache.join(format!("{key}.txt"));
    if let Ok(text) = std::fs::read_to_string(&file) {
        return text.trim().parse().expect("a cached reference");
    }
    let options = Options {
        reference_seconds: 30.0,
        ..Options::default()
    };
    let r = reference::reference(sc, &options, &Cancel::never()).expect("a reference");
    let v = r.min_log_success();
    std::fs::create_dir_all(cache).unwrap();
    std::fs::write(&file, format!("{v:e}\n")).unwrap();
    v
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |k: usize, d: &str| args.get(k).cloned().unwrap_or_else(|| d.to_string());
    let families = arg(0, "swarm,contested");
    let sizes = arg(1, "100,250,500,1000,2000");
    let count: usize = arg(2, "4").parse().unwrap();
    let cache = std::path::PathBuf::from(arg(3, "/tmp/rata-refs"));
    for family in families.split(',') {
        let fam: Family = family.parse().expect("a family");
        for size in sizes.split(',') {
            let n: u32 = size.parse().unwrap();
            let mut lines = Vec::new();
            for k in 0..count {
                let sc = instance(fam, 1, k, n);
                let key = format!("{family}-{n}-{k}");
                let r = reference_value(&cache, &key, &sc);
                let roster = Roster::prior(&sc);
                let mut cells = Vec::new();
                for stages in [Stages::ALL, Stages::RESTARTS, Stages::GROWTH] {
                    let t = Instant::now();
                    let start = vec![Slot::Out; roster.num_robots()];
                    let a = greedy::run_rounds(&roster, start, stages, &Cancel::never()).unwrap();
                    let secs = t.elapsed().as_secs_f64();
                    let x = greedy::to_assignment(&roster, &a.slots);
                    let v = rata_proto::objective::min_log(
                        &rata_proto::success::assignment_log_success(&sc, &x),
                    );
                    let ratio = (v - r).exp().min(1.0);
                    cells.push((a.rounds, a.restarts, secs, ratio));
                }
                println!(
                    "{key:>18} model {:?}  all: {} rounds {:.3} s {:.5}   restarts: {} rounds {} restarts {:.3} s {:.5}   growth: {} rounds {:.5}",
                    sc.variance_model,
                    cells[0].0,
                    cells[0].2,
                    cells[0].3,
                    cells[1].0,
                    cells[1].1,
                    cells[1].2,
                    cells[1].3,
                    cells[2].0,
                    cells[2].3
                );
                lines.push(cells);
            }
            let min = |i: usize| lines.iter().map(|c| c[i].3).fold(1.0, f64::min);
            let rounds = |i: usize| lines.iter().map(|c| c[i].0).max().unwrap();
            let good = |i: usize| lines.iter().filter(|c| c[i].3 >= 0.99).count();
            println!(
                "SUMMARY {family} {n}: all max rounds {} min ratio {:.5} >=0.99 {}/{}; restarts max rounds {} min ratio {:.5} >=0.99 {}/{}",
                rounds(0),
                min(0),
                good(0),
                lines.len(),
                rounds(1),
                min(1),
                good(1),
                lines.len()
            );
        }
    }
}
