//! Python bindings of `swan_eval::rl`: `Env` (one world) and `VecEnv` (several, stepped on
//! Rust threads), with numpy arrays in and out. The GIL is released while the worlds step, so
//! Python threads (and PyTorch) run meanwhile. The gymnasium classes are in the Python package
//! (`python/swan_gym/__init__.py`); this module is `swan_gym._swan_gym`.

use numpy::{PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::Arc;

use swan_eval::rl::{
    RewardParams, RlEnv, RlError, RlObs, RlParams, StepInfo, StepResult, VecEnv, parse_controller,
};
use swan_local_maps::{OBS_CELLS, STATE_LEN, TENSOR_LEN};
use swan_stack::{Navigation, Perception, StackParams};

fn py_err(e: RlError) -> PyErr {
    match e {
        RlError::ActionLength { .. }
        | RlError::VecActionLength { .. }
        | RlError::NonFinite(_)
        | RlError::BadParam(_)
        | RlError::UnknownController(_)
        | RlError::Scene(_) => PyValueError::new_err(e.to_string()),
        _ => PyRuntimeError::new_err(e.to_string()),
    }
}

/// What configures an environment, as Python gives it.
struct EnvArgs<'a, 'py> {
    scene: &'a str,
    controller: &'a str,
    time_limit_s: f64,
    max_consecutive_failures: u32,
    time_out_truncates: bool,
    perception: &'a str,
    navigation: &'a str,
    reward: Option<&'a Bound<'py, PyDict>>,
    /// ROS 2 params files on top of the params folder's (as `swan eval --params` takes them).
    params: Vec<String>,
    params_dir: Option<String>,
}

fn make_params(a: EnvArgs<'_, '_>) -> PyResult<RlParams> {
    let perception = Perception::parse(a.perception).ok_or_else(|| {
        PyValueError::new_err(format!(
            "unknown perception `{}` (ground_truth or leg_tracker)",
            a.perception
        ))
    })?;
    let navigation = Navigation::parse(a.navigation).ok_or_else(|| {
        PyValueError::new_err(format!(
            "unknown navigation `{}` (goal or route)",
            a.navigation
        ))
    })?;
    let dir =
        swan_stack::params::find_params_dir(a.params_dir.as_deref().map(std::path::Path::new))
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let extra: Vec<PathBuf> = a.params.iter().map(PathBuf::from).collect();
    let stack =
        StackParams::load_sim(&dir, &extra).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let reward = a.reward;
    let mut r = RewardParams::default();
    if let Some(d) = reward {
        for (k, v) in d.iter() {
            let k: String = k.extract()?;
            let v: f64 = v.extract()?;
            let slot = match k.as_str() {
                "time_step" => &mut r.time_step,
                "active_collision" => &mut r.active_collision,
                "slow_collision" => &mut r.slow_collision,
                "goal" => &mut r.goal,
                "early_termination" => &mut r.early_termination,
                _ => {
                    return Err(PyValueError::new_err(format!(
                        "unknown reward key `{k}` (time_step, active_collision, slow_collision, goal, early_termination)"
                    )));
                }
            };
            *slot = v;
        }
    }
    let p = RlParams {
        scene: a.scene.to_string(),
        controller: parse_controller(a.controller).map_err(py_err)?,
        time_limit_s: a.time_limit_s,
        max_consecutive_failures: a.max_consecutive_failures,
        time_out_truncates: a.time_out_truncates,
        reward: r,
        perception,
        navigation,
        stack: Arc::new(stack),
        params_dir: Some(dir),
    };
    p.validate().map_err(py_err)?;
    Ok(p)
}

fn maps_array<'py>(
    py: Python<'py>,
    flat: Vec<f32>,
    n: Option<usize>,
) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
    let shape: Vec<usize> = match n {
        Some(n) => vec![n, 2, OBS_CELLS, OBS_CELLS],
        None => vec![2, OBS_CELLS, OBS_CELLS],
    };
    PyArray1::from_vec(py, flat).reshape(shape)
}

