//! What a process records: fixed 32-byte records in a buffer allocated once. A robot
//! process's buffer is a file it maps (so what it recorded survives it, however it dies:
//! the pages belong to the file); the auctioneer's and the robot threads' are in memory.

use super::clock::Clock;
use memmap2::MmapMut;
use std::path::Path;
use std::time::Instant;

/// What a record says happened. The auctioneer's kinds come first, then the robots'.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Kind {
    /// A robot process spawned (`a`: the robot).
    Spawn = 1,
    /// The run's node and services made.
    Services = 2,
    /// A robot's registration accepted (instant; `a`: the robot).
    Registered = 3,
    /// A message sent (`c`: `Sent`, `round`, `a`: robots woken).
    Broadcast = 4,
    /// A bid accepted (instant; `round`, `a`: the robot).
    BidReceived = 5,
    /// A round from its decision to its close (`round`, `a`: bidders, `b`: the slowest
    /// bid computation in us, `c`: awards, `d`: its phase in the low three bits,
    /// `probe::ABANDONED` if abandoned, not closed, and its busy lanes from
    /// `probe::LANES_SHIFT` up).
    Round = 6,
    /// The handling of the bid that closed a round: awards applied, the next round
    /// decided (`round`, `a`: awards).
    Award = 7,
    /// A local search begins again (instant; `a`: restarts so far).
    Restart = 8,
    /// A stretch of the run (`c`: `Stretch`).
    Stretch = 9,
    /// A reference computation (`c`: `Reference`).
    Reference = 10,
    /// An acknowledgement of the final allocation accepted (instant; `round`: the final's,
    /// `a`: the robot).
    AckReceived = 11,
    /// The robot process began (instant).
    Launched = 32,
    /// The robot joined the run's services (node, ports).
    Join = 33,
    /// The robot's wait returned with messages, and it handled them all (`a`: messages).
    Drain = 34,
    /// The round's message decoded and the board brought up to date (`round`).
    Decode = 35,
    /// The bid computed (`round`, `a`: its computation in us, as the bid says).
    Compute = 36,
    /// A report sent (`c`: `Sent`, `round` for a bid).
    Send = 37,
    /// A message that changed the robot's part: the roster, the final, the end (`c`:
    /// `Sent` of what it answered, or 0 when it left).
    Handle = 38,
    /// The robot's part ended (instant).
    Exit = 39,
}

impl Kind {
    /// The kind a byte names.
    pub fn from_byte(b: u8) -> Option<Kind> {
        use Kind::*;
        Some(match b {
            1 => Spawn,
            2 => Services,
            3 => Registered,
            4 => Broadcast,
            5 => BidReceived,
            6 => Round,
            7 => Award,
            8 => Restart,
            9 => Stretch,
            10 => Reference,
            11 => AckReceived,
            32 => Launched,
            33 => Join,
            34 => Drain,
            35 => Decode,
            36 => Compute,
            37 => Send,
            38 => Handle,
            39 => Exit,
            _ => return None,
        })
    }
}

/// Which message a `Broadcast`, `Send` or `Handle` record is of.
pub mod sent {
    /// The start: the roster every robot bids from.
    pub const START: u16 = 1;
    /// A round's announcement: its lanes' boards and whom it asks.
    pub const ROUND: u16 = 2;
    /// The final allocation.
    pub const FINAL: u16 = 3;
    /// The dismissal: every acknowledgement is in, robots exit.
    pub const DISMISS: u16 = 4;
    /// A stop: the run was interrupted or failed, robots exit at once.
    pub const STOP: u16 = 5;
    /// A robot's registration: its id and belief.
    pub const REGISTER: u16 = 6;
    /// A start confirmation.
    pub const READY: u16 = 7;
    /// A robot's bids in a round, per lane.
    pub const BID: u16 = 8;
    /// An acknowledgement of the final allocation.
    pub const ACK: u16 = 9;
    /// A mission's revised roster.
    pub const REVISE: u16 = 10;
    /// Robots asked to leave a mission.
    pub const LEAVE: u16 = 11;
    /// A robot's goodbye.
    pub const GOODBYE: u16 = 12;
    /// Robots asked to observe their traits again in a mission.
    pub const OBSERVE: u16 = 13;
}

