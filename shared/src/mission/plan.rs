//! Resolving a mission's events against the swarm as it will stand: the robots each loss
//! takes (chosen by the seed), and the tasks after each revision. Every field is checked
//! here, so a mission that plans plays.

use super::file::RawEvent;
use super::{Change, How, MAX_EVENTS, MissionError, Plan, Step, When, invalid};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rata_proto::model::{Scenario, Task};
use rata_solvers::scenario::MAX_DIMENSION;
use rata_solvers::scenario::ScenarioError;

/// The swarm as the events leave it: who is left, and the tasks.
struct Swarm {
    species_of: Vec<u16>,
    alive: Vec<bool>,
    situation: Scenario,
}

impl Swarm {
    fn live(&self) -> impl Iterator<Item = u32> + '_ {
        (0..self.alive.len())
            .filter(|&i| self.alive[i])
            .map(|i| i as u32)
    }

    /// The situation's species counts: the robots alive.
    fn recount(&mut self) {
        let alive = &self.alive;
        self.situation = super::recounted(&self.situation, &self.species_of, |i| alive[i]);
    }

    fn live_of(&self, species: u16) -> Vec<u32> {
        self.live()
            .filter(|&i| self.species_of[i as usize] == species)
            .collect()
    }
}

/// The fields each kind of event may have (besides `kind` and `at_ms`).
fn fields_of(kind: &str) -> Option<&'static [&'static str]> {
    Some(match kind {
        "lose" => &["how", "robots", "species", "count", "fraction"],
        "join" => &["species", "count"],
        "observe" => &["robots", "species", "count", "fraction", "noise"],
        "require" => &["task", "trait", "value"],
        "add_task" => &["task", "requirement"],
        "remove_task" => &["task"],
        _ => return None,
    })
}

/// Resolves `events` in order against `scenario`'s swarm (robots numbered species by
/// species), choosing robots by `seed`: the steps, and the species of every robot the
/// mission ever has.
pub(super) fn plan_events(
    scenario: &Scenario,
    seed: u64,
    events: &[RawEvent],
) -> Result<(Vec<Step>, Vec<u16>), MissionError> {
    let species_of = crate::swarm::species_of(scenario);
    let mut swarm = Swarm {
        alive: vec![true; species_of.len()],
        species_of,
        situation: scenario.clone(),
    };
    let mut last_at = 0;
    let mut steps = Vec::with_capacity(events.len());
    for (index, e) in events.iter().enumerate() {
        let field = |f: &str| format!("event[{index}] ({}).{f}", e.kind);
        let allowed = fields_of(&e.kind).ok_or_else(|| {
            invalid(
                format!("event[{index}].kind"),
                format!(
                    "unknown kind {:?} (lose, join, observe, require, add_task or remove_task)",
                    e.kind
                ),
            )
        })?;
        if let Some(f) = present(e).into_iter().find(|f| !allowed.contains(f)) {
            return Err(invalid(
                field(f),
                format!("{} {} event has no field {f}", article(&e.kind), e.kind),
            ));
        }
        let when = match e.at_ms {
            None => When::Settled,
            Some(ms)
                if ms < last_at as i64 || ms > crate::swarm::MAX_DURATION.as_millis() as i64 =>
            {
                return Err(invalid(
                    field("at_ms"),
                    format!("must be from {last_at} (the previous event's) to a day, got {ms}"),
                ));
            }
            Some(ms) => {
                last_at = ms as u64;
                When::AtMs(ms as u64)
            }
        };
        let rng_seed = seed ^ (index as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        let (label, change) = match e.kind.as_str() {
            "lose" => lose(&mut swarm, e, &field, rng_seed)?,
            "join" => join(&mut swarm, e, &field)?,
            "observe" => observe(&swarm, e, &field, rng_seed)?,
            "require" => require(&mut swarm, e, &field)?,
            "add_task" => add_task(&mut swarm, e, &field)?,
            _ => remove_task(&mut swarm, e, &field)?,
        };
        steps.push(Step {
            index,
            kind: fields_kind(&e.kind),
            label,
            when,
            change,
            situation: swarm.situation.clone(),
        });
    }
    Ok((steps, swarm.species_of))
}

/// "a" or "an", before `word`.
fn article(word: &str) -> &'static str {
    match word.chars().next() {
        Some('a' | 'e' | 'i' | 'o' | 'u') => "an",
        _ => "a",
    }
}

fn fields_kind(kind: &str) -> &'static str {
    match kind {
        "lose" => "lose",
        "join" => "join",
        "observe" => "observe",
        "require" => "require",
        "add_task" => "add_task",
        _ => "remove_task",
    }
}

