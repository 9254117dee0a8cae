//! Human-readable tables of allocations and references.

use rata_proto::model::{Assignment, Scenario};
use rata_solvers::bound::Bound;
use rata_solvers::reference::Reference;

pub fn reference_line(r: &Reference, min_log_success: f64) -> String {
    let ratio = r.ratio(min_log_success);
    match r {
        Reference::Optimum(s) => format!(
            "optimum     {} (exact){}",
            prob(s.min_success()),
            ratio.map_or(String::new(), |x| format!("; ratio {x:.4}"))
        ),
        Reference::Bound(b) => format!(
            "bound       {} on the optimum (certified, {}; exact is beyond the budget; \
             an allocation reaches {}){}{}",
            prob(b.min_log_success.exp()),
            Bound::METHOD,
            prob(b.reached.exp()),
            ratio.map_or(String::new(), |x| format!("; ratio at least {x:.4}")),
            if b.reached > min_log_success {
                format!(
                    "\nbetter      the bound's own allocation reaches {}, above the {} shown here \
                     (the figures above are the method's)",
                    prob(b.reached.exp()),
                    prob(min_log_success.exp())
                )
            } else {
                String::new()
            }
        ),
    }
}

/// A name as the terminal may show it: control characters escaped (a scenario's names are
/// the user's input, and a raw escape sequence would reach the terminal).
pub fn name(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

pub fn describe(scenario: &Scenario) -> String {
    format!(
        "{} ({} species, {} robots, {} traits, {} tasks; {} variance)",
        name(&scenario.name),
        scenario.num_species(),
        scenario.num_robots(),
        scenario.num_traits(),
        scenario.num_tasks(),
        scenario.variance_model
    )
}

/// Allocation table: a row per task with its coalition and extra columns.
pub fn allocation_table(
    scenario: &Scenario,
    x: &Assignment,
    extra_heads: &[&str],
    extra: &[Vec<String>],
) -> String {
    let mut head = vec!["task".to_string()];
    head.extend(scenario.species.iter().map(|s| name(&s.name)));
    head.extend(extra_heads.iter().map(|s| s.to_string()));
    let mut rows = vec![head];
    for (m, task) in scenario.tasks.iter().enumerate() {
        let mut row = vec![name(&task.name)];
        row.extend((0..scenario.num_species()).map(|s| x.get(m, s).to_string()));
        row.extend(extra.get(m).cloned().unwrap_or_default());
        rows.push(row);
    }
    let mut unused = vec!["(unassigned)".to_string()];
    unused.extend(
        scenario
            .species
            .iter()
            .enumerate()
            .map(|(s, sp)| (sp.count - x.used(s)).to_string()),
    );
    rows.push(unused);
    table(&rows)
}

/// Left-aligned first column, right-aligned others.
pub fn table(rows: &[Vec<String>]) -> String {
    let cols = rows.iter().map(Vec::len).max().unwrap_or(0);
    let width: Vec<usize> = (0..cols)
        .map(|c| {
            rows.iter()
                .filter_map(|r| r.get(c))
                .map(|s| s.chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    for row in rows {
        let cells: Vec<String> = row
            .iter()
            .enumerate()
            .map(|(c, s)| {
                if c == 0 {
                    format!("{s:<w$}", w = width[c])
                } else {
                    format!("{s:>w$}", w = width[c])
                }
            })
            .collect();
        out.push_str(cells.join("  ").trim_end());
        out.push('\n');
    }
    out
}

pub fn prob(p: f64) -> String {
    format!("{p:.4}")
}

pub fn log(l: f64) -> String {
    if l == f64::NEG_INFINITY {
        "-inf".to_string()
    } else {
        format!("{l:.4e}")
    }
}