/// Which stretch of the run a `Stretch` record spans.
pub mod stretch {
    /// Spawning the robots.
    pub const SPAWN: u16 = 1;
    /// From the auctioneer's start to registration's close.
    pub const REGISTRATION: u16 = 2;
    /// The roster out, every robot confirming it.
    pub const START: u16 = 3;
    /// The first round to the final allocation.
    pub const AUCTION: u16 = 4;
    /// The final allocation to the dismissal.
    pub const FINAL: u16 = 5;
    /// A mission's event (its index in `a`) to its repair confirmed by every robot.
    pub const REPAIR: u16 = 6;
}

/// Which reference a `Reference` record spans.
pub mod reference {
    /// The centralized greedy twin.
    pub const GREEDY: u16 = 1;
    /// The exact optimum, or its certified bound.
    pub const OPTIMUM: u16 = 2;
}

/// One record: a span from `start_ns` to `end_ns` (equal for an instant) and what it was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Record {
    /// What happened (its kind says what `a` to `d` hold).
    pub kind: Kind,
    /// Start, CLOCK_MONOTONIC nanoseconds.
    pub start_ns: u64,
    /// End, CLOCK_MONOTONIC nanoseconds (the start's, for an instant).
    pub end_ns: u64,
    /// The round it belongs to (0: none).
    pub round: u32,
    /// Kind-specific (see `Kind`).
    pub a: u32,
    /// Kind-specific, as `a`.
    pub b: u32,
    /// Kind-specific, as `a` (for a message, which one: `sent`).
    pub c: u16,
    /// Kind-specific, as `a` (for a round, its phase, flag and lanes: `Kind::Round`).
    pub d: u8,
}

/// Bytes per record.
pub const RECORD_BYTES: usize = 32;

impl Record {
    /// A record of `kind` from `start_ns` to `end_ns`, its other fields zero.
    pub fn new(kind: Kind, start_ns: u64, end_ns: u64) -> Self {
        Record {
            kind,
            start_ns,
            end_ns,
            round: 0,
            a: 0,
            b: 0,
            c: 0,
            d: 0,
        }
    }

    fn write(&self, out: &mut [u8]) {
        out[0..8].copy_from_slice(&self.start_ns.to_le_bytes());
        out[8..16].copy_from_slice(&self.end_ns.to_le_bytes());
        out[16..20].copy_from_slice(&self.round.to_le_bytes());
        out[20..24].copy_from_slice(&self.a.to_le_bytes());
        out[24..28].copy_from_slice(&self.b.to_le_bytes());
        out[28..30].copy_from_slice(&self.c.to_le_bytes());
        out[30] = self.d;
        out[31] = self.kind as u8;
    }

    fn read(b: &[u8]) -> Option<Record> {
        let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().expect("8 bytes"));
        let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().expect("4 bytes"));
        let r = Record {
            kind: Kind::from_byte(b[31])?,
            start_ns: u64_at(0),
            end_ns: u64_at(8),
            round: u32_at(16),
            a: u32_at(20),
            b: u32_at(24),
            c: u16::from_le_bytes([b[28], b[29]]),
            d: b[30],
        };
        (r.end_ns >= r.start_ns).then_some(r)
    }
}

/// Who a track's records are of, as its file's header says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrackHeader {
    /// The robot's id in the run.
    pub robot: u32,
    /// Its species' index in the scenario.
    pub species: u16,
    /// Its OS process.
    pub pid: u32,
}