/// The fields an event sets, besides its kind and time.
fn present(e: &RawEvent) -> Vec<&'static str> {
    let set = [
        ("how", e.how.is_some()),
        ("robots", e.robots.is_some()),
        ("species", e.species.is_some()),
        ("count", e.count.is_some()),
        ("fraction", e.fraction.is_some()),
        ("task", e.task.is_some()),
        ("trait", e.trait_name.is_some()),
        ("value", e.value.is_some()),
        ("requirement", e.requirement.is_some()),
        ("noise", e.noise.is_some()),
    ];
    set.into_iter()
        .filter(|(_, s)| *s)
        .map(|(f, _)| f)
        .collect()
}

fn lose(
    swarm: &mut Swarm,
    e: &RawEvent,
    field: &dyn Fn(&str) -> String,
    rng_seed: u64,
) -> Result<(String, Change), MissionError> {
    let how = match e.how.as_deref() {
        None | Some("killed") => How::Killed,
        Some("leaving") => How::Leaving,
        Some(other) => {
            return Err(invalid(
                field("how"),
                format!("killed or leaving, got {other:?}"),
            ));
        }
    };
    let robots = chosen(swarm, e, field, rng_seed)?;
    if robots.len() == swarm.live().count() {
        return Err(invalid(
            field(if e.robots.is_some() {
                "robots"
            } else {
                "count"
            }),
            format!(
                "would lose all {} robots left: a mission keeps one",
                robots.len()
            ),
        ));
    }
    for &r in &robots {
        swarm.alive[r as usize] = false;
    }
    swarm.recount();
    let how_word = if how == How::Killed {
        "killed"
    } else {
        "leaving"
    };
    let label = format!("lose {} robots ({how_word})", robots.len());
    Ok((label, Change::Lose { robots, how }))
}

/// The species named `name`, or an error naming the event's `species` field.
fn species_index(
    swarm: &Swarm,
    name: &str,
    field: &dyn Fn(&str) -> String,
) -> Result<usize, MissionError> {
    let species = &swarm.situation.species;
    species
        .iter()
        .position(|sp| sp.name == name)
        .ok_or_else(|| {
            let names: Vec<&str> = species.iter().map(|sp| sp.name.as_str()).collect();
            invalid(
                field("species"),
                format!("unknown species {name:?} (species are {names:?})"),
            )
        })
}

/// New robots of a species: the next ids, past every robot the mission has had.
fn join(
    swarm: &mut Swarm,
    e: &RawEvent,
    field: &dyn Fn(&str) -> String,
) -> Result<(String, Change), MissionError> {
    let name = e
        .species
        .as_deref()
        .ok_or_else(|| invalid(field("species"), "missing"))?;
    let species = species_index(swarm, name, field)?;
    let most = crate::swarm::MAX_ROBOTS as usize - swarm.alive.len();
    let count = e.count.ok_or_else(|| invalid(field("count"), "missing"))?;
    if most == 0 {
        return Err(invalid(
            field("count"),
            format!(
                "no robot can join: the mission has had {} robots (lost ones included), the most it may",
                crate::swarm::MAX_ROBOTS
            ),
        ));
    }
    if count < 1 || count as usize > most {
        return Err(invalid(
            field("count"),
            format!(
                "must be 1 to {most} (a mission has at most {} robots, lost ones included), got {count}",
                crate::swarm::MAX_ROBOTS
            ),
        ));
    }
    let first = swarm.alive.len() as u32;
    let robots: Vec<u32> = (first..first + count as u32).collect();
    swarm
        .species_of
        .extend(std::iter::repeat_n(species as u16, count as usize));
    swarm
        .alive
        .extend(std::iter::repeat_n(true, count as usize));
    swarm.recount();
    Ok((
        format!("join {count} robots of {name}"),
        Change::Join { robots },
    ))
}

/// Robots measure their own traits once more: those named as a loss names them, or every
/// robot left (of `species`, if given). Their beliefs become individual, so the variance
/// model must be independent, as for `--knowledge measured`.
fn observe(
    swarm: &Swarm,
    e: &RawEvent,
    field: &dyn Fn(&str) -> String,
    rng_seed: u64,
) -> Result<(String, Change), MissionError> {
    let noise = e.noise.ok_or_else(|| invalid(field("noise"), "missing"))?;
    rata_proto::knowledge::check_obs_noise(noise).map_err(|why| invalid(field("noise"), why))?;
    if swarm.situation.variance_model != rata_proto::model::VarianceModel::Independent {
        return Err(invalid(
            field("kind"),
            "needs variance_model = \"independent\" (robots of a correlated species share one draw), got \"correlated\"",
        ));
    }
    let named = e.robots.is_some() || e.count.is_some() || e.fraction.is_some();
    let robots = match (&e.species, named) {
        (_, true) => chosen(swarm, e, field, rng_seed)?,
        (Some(name), false) => swarm.live_of(species_index(swarm, name, field)? as u16),
        (None, false) => swarm.live().collect(),
    };
    let label = format!(
        "observe {} robots (noise {})",
        robots.len(),
        rata_proto::model::show(noise)
    );
    Ok((label, Change::Observe { robots, noise }))
}

