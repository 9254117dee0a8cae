//! `rata bench hop` and `rata bench swarm`, briefly: valid JSON, CSV and plots, nothing left
//! behind.

use rata_tests::{loose_files, rata, rata_json};
use serde_json::Value;
use std::path::Path;

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("rata-bench-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

fn machine_is_recorded(m: &Value) {
    for k in [
        "cpu",
        "cores",
        "kernel",
        "clocksource",
        "clock",
        "load_before",
        "load_after",
    ] {
        assert!(!m[k].is_null(), "machine.{k}: {m}");
    }
}

#[test]
fn hop_measures_every_transport_and_mode_and_writes_histograms() {
    let dir = scratch("hop");
    let v = rata_json(&[
        "bench",
        "hop",
        "--iterations",
        "300",
        "--size",
        "64,4096",
        "--listeners",
        "3",
        "--out",
        dir.to_str().unwrap(),
        "--json",
    ]);
    machine_is_recorded(&v["machine"]);
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 3 * 2 * 2);
    for r in results {
        let q: Vec<f64> = ["p50", "p90", "p99", "p999", "max"]
            .iter()
            .map(|k| r["rtt_us"][k].as_f64().unwrap())
            .collect();
        assert!(q[0] > 0.0 && q.windows(2).all(|w| w[0] <= w[1]), "{r}");
        assert_eq!(r["iterations"], 300);
        let listeners = if r["transport"] == "iceoryx2" { 3 } else { 1 };
        assert_eq!(r["listeners"], listeners);
        let f = dir.join(format!(
            "hop-{}-{}-{}.hgrm",
            r["transport"].as_str().unwrap(),
            r["wait"].as_str().unwrap(),
            r["size"]
        ));
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(text.contains("Total count = 300"), "{}", f.display());
    }
    let saved: Value =
        serde_json::from_slice(&std::fs::read(dir.join("results.json")).unwrap()).unwrap();
    assert_eq!(saved["results"], v["results"]);
    // The peer processes are gone and so are their shared-memory files and sockets.
    let left: Vec<String> = loose_files()
        .into_iter()
        .filter(|f| f.contains("_be7c") || f.contains("bench-be7c"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    let o = rata(&["bench", "hop", "--size", "4"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--size: each from 8 to 16777216 bytes, got 4")
    );
    let o = rata(&["bench", "hop", "--transport", "zenoh"]);
    assert_eq!(o.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).unwrap();
}

const COLUMNS: &str = "robots,transport,wait,repeat,startup_s,auction_s,rounds,mean_bidders,round_us,compute_us,communication_us,hop_one_way_us,floor_us,round_over_floor,latency_p50_us,latency_p99_us,messages,cpu_s,auctioneer_cpu_s,robots_cpu_s,peak_rss_mb,robot_peak_rss_mb,peak_shm_mb,min_success,spawn_floor_s,agent_floor_s,startup_over_floor";

#[test]
fn swarm_sweeps_transports_and_modes_into_csv_json_and_plots() {
    let dir = scratch("swarm");
    let o = rata(&[
        "bench",
        "swarm",
        "--robots",
        "15,24",
        "--hop-iterations",
        "200",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some(COLUMNS));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2 * 2 * 2);
    let doc: Value =
        serde_json::from_slice(&std::fs::read(dir.join("results.json")).unwrap()).unwrap();
    machine_is_recorded(&doc["machine"]);
    let results = doc["results"].as_array().unwrap();
    // Every run of the default swarm (15 robots) gives the same allocation's success and
    // rounds, whatever the transport and wait mode.
    let of15: Vec<&Value> = results.iter().filter(|r| r["robots"] == 15).collect();
    assert_eq!(of15.len(), 4);
    for r in &of15 {
        assert_eq!(r["rounds"], of15[0]["rounds"]);
        assert_eq!(r["min_success"], of15[0]["min_success"]);
        assert!(r["round_us"].as_f64().unwrap() > 0.0 && r["floor_us"].as_f64().unwrap() > 0.0);
        let split = r["compute_us"].as_f64().unwrap() + r["communication_us"].as_f64().unwrap();
        assert!(
            (split - r["round_us"].as_f64().unwrap()).abs() < 1e-6 * split.max(1.0),
            "{r}"
        );
    }
    // Robots as processes carry the start-up's floor, measured beside them; threads none.
    for r in results {
        let startup = r["startup_s"].as_f64().unwrap();
        if r["transport"] == "iceoryx2" {
            let floor = r["spawn_floor_s"].as_f64().unwrap();
            assert!(
                floor > 0.0 && r["agent_floor_s"].as_f64().unwrap() > 0.0,
                "{r}"
            );
            let ratio = r["startup_over_floor"].as_f64().unwrap();
            assert!((ratio - startup / floor).abs() < 1e-9 * ratio, "{r}");
        } else {
            assert!(r["spawn_floor_s"].is_null() && r["startup_over_floor"].is_null());
        }
    }
    let threads: Vec<&Vec<&str>> = rows.iter().filter(|r| r[1] == "channels").collect();
    assert_eq!(threads.len(), 4);
    assert!(
        threads.iter().all(|r| r[24..] == ["", "", ""]),
        "{threads:?}"
    );
    // The plots again from results.json alone, byte for byte the same.
    let svg = |name: &str| std::fs::read(dir.join("plots").join(format!("{name}.svg"))).unwrap();
    let before = svg("latency");
    std::fs::remove_dir_all(dir.join("plots")).unwrap();
    let o = rata(&["bench", "swarm", "--replot", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(svg("latency"), before);
    for name in ["latency", "auction-time", "round-split"] {
        assert_eq!(
            png_size(&dir.join("plots").join(format!("{name}.png"))),
            (1280, 720),
            "{name}"
        );
        let svg = std::fs::read_to_string(dir.join("plots").join(format!("{name}.svg"))).unwrap();
        assert!(svg.len() > 2000 && svg.contains("width=\"1280\""), "{name}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Two instances per family at 60 robots over iceoryx2: each auction's rounds and its ratio
/// to the exact optimum (deterministic: the same allocation on every run), the summary's
/// lines and the plots.
#[test]
fn quality_sets_each_auction_against_the_optimum_and_plots_it() {
    let dir = scratch("quality");
    let out = rata(&[
        "bench",
        "quality",
        "--families",
        "swarm,contested",
        "--robots",
        "60",
        "--count",
        "2",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    // family, instance, stages, rounds, restarts, reference, ratio (to 6 places)
    let got: Vec<String> = rows
        .iter()
        .map(|r| {
            let ratio: f64 = r[13].parse().unwrap();
            format!(
                "{} {} {} {} {} {} {ratio:.6}",
                r[0], r[2], r[4], r[5], r[6], r[10]
            )
        })
        .collect();
    assert_eq!(
        got,
        [
            "swarm 0 all 64 0 optimum 1.000000",
            "swarm 0 restarts 64 0 optimum 1.000000",
            "swarm 1 all 73 0 optimum 0.949849",
            "swarm 1 restarts 73 7 optimum 1.000000",
            "contested 0 all 62 0 optimum 1.000000",
            "contested 0 restarts 62 0 optimum 1.000000",
            "contested 1 all 72 0 optimum 1.000000",
            "contested 1 restarts 72 0 optimum 1.000000",
        ]
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let lines = summary["lines"].as_array().unwrap();
    let at_099: Vec<u64> = lines
        .iter()
        .map(|l| l["at_099"].as_u64().unwrap())
        .collect();
    assert_eq!(at_099, [1, 2, 2, 2]);
    assert_eq!(lines[1]["rounds_max"], 73);
    machine_is_recorded(&summary["machine"]);
    for name in ["quality-median", "quality-min"] {
        assert!(png_size(&dir.join("plots").join(format!("{name}.png"))).0 > 400);
        assert!(dir.join("plots").join(format!("{name}.svg")).exists());
    }
    assert!(loose_files().is_empty(), "{:?}", loose_files());
    let _ = std::fs::remove_dir_all(&dir);
}