const MAGIC: &[u8; 8] = b"RATATRC1";
const HEADER_BYTES: usize = 64;
const COUNT_AT: usize = 24;
const LOST_AT: usize = 32;

/// Records a robot process keeps at most: 64 Ki (2 MiB of file, touched only as used; a
/// robot records about four per round it bids in).
pub const ROBOT_CAPACITY: usize = 1 << 16;

enum Sink {
    Memory(Vec<Record>),
    File { map: MmapMut, capacity: usize },
}

/// A process's records, on its clock.
pub struct Recorder {
    clock: Clock,
    sink: Sink,
    count: usize,
    lost: u64,
}

/// Bytes of a robot's file written once before the run: the first write to a page of a
/// shared file mapping faults (on ext4, page_mkwrite reserves a block), and that fault
/// belongs in the start-up, not on a round's path. 64 KiB holds 2048 records, four times
/// what a robot of the default swarm writes; the rest stays sparse, so 2000 robots do not
/// write 4 GiB.
const PREFAULT_BYTES: usize = 64 << 10;

/// Touches every page of the first `PREFAULT_BYTES` for writing.
fn prefault(map: &mut MmapMut) {
    let end = map.len().min(PREFAULT_BYTES);
    for at in (HEADER_BYTES..end).step_by(4096) {
        // Volatile: a store of the byte already there must not be optimized away.
        // SAFETY: `at` is inside the mapping.
        unsafe { std::ptr::write_volatile(map.as_mut_ptr().add(at), 0) };
    }
}

impl Recorder {
    /// Records kept in memory (the auctioneer, robot threads).
    pub fn in_memory() -> Self {
        Recorder {
            clock: Clock::new(),
            sink: Sink::Memory(Vec::with_capacity(4096)),
            count: 0,
            lost: 0,
        }
    }

    /// Records kept in a new file at `path` (private to the user), room for `capacity`.
    pub fn to_file(path: &Path, header: TrackHeader, capacity: usize) -> std::io::Result<Self> {
        use std::os::unix::fs::OpenOptionsExt;
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(path)?;
        file.set_len((HEADER_BYTES + capacity * RECORD_BYTES) as u64)?;
        // SAFETY: the file is ours, just made (create_new), and nothing else maps it while
        // we write; a reader comes after this process is done.
        let mut map = unsafe { MmapMut::map_mut(&file)? };
        map[0..8].copy_from_slice(MAGIC);
        map[8..12].copy_from_slice(&header.robot.to_le_bytes());
        map[12..14].copy_from_slice(&header.species.to_le_bytes());
        map[16..20].copy_from_slice(&header.pid.to_le_bytes());
        prefault(&mut map);
        Ok(Recorder {
            clock: Clock::new(),
            sink: Sink::File { map, capacity },
            count: 0,
            lost: 0,
        })
    }

    /// `t` on this recorder's clock.
    pub fn ns(&self, t: Instant) -> u64 {
        self.clock.ns(t)
    }

    /// Keeps one record (counted as lost when the buffer is full).
    pub fn push(&mut self, r: Record) {
        match &mut self.sink {
            Sink::Memory(v) => v.push(r),
            Sink::File { map, capacity } => {
                if self.count >= *capacity {
                    self.lost += 1;
                    map[LOST_AT..LOST_AT + 8].copy_from_slice(&self.lost.to_le_bytes());
                    return;
                }
                let at = HEADER_BYTES + self.count * RECORD_BYTES;
                r.write(&mut map[at..at + RECORD_BYTES]);
                // The count last: a reader never sees a record half-written.
                map[COUNT_AT..COUNT_AT + 8].copy_from_slice(&(self.count as u64 + 1).to_le_bytes());
            }
        }
        self.count += 1;
    }

    /// A record of `kind` from `start` to `end` on this recorder's clock, its other
    /// fields zero.
    pub fn record(&self, kind: Kind, start: Instant, end: Instant) -> Record {
        let (start_ns, end_ns) = (self.ns(start), self.ns(end));
        Record::new(kind, start_ns, end_ns.max(start_ns))
    }

