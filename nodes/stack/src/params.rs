//! The one params loader of every runner: `swan sim`, `swan eval`, `swan bag replay` and the
//! training environment read each node's section from the same ROS 2 parameter files, with the
//! same loader the DDS nodes use (`swan_common::params::load`), so tuning
//! `params/st_planner.yaml` changes the evaluation that predicts the robot, not only the robot.

use std::path::{Path, PathBuf};

use serde::Serialize;
use swan_common::params::{self, NodeParams, ParamError};
use swan_leg_tracker::LegTrackerNodeParams;
use swan_local_maps::LocalMapsNodeParams;
use swan_route_planner::RoutePlannerParams;
use swan_sim::node::HeadlessSimParams;
use swan_st_planner::StPlannerNodeParams;
use swan_traj_tracker::TrajTrackerNodeParams;
use swan_weight_policy::WeightPolicyParams;

/// The nodes of the stack, in the order their params files are listed.
pub const NODES: &[&str] = &[
    "headless_sim",
    "leg_tracker",
    "local_maps",
    "route_planner",
    "st_planner",
    "traj_tracker",
    "weight_policy",
];

/// What the stack runs in simulation on top of each node's own file (`params/stack_sim.yaml`).
pub const SIM_OVERLAY: &str = "stack_sim.yaml";

/// Every node's params, each exactly its section of the files.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StackParams {
    pub headless_sim: HeadlessSimParams,
    pub leg_tracker: LegTrackerNodeParams,
    pub local_maps: LocalMapsNodeParams,
    pub route_planner: RoutePlannerParams,
    pub st_planner: StPlannerNodeParams,
    pub traj_tracker: TrajTrackerNodeParams,
    pub weight_policy: WeightPolicyParams,
    /// The files they were read from, in order (later ones win).
    #[serde(skip)]
    pub files: Vec<PathBuf>,
}

/// A params problem, naming the node and the files.
#[derive(Debug, thiserror::Error)]
pub enum StackParamsError {
    /// The error already names the node and the file; `node` is for callers that branch on it.
    #[error("{error}")]
    Node {
        node: &'static str,
        error: Box<ParamError>,
    },
    #[error("no params folder with {SIM_OVERLAY} (run from the repository, or give --params-dir)")]
    NoParamsDir,
    #[error("--params-dir {0}: no {SIM_OVERLAY} there")]
    BadParamsDir(PathBuf),
    #[error(
        "the robot is described differently in the params ({files}):\n  {}",
        .disagreements.join("\n  ")
    )]
    Robot {
        files: String,
        disagreements: Vec<String>,
    },
}

fn load_one<P: NodeParams>(node: &'static str, files: &[PathBuf]) -> Result<P, StackParamsError> {
    params::load::<P>(node, "/", files, &[])
        .map(|l| l.params)
        .map_err(|error| StackParamsError::Node {
            node,
            error: Box::new(error),
        })
}

impl StackParams {
    /// Each node's section of `files` (in order; a node without a section keeps its defaults).
    /// Unknown keys, wrong types and out-of-range values are errors naming the file and key.
    pub fn load(files: &[PathBuf]) -> Result<Self, StackParamsError> {
        Ok(Self {
            headless_sim: load_one("headless_sim", files)?,
            leg_tracker: load_one("leg_tracker", files)?,
            local_maps: load_one("local_maps", files)?,
            route_planner: load_one("route_planner", files)?,
            st_planner: load_one("st_planner", files)?,
            traj_tracker: load_one("traj_tracker", files)?,
            weight_policy: load_one("weight_policy", files)?,
            files: files.to_vec(),
        })
    }

    /// The files the stack runs on in simulation, as `swan sim` hands them to its nodes:
    /// `DIR/<node>.yaml` for every node, then `DIR/stack_sim.yaml`, then `extra` (a user's
    /// `--params FILE...`, which win).
    pub fn sim_files(dir: &Path, extra: &[PathBuf]) -> Vec<PathBuf> {
        let mut files: Vec<PathBuf> = NODES
            .iter()
            .map(|n| dir.join(format!("{n}.yaml")))
            .filter(|p| p.is_file())
            .collect();
        files.push(dir.join(SIM_OVERLAY));
        files.extend(extra.iter().cloned());
        files
    }

    /// [`Self::sim_files`] of `dir`, loaded and checked for one robot ([`crate::robot::check`]).
    pub fn load_sim(dir: &Path, extra: &[PathBuf]) -> Result<Self, StackParamsError> {
        let p = Self::load(&Self::sim_files(dir, extra))?;
        p.check_robot()?;
        Ok(p)
    }

    /// Whether every node describes the same robot (body, steering, drive, limits).
    pub fn check_robot(&self) -> Result<(), StackParamsError> {
        let d = crate::robot::check(self);
        if d.is_empty() {
            Ok(())
        } else {
            Err(StackParamsError::Robot {
                files: self
                    .files
                    .iter()
                    .map(|f| f.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                disagreements: d,
            })
        }
    }

    /// Every node's effective params as one ROS 2 params file (a run's `params.yaml`).
    pub fn dump(&self) -> Result<String, ParamError> {
        let mut out = String::from(
            "# The effective parameters of every node of this run (ROS 2 layout), loaded from:\n",
        );
        for f in &self.files {
            out += &format!("#   {}\n", f.display());
        }
        out += &params::dump_yaml("headless_sim", &self.headless_sim)?;
        out += &params::dump_yaml("leg_tracker", &self.leg_tracker)?;
        out += &params::dump_yaml("local_maps", &self.local_maps)?;
        out += &params::dump_yaml("route_planner", &self.route_planner)?;
        out += &params::dump_yaml("st_planner", &self.st_planner)?;
        out += &params::dump_yaml("traj_tracker", &self.traj_tracker)?;
        out += &params::dump_yaml("weight_policy", &self.weight_policy)?;
        Ok(out)
    }
}

/// The params folder: `given` (which must hold `stack_sim.yaml`), else `./params`, else the
/// repository's `params/` above the running binary (`target/<profile>/...`).
pub fn find_params_dir(given: Option<&Path>) -> Result<PathBuf, StackParamsError> {
    if let Some(d) = given {
        if d.join(SIM_OVERLAY).is_file() {
            return Ok(d.to_owned());
        }
        return Err(StackParamsError::BadParamsDir(d.to_owned()));
    }
    let mut candidates = vec![PathBuf::from("params")];
    if let Ok(exe) = std::env::current_exe() {
        for up in exe.ancestors().skip(1).take(4) {
            candidates.push(up.join("params"));
        }
    }
    // The crate's own repository, for tests and benchmarks run from anywhere.
    candidates.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../params"));
    candidates
        .into_iter()
        .find(|d| d.join(SIM_OVERLAY).is_file())
        .ok_or(StackParamsError::NoParamsDir)
}
