//! A host's plan: what its gateway needs to serve its robots in a run whose auctioneer is on
//! another host. The auctioneer writes one per host (readable by its user only); the
//! gateway reads it, opens the host's services and spawns the robots it names.

use rata_proto::protocol::wire::{Credentials, Key};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// One robot of the host: its id and its `rata-agent` arguments (keys excepted: they come
/// on its standard input).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedRobot {
    /// The robot's id in the run.
    pub id: u32,
    /// Its `rata-agent` arguments, transport and keys excepted.
    pub args: Vec<String>,
    /// Its own key (hex).
    pub key: String,
}

/// Everything host `host`'s gateway needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HostPlan {
    /// The run's id (hex).
    pub run: String,
    /// This host, counted from 0.
    pub host: u32,
    /// Hosts of the run.
    pub hosts: u32,
    /// Robots of the whole run (messages are sized for it).
    pub robots: usize,
    /// The most tasks the run has.
    pub tasks: usize,
    /// Traits of the scenario.
    pub traits: usize,
    /// Where the auctioneer listens (a zenoh locator).
    pub connect: String,
    /// The gateway's zenoh configuration file, if any.
    pub zenoh_config: Option<PathBuf>,
    /// The gateway's own key (hex): it signs what the gateway says itself.
    pub host_key: String,
    /// The announcements' key (hex), handed to every robot.
    pub announcements: String,
    /// The host's robots, ids ascending and contiguous.
    pub robots_here: Vec<PlannedRobot>,
}

/// A plan that could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The plan's file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a plan, or one that makes no sense.
    #[error("{}: {field}: {why}", path.display())]
    Invalid {
        /// The plan's file.
        path: PathBuf,
        /// The field at fault.
        field: String,
        /// What is wrong with it.
        why: String,
    },
}

impl HostPlan {
    /// The run's id.
    pub fn run_id(&self) -> Option<u64> {
        u64::from_str_radix(&self.run, 16).ok()
    }

    /// The ids served, first to last.
    pub fn served(&self) -> std::ops::Range<u32> {
        let first = self.robots_here.first().map_or(0, |r| r.id);
        first..first + self.robots_here.len() as u32
    }

    /// The gateway's key.
    pub fn key(&self) -> Option<Key> {
        Key::from_hex(&self.host_key)
    }

    /// Robot `r`'s keys, as its standard input takes them.
    pub fn credentials(&self, r: &PlannedRobot) -> Option<Credentials> {
        Some(Credentials {
            robot: Key::from_hex(&r.key)?,
            announcements: Key::from_hex(&self.announcements)?,
        })
    }

    /// Writes the plan to `path`, readable by this user only, whole or not at all (written
    /// aside, then renamed).
    pub fn write(&self, path: &Path) -> Result<(), PlanError> {
        let io = |source| PlanError::Io {
            path: path.to_path_buf(),
            source,
        };
        let aside = path.with_extension("part");
        let text = serde_json::to_vec(self).expect("a plan is JSON");
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .mode(0o600)
            .open(&aside)
            .map_err(io)?;
        f.write_all(&text).map_err(io)?;
        f.sync_all().map_err(io)?;
        std::fs::rename(&aside, path).map_err(io)
    }

