//! A host's gateway between its robots and the auctioneer on another host: what the gateway
//! itself says (its robots' frames it forwards as they are, signed by the robots), and how
//! the frames of one host travel together.
//!
//! A gateway signs its own reports with its host's key (derived from the run's secret and
//! handed only to that gateway), with a sender id of its own below the auctioneer's, so a
//! gateway cannot speak for another host, and a frame it forges in a robot's name fails that
//! robot's tag at the auctioneer.

use super::messages::Wake;
use super::wire::{self, Header, Key, RunSecret};
use serde::{Deserialize, Serialize};

/// Hosts a run may have.
pub const MAX_HOSTS: u32 = 64;

/// The sender id of host `h`'s gateway (just below the auctioneer's).
pub fn host_sender(h: u32) -> u32 {
    wire::AUCTIONEER - 1 - h
}

/// The host a sender id names, if it is a gateway's.
pub fn host_of_sender(sender: u32) -> Option<u32> {
    let h = (wire::AUCTIONEER - 1).checked_sub(sender)?;
    (h < MAX_HOSTS).then_some(h)
}

/// Host `h`'s gateway key.
pub fn host_key(secret: &RunSecret, h: u32) -> Key {
    secret.derive(b"rata host ", h)
}

/// A gateway to the auctioneer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum HostReport {
    /// These robots of the host are gone (their processes exited), and why.
    Lost {
        /// The robots.
        robots: Vec<u32>,
        /// How their processes ended.
        reason: String,
    },
    /// What the host uses, measured when the final allocation came.
    Usage(HostUsage),
    /// The host cannot serve its robots (its preflight failed), and what it lacks.
    Refused {
        /// What is short, with the numbers.
        why: String,
    },
}

/// A host's memory, as its gateway measured it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct HostUsage {
    /// Robot processes running on the host.
    pub robots: u32,
    /// Of them, those measured (evenly spaced by id, still running when read).
    pub sampled: u32,
    /// The gateway's proportional set size (kB).
    pub gateway_pss_kb: u64,
    /// The robots' proportional set sizes: the sample's mean times `robots` (kB).
    pub robots_pss_kb: u64,
    /// The host's /dev/shm in use (kB).
    pub shm_kb: u64,
}

/// Host `h`'s report as a signed frame of run `run`.
pub fn sign(report: &HostReport, run: u64, h: u32, key: &Key) -> Vec<u8> {
    let header = Header {
        version: wire::PROTOCOL_VERSION,
        run,
        sender: host_sender(h),
    };
    wire::encode(report, header, key)
}

/// Frames one after another, each after its length (4 bytes, little-endian): what crosses
/// the network from a host, or to it, as one message.
pub fn pack(frames: &[Vec<u8>]) -> Vec<u8> {
    let mut out = Vec::with_capacity(frames.iter().map(|f| f.len() + 4).sum());
    for f in frames {
        out.extend_from_slice(&(f.len() as u32).to_le_bytes());
        out.extend_from_slice(f);
    }
    out
}

/// The frames of a packed message, or None where it is malformed (a length past its end).
pub fn unpack(bytes: &[u8]) -> Option<Vec<&[u8]>> {
    let mut frames = Vec::new();
    let mut rest = bytes;
    while !rest.is_empty() {
        let len = u32::from_le_bytes(rest.get(..4)?.try_into().ok()?) as usize;
        let frame = rest.get(4..4 + len)?;
        frames.push(frame);
        rest = &rest[4 + len..];
    }
    Some(frames)
}

/// An announcement on its way to a host: whom there to wake, whether it is bulk (the
/// roster, which goes on its own service), and the auctioneer's frame as it is.
#[derive(Debug, Clone, PartialEq)]
pub struct Routed<'a> {
    /// Whom the gateway wakes for it.
    pub wake: Wake,
    /// Whether it is a roster.
    pub bulk: bool,
    /// Whether the frame is a round with its boards as deltas (`boards::RoundDelta`), for
    /// the gateway to rebuild.
    pub delta: bool,
    /// The auctioneer's signed frame.
    pub frame: &'a [u8],
}