/// The robots a loss names: by id, N of a species, N of any, or a fraction of those left.
fn chosen(
    swarm: &Swarm,
    e: &RawEvent,
    field: &dyn Fn(&str) -> String,
    rng_seed: u64,
) -> Result<Vec<u32>, MissionError> {
    let selectors = [e.robots.is_some(), e.count.is_some(), e.fraction.is_some()];
    if selectors.iter().filter(|s| **s).count() != 1 {
        return Err(invalid(
            field("robots"),
            "name the robots one way: robots = [ids], count = N (with species = \"name\" or not), or fraction = F",
        ));
    }
    if let Some(ids) = &e.robots {
        return by_id(swarm, ids, field);
    }
    let pool = match &e.species {
        None => swarm.live().collect::<Vec<_>>(),
        Some(name) => swarm.live_of(species_index(swarm, name, field)? as u16),
    };
    let count = match (e.count, e.fraction) {
        (Some(n), _) if n < 1 || n as usize > pool.len() => {
            return Err(invalid(
                field("count"),
                format!("must be 1 to the {} robots left there, got {n}", pool.len()),
            ));
        }
        (Some(n), _) => n as usize,
        (_, Some(f)) if !(f > 0.0 && f < 1.0) => {
            return Err(invalid(
                field("fraction"),
                format!("must be more than 0 and less than 1, got {f}"),
            ));
        }
        (_, Some(f)) => ((f * pool.len() as f64).round() as usize).max(1),
        _ => unreachable!("one selector"),
    };
    let mut rng = StdRng::seed_from_u64(rng_seed);
    let picked = rand::seq::index::sample(&mut rng, pool.len(), count);
    let mut robots: Vec<u32> = picked.into_iter().map(|k| pool[k]).collect();
    robots.sort_unstable();
    Ok(robots)
}

fn by_id(
    swarm: &Swarm,
    ids: &[i64],
    field: &dyn Fn(&str) -> String,
) -> Result<Vec<u32>, MissionError> {
    let n = swarm.alive.len();
    if ids.is_empty() {
        return Err(invalid(field("robots"), "must list at least one robot"));
    }
    let mut robots = Vec::with_capacity(ids.len());
    for (k, &id) in ids.iter().enumerate() {
        let at = format!("{}[{k}]", field("robots"));
        if id < 0 || id as usize >= n {
            return Err(invalid(
                at,
                format!("no robot {id} (robots are 0 to {})", n - 1),
            ));
        }
        if !swarm.alive[id as usize] {
            return Err(invalid(at, format!("robot {id} is lost already")));
        }
        robots.push(id as u32);
    }
    robots.sort_unstable();
    if robots.windows(2).any(|w| w[0] == w[1]) {
        return Err(invalid(field("robots"), "names a robot twice"));
    }
    Ok(robots)
}

fn task_index(
    swarm: &Swarm,
    e: &RawEvent,
    field: &dyn Fn(&str) -> String,
) -> Result<usize, MissionError> {
    let name = e
        .task
        .as_deref()
        .ok_or_else(|| invalid(field("task"), "missing"))?;
    let tasks = &swarm.situation.tasks;
    tasks.iter().position(|t| t.name == name).ok_or_else(|| {
        let names: Vec<&str> = tasks.iter().map(|t| t.name.as_str()).collect();
        invalid(
            field("task"),
            format!("no task {name:?} now (tasks are {names:?})"),
        )
    })
}

fn trait_index(sc: &Scenario, name: &str, field: &str) -> Result<usize, MissionError> {
    sc.traits.iter().position(|t| t == name).ok_or_else(|| {
        invalid(
            field,
            format!("unknown trait {name:?} (traits are {:?})", sc.traits),
        )
    })
}

/// A scenario check's failure as the mission field's.
fn at_field(field: &str, e: ScenarioError) -> MissionError {
    match e {
        ScenarioError::Invalid { message, .. } => invalid(field, message),
        other => invalid(field, other.to_string()),
    }
}

fn number(field: &str, v: f64) -> Result<f64, MissionError> {
    rata_solvers::scenario::check_number(field, v).map_err(|e| at_field(field, e))?;
    Ok(v)
}

fn identity(tasks: usize) -> Vec<Option<usize>> {
    (0..tasks).map(Some).collect()
}

