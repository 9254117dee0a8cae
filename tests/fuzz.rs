//! Fuzzing in the test suite: seeded mutations of a real auction's frames (bit flips,
//! byte changes, insertions, deletions, truncations, splices), raw and re-signed, fed to
//! both state machines; and every input AFL++ ever crashed them with (`fuzz/regressions`),
//! replayed. The coverage-guided runs are `scripts/fuzz.sh`. Nothing here may panic.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rata_core::fuzzing::{auctioneer_target, corpus, input, robot_target};

fn mutate(rng: &mut StdRng, body: &mut Vec<u8>) {
    for _ in 0..rng.random_range(1..4) {
        if body.is_empty() {
            body.push(rng.random());
            continue;
        }
        let at = rng.random_range(0..body.len());
        match rng.random_range(0..6) {
            0 => body[at] ^= 1 << rng.random_range(0..8),
            1 => body[at] = rng.random(),
            2 => body.insert(at, rng.random()),
            3 => {
                body.remove(at);
            }
            4 => body.truncate(at),
            // An "interesting" value, as fuzzers splice them in: a varint at its widest.
            _ => {
                let wide = [0xfb, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff];
                body.splice(at..at, wide);
            }
        }
    }
}

#[test]
fn mutated_frames_never_crash_either_state_machine() {
    let seeds = corpus();
    assert!(seeds.len() > 40, "{} seeds", seeds.len());
    let mut rng = StdRng::seed_from_u64(0xf022);
    for case in 0..6000 {
        let pieces: Vec<(bool, u8, Vec<u8>)> = (0..rng.random_range(1..12))
            .map(|_| {
                let (from_auctioneer, body) = &seeds[rng.random_range(0..seeds.len())];
                let mut body = body.clone();
                if rng.random_bool(0.8) {
                    mutate(&mut rng, &mut body);
                }
                let _ = from_auctioneer;
                (rng.random_bool(0.7), rng.random(), body)
            })
            .collect();
        let borrowed: Vec<(bool, u8, &[u8])> = pieces
            .iter()
            .map(|(s, k, b)| (*s, *k, b.as_slice()))
            .collect();
        let data = input(&borrowed);
        if case % 2 == 0 {
            auctioneer_target(&data);
        } else {
            robot_target(&data);
        }
    }
}

#[test]
fn arbitrary_bytes_never_crash_either_state_machine() {
    let mut rng = StdRng::seed_from_u64(7);
    for _ in 0..3000 {
        let data: Vec<u8> = (0..rng.random_range(0..600))
            .map(|_| rng.random())
            .collect();
        auctioneer_target(&data);
        robot_target(&data);
    }
}

#[test]
fn every_input_afl_ever_crashed_a_target_with_is_harmless_now() {
    let dir = rata_tests::repo().join("fuzz/regressions");
    let mut replayed = 0;
    for (target, run) in [
        ("auctioneer", auctioneer_target as fn(&[u8])),
        ("robot", robot_target),
    ] {
        let Ok(entries) = std::fs::read_dir(dir.join(target)) else {
            continue;
        };
        for e in entries.flatten() {
            run(&std::fs::read(e.path()).unwrap());
            replayed += 1;
        }
    }
    assert!(
        replayed >= 1,
        "the regressions directory holds the crashes found so far"
    );
}