impl Routed<'_> {
    /// As one message: a flags byte (1: bulk, 2: some robots only, 4: a delta), the robots (a count,
    /// then ids, 4 bytes each, little-endian) if some only, and the frame.
    pub fn to_bytes(&self) -> Vec<u8> {
        let ids: &[u32] = match &self.wake {
            Wake::All => &[],
            Wake::Only(ids) => ids,
        };
        let only = matches!(self.wake, Wake::Only(_));
        let mut out = Vec::with_capacity(1 + 4 + 4 * ids.len() + self.frame.len());
        out.push(u8::from(self.bulk) | (u8::from(only) << 1) | (u8::from(self.delta) << 2));
        if only {
            out.extend_from_slice(&(ids.len() as u32).to_le_bytes());
            ids.iter()
                .for_each(|i| out.extend_from_slice(&i.to_le_bytes()));
        }
        out.extend_from_slice(self.frame);
        out
    }

    /// The message `to_bytes` made, or None where it is malformed.
    pub fn from_bytes(bytes: &[u8]) -> Option<Routed<'_>> {
        let (&flags, rest) = bytes.split_first()?;
        if flags > 7 {
            return None;
        }
        let (wake, frame) = if flags & 2 != 0 {
            let n = u32::from_le_bytes(rest.get(..4)?.try_into().ok()?) as usize;
            let ids = rest.get(4..4 + 4 * n)?;
            let ids = ids
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes(c.try_into().expect("4")));
            (Wake::Only(ids.collect()), &rest[4 + 4 * n..])
        } else {
            (Wake::All, rest)
        };
        Some(Routed {
            wake,
            bulk: flags & 1 != 0,
            delta: flags & 4 != 0,
            frame,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packed_frames_come_back_and_a_cut_pack_is_refused() {
        let frames = vec![vec![1, 2, 3], vec![], vec![9; 300]];
        let packed = pack(&frames);
        let back: Vec<Vec<u8>> = unpack(&packed)
            .unwrap()
            .iter()
            .map(|f| f.to_vec())
            .collect();
        assert_eq!(back, frames);
        assert_eq!(unpack(&packed[..packed.len() - 1]), None);
        assert_eq!(unpack(&[5, 0, 0]), None);
        assert_eq!(unpack(&[]), Some(vec![]));
    }

    #[test]
    fn a_routed_announcement_comes_back_and_a_cut_one_is_refused() {
        let frame = [1u8, 2, 3];
        for (wake, bulk) in [(Wake::All, true), (Wake::Only(vec![4, 70000]), false)] {
            let routed = Routed {
                wake,
                bulk,
                delta: !bulk,
                frame: &frame,
            };
            let bytes = routed.to_bytes();
            assert_eq!(Routed::from_bytes(&bytes), Some(routed.clone()));
        }
        assert_eq!(Routed::from_bytes(&[2, 9, 0, 0, 0, 1]), None);
        assert_eq!(Routed::from_bytes(&[8]), None);
        assert_eq!(Routed::from_bytes(&[]), None);
    }

    #[test]
    fn a_hosts_report_opens_with_its_key_only() {
        let secret = RunSecret::from_bytes([7; 32]);
        let report = HostReport::Lost {
            robots: vec![3, 4],
            reason: "killed".into(),
        };
        let frame = sign(&report, 9, 2, &host_key(&secret, 2));
        let header = wire::header_for(&frame, 9).unwrap();
        assert_eq!(host_of_sender(header.sender), Some(2));
        assert_eq!(
            wire::open::<HostReport>(&frame, &host_key(&secret, 2)),
            Ok(report)
        );
        assert!(wire::open::<HostReport>(&frame, &host_key(&secret, 1)).is_err());
        assert!(wire::open::<HostReport>(&frame, &secret.robot(host_sender(2))).is_err());
        assert_eq!(host_of_sender(wire::AUCTIONEER), None);
        assert_eq!(host_of_sender(17), None);
    }
}