    /// Reads and checks a plan.
    pub fn read(path: &Path) -> Result<HostPlan, PlanError> {
        let text = std::fs::read(path).map_err(|source| PlanError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let invalid = |field: &str, why: String| PlanError::Invalid {
            path: path.to_path_buf(),
            field: field.into(),
            why,
        };
        let plan: HostPlan =
            serde_json::from_slice(&text).map_err(|e| invalid("(file)", e.to_string()))?;
        if plan.run_id().is_none() {
            return Err(invalid("run", format!("expected hex, got {:?}", plan.run)));
        }
        if plan.host >= plan.hosts {
            let why = format!("expected below hosts = {}, got {}", plan.hosts, plan.host);
            return Err(invalid("host", why));
        }
        if plan.key().is_none() || Key::from_hex(&plan.announcements).is_none() {
            return Err(invalid("host_key", "expected 64 hex digits".into()));
        }
        let served = plan.served();
        let contiguous = (plan.robots_here.iter().zip(served.clone())).all(|(r, id)| r.id == id);
        if !contiguous || served.end as usize > plan.robots {
            let why = format!("expected contiguous ids below {}", plan.robots);
            return Err(invalid("robots_here", why));
        }
        if let Some(r) = plan
            .robots_here
            .iter()
            .find(|r| plan.credentials(r).is_none())
        {
            let why = format!("robot {}: expected 64 hex digits", r.id);
            return Err(invalid("robots_here[*].key", why));
        }
        Ok(plan)
    }
}

/// The ids of host `h` of `hosts` in a run of `robots`: contiguous blocks, the first
/// `robots % hosts` hosts one robot more.
pub fn block(robots: usize, hosts: u32, h: u32) -> std::ops::Range<u32> {
    let (per, extra) = (robots / hosts as usize, robots % hosts as usize);
    let start = h as usize * per + (h as usize).min(extra);
    let len = per + usize::from((h as usize) < extra);
    start as u32..(start + len) as u32
}

/// Where host `h`'s plan of run `run` goes in `dir`.
pub fn plan_path(dir: &Path, run: u64, h: u32) -> PathBuf {
    dir.join(format!("{run:016x}-host-{h}.json"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn plan() -> HostPlan {
        let key = "ab".repeat(32);
        HostPlan {
            run: "00000000000000ff".into(),
            host: 1,
            hosts: 2,
            robots: 10,
            tasks: 2,
            traits: 3,
            connect: "tcp/127.0.0.1:7447".into(),
            zenoh_config: None,
            host_key: key.clone(),
            announcements: key.clone(),
            robots_here: (5..10)
                .map(|id| PlannedRobot {
                    id,
                    args: vec!["--robot".into(), id.to_string()],
                    key: key.clone(),
                })
                .collect(),
        }
    }

    #[test]
    fn a_plan_reads_back_as_written_for_its_user_only_and_a_bad_one_names_its_field() {
        let dir = std::env::temp_dir().join(format!("rata-plan-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = plan_path(&dir, 0xff, 1);
        plan().write(&path).unwrap();
        assert_eq!(HostPlan::read(&path).unwrap(), plan());
        let mode = std::fs::metadata(&path).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        assert_eq!(plan().served(), 5..10);
        let field = |p: HostPlan| {
            p.write(&path).unwrap();
            match HostPlan::read(&path) {
                Err(PlanError::Invalid { field, .. }) => field,
                other => panic!("{other:?}"),
            }
        };
        assert_eq!(field(HostPlan { host: 2, ..plan() }), "host");
        assert_eq!(
            field(HostPlan {
                run: "xyz".into(),
                ..plan()
            }),
            "run"
        );
        assert_eq!(
            field(HostPlan {
                host_key: "00".into(),
                ..plan()
            }),
            "host_key"
        );
        let mut gap = plan();
        gap.robots_here[2].id = 9;
        assert_eq!(field(gap), "robots_here");
        assert_eq!(
            field(HostPlan {
                robots: 9,
                ..plan()
            }),
            "robots_here"
        );
        let mut bad_key = plan();
        bad_key.robots_here[0].key = "no".into();
        assert_eq!(field(bad_key), "robots_here[*].key");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn blocks_cover_the_swarm_once_in_order() {
        for (robots, hosts) in [(10, 3), (9, 3), (2, 2), (10_000, 5), (7, 7)] {
            let blocks: Vec<_> = (0..hosts).map(|h| block(robots, hosts, h)).collect();
            assert_eq!(blocks[0].start, 0);
            assert!(blocks.windows(2).all(|w| w[0].end == w[1].start));
            assert_eq!(blocks.last().unwrap().end as usize, robots);
            let (least, most) = (
                blocks.iter().map(|b| b.len()).min(),
                blocks.iter().map(|b| b.len()).max(),
            );
            assert!(most.unwrap() - least.unwrap() <= 1);
        }
        assert_eq!(block(10, 3, 0), 0..4);
        assert_eq!(block(10, 3, 2), 7..10);
    }
}
