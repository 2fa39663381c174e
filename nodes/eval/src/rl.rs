//! The reinforcement-learning environment: the in-process stack (`swan_stack::Stack`, with the
//! caller's weights) as a Gym-style environment, one step per policy period, with the paper's
//! reward and early termination (section III-C and IV), and a [`VecEnv`] that steps several
//! worlds on threads.
//!
//! The contract the training code (train/) and the inference node share:
//! - observation: what the `weight_policy` node builds at each policy tick (one encoder):
//!   `maps`, the [`TENSOR_LEN`] floats of [`ObservationMaps::write_tensor`] (`I_s`, `I_p`,
//!   2 x 50 x 50), and `state`, [`swan_local_maps::policy_state`] ([`STATE_LEN`]); zeros for
//!   the maps before the first ones (the first step) or while they are stale;
//! - action: [`PLANNER_ACTION_LEN`] values in [-1, 1] mapped by
//!   [`PlannerWeights::from_action`], or [`DWA_ACTION_LEN`] by [`DwaWeights::from_action`]
//!   (values outside [-1, 1] are clamped there; NaN or infinite ones are an error);
//! - reward per step: `time_step` always; `active_collision` if the robot was in contact
//!   faster than v_safe at any contact sample of the period, else `slow_collision` if in
//!   contact at all; `goal` when the goal is reached; `early_termination` when the
//!   controller failed `max_consecutive_failures` cycles in a row or the time ran out.
//!
//! [`ObservationMaps::write_tensor`]: swan_local_maps::ObservationMaps::write_tensor

use std::path::PathBuf;
use std::sync::Arc;

use swan_common::PlannerWeights;
use swan_local_maps::{STATE_LEN, TENSOR_LEN};
use swan_sim::procgen::{self, Family, ProcgenName};
use swan_sim::sim::{EpisodeStatus, Event};
use swan_stack::dwa::DwaWeights;
use swan_stack::{
    Action, Navigation, Observation, Perception, Stack, StackConfig, StackError, StackParams,
    Weights,
};

use crate::protocol::{ProtocolError, Scene, Setup, scene};

/// How many decades a weight moves over the action range (the exported model records it).
pub use swan_common::ACTION_DECADES;

pub use swan_stack::Controller;

/// Action length of the planner's weights policy.
pub const PLANNER_ACTION_LEN: usize = Controller::Planner.action_len();
/// Action length of the DADWA policy.
pub const DWA_ACTION_LEN: usize = Controller::Dwa.action_len();

/// The controller a training run names (`planner` or `dwa`).
pub fn parse_controller(s: &str) -> Result<Controller, RlError> {
    Controller::parse(s).ok_or_else(|| RlError::UnknownController(s.to_string()))
}

/// The paper's reward constants (section III-C, IV).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewardParams {
    /// Every step (policy period).
    pub time_step: f64,
    /// A step with a contact faster than v_safe (the simulator's `episode.v_safe_mps`).
    pub active_collision: f64,
    /// A step with only slow contacts.
    pub slow_collision: f64,
    /// The step that reaches the goal.
    pub goal: f64,
    /// The step that ends the episode early (controller failures or time-out).
    pub early_termination: f64,
}

impl Default for RewardParams {
    fn default() -> Self {
        Self {
            time_step: -10.0,
            active_collision: -150.0,
            slow_collision: -50.0,
            goal: 50.0,
            early_termination: -1500.0,
        }
    }
}

/// Everything that configures an environment.
#[derive(Clone, Debug)]
pub struct RlParams {
    /// A built-in scene of `swan_sim::scenes` (the paper trained on `training`), one generated
    /// world (`procgen:SEED`, `procgen:FAMILY:SEED`), or a distribution of generated worlds
    /// (`procgen`, `procgen:FAMILY`): then each episode's seed also draws its world.
    pub scene: String,
    pub controller: Controller,
    /// Episode time limit, simulated seconds (the paper: 60 s).
    pub time_limit_s: f64,
    /// Early termination after this many consecutive failed controller cycles (planner
    /// replans with a failure status, or DWA cycles with no safe sample). Cycles run at the
    /// scan rate (10 Hz), so the default 10 is one policy period of nothing but failures.
    pub max_consecutive_failures: u32,
    /// A time-out counts as truncation (no penalty, `truncated`) instead of the paper's
    /// early termination (penalty, `terminated`).
    pub time_out_truncates: bool,
    pub reward: RewardParams,
    /// Where the planner's people come from (the paper: the simulator's, exact).
    pub perception: Perception,
    /// How the planner gets its goal (the paper: the goal itself).
    pub navigation: Navigation,
    /// The stack's params (the files the nodes read); the time limit above overrides theirs.
    pub stack: Arc<StackParams>,
    /// Where the params came from (scenes' prior maps are looked up there).
    pub params_dir: Option<PathBuf>,
}