fn info_dict<'py>(py: Python<'py>, i: &StepInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("seed", i.seed)?;
    d.set_item("steps", i.steps)?;
    d.set_item("sim_time_s", i.sim_time_s)?;
    d.set_item("active_contact_starts", i.active_contact_starts)?;
    d.set_item("slow_contact_starts", i.slow_contact_starts)?;
    d.set_item("contact_samples", i.contact_samples)?;
    d.set_item("active_contact_samples", i.active_contact_samples)?;
    d.set_item("controller_failures", i.controller_failures)?;
    d.set_item("consecutive_failures", i.consecutive_failures)?;
    d.set_item("outcome", i.outcome.as_str())?;
    d.set_item("episode_return", i.episode_return)?;
    Ok(d)
}

fn action_vec(a: &PyReadonlyArrayDyn<'_, f32>) -> Vec<f32> {
    a.as_array().iter().copied().collect()
}

type Obs<'py> = (Bound<'py, PyArrayDyn<f32>>, Bound<'py, PyArray1<f32>>);

/// One world: `reset(seed) -> (maps[2,50,50], state[5])`, `step(action) -> (maps, state,
/// reward, terminated, truncated, info)`.
#[pyclass(module = "swan_gym._swan_gym")]
struct Env {
    inner: RlEnv,
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (scene="training", controller="planner", time_limit_s=60.0, max_consecutive_failures=10, time_out_truncates=false, perception="ground_truth", reward=None, navigation="goal", params=Vec::new(), params_dir=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        scene: &str,
        controller: &str,
        time_limit_s: f64,
        max_consecutive_failures: u32,
        time_out_truncates: bool,
        perception: &str,
        reward: Option<&Bound<'_, PyDict>>,
        navigation: &str,
        params: Vec<String>,
        params_dir: Option<String>,
    ) -> PyResult<Self> {
        let p = make_params(EnvArgs {
            scene,
            controller,
            time_limit_s,
            max_consecutive_failures,
            time_out_truncates,
            perception,
            navigation,
            reward,
            params,
            params_dir,
        })?;
        Ok(Self {
            inner: RlEnv::new(p).map_err(py_err)?,
        })
    }

    #[getter]
    fn action_len(&self) -> usize {
        self.inner.action_len()
    }

    /// The effective params of every node of the stack, as a ROS 2 params file.
    fn effective_params(&self) -> PyResult<String> {
        self.inner.effective_params().map_err(py_err)
    }

    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Obs<'py>> {
        let env = &mut self.inner;
        let obs = py.detach(|| env.reset(seed)).map_err(py_err)?;
        Ok((
            maps_array(py, obs.maps, None)?,
            PyArray1::from_slice(py, &obs.state),
        ))
    }

    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArrayDyn<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArrayDyn<f32>>,
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let a = action_vec(&action);
        let env = &mut self.inner;
        let r = py.detach(|| env.step(&a)).map_err(py_err)?;
        Ok((
            maps_array(py, r.obs.maps, None)?,
            PyArray1::from_slice(py, &r.obs.state),
            r.reward,
            r.terminated,
            r.truncated,
            info_dict(py, &r.info)?,
        ))
    }
}

type VecObs<'py> = (Bound<'py, PyArrayDyn<f32>>, Bound<'py, PyArray2<f32>>);

fn stack_obs<'py>(py: Python<'py>, obs: &[&RlObs]) -> PyResult<VecObs<'py>> {
    let n = obs.len();
    let mut maps = Vec::with_capacity(n * TENSOR_LEN);
    let mut state = Vec::with_capacity(n * STATE_LEN);
    for o in obs {
        maps.extend_from_slice(&o.maps);
        state.extend_from_slice(&o.state);
    }
    Ok((
        maps_array(py, maps, Some(n))?,
        PyArray1::from_vec(py, state).reshape([n, STATE_LEN])?,
    ))
}

