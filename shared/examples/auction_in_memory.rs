//! An auction in memory: the emergency-response scenario's robots as threads talking over
//! channels, the same protocol state machines the robot processes run over iceoryx2, and
//! the allocation checked against the exact optimum.
//!
//! Run: `cargo run --release -p rata-core --example auction_in_memory`

use rata_core::swarm::{self, SwarmConfig, TransportKind};
use std::sync::atomic::AtomicBool;

fn main() -> Result<(), String> {
    let scenario = rata_solvers::scenario::emergency_response();
    let config = SwarmConfig {
        transport: TransportKind::Channels,
        ..SwarmConfig::new(scenario, 1)
    };
    // Set it (from a Ctrl-C handler, say) to stop the auction at its next round.
    let stop = AtomicBool::new(false);
    // The auction, then the references (the greedy twin, the exact optimum) within the
    // config's budget.
    let report = swarm::run(&config, &stop, &mut |_| {}).map_err(|e| e.to_string())?;
    println!("assignment  {} (tasks x species)", report.assignment);
    println!("min success {:.4}", report.min_success);
    match report.ratio_to_optimum {
        Some(r) => println!("ratio to the exact optimum {r:.4}"),
        None => println!("the optimum was not reached within the budget"),
    }
    Ok(())
}