fn require(
    swarm: &mut Swarm,
    e: &RawEvent,
    field: &dyn Fn(&str) -> String,
) -> Result<(String, Change), MissionError> {
    let m = task_index(swarm, e, field)?;
    let name = e
        .trait_name
        .as_deref()
        .ok_or_else(|| invalid(field("trait"), "missing"))?;
    let u = trait_index(&swarm.situation, name, &field("trait"))?;
    let value = e.value.ok_or_else(|| invalid(field("value"), "missing"))?;
    let value = number(&field("value"), value)?;
    let task = &mut swarm.situation.tasks[m];
    task.requirement[u] = Some(value);
    let label = format!(
        "require {} {name} >= {}",
        task.name,
        rata_solvers::scenario::show(value)
    );
    let tasks = swarm.situation.num_tasks();
    Ok((
        label,
        Change::Revise {
            task_map: identity(tasks),
        },
    ))
}

fn add_task(
    swarm: &mut Swarm,
    e: &RawEvent,
    field: &dyn Fn(&str) -> String,
) -> Result<(String, Change), MissionError> {
    let name = e
        .task
        .clone()
        .ok_or_else(|| invalid(field("task"), "missing"))?;
    let mut seen: std::collections::HashSet<String> = swarm
        .situation
        .tasks
        .iter()
        .map(|t| t.name.clone())
        .collect();
    rata_solvers::scenario::check_name(&field("task"), &name, &mut seen)
        .map_err(|e| at_field(&field("task"), e))?;
    let tasks = swarm.situation.num_tasks();
    if tasks >= MAX_DIMENSION {
        return Err(invalid(
            field("task"),
            format!("the swarm has {MAX_DIMENSION} tasks already, the most"),
        ));
    }
    let table = e.requirement.as_ref().filter(|t| !t.is_empty());
    let table =
        table.ok_or_else(|| invalid(field("requirement"), "must require at least one trait"))?;
    let mut requirement = vec![None; swarm.situation.num_traits()];
    for (t, &v) in table {
        let at = format!("{}.{t}", field("requirement"));
        let u = trait_index(&swarm.situation, t, &at)?;
        requirement[u] = Some(number(&at, v)?);
    }
    swarm.situation.tasks.push(Task {
        name: name.clone(),
        requirement,
    });
    Ok((
        format!("add task {name}"),
        Change::Revise {
            task_map: identity(tasks),
        },
    ))
}

fn remove_task(
    swarm: &mut Swarm,
    e: &RawEvent,
    field: &dyn Fn(&str) -> String,
) -> Result<(String, Change), MissionError> {
    let m = task_index(swarm, e, field)?;
    let tasks = swarm.situation.num_tasks();
    if tasks == 1 {
        return Err(invalid(
            field("task"),
            "would remove the last task: a mission keeps one",
        ));
    }
    let name = swarm.situation.tasks.remove(m).name;
    let task_map = (0..tasks)
        .map(|k| match k.cmp(&m) {
            std::cmp::Ordering::Less => Some(k),
            std::cmp::Ordering::Equal => None,
            std::cmp::Ordering::Greater => Some(k - 1),
        })
        .collect();
    Ok((format!("remove task {name}"), Change::Revise { task_map }))
}

/// The common mission: random losses (killed) in `waves` waves, each once the previous
/// repair has settled, that total `fraction` of the swarm.
pub fn attrition(
    scenario: &Scenario,
    seed: u64,
    fraction: f64,
    waves: usize,
) -> Result<Plan, MissionError> {
    let n = crate::swarm::species_of(scenario).len();
    if !(fraction > 0.0 && fraction < 1.0) {
        return Err(invalid(
            "--attrition",
            format!("must be more than 0 and less than 1, got {fraction}"),
        ));
    }
    let total = (fraction * n as f64).round() as usize;
    if !(1..=MAX_EVENTS).contains(&waves) || waves > total {
        return Err(invalid(
            "--waves",
            format!(
                "must be 1 to the {total} robots --attrition {fraction} loses (and at most {MAX_EVENTS}), got {waves}"
            ),
        ));
    }
    let lost_by = |k: usize| (total * k + waves / 2) / waves;
    let events: Vec<RawEvent> = (0..waves)
        .map(|k| RawEvent {
            kind: "lose".into(),
            how: Some("killed".into()),
            count: Some((lost_by(k + 1) - lost_by(k)) as i64),
            ..RawEvent::default()
        })
        .collect();
    let (steps, robots) = plan_events(scenario, seed, &events)?;
    Ok(Plan {
        name: format!("attrition {fraction} in {waves} waves"),
        scenario: scenario.clone(),
        seed,
        steps,
        robots,
    })
}
