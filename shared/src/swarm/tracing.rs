//! `--trace FILE`: the run's timeline. The auctioneer records in memory; each robot process
//! records into its own file in a private directory beside FILE (named by the run, so a
//! robot started by hand is told it too); at the end the records are merged into FILE and
//! the directory is removed. A robot that died leaves what it recorded up to its death.

use super::{SwarmConfig, SwarmError};
use crate::trace::chrome::{self, RobotTrack, RunTracks};
use crate::trace::{AuctioneerTrace, handover, record};
use rata_proto::model::Scenario;
use rata_proto::protocol::wire::RunSecret;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Where run `config.run`'s robots write their records, if it is traced.
pub fn robot_trace_dir(config: &SwarmConfig) -> Option<PathBuf> {
    let out = config.trace.as_ref()?;
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = out.file_name()?.to_string_lossy();
    Some(dir.join(format!(".{name}.{:016x}.robots", config.run)))
}

/// Robot `id`'s record file.
pub fn robot_trace_file(dir: &Path, id: u32) -> PathBuf {
    dir.join(format!("robot-{id}.rec"))
}

/// A traced run's records as they are gathered.
pub struct RunTrace {
    out: PathBuf,
    dir: PathBuf,
    secret: RunSecret,
    /// Tracks robots handed over through the link (sealed), by robot.
    pub handed: HashMap<u32, Vec<u8>>,
    /// The auctioneer's.
    pub auctioneer: AuctioneerTrace,
    /// Robot threads' (channels).
    pub threads: Vec<RobotTrack>,
}

impl RunTrace {
    /// The trace of a run, if `--trace` asks for one: its robots' directory made now
    /// (private), so a path that cannot be written is refused before anything runs.
    pub fn begin(config: &SwarmConfig, secret: &RunSecret) -> Result<Option<Self>, SwarmError> {
        let (Some(out), Some(dir)) = (&config.trace, robot_trace_dir(config)) else {
            return Ok(None);
        };
        let field = format!("--trace {}", out.display());
        let refuse = |e: std::io::Error| {
            SwarmError::config(&field, format!("{e} (making {})", dir.display()))
        };
        if out.is_dir() {
            return Err(SwarmError::config(&field, "is a directory; give a file"));
        }
        {
            use std::os::unix::fs::DirBuilderExt;
            std::fs::DirBuilder::new()
                .mode(0o700)
                .create(&dir)
                .map_err(refuse)?;
        }
        Ok(Some(RunTrace {
            out: out.clone(),
            dir,
            secret: secret.clone(),
            handed: HashMap::new(),
            auctioneer: AuctioneerTrace::new(config.run),
            threads: Vec::new(),
        }))
    }

    /// The directory robot processes write into.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Drops the records and the robots' directory.
    pub fn abandon(self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }

    /// Merges every record into the trace file (its size, in bytes), and removes the
    /// robots' directory.
    pub fn finish(self, config: &SwarmConfig) -> Result<u64, String> {
        let robots = self.robot_tracks(config);
        let _ = std::fs::remove_dir_all(&self.dir);
        let tracks = RunTracks {
            run: config.run,
            pid: std::process::id(),
            auctioneer: self.auctioneer.into_records(),
            robots: robots?,
        };
        let trace = chrome::build(&tracks);
        chrome::write(&self.out, &trace)?;
        Ok(std::fs::metadata(&self.out).map_or(0, |m| m.len()))
    }

    /// Every robot's track: the threads', or what robot processes wrote into their files
    /// or handed over (the fuller of the two; a robot that never started has neither).
    fn robot_tracks(&self, config: &SwarmConfig) -> Result<Vec<RobotTrack>, String> {
        if !self.threads.is_empty() {
            return Ok(self.threads.clone());
        }
        let name = |s: u16| species_name(&config.scenario, s);
        let mut tracks = Vec::new();
        for id in 0..config.scenario.num_robots() {
            let path = robot_trace_file(&self.dir, id);
            let local = path
                .exists()
                .then(|| record::read_track(&path))
                .transpose()?;
            let key = self.secret.robot(id);
            let handed = self
                .handed
                .get(&id)
                .and_then(|h| handover::open(config.run, id, &key, h).ok());
            // A file here means this host: its clock is ours.
            let (t, same_clock) = match (local, handed) {
                (Some(l), Some(h)) if h.records.len() > l.records.len() => (h, true),
                (Some(l), _) => (l, true),
                (None, Some(h)) => (h, false),
                (None, None) => continue,
            };
            tracks.push(RobotTrack {
                robot: t.header.robot,
                species: name(t.header.species),
                pid: t.header.pid,
                records: t.records,
                lost: t.lost,
                same_clock,
            });
        }
        Ok(tracks)
    }
}

/// A species as a track names it: its name, or `species-S`.
pub fn species_name(scenario: &Scenario, s: u16) -> String {
    match scenario.species.get(s as usize) {
        Some(sp) if !sp.name.is_empty() => sp.name.clone(),
        _ => format!("species-{s}"),
    }
}
