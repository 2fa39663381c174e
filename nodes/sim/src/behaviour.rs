//! How people treat the robot: HuNavSim's behaviour set on top of the social force model.
//!
//! Every person has a [`Behaviour`], drawn by seed from the crowd's mix
//! (`crowd.behaviours: {regular: 0.6, distracted: 0.2, ...}`) unless the scene names one for
//! its route, and a reaction factor: how strongly they are pushed away by the robot, drawn from
//! a log-normal distribution of mean 1 (`crowd.robot_reaction_log_std`; 0: all alike).
//!
//! - `regular`: the social force model as calibrated (HM95 plus the robot's repulsion).
//! - `distracted`: does not see the robot until it is within `distracted_notice_m` of them
//!   (looking at a phone), and then only bounces off it, without sliding round.
//! - `curious`: walks up to the robot once it is within `curious_range_m`, stops
//!   `curious_stop_distance_m` from it, looks for `curious_linger_s`, then goes on their way.
//! - `scared`: keeps a wide berth: the robot's repulsion `scared_strength_factor` times stronger
//!   and `scared_range_factor` times longer-reaching.
//! - `slow`: walks at `slow_speed_factor` times the speed they would have had.
//!
//! Draws come from their own random stream, so a crowd of regular people with identical
//! reactions (the defaults) is the very crowd of before behaviours existed, to the bit.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use swan_common::params::{Violation, check_range};

/// What a person does about the robot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Behaviour {
    #[default]
    Regular,
    Distracted,
    Curious,
    Scared,
    Slow,
}

impl Behaviour {
    pub const ALL: [Behaviour; 5] = [
        Behaviour::Regular,
        Behaviour::Distracted,
        Behaviour::Curious,
        Behaviour::Scared,
        Behaviour::Slow,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Behaviour::Regular => "regular",
            Behaviour::Distracted => "distracted",
            Behaviour::Curious => "curious",
            Behaviour::Scared => "scared",
            Behaviour::Slow => "slow",
        }
    }
}

/// Shares of each behaviour in a crowd (relative weights; they need not sum to 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BehaviourMix {
    pub regular: f64,
    pub distracted: f64,
    pub curious: f64,
    pub scared: f64,
    pub slow: f64,
}

impl Default for BehaviourMix {
    fn default() -> Self {
        Self {
            regular: 1.0,
            distracted: 0.0,
            curious: 0.0,
            scared: 0.0,
            slow: 0.0,
        }
    }
}

impl BehaviourMix {
    fn share(&self, b: Behaviour) -> f64 {
        match b {
            Behaviour::Regular => self.regular,
            Behaviour::Distracted => self.distracted,
            Behaviour::Curious => self.curious,
            Behaviour::Scared => self.scared,
            Behaviour::Slow => self.slow,
        }
    }

    pub fn check(&self) -> Result<(), Violation> {
        for b in Behaviour::ALL {
            check_range(b.name(), self.share(b), 0.0, 1e6)?;
        }
        let total: f64 = Behaviour::ALL.iter().map(|b| self.share(*b)).sum();
        if total <= 0.0 {
            return Err(Violation {
                key: "regular".into(),
                value: "0".into(),
                allowed: "shares that sum to more than 0".into(),
            });
        }
        Ok(())
    }

    /// The behaviour at `u` in [0, 1) of the cumulative shares.
    pub fn pick(&self, u: f64) -> Behaviour {
        let total: f64 = Behaviour::ALL.iter().map(|b| self.share(*b)).sum();
        let mut acc = 0.0;
        for b in Behaviour::ALL {
            acc += self.share(b) / total;
            if u < acc && self.share(b) > 0.0 {
                return b;
            }
        }
        // Rounding at the top end: the last behaviour with a share.
        Behaviour::ALL
            .iter()
            .rev()
            .copied()
            .find(|b| self.share(*b) > 0.0)
            .unwrap_or_default()
    }
}

/// A curious person's progress towards the robot.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Curiosity {
    /// Not (yet) interested: walks their route.
    #[default]
    Idle,
    /// Walking up to the robot.
    Approaching,
    /// Standing near it, seconds left.
    Lingering { left_s: f64 },
    /// Has looked; walks their route from now on.
    Satisfied,
}

/// A reaction factor of mean 1: `exp(sigma n - sigma^2 / 2)`, `n` standard normal.
pub fn draw_reaction(log_std: f64, rng: &mut impl Rng) -> f64 {
    if log_std == 0.0 {
        return 1.0;
    }
    let n: f64 = StandardNormal.sample(rng);
    (log_std * n - 0.5 * log_std * log_std).exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_mix_is_drawn_in_its_shares() {
        let mix = BehaviourMix {
            regular: 0.6,
            distracted: 0.2,
            curious: 0.0,
            scared: 0.1,
            slow: 0.1,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut counts = [0usize; 5];
        for _ in 0..20_000 {
            let b = mix.pick(rng.random());
            counts[Behaviour::ALL
                .iter()
                .position(|x| *x == b)
                .expect("a behaviour")] += 1;
        }
        let f = |k: usize| counts[k] as f64 / 20_000.0;
        assert!(
            (f(0) - 0.6).abs() < 0.02 && (f(1) - 0.2).abs() < 0.02,
            "{counts:?}"
        );
        assert_eq!(counts[2], 0);
        assert!(
            (f(3) - 0.1).abs() < 0.02 && (f(4) - 0.1).abs() < 0.02,
            "{counts:?}"
        );
        // The top end never falls through to a behaviour without a share.
        assert_eq!(mix.pick(1.0 - 1e-17), Behaviour::Slow);
        let only = BehaviourMix {
            regular: 0.0,
            curious: 2.0,
            ..BehaviourMix::default()
        };
        assert_eq!(only.pick(0.0), Behaviour::Curious);
        assert_eq!(only.pick(0.999_999), Behaviour::Curious);
    }

    #[test]
    fn a_mix_without_shares_or_with_negative_ones_is_refused() {
        let none = BehaviourMix {
            regular: 0.0,
            ..BehaviourMix::default()
        };
        assert!(none.check().is_err());
        let negative = BehaviourMix {
            scared: -0.1,
            ..BehaviourMix::default()
        };
        assert_eq!(negative.check().expect_err("negative share").key, "scared");
    }

    #[test]
    fn reactions_have_mean_one_and_the_asked_spread() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        assert_eq!(draw_reaction(0.0, &mut rng), 1.0);
        let v: Vec<f64> = (0..50_000).map(|_| draw_reaction(0.5, &mut rng)).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let log_std = {
            let l: Vec<f64> = v.iter().map(|x| x.ln()).collect();
            let m = l.iter().sum::<f64>() / l.len() as f64;
            (l.iter().map(|x| (x - m).powi(2)).sum::<f64>() / l.len() as f64).sqrt()
        };
        assert!((mean - 1.0).abs() < 0.02, "{mean}");
        assert!((log_std - 0.5).abs() < 0.01, "{log_std}");
        assert!(v.iter().all(|x| *x > 0.0));
    }
}