/// `n` worlds on `threads` Rust threads; env `i` runs seeds `base + i`, `base + i + n`, ...
/// and resets itself when its episode ends (the ended episode's last observation comes back
/// as `final_maps`/`final_state`, flagged by `has_final`).
#[pyclass(module = "swan_gym._swan_gym", name = "VecEnv")]
struct VecEnvPy {
    inner: VecEnv,
}

#[pymethods]
impl VecEnvPy {
    #[new]
    #[pyo3(signature = (n, threads, scene="training", controller="planner", time_limit_s=60.0, max_consecutive_failures=10, time_out_truncates=false, perception="ground_truth", reward=None, navigation="goal", params=Vec::new(), params_dir=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n: usize,
        threads: usize,
        scene: &str,
        controller: &str,
        time_limit_s: f64,
        max_consecutive_failures: u32,
        time_out_truncates: bool,
        perception: &str,
        reward: Option<&Bound<'_, PyDict>>,
        navigation: &str,
        params: Vec<String>,
        params_dir: Option<String>,
    ) -> PyResult<Self> {
        let p = make_params(EnvArgs {
            scene,
            controller,
            time_limit_s,
            max_consecutive_failures,
            time_out_truncates,
            perception,
            navigation,
            reward,
            params,
            params_dir,
        })?;
        Ok(Self {
            inner: VecEnv::new(p, n, threads).map_err(py_err)?,
        })
    }

    #[getter]
    fn action_len(&self) -> usize {
        self.inner.action_len()
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    /// The effective params of every node of the stack, as a ROS 2 params file.
    fn effective_params(&self) -> PyResult<String> {
        self.inner.effective_params().map_err(py_err)
    }

    fn reset<'py>(&mut self, py: Python<'py>, base_seed: u64) -> PyResult<VecObs<'py>> {
        let env = &mut self.inner;
        let obs = py.detach(|| env.reset(base_seed)).map_err(py_err)?;
        let refs: Vec<&RlObs> = obs.iter().collect();
        stack_obs(py, &refs)
    }

    /// Returns `(maps, state, rewards, terminated, truncated, infos, final_maps,
    /// final_state, has_final)`; `final_*` rows of envs that did not end repeat `maps`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArrayDyn<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArrayDyn<f32>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Vec<Bound<'py, PyDict>>,
        Bound<'py, PyArrayDyn<f32>>,
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let a = action_vec(&actions);
        let env = &mut self.inner;
        let rs: Vec<StepResult> = py.detach(|| env.step(&a)).map_err(py_err)?;
        let obs: Vec<&RlObs> = rs.iter().map(|r| &r.obs).collect();
        let finals: Vec<&RlObs> = rs
            .iter()
            .map(|r| r.final_obs.as_ref().unwrap_or(&r.obs))
            .collect();
        let (maps, state) = stack_obs(py, &obs)?;
        let (fmaps, fstate) = stack_obs(py, &finals)?;
        let infos = rs
            .iter()
            .map(|r| info_dict(py, &r.info))
            .collect::<PyResult<Vec<_>>>()?;
        Ok((
            maps,
            state,
            PyArray1::from_vec(py, rs.iter().map(|r| r.reward).collect()),
            PyArray1::from_vec(py, rs.iter().map(|r| r.terminated).collect()),
            PyArray1::from_vec(py, rs.iter().map(|r| r.truncated).collect()),
            infos,
            fmaps,
            fstate,
            PyArray1::from_vec(py, rs.iter().map(|r| r.final_obs.is_some()).collect()),
        ))
    }
}

#[pymodule]
fn _swan_gym(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<VecEnvPy>()?;
    m.add("OBS_CELLS", OBS_CELLS)?;
    m.add("STATE_LEN", STATE_LEN)?;
    m.add("PLANNER_ACTION_LEN", swan_eval::rl::PLANNER_ACTION_LEN)?;
    m.add("DWA_ACTION_LEN", swan_eval::rl::DWA_ACTION_LEN)?;
    m.add("ACTION_DECADES", swan_eval::rl::ACTION_DECADES)?;
    Ok(())
}
