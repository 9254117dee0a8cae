//! `cargo bench -p rata-core`: log Phi per call, `exact` per paper instance, the 100-instance
//! suite per method, and one in-process (channels) swarm auction.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rata_core::normal::log_phi;
use rata_core::scenario::{self, Instance};
use rata_core::solvers::{self, Method, Options};
use rata_core::swarm::{self, SwarmConfig, TransportKind};
use std::hint::black_box;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

fn paper() -> Vec<Instance> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/iros2021-numerical.json");
    scenario::load_suite(&path).expect("paper data")
}

fn bench_log_phi(c: &mut Criterion) {
    let mut g = c.benchmark_group("log_phi");
    for z in [-1000.0, -30.0, -3.0, 0.5, 6.0] {
        g.bench_with_input(BenchmarkId::from_parameter(z), &z, |b, &z| {
            b.iter(|| log_phi(black_box(z)))
        });
    }
    g.finish();
}

fn bench_exact(c: &mut Criterion) {
    let mut instances = paper();
    // The smallest, the median and the largest instance by number of robot-count vectors.
    instances.sort_by_key(|i| {
        i.scenario
            .species
            .iter()
            .map(|s| s.count as u64 + 1)
            .product::<u64>()
    });
    let mut g = c.benchmark_group("exact");
    for k in [0, instances.len() / 2, instances.len() - 1] {
        let inst = &instances[k];
        let counts: Vec<u32> = inst.scenario.counts();
        let id = format!("{}-counts-{:?}", inst.scenario.name, counts);
        g.bench_function(id, |b| {
            b.iter(|| {
                solvers::solve(
                    black_box(&inst.scenario),
                    Method::Exact,
                    &Options::default(),
                )
                .unwrap()
            })
        });
    }
    g.finish();
}

fn bench_suite(c: &mut Criterion) {
    let instances = paper();
    let mut g = c.benchmark_group("suite-100");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for method in [
        Method::Exact,
        Method::Greedy,
        Method::Relaxed,
        Method::RiskNeutral,
        Method::RiskAverse,
        Method::Random,
    ] {
        g.bench_function(method.name(), |b| {
            b.iter(|| {
                for inst in &instances {
                    black_box(solvers::solve(&inst.scenario, method, &Options::default()).unwrap());
                }
            })
        });
    }
    g.finish();
}

fn bench_swarm_channels(c: &mut Criterion) {
    let cfg = SwarmConfig {
        transport: TransportKind::Channels,
        with_optimum: false,
        ..SwarmConfig::new(scenario::emergency_response(), 7)
    };
    let mut g = c.benchmark_group("swarm-channels");
    g.sample_size(30);
    g.bench_function("emergency-response (threads, start to dismiss)", |b| {
        b.iter(|| swarm::run(&cfg, &AtomicBool::new(false), &mut |_| {}).unwrap())
    });
    g.finish();
}

/// What bincode costs on the hot path: a round's board for 200 robots, encoded into a
/// buffer (as into a loaned slice) and decoded, against the ~20 us a wake-up costs.
fn bench_codec(c: &mut Criterion) {
    use rata_core::bidding::Phase;
    use rata_core::coalition::{Board, Roster, Slot};
    use rata_core::protocol::codec;
    use rata_core::protocol::messages::{Announcement, Envelope};
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/swarm-200x5x3.toml");
    let sc = scenario::load(&path).expect("benchmark scenario").scenario;
    let roster = Roster::prior(&sc);
    let slots = (0..roster.num_robots())
        .map(|i| Slot::Task((i % 5) as u16))
        .collect();
    let board = Board::compute(&roster, slots);
    let bidders = (0..20).collect();
    let message = Envelope {
        version: 1,
        run: 7,
        body: Announcement::Round {
            round: 9,
            phase: Phase::Growth,
            board,
            bidders,
        },
    };
    let bytes = codec::encode(&message);
    let mut buf = vec![0u8; bytes.len()];
    let mut g = c.benchmark_group(format!("codec-round-200-robots-{}-bytes", bytes.len()));
    g.bench_function("encode (size, then write)", |b| {
        b.iter(|| {
            let len = codec::encoded_len(black_box(&message));
            codec::encode_into(&message, &mut buf[..len])
        })
    });
    g.bench_function("decode", |b| {
        b.iter(|| codec::decode::<Announcement>(black_box(&bytes)).unwrap())
    });
    g.finish();
}

criterion_group!(
    benches,
    bench_log_phi,
    bench_exact,
    bench_suite,
    bench_swarm_channels,
    bench_codec
);
criterion_main!(benches);
