//! What a robot knows of itself: its true traits, sampled from its species, and its belief.

use crate::coalition::Belief;
use crate::model::Species;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use std::fmt;
use std::str::FromStr;

/// What robots know of their own traits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Knowledge {
    /// The belief is the species distribution (the paper's setting).
    Prior,
    /// The robot measured itself with Gaussian noise of this standard deviation; its belief
    /// is the posterior given the species prior and that measurement.
    Measured {
        /// The noise's standard deviation, the same for every trait.
        obs_noise: f64,
    },
}

impl Knowledge {
    /// `prior` or `measured`.
    pub fn name(&self) -> &'static str {
        match self {
            Knowledge::Prior => "prior",
            Knowledge::Measured { .. } => "measured",
        }
    }
}

impl fmt::Display for Knowledge {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// `prior` or `measured` (the noise comes separately).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KnowledgeKind {
    /// The species' prior.
    Prior,
    /// A noisy measurement of its own traits.
    Measured,
}

impl FromStr for KnowledgeKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "prior" => Ok(KnowledgeKind::Prior),
            "measured" => Ok(KnowledgeKind::Measured),
            _ => Err(format!("unknown knowledge {s:?} (prior or measured)")),
        }
    }
}

/// The largest self-measurement noise accepted: its square must stay finite (past it the
/// posterior would be inf/inf).
pub const MAX_OBS_NOISE: f64 = 1e6;

/// `--obs-noise` is finite, > 0 and at most `MAX_OBS_NOISE`.
pub fn check_obs_noise(obs_noise: f64) -> Result<(), String> {
    if !(obs_noise.is_finite() && obs_noise > 0.0 && obs_noise <= MAX_OBS_NOISE) {
        return Err(format!(
            "must be finite, > 0 and at most {MAX_OBS_NOISE:e}, got {}",
            crate::model::show(obs_noise)
        ));
    }
    Ok(())
}

/// A robot's own stream of randomness: the run's seed mixed with its id (splitmix64), so
/// every transport and every process scheduling gives each robot the same traits.
pub fn robot_seed(seed: u64, robot: u32) -> u64 {
    let mut z = seed ^ (robot as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Samples a robot's true traits (clamped at 0: no robot carries negative water) and forms
/// its belief.
pub fn sample_robot(
    species: &Species,
    species_index: u16,
    knowledge: Knowledge,
    seed: u64,
) -> (Belief, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let truth: Vec<f64> = species
        .mean
        .iter()
        .zip(&species.variance)
        .map(|(m, v)| {
            let e: f64 = StandardNormal.sample(&mut rng);
            (m + v.sqrt() * e).max(0.0)
        })
        .collect();
    let belief = match knowledge {
        Knowledge::Prior => Belief {
            species: species_index,
            mean: species.mean.clone(),
            variance: species.variance.clone(),
        },
        Knowledge::Measured { obs_noise } => {
            let prior = Belief {
                species: species_index,
                mean: species.mean.clone(),
                variance: species.variance.clone(),
            };
            observe(&prior, &truth, obs_noise, &mut rng)
        }
    };
    (belief, truth)
}

/// The belief after one more measurement of the true traits `truth`, with Gaussian noise of
/// standard deviation `noise` (drawn from `rng`): the conjugate update, `belief` the prior.
pub fn observe(belief: &Belief, truth: &[f64], noise: f64, rng: &mut StdRng) -> Belief {
    let noise_var = noise * noise;
    let (mut mean, mut variance) = (Vec::new(), Vec::new());
    for ((&m, &v), &t) in belief.mean.iter().zip(&belief.variance).zip(truth) {
        let e: f64 = StandardNormal.sample(rng);
        let observed = t + noise * e;
        // Gaussian prior N(m, v), observation N(t, noise_var).
        let gain = v / (v + noise_var);
        mean.push((m + gain * (observed - m)).max(0.0));
        variance.push(v * noise_var / (v + noise_var));
    }
    Belief {
        species: belief.species,
        mean,
        variance,
    }
}

/// The randomness of a robot's `index`-th observation during a mission: its own stream
/// (`robot_seed`) mixed with the index, so each observation is new and the same on every
/// run and transport.
pub fn observation_rng(robot_seed: u64, index: u32) -> StdRng {
    StdRng::seed_from_u64(self::robot_seed(robot_seed ^ 0x6f62_7365_7276_6500, index))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn species() -> Species {
        Species {
            name: "s".into(),
            count: 1,
            mean: vec![2.0, 1.0],
            variance: vec![0.5, 1.0],
        }
    }

    #[test]
    fn posterior_tends_to_prior_and_to_truth() {
        let (wide, _) = sample_robot(&species(), 0, Knowledge::Measured { obs_noise: 1e4 }, 3);
        assert!((wide.mean[0] - 2.0).abs() < 1e-3 && (wide.variance[0] - 0.5).abs() < 1e-3);
        let (sharp, truth) =
            sample_robot(&species(), 0, Knowledge::Measured { obs_noise: 1e-4 }, 3);
        assert!((sharp.mean[0] - truth[0]).abs() < 1e-3 && sharp.variance[0] < 1e-6);
        let (prior, truth2) = sample_robot(&species(), 0, Knowledge::Prior, 3);
        assert_eq!(prior.mean, species().mean);
        assert_eq!(truth, truth2, "the truth does not depend on the knowledge");
    }

    #[test]
    fn observations_narrow_the_belief_towards_the_truth() {
        let truth = vec![2.7, 0.4];
        let mut belief = Belief {
            species: 0,
            mean: species().mean,
            variance: species().variance,
        };
        for k in 0..200 {
            let next = observe(&belief, &truth, 0.5, &mut observation_rng(11, k));
            assert!(next.variance[0] < belief.variance[0]);
            belief = next;
        }
        // 200 observations of noise 0.25 (variance): posterior variance about 0.25 / 200.
        assert!(belief.variance[0] < 0.0013 && belief.variance[0] > 0.0012);
        assert!((belief.mean[0] - 2.7).abs() < 0.15, "{}", belief.mean[0]);
        let once = |k| observe(&belief, &truth, 0.5, &mut observation_rng(11, k));
        assert_ne!(once(1).mean, once(2).mean, "each observation is new");
        assert_eq!(once(1), once(1), "and the same every time");
    }

    #[test]
    fn seeds_differ_per_robot_and_are_fixed_forever() {
        assert_ne!(robot_seed(1, 0), robot_seed(1, 1));
        assert_ne!(robot_seed(1, 0), robot_seed(2, 0));
        // splitmix64 of the mixed seed: a change here changes every robot's traits.
        assert_eq!(robot_seed(9, 4), 0xed86_7dfa_e92c_6993);
    }

    #[test]
    fn obs_noise_is_bounded() {
        assert!(check_obs_noise(0.5).is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e7] {
            assert!(check_obs_noise(bad).is_err(), "{bad}");
        }
    }
}
