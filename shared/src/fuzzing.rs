//! Fuzz targets: arbitrary input fed to the decoders and both state machines, which must
//! never panic, whatever arrives. The input drives a real auction (the built-in scenario,
//! fifteen robots) and is cut into messages injected between its steps, each either raw (it
//! meets the framing and the tag check) or signed with the right key (it gets past the tag
//! and meets bincode and the state machines' own checks: a forger's best case). Driven by
//! `cargo afl` (coverage-guided, `fuzz/`) and by the test suite's seeded mutations.

use crate::swarm::{self, SwarmConfig, TransportKind};
use rata_proto::protocol::messages::Report;
use rata_proto::protocol::wire::{self, AUCTIONEER, Header, PROTOCOL_VERSION, RunSecret};
use rata_proto::protocol::{Auctioneer, AuctioneerConfig, Robot};
use rata_solvers::scenario::emergency_response;
use std::time::{Duration, Instant};

const RUN: u64 = 0xf022;

fn secret() -> RunSecret {
    RunSecret::from_bytes([0x5a; 32])
}

/// Cuts `data` into messages: a flags byte (its low bit: signed or raw), a sender byte, a
/// length (two bytes, little-endian), then that many bytes.
struct Cutter<'a> {
    data: &'a [u8],
}

struct Piece<'a> {
    signed: bool,
    sender: u8,
    body: &'a [u8],
}

impl<'a> Iterator for Cutter<'a> {
    type Item = Piece<'a>;
    fn next(&mut self) -> Option<Piece<'a>> {
        let (&flags, rest) = self.data.split_first()?;
        let (&sender, rest) = rest.split_first().unwrap_or((&0, rest));
        let (len, rest) = match rest {
            [lo, hi, rest @ ..] => (u16::from_le_bytes([*lo, *hi]) as usize, rest),
            _ => (rest.len(), rest),
        };
        let (body, rest) = rest.split_at(len.min(rest.len()));
        self.data = rest;
        Some(Piece {
            signed: flags & 1 != 0,
            sender,
            body,
        })
    }
}

/// A frame around `body`: signed with the key its sender should have, or as it came.
fn frame(piece: &Piece, from_auctioneer: bool) -> Vec<u8> {
    if !piece.signed {
        return piece.body.to_vec();
    }
    let secret = secret();
    let (sender, key) = if from_auctioneer {
        (AUCTIONEER, secret.announcements())
    } else {
        let id = u32::from(piece.sender) % 20;
        (id, secret.robot(id))
    };
    let header = Header {
        version: PROTOCOL_VERSION,
        run: RUN,
        sender,
    };
    // The body as bincode bytes of the message, signed as is.
    let mut bytes = Vec::with_capacity(wire::HEADER_LEN + piece.body.len() + wire::TAG_LEN);
    bytes.extend_from_slice(b"RT");
    bytes.extend_from_slice(&header.version.to_le_bytes());
    bytes.extend_from_slice(&header.run.to_le_bytes());
    bytes.extend_from_slice(&header.sender.to_le_bytes());
    bytes.extend_from_slice(piece.body);
    let tag = blake3::keyed_hash(&key.0, &bytes);
    bytes.extend_from_slice(&tag.as_bytes()[..wire::TAG_LEN]);
    bytes
}

fn auction() -> (Auctioneer, Vec<Robot>, Instant) {
    let sc = emergency_response();
    let now = Instant::now();
    let cfg = SwarmConfig {
        transport: TransportKind::Channels,
        ..SwarmConfig::new(sc.clone(), RUN)
    };
    let species = swarm::species_of(&sc);
    let robots = species
        .iter()
        .enumerate()
        .map(|(i, &s)| swarm::new_robot(&cfg, i as u32, s, &secret(), now))
        .collect();
    let mut acfg = AuctioneerConfig::new(RUN, secret());
    acfg.bid_timeout = Duration::from_millis(300);
    acfg.register_timeout = Duration::from_secs(2);
    (Auctioneer::new(&sc, species, acfg, now), robots, now)
}

