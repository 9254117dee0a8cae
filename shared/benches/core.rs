//! `cargo bench -p rata-core`: log Phi per call, `exact` per paper instance and at swarm scale,
//! the certified bound beyond it, the 100-instance
//! suite per method, and one in-process (channels) swarm auction.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rata_core::swarm::{self, SwarmConfig, TransportKind};
use rata_proto::normal::log_phi;
use rata_solvers::scenario::{self, Instance};
use rata_solvers::{self as solvers, Method, Options};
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

fn scenario_file(name: &str) -> rata_proto::model::Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    scenario::load(&path).expect("scenario").scenario
}

/// The exact optimum at swarm scale (issue 8's targets), and the certified bound beyond it.
fn bench_swarm_scale(c: &mut Criterion) {
    let never = solvers::Cancel::never();
    let mut g = c.benchmark_group("exact-swarm");
    g.sample_size(10);
    for (name, secs) in [
        ("swarm-201x5x3-3sp.toml", 10),
        ("swarm-100x5x3.toml", 20),
        ("swarm-200x5x3.toml", 200),
    ] {
        let sc = scenario_file(name);
        g.measurement_time(Duration::from_secs(secs));
        g.bench_function(name.trim_end_matches(".toml"), |b| {
            b.iter(|| solvers::exact::by_thresholds(black_box(&sc), &never).unwrap())
        });
    }
    g.finish();
    let mut g = c.benchmark_group("bound");
    g.sample_size(10).measurement_time(Duration::from_secs(30));
    for name in ["swarm-500x5x3.toml", "swarm-2000x5x3.toml"] {
        let sc = scenario_file(name);
        let reached = solvers::greedy::reached(&sc);
        g.bench_function(name.trim_end_matches(".toml"), |b| {
            b.iter(|| solvers::bound::certify(black_box(&sc), reached, &never))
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

/// What a frame costs on the hot path: a round's announcement for 2000 robots and a bid
/// report, signed (bincode into the buffer, then the BLAKE3 tag) and opened (tag, then
/// decode), and what a robot that is not asked pays (the head alone), against the ~20 us a
/// wake-up costs.
fn bench_wire(c: &mut Criterion) {
    use rata_proto::bidding::{Action, Bid, Phase};
    use rata_proto::coalition::Slot;
    use rata_proto::protocol::messages::{
        Announcement, AnnouncementHead, Bidders, LaneBoard, Report, Slots,
    };
    use rata_proto::protocol::wire::{self, AUCTIONEER, Header, RunSecret};
    let secret = RunSecret::from_bytes([5; 32]);
    let key = secret.announcements();
    let header = |sender| Header {
        version: wire::PROTOCOL_VERSION,
        run: 7,
        sender,
    };
    let slots: Vec<Slot> = (0..2000).map(|i| Slot::Task((i % 5) as u16)).collect();
    // A round of the default lanes, each asking 20 robots.
    let asked: Vec<u32> = (0..20).map(|i| i * 97).collect();
    let round = Announcement::Round {
        round: 900,
        asked: Bidders::new(&asked, 2000),
        lanes: (0..rata_proto::lanes::LANES as u8)
            .map(|lane| LaneBoard {
                lane,
                phase: Phase::Exchange { swaps: true },
                bidders: Bidders::new(&asked, 2000),
                slots: Slots::encode(&slots),
            })
            .collect(),
    };
    let bid = Report::Bid {
        round: 900,
        lanes: vec![vec![Bid {
            robot: 11,
            action: Action::SwapWith(1200),
            count: 1,
            value: vec![-0.5, -0.4, -0.3, -0.2, -0.1],
        }]],
        compute_us: 40,
    };
    for (name, bytes_of, open) in [
        (
            "round-2000-robots",
            wire::encode(&round, header(AUCTIONEER), &key),
            &(|b: &[u8], k: &wire::Key| wire::open::<Announcement>(b, k).is_ok())
                as &dyn Fn(&[u8], &wire::Key) -> bool,
        ),
        (
            "bid-report",
            wire::encode(&bid, header(11), &key),
            &|b: &[u8], k: &wire::Key| wire::open::<Report>(b, k).is_ok(),
        ),
    ] {
        let mut g = c.benchmark_group(format!("wire-{name}-{}-bytes", bytes_of.len()));
        let mut buf = vec![0u8; bytes_of.len()];
        g.bench_function("sign (encode and tag)", |b| {
            b.iter(|| {
                if name.starts_with("round") {
                    wire::encode_into(black_box(&round), header(AUCTIONEER), &key, &mut buf)
                } else {
                    wire::encode_into(black_box(&bid), header(11), &key, &mut buf)
                }
            })
        });
        g.bench_function("open (check tag and decode)", |b| {
            b.iter(|| assert!(open(black_box(&bytes_of), &key)))
        });
        g.bench_function("tag alone (BLAKE3 keyed)", |b| {
            b.iter(|| blake3::keyed_hash(&key.0, black_box(&bytes_of)))
        });
        if name.starts_with("round") {
            g.bench_function("head alone (a robot not asked)", |b| {
                b.iter(|| wire::peek_body::<AnnouncementHead>(black_box(&bytes_of)).unwrap())
            });
        }
        g.finish();
    }
}

criterion_group!(
    benches,
    bench_log_phi,
    bench_exact,
    bench_swarm_scale,
    bench_suite,
    bench_swarm_channels,
    bench_wire
);
criterion_main!(benches);
