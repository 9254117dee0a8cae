//! `rata host`: a host's gateway in a run spread over hosts.

use crate::Failure;
use rata_core::gateway::plan::HostPlan;
use rata_core::gateway::{GatewayEnd, serve};
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(after_help = "\
Exit status: 0 when the run was dismissed and every robot of the host left; 1 when it was
stopped (the auctioneer stopped it or went away, Ctrl-C) or failed; 2 for a plan that
does not read.")]
pub struct Args {
    /// The host's plan, written by `rata run --hosts K` (its robots and their keys)
    #[arg(long)]
    plan: PathBuf,
}

pub fn run(a: Args) -> Result<(), Failure> {
    let plan = HostPlan::read(&a.plan).map_err(|e| Failure::BadInput(e.to_string()))?;
    let interrupted = crate::console::interrupted_flag()?;
    let served = serve(&plan, &crate::run::agent_path(), &interrupted);
    let robots = plan.robots_here.len();
    match served.map_err(|e| Failure::Runtime(e.to_string()))? {
        GatewayEnd::Dismissed => {
            eprintln!("rata host {}: {robots} robots served, dismissed", plan.host);
            Ok(())
        }
        GatewayEnd::Stopped(why) => Err(Failure::Runtime(format!(
            "host {}: stopped: {why}",
            plan.host
        ))),
    }
}