/// One step of the real auction: every queued message delivered once, both ways.
fn step(auctioneer: &mut Auctioneer, robots: &mut [Robot], now: Instant) {
    while let Some((m, _)) = auctioneer.poll_transmit() {
        let bytes = m.to_bytes();
        robots.iter_mut().for_each(|r| r.handle_bytes(now, &bytes));
    }
    for r in robots.iter_mut() {
        while let Some(m) = r.poll_transmit() {
            auctioneer.handle_bytes(now, &m.to_bytes());
        }
    }
}

/// The auctioneer under fire: fuzzed reports between the steps of a real auction, with time
/// moving on so timeouts fire too.
pub fn auctioneer_target(data: &[u8]) {
    let (mut auctioneer, mut robots, mut now) = auction();
    for (k, piece) in (Cutter { data }).enumerate() {
        auctioneer.handle_bytes(now, &frame(&piece, false));
        if k % 3 == 0 {
            step(&mut auctioneer, &mut robots, now);
            now += Duration::from_millis(u64::from(piece.sender) * 4);
            auctioneer.handle_timeout(now);
            robots.iter_mut().for_each(|r| r.handle_timeout(now));
        }
        if k % 7 == 6 {
            auctioneer.robot_lost(now, u32::from(piece.sender) % 20, "fuzzed loss");
        }
    }
    for _ in 0..50 {
        step(&mut auctioneer, &mut robots, now);
        now += Duration::from_millis(100);
        auctioneer.handle_timeout(now);
    }
    let _ = auctioneer.outcome();
}

/// A robot under fire: fuzzed announcements between the real ones.
pub fn robot_target(data: &[u8]) {
    let (mut auctioneer, mut robots, mut now) = auction();
    for (k, piece) in (Cutter { data }).enumerate() {
        let bytes = frame(&piece, true);
        let r = &mut robots[piece.sender as usize % 15];
        r.handle_bytes(now, &bytes);
        while r.poll_transmit().is_some() {}
        if k % 3 == 0 {
            step(&mut auctioneer, &mut robots, now);
            now += Duration::from_millis(u64::from(piece.sender) * 4);
            robots.iter_mut().for_each(|r| r.handle_timeout(now));
            auctioneer.handle_timeout(now);
        }
    }
}

/// Valid messages of every kind, as a fuzzer's seeds: every frame of a real auction, both
/// ways, each as its body (what the signed mode wraps).
pub fn corpus() -> Vec<(bool, Vec<u8>)> {
    let (mut auctioneer, mut robots, now) = auction();
    let mut out = Vec::new();
    for _ in 0..100 {
        let mut moved = false;
        while let Some((m, _)) = auctioneer.poll_transmit() {
            let bytes = m.to_bytes();
            out.push((
                true,
                bytes[wire::HEADER_LEN..bytes.len() - wire::TAG_LEN].to_vec(),
            ));
            robots.iter_mut().for_each(|r| r.handle_bytes(now, &bytes));
            moved = true;
        }
        for r in robots.iter_mut() {
            while let Some(m) = r.poll_transmit() {
                let bytes = m.to_bytes();
                out.push((
                    false,
                    bytes[wire::HEADER_LEN..bytes.len() - wire::TAG_LEN].to_vec(),
                ));
                auctioneer.handle_bytes(now, &bytes);
                moved = true;
            }
        }
        if !moved {
            break;
        }
    }
    // A report of each kind even if the auction did not need it.
    let extra = Report::Ack {
        round: 1,
        true_traits: vec![1.0, 2.0],
    };
    let header = Header {
        version: PROTOCOL_VERSION,
        run: RUN,
        sender: 0,
    };
    let bytes = wire::encode(&extra, header, &secret().robot(0));
    out.push((
        false,
        bytes[wire::HEADER_LEN..bytes.len() - wire::TAG_LEN].to_vec(),
    ));
    out
}

/// An input for the targets from pieces: each (signed, sender, body) laid out as the
/// cutter reads it.
pub fn input(pieces: &[(bool, u8, &[u8])]) -> Vec<u8> {
    let mut out = Vec::new();
    for &(signed, sender, body) in pieces {
        let len = body.len().min(u16::MAX as usize);
        out.push(u8::from(signed));
        out.push(sender);
        out.extend_from_slice(&(len as u16).to_le_bytes());
        out.extend_from_slice(&body[..len]);
    }
    out
}
