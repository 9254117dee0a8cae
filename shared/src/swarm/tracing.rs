//! `--trace FILE`: the run's timeline. The auctioneer records in memory; each robot process
//! records into its own file in a private directory beside FILE (named by the run, so a
//! robot started by hand is told it too); at the end the records are merged into FILE and
//! the directory is removed. A robot that died leaves what it recorded up to its death.

use super::{SwarmConfig, SwarmError, TransportKind};
use crate::model::Scenario;
use crate::trace::chrome::{self, Clocks, RobotTrack, RunTracks};
use crate::trace::{AuctioneerTrace, record};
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
    /// The auctioneer's.
    pub auctioneer: AuctioneerTrace,
    /// Robot threads' (channels).
    pub threads: Vec<RobotTrack>,
}

impl RunTrace {
    /// The trace of a run, if `--trace` asks for one: its robots' directory made now
    /// (private), so a path that cannot be written is refused before anything runs.
    pub fn begin(config: &SwarmConfig) -> Result<Option<Self>, SwarmError> {
        let (Some(out), Some(dir)) = (&config.trace, robot_trace_dir(config)) else {
            return Ok(None);
        };
        let refuse = |e: std::io::Error| {
            SwarmError::Config(format!(
                "--trace {}: {e} (making {})",
                out.display(),
                dir.display()
            ))
        };
        if out.is_dir() {
            return Err(SwarmError::Config(format!(
                "--trace {}: is a directory; give a file",
                out.display()
            )));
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
        let robots = self.robot_tracks(&config.scenario);
        let _ = std::fs::remove_dir_all(&self.dir);
        let tracks = RunTracks {
            run: config.run,
            pid: std::process::id(),
            auctioneer: self.auctioneer.into_records(),
            robots: robots?,
            clocks: match config.transport {
                TransportKind::Zenoh => Clocks::Estimated,
                _ => Clocks::Shared,
            },
        };
        let trace = chrome::build(&tracks);
        chrome::write(&self.out, &trace)?;
        Ok(std::fs::metadata(&self.out).map_or(0, |m| m.len()))
    }

    /// Every robot's track: the threads', or the files robot processes wrote (a robot
    /// that never started has none).
    fn robot_tracks(&self, scenario: &Scenario) -> Result<Vec<RobotTrack>, String> {
        if !self.threads.is_empty() {
            return Ok(self.threads.clone());
        }
        let name = |s: u16| species_name(scenario, s);
        let mut tracks = Vec::new();
        for id in 0..scenario.num_robots() {
            let path = robot_trace_file(&self.dir, id);
            if !path.exists() {
                continue;
            }
            let t = record::read_track(&path)?;
            tracks.push(RobotTrack {
                robot: t.header.robot,
                species: name(t.header.species),
                pid: t.header.pid,
                records: t.records,
                lost: t.lost,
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