impl Default for RlParams {
    fn default() -> Self {
        Self {
            scene: "training".into(),
            controller: Controller::Planner,
            time_limit_s: 60.0,
            max_consecutive_failures: 10,
            time_out_truncates: false,
            reward: RewardParams::default(),
            perception: Perception::GroundTruth,
            navigation: Navigation::Goal,
            stack: Arc::new(default_stack_params()),
            params_dir: None,
        }
    }
}

/// The params the nodes run with in simulation (the repository's `params/`), or the nodes'
/// defaults where no params folder can be found.
pub fn default_stack_params() -> StackParams {
    swan_stack::params::find_params_dir(None)
        .ok()
        .and_then(|d| StackParams::load_sim(&d, &[]).ok())
        .unwrap_or_else(|| {
            StackParams::load(&[]).unwrap_or_else(|e| unreachable!("the defaults are valid: {e}"))
        })
}

impl RlParams {
    pub fn validate(&self) -> Result<(), RlError> {
        if !(self.time_limit_s.is_finite() && self.time_limit_s >= 1.0) {
            return Err(RlError::BadParam(format!(
                "time_limit_s = {} must be finite and >= 1 s",
                self.time_limit_s
            )));
        }
        if self.max_consecutive_failures == 0 {
            return Err(RlError::BadParam(
                "max_consecutive_failures must be at least 1".into(),
            ));
        }
        let r = &self.reward;
        for (name, v) in [
            ("reward.time_step", r.time_step),
            ("reward.active_collision", r.active_collision),
            ("reward.slow_collision", r.slow_collision),
            ("reward.goal", r.goal),
            ("reward.early_termination", r.early_termination),
        ] {
            if !v.is_finite() {
                return Err(RlError::BadParam(format!("{name} = {v} must be finite")));
            }
        }
        Ok(())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RlError {
    #[error("unknown controller `{0}` (planner or dwa)")]
    UnknownController(String),
    #[error("bad parameter: {0}")]
    BadParam(String),
    #[error(transparent)]
    Scene(#[from] ProtocolError),
    #[error(transparent)]
    Stack(#[from] StackError),
    #[error("action has {got} values; the {controller} controller takes {expected}")]
    ActionLength {
        controller: &'static str,
        expected: usize,
        got: usize,
    },
    #[error(transparent)]
    NonFinite(#[from] swan_common::NonFiniteAction),
    #[error("step called before reset")]
    NotReset,
    #[error("step called after the episode ended; call reset")]
    EpisodeOver,
    #[error("vec env: {got} actions values for {envs} envs x {len}")]
    VecActionLength { envs: usize, len: usize, got: usize },
}

/// What the policy sees.
#[derive(Clone, Debug, PartialEq)]
pub struct RlObs {
    /// `I_s` then `I_p`, row-major 50 x 50 each, values in [0, 1].
    pub maps: Vec<f32>,
    pub state: [f32; STATE_LEN],
}

impl RlObs {
    fn from_observation(o: &Observation) -> Self {
        debug_assert_eq!(o.maps.len(), TENSOR_LEN);
        Self {
            maps: o.maps.clone(),
            state: o.state,
        }
    }
}

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    Running,
    Goal,
    ControllerFailure,
    TimeOut,
}

impl Outcome {
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Running => "running",
            Outcome::Goal => "goal",
            Outcome::ControllerFailure => "controller_failure",
            Outcome::TimeOut => "time_out",
        }
    }
}

/// Counters of one step (and of the episode so far).
#[derive(Clone, Debug, PartialEq)]
pub struct StepInfo {
    /// Seed of the episode this step belongs to.
    pub seed: u64,
    /// Steps of the episode so far, this one included.
    pub steps: u32,
    pub sim_time_s: f64,
    /// Contacts that began in this step, faster / slower than v_safe.
    pub active_contact_starts: u32,
    pub slow_contact_starts: u32,
    /// Contact samples of this step (any speed) and of them the active ones.
    pub contact_samples: u64,
    pub active_contact_samples: u64,
    /// Failed controller cycles in this step, and in a row at its end.
    pub controller_failures: u32,
    pub consecutive_failures: u32,
    pub outcome: Outcome,
    /// The episode's return so far.
    pub episode_return: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct StepResult {
    /// The next observation (for a [`VecEnv`] whose episode ended: the first observation of
    /// the next episode; the last one of the ended episode is in `final_obs`).
    pub obs: RlObs,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub info: StepInfo,
    pub final_obs: Option<RlObs>,
}

/// The reward of a step and whether it ends the episode (`terminated`, `truncated`), from
/// the step's contact samples (all, and those faster than v_safe) and its outcome.
pub fn step_reward(
    r: &RewardParams,
    time_out_truncates: bool,
    contact_samples: u64,
    active_contact_samples: u64,
    outcome: Outcome,
) -> (f64, bool, bool) {
    let mut reward = r.time_step;
    // One collision term per step, the worse one, as the paper's r_collision.
    if active_contact_samples > 0 {
        reward += r.active_collision;
    } else if contact_samples > 0 {
        reward += r.slow_collision;
    }
    match outcome {
        Outcome::Running => (reward, false, false),
        Outcome::Goal => (reward + r.goal, true, false),
        Outcome::ControllerFailure => (reward + r.early_termination, true, false),
        Outcome::TimeOut if time_out_truncates => (reward, false, true),
        Outcome::TimeOut => (reward + r.early_termination, true, false),
    }
}

/// One environment: one world, one episode at a time.
#[derive(Debug)]
pub struct RlEnv {
    params: RlParams,
    setup: Setup,
    scene: Arc<Scene>,
    /// `Some` for a distribution of generated worlds: the family (`None`: drawn per seed).
    distribution: Option<Option<Family>>,
    episode: Option<Stack>,
    seed: u64,
    steps: u32,
    episode_return: f64,
    last_metrics: (u64, u64),
}

impl RlEnv {
    pub fn new(params: RlParams) -> Result<Self, RlError> {
        params.validate()?;
        let setup = Self::setup_of(&params);
        let distribution = match procgen::parse_name(&params.scene) {
            Some(Ok(ProcgenName { family, seed: None })) => Some(family),
            Some(Err(message)) => return Err(RlError::BadParam(message)),
            _ => None,
        };
        let name = match distribution {
            // Checked here so a wrong parameter fails at construction, not at reset.
            Some(family) => Self::generated_name(family, 0),
            None => params.scene.clone(),
        };
        let scene = Arc::new(scene(&name, &setup, params.navigation)?);
        Ok(Self {
            params,
            setup,
            scene,
            distribution,
            episode: None,
            seed: 0,
            steps: 0,
            episode_return: 0.0,
            last_metrics: (0, 0),
        })
    }

    fn generated_name(family: Option<Family>, seed: u64) -> String {
        match family {
            Some(f) => format!("procgen:{}:{seed}", f.as_str()),
            None => format!("procgen:{seed}"),
        }
    }

    /// An environment on a world of the caller's (a scene written for a test or an
    /// experiment) instead of `params.scene`, which is ignored.
    pub fn with_world(params: RlParams, world: swan_sim::world::World) -> Result<Self, RlError> {
        params.validate()?;
        let setup = Self::setup_of(&params);
        let hp = &setup.params.headless_sim;
        let prior_map = match params.navigation {
            Navigation::Goal => None,
            Navigation::Route => {
                let mut g = swan_sim::prior_map::rasterise(&world, swan_stack::prior::RESOLUTION_M);
                g.frame_id = hp.map_frame.clone();
                Some(g)
            }
        };
        let mut sp = hp.sim.clone();
        sp.scene_file = format!("custom:{}", world.name);
        let name = world.name.clone();
        let sim = swan_sim::sim::Sim::new(sp, world).map_err(|source| ProtocolError::Sim {
            scene: name.clone(),
            source,
        })?;
        Ok(Self {
            scene: Arc::new(Scene {
                name,
                sim: Arc::new(sim),
                prior_map,
            }),
            params,
            setup,
            distribution: None,
            episode: None,
            seed: 0,
            steps: 0,
            episode_return: 0.0,
            last_metrics: (0, 0),
        })
    }

    fn setup_of(params: &RlParams) -> Setup {
        let mut sp = (*params.stack).clone();
        sp.headless_sim.sim.episode.time_limit_s = params.time_limit_s;
        Setup {
            params: Arc::new(sp),
            params_dir: params.params_dir.clone(),
        }
    }

    pub fn params(&self) -> &RlParams {
        &self.params
    }

    /// The effective params of every node of this environment's stack, as a ROS 2 params file
    /// (what `swan sim` and `swan eval` write to `params.yaml`), for a training run's results.
    pub fn effective_params(&self) -> Result<String, RlError> {
        self.setup
            .params
            .dump()
            .map_err(|e| RlError::BadParam(e.to_string()))
    }

    pub fn action_len(&self) -> usize {
        self.params.controller.action_len()
    }

    /// The episode in progress, if any.
    pub fn episode(&self) -> Option<&Stack> {
        self.episode.as_ref()
    }

    /// Starts the episode of `seed` and returns its first observation (zero maps: the policy
    /// acts before the first scan).
    pub fn reset(&mut self, seed: u64) -> Result<RlObs, RlError> {
        if let Some(family) = self.distribution {
            let name = Self::generated_name(family, seed);
            self.scene = Arc::new(scene(&name, &self.setup, self.params.navigation)?);
        }
        let config = StackConfig {
            perception: self.params.perception,
            navigation: self.params.navigation,
            controller: self.params.controller,
            weights: Weights::External,
            record_every_ticks: 0,
            model_failure_is_error: true,
        };
        let mut ep = Stack::new(
            Arc::clone(&self.setup.params),
            Arc::clone(&self.scene.sim),
            seed,
            config,
            self.scene.prior_map.clone(),
        )?;
        let obs = RlObs::from_observation(&ep.observation());
        self.episode = Some(ep);
        self.seed = seed;
        self.steps = 0;
        self.episode_return = 0.0;
        self.last_metrics = (0, 0);
        Ok(obs)
    }

    /// The weights an action means, by the one mapping of `swan-common` / `dwa`.
    pub fn action_from(&self, a: &[f32]) -> Result<Action, RlError> {
        let c = self.params.controller;
        let len_err = || RlError::ActionLength {
            controller: c.as_str(),
            expected: c.action_len(),
            got: a.len(),
        };
        Ok(match c {
            Controller::Planner => {
                let a: &[f32; PLANNER_ACTION_LEN] = a.try_into().map_err(|_| len_err())?;
                Action::Planner(PlannerWeights::from_action(a)?)
            }
            Controller::Dwa => {
                let a: &[f32; DWA_ACTION_LEN] = a.try_into().map_err(|_| len_err())?;
                Action::Dwa(DwaWeights::from_action(a)?)
            }
        })
    }

    /// One policy period under `action`.
    pub fn step(&mut self, action: &[f32]) -> Result<StepResult, RlError> {
        let weights = self.action_from(action)?;
        let ep = self.episode.as_mut().ok_or(RlError::NotReset)?;
        if ep.done() {
            return Err(RlError::EpisodeOver);
        }
        let period = ep.run_period(Some(weights))?;
        self.steps += 1;
        let m = ep.metrics();
        let contact_samples = m.contact_samples - self.last_metrics.0;
        let active_samples = m.active_collisions - self.last_metrics.1;
        self.last_metrics = (m.contact_samples, m.active_collisions);
        let (mut active_starts, mut slow_starts) = (0, 0);
        for e in &period.events {
            if let Event::ContactStart { active, .. } = e {
                if *active {
                    active_starts += 1;
                } else {
                    slow_starts += 1;
                }
            }
        }
        let outcome = match period.status {
            EpisodeStatus::Complete => Outcome::Goal,
            EpisodeStatus::TimedOut => Outcome::TimeOut,
            EpisodeStatus::Running
                if period.consecutive_failures >= self.params.max_consecutive_failures =>
            {
                Outcome::ControllerFailure
            }
            EpisodeStatus::Running => Outcome::Running,
        };
        let (reward, terminated, truncated) = step_reward(
            &self.params.reward,
            self.params.time_out_truncates,
            contact_samples,
            active_samples,
            outcome,
        );
        self.episode_return += reward;
        let obs = RlObs::from_observation(&period.observation);
        if terminated || truncated {
            // A controller-failure ending leaves the simulator running; drop the episode so
            // a further step is refused rather than silently continuing it.
            self.episode = None;
        }
        Ok(StepResult {
            obs,
            reward,
            terminated,
            truncated,
            info: StepInfo {
                seed: self.seed,
                steps: self.steps,
                sim_time_s: period.observation.stamp.as_secs_f64(),
                active_contact_starts: active_starts,
                slow_contact_starts: slow_starts,
                contact_samples,
                active_contact_samples: active_samples,
                controller_failures: period.planner_failures,
                consecutive_failures: period.consecutive_failures,
                outcome,
                episode_return: self.episode_return,
            },
            final_obs: None,
        })
    }
}

/// `n` environments stepped in parallel on up to `threads` threads. Env `i` runs the
/// episodes of seeds `base_seed + i`, `base_seed + i + n`, `base_seed + i + 2n`, ...
/// (auto-reset on the next one when an episode ends), so results do not depend on the
/// thread count or scheduling.
#[derive(Debug)]
pub struct VecEnv {
    envs: Vec<RlEnv>,
    next_seed: Vec<u64>,
    threads: usize,
    started: bool,
}

impl VecEnv {
    /// [`RlEnv::effective_params`]: every env of the vector runs the same params.
    pub fn effective_params(&self) -> Result<String, RlError> {
        self.envs
            .first()
            .ok_or_else(|| RlError::BadParam("a vec env needs at least one env".into()))?
            .effective_params()
    }

    pub fn new(params: RlParams, n: usize, threads: usize) -> Result<Self, RlError> {
        if n == 0 {
            return Err(RlError::BadParam("a vec env needs at least one env".into()));
        }
        let first = RlEnv::new(params.clone())?;
        let mut envs = Vec::with_capacity(n);
        envs.push(first);
        for _ in 1..n {
            envs.push(RlEnv::new(params.clone())?);
        }
        Ok(Self {
            envs,
            next_seed: vec![0; n],
            threads: threads.max(1),
            started: false,
        })
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    pub fn action_len(&self) -> usize {
        self.envs[0].action_len()
    }

    pub fn envs(&self) -> &[RlEnv] {
        &self.envs
    }

    /// Resets every env: env `i` to seed `base_seed + i`.
    pub fn reset(&mut self, base_seed: u64) -> Result<Vec<RlObs>, RlError> {
        let n = self.envs.len() as u64;
        for (i, s) in self.next_seed.iter_mut().enumerate() {
            *s = base_seed.wrapping_add(i as u64);
        }
        let seeds = self.next_seed.clone();
        for s in &mut self.next_seed {
            *s = s.wrapping_add(n);
        }
        self.started = true;
        self.par_map(|env, i| env.reset(seeds[i]))
    }

    /// Steps every env with its slice of `actions` (`len() x action_len()` values, env-major).
    pub fn step(&mut self, actions: &[f32]) -> Result<Vec<StepResult>, RlError> {
        let (n, len) = (self.envs.len(), self.action_len());
        if actions.len() != n * len {
            return Err(RlError::VecActionLength {
                envs: n,
                len,
                got: actions.len(),
            });
        }
        if !self.started {
            return Err(RlError::NotReset);
        }
        // Refuse a bad action before any env moves, so an error leaves every env as it was.
        for (i, env) in self.envs.iter().enumerate() {
            env.action_from(&actions[i * len..(i + 1) * len])?;
        }
        let stride = n as u64;
        let next: Vec<u64> = self.next_seed.clone();
        let results = self.par_map(|env, i| {
            let mut r = env.step(&actions[i * len..(i + 1) * len])?;
            if r.terminated || r.truncated {
                let obs = env.reset(next[i])?;
                r.final_obs = Some(std::mem::replace(&mut r.obs, obs));
            }
            Ok(r)
        })?;
        for (i, r) in results.iter().enumerate() {
            if r.final_obs.is_some() {
                self.next_seed[i] = self.next_seed[i].wrapping_add(stride);
            }
        }
        Ok(results)
    }

    /// Runs `f(env, index)` over all envs on the threads, in chunks; results in env order.
    fn par_map<T: Send>(
        &mut self,
        f: impl Fn(&mut RlEnv, usize) -> Result<T, RlError> + Sync,
    ) -> Result<Vec<T>, RlError> {
        let n = self.envs.len();
        let threads = self.threads.min(n);
        if threads <= 1 {
            return self
                .envs
                .iter_mut()
                .enumerate()
                .map(|(i, e)| f(e, i))
                .collect();
        }
        let chunk = n.div_ceil(threads);
        let f = &f;
        let parts: Vec<Vec<Result<T, RlError>>> = std::thread::scope(|scope| {
            let handles: Vec<_> = self
                .envs
                .chunks_mut(chunk)
                .enumerate()
                .map(|(c, envs)| {
                    scope.spawn(move || {
                        envs.iter_mut()
                            .enumerate()
                            .map(|(k, e)| f(e, c * chunk + k))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
                .collect()
        });
        parts.into_iter().flatten().collect()
    }
}