    /// The records kept in memory (a file's are read back with `read_track`).
    pub fn into_records(self) -> Vec<Record> {
        match self.sink {
            Sink::Memory(v) => v,
            Sink::File { map, .. } => records_of(&map).map(|(_, r, _)| r).unwrap_or_default(),
        }
    }

    /// Records that did not fit.
    pub fn lost(&self) -> u64 {
        self.lost
    }

    /// A file's records as the file holds them (header and records), to hand over.
    pub fn image(&self) -> Option<Vec<u8>> {
        match &self.sink {
            // `push` never counts past the capacity.
            Sink::File { map, .. } => {
                Some(map[..HEADER_BYTES + self.count * RECORD_BYTES].to_vec())
            }
            Sink::Memory(_) => None,
        }
    }
}

/// One robot's track as its file holds it.
#[derive(Debug, Clone)]
pub struct Track {
    /// Whose records they are: the robot, its species, its process.
    pub header: TrackHeader,
    /// Its records, in the order made.
    pub records: Vec<Record>,
    /// Records that did not fit its buffer.
    pub lost: u64,
}

fn records_of(bytes: &[u8]) -> Option<(TrackHeader, Vec<Record>, u64)> {
    if bytes.len() < HEADER_BYTES || &bytes[0..8] != MAGIC {
        return None;
    }
    let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().expect("4 bytes"));
    let u64_at = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
    let header = TrackHeader {
        robot: u32_at(8),
        species: u16::from_le_bytes([bytes[12], bytes[13]]),
        pid: u32_at(16),
    };
    let room = (bytes.len() - HEADER_BYTES) / RECORD_BYTES;
    let count = (u64_at(COUNT_AT) as usize).min(room);
    let records = bytes[HEADER_BYTES..HEADER_BYTES + count * RECORD_BYTES]
        .chunks_exact(RECORD_BYTES)
        .filter_map(Record::read)
        .collect();
    Some((header, records, u64_at(LOST_AT)))
}

/// A track from a track file's bytes.
pub fn track_of(bytes: &[u8]) -> Option<Track> {
    let (header, records, lost) = records_of(bytes)?;
    Some(Track {
        header,
        records,
        lost,
    })
}

/// Reads a robot's track file (whatever it held when its robot ended, or died).
pub fn read_track(path: &Path) -> Result<Track, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    track_of(&bytes).ok_or_else(|| format!("{}: not a rata track file", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_track_reads_back_what_was_recorded_and_counts_what_did_not_fit() {
        let dir = std::env::temp_dir().join(format!("rata-track-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("robot-3.rec");
        let _ = std::fs::remove_file(&path);
        let header = TrackHeader {
            robot: 3,
            species: 1,
            pid: 4242,
        };
        let mut rec = Recorder::to_file(&path, header, 2).unwrap();
        let now = Instant::now();
        for round in 1..=3 {
            let r = Record {
                round,
                a: 7,
                b: 9,
                c: sent::BID,
                d: 2,
                ..rec.record(Kind::Compute, now, now)
            };
            rec.push(r);
        }
        assert_eq!(rec.lost(), 1);
        // Read while the recorder still maps it, as after a robot's death.
        let track = read_track(&path).unwrap();
        assert_eq!(track.header, header);
        assert_eq!(track.lost, 1);
        assert_eq!(track.records.len(), 2);
        assert_eq!((track.records[1].round, track.records[1].c), (2, sent::BID));
        // A full file's image, to hand over, holds the same track and no more.
        let image = rec.image().unwrap();
        assert_eq!(image.len(), HEADER_BYTES + 2 * RECORD_BYTES);
        assert_eq!(track_of(&image).unwrap().records, track.records);
        assert_eq!(rec.into_records().len(), 2);
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(read_track(&path).is_err());
    }
}
