//! The floor of a swarm's start-up: spawning and reaping as many processes as the swarm has
//! robots, one after another as the auctioneer spawns them, measured in the same sweep as the
//! swarm. Two floors: a bare process (`true`, nothing loaded but the C runtime) and the
//! robot's own binary exiting at once (`rata-agent --version`: its loading, dynamic linking
//! and argument parsing, which every robot pays before it does anything of its own).

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Instant;

/// A bare process: does nothing and exits 0.
pub const BARE: &str = "/bin/true";

/// Seconds to spawn `n` processes of `program` with `args`, then reap them all. Every child
/// spawned is reaped whatever happens; a spawn that fails, or a child that exits non-zero,
/// is an error naming the program.
pub fn floor(program: &Path, args: &[&str], n: u32) -> Result<f64, String> {
    let start = Instant::now();
    let mut children: Vec<Child> = Vec::with_capacity(n as usize);
    let mut failure = None;
    for _ in 0..n {
        match Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
        {
            Ok(child) => children.push(child),
            Err(e) => {
                failure = Some(format!("spawn {}: {e}", program.display()));
                break;
            }
        }
    }
    for child in &mut children {
        match child.wait() {
            Ok(status) if !status.success() && failure.is_none() => {
                failure = Some(format!(
                    "{} {}: {status}",
                    program.display(),
                    args.join(" ")
                ));
            }
            Err(e) if failure.is_none() => {
                failure = Some(format!("wait for {}: {e}", program.display()));
            }
            _ => {}
        }
    }
    match failure {
        Some(f) => Err(f),
        None => Ok(start.elapsed().as_secs_f64()),
    }
}

/// Both floors for `n` robots whose binary is `agent`: (bare, agent).
pub fn floors(agent: &Path, n: u32) -> Result<(f64, f64), String> {
    Ok((
        floor(Path::new(BARE), &[], n)?,
        floor(agent, &["--version"], n)?,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_floor_spawns_and_reaps_every_process_and_says_which_failed() {
        assert!(floor(Path::new(BARE), &[], 20).is_ok());
        let e = floor(Path::new("/bin/false"), &[], 3).unwrap_err();
        assert!(e.contains("/bin/false"), "{e}");
        let e = floor(Path::new("/nonexistent/rata-agent"), &[], 3).unwrap_err();
        assert!(e.starts_with("spawn /nonexistent/rata-agent"), "{e}");
    }
}
