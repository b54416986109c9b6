//! `lifters._lifters`: the Rust core of the Python package. It holds a
//! [`lifters::env::gym::GymVecEnv`] and a trained [`lifters::learn::infer::policy::Policy`]; the
//! Gymnasium spaces, the dict of infos and the PettingZoo API are written in Python on
//! top (`python/lifters/`).
//!
//! Observations reach Python as a numpy view over the simulator's own buffer, which
//! never moves: `reset` and `restart` reuse it (tested in `kernels-tests/rollout.rs`),
//! and the view keeps the environment object alive as its base. Each `step` runs with the
//! GIL released.

use lifters::env::gym::{AutoReset, GymVecEnv};
use lifters::env::{Backend, make_env, move_as_velocity};
use lifters::learn::infer::eval::sampling_seed;
use lifters::learn::infer::policy::{Mode, Policy};
use lifters::learn::nn::model::{Memory, masked_actions};
use lifters::learn::nn::rand::Rng;
use lifters::render::View;
use lifters::sim::scenario;
use lifters::sim::state::Field;
use lifters::sim::vecenv::{Actions, Summary, random_actions};
use numpy::ndarray::{ArrayView1, ArrayView2};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyFileNotFoundError, PyValueError};
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

/// Every error of the core reaches Python as a `ValueError` naming the problem.
fn value_error(e: anyhow::Error) -> PyErr {
    PyValueError::new_err(format!("{e:#}"))
}

fn backend(name: &str) -> PyResult<Backend> {
    match name {
        "cpu" => Ok(Backend::Cpu),
        "gpu" => Ok(Backend::Gpu),
        _ => Err(PyValueError::new_err(format!("backend must be \"cpu\" or \"gpu\", not {name:?}"))),
    }
}

/// The columns of `events()`: the fields of `EventTotals`, in their order.
const EVENT_COLUMNS: [&str; 14] = [
    // Steps on which a move was blocked, by what blocked it.
    "blocked_steps_wall",
    "blocked_steps_obstacle",
    "blocked_steps_machine",
    "blocked_steps_truck",
    "blocked_steps_human",
    "blocked_steps_lifter",
    "picks",
    // `EventTotals::drops`: a brick set down in a drop zone is a delivery.
    "deliveries",
    // Collisions as events: contacts begun, by kind.
    "contacts_wall",
    "contacts_obstacle",
    "contacts_machine",
    "contacts_truck",
    "contacts_human",
    "contacts_lifter",
];
const _: () = assert!(std::mem::size_of::<lifters::sim::layout::EventTotals>() == 4 * EVENT_COLUMNS.len());

#[pyclass(module = "lifters._lifters", frozen)]
struct CoreVecEnv {
    inner: Mutex<GymVecEnv>,
    #[pyo3(get)]
    num_factories: usize,
    #[pyo3(get)]
    lifters: usize,
    #[pyo3(get)]
    obs_len: usize,
    /// Discrete actions (4, or 5 with "stay"), or 2 for continuous (vx, vy).
    #[pyo3(get)]
    action_dim: usize,
    #[pyo3(get)]
    continuous: bool,
    #[pyo3(get)]
    decision_period: u32,
    /// Decisions per episode.
    #[pyo3(get)]
    max_decisions: u32,
    #[pyo3(get)]
    scenario_name: String,
}

impl CoreVecEnv {
    fn env(&self) -> MutexGuard<'_, GymVecEnv> {
        // A panic inside a step would poison the lock; the state may then be half
        // stepped, which a later reset repairs, so the lock is taken over.
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn agents(&self) -> usize {
        self.num_factories * self.lifters
    }
}

#[pymethods]
impl CoreVecEnv {
    #[new]
    #[pyo3(signature = (scenario, num_factories, backend = "cpu", seed = 0, autoreset = "next_step"))]
    fn new(scenario: &str, num_factories: i64, backend: &str, seed: i64, autoreset: &str) -> PyResult<Self> {
        let backend = self::backend(backend)?;
        let mode: AutoReset = autoreset.parse().map_err(value_error)?;
        let factories = usize::try_from(num_factories)
            .ok()
            .filter(|&f| f >= 1)
            .ok_or_else(|| PyValueError::new_err(format!("num_factories must be at least 1, not {num_factories}")))?;
        let seed =
            u32::try_from(seed).map_err(|_| PyValueError::new_err(format!("seed must be in 0..2**32, not {seed}")))?;
        let s = scenario::load(scenario, seed).map_err(value_error)?;
        let env = make_env(&s, factories, backend).map_err(value_error)?;
        let gym = GymVecEnv::new(env, scenario, mode).map_err(value_error)?;
        let p = &s.params;
        Ok(CoreVecEnv {
            num_factories: factories,
            lifters: s.lifters(),
            obs_len: s.obs_len(),
            action_dim: s.action_dim(),
            continuous: p.continuous != 0,
            decision_period: p.decision_period,
            max_decisions: p.max_steps / p.decision_period,
            scenario_name: s.config.name.clone(),
            inner: Mutex::new(gym),
        })
    }

    /// The observations, `[agents, obs_len]`: a read-only view over the simulator's
    /// buffer, overwritten in place by every `step` and `reset`.
    fn observations<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let this = slf.get();
        let mut env = this.env();
        let obs = env.env().observations().map_err(value_error)?;
        let view = ArrayView2::from_shape((this.agents(), this.obs_len), obs)
            .map_err(|e| PyValueError::new_err(format!("observation buffer: {e}")))?;
        // SAFETY: the buffer belongs to the environment inside `slf`, which the array
        // keeps alive as its base, and it is never reallocated (reset and restart reuse
        // it), so the pointer stays valid for the array's whole life.
        let array = unsafe { PyArray2::borrow_from_array(&view, slf.clone().into_any()) };
        array.readwrite().make_nonwriteable();
        Ok(array)
    }

    #[pyo3(signature = (seed = None))]
    fn reset(&self, py: Python<'_>, seed: Option<i64>) -> PyResult<()> {
        let seed = seed
            .map(|s| u32::try_from(s).map_err(|_| PyValueError::new_err(format!("seed must be in 0..2**32, not {s}"))))
            .transpose()?;
        py.detach(|| self.env().reset(seed)).map_err(value_error)
    }

    /// One decision. Discrete scenarios take `uint32[agents]`, continuous ones
    /// `float32[agents, 2]` (the Python layer converts and checks dtypes and shapes).
    fn step_discrete(&self, py: Python<'_>, actions: PyReadonlyArray1<'_, u32>) -> PyResult<()> {
        let a = actions.as_slice().map_err(|e| PyValueError::new_err(format!("actions: {e}")))?;
        py.detach(|| self.env().step(Actions::Discrete(a))).map_err(value_error)
    }

    fn step_continuous(&self, py: Python<'_>, actions: PyReadonlyArray2<'_, f32>) -> PyResult<()> {
        let a = actions.as_slice().map_err(|e| PyValueError::new_err(format!("actions: {e}")))?;
        py.detach(|| self.env().step(Actions::Continuous(a))).map_err(value_error)
    }

    /// The moves of `lifters simulate --policy random` for decision `t` (a function of
    /// the seed, the factory, `t` and the lifter): `uint32[agents]`, or for a continuous
    /// scenario the same moves as `float32[agents, 2]` velocities.
    fn random_actions<'py>(&self, py: Python<'py>, t: u32) -> PyResult<Bound<'py, PyAny>> {
        let env = self.env();
        let mut moves = vec![0; self.agents()];
        random_actions(env.scenario(), self.num_factories, t, &mut moves);
        if !self.continuous {
            return Ok(PyArray1::from_vec(py, moves).into_any());
        }
        let v: Vec<f32> = moves.iter().flat_map(|&m| move_as_velocity(m)).collect();
        Ok(PyArray1::from_vec(py, v).reshape([self.agents(), 2])?.into_any())
    }

    /// `bool[agents, actions]`, True where an action is allowed, as SB3-contrib's
    /// `action_masks()`: every action but the moves that the rule `mask_moves` marks
    /// unsafe for the next decision (all of them where every action is unsafe).
    fn action_masks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let mut env = self.env();
        let dim = env.scenario().action_dim();
        let world = env.env().fields(&[Field::UnsafeMoves]).map_err(value_error)?;
        let allowed: Vec<bool> = world
            .unsafe_moves
            .iter()
            .flat_map(|&b| (0..dim).map(move |a| masked_actions(b, dim) >> a & 1 == 0))
            .collect();
        PyArray1::from_vec(py, allowed).reshape([self.agents(), dim])
    }

    /// The last step's `(rewards float32[agents], truncated bool[agents], events
    /// uint32[agents, 14])`, copies; the events' columns are `EVENT_COLUMNS` (checked
    /// against the summary's counters by the Python tests).
    #[allow(clippy::type_complexity)]
    fn outputs<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyArray2<u32>>)> {
        let env = self.env();
        let events: &[u32] = bytemuck::cast_slice(&env.events);
        Ok((
            PyArray1::from_slice(py, &env.rewards),
            PyArray1::from_slice(py, &env.truncated),
            PyArray1::from_slice(py, events).reshape([self.agents(), EVENT_COLUMNS.len()])?,
        ))
    }

    /// `(returns float32[agents], lengths uint32[agents])` of the episodes that ended
    /// with the last step (zero for the other agents).
    fn episodes<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<u32>>) {
        let env = self.env();
        (PyArray1::from_slice(py, &env.episode_return), PyArray1::from_slice(py, &env.episode_length))
    }

    /// `[agents, obs_len]`: each ended episode's last observation, zeros elsewhere.
    fn final_obs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let env = self.env();
        let view = ArrayView2::from_shape((self.agents(), self.obs_len), &env.final_obs[..])
            .map_err(|e| PyValueError::new_err(format!("final observations: {e}")))?;
        Ok(PyArray2::from_array(py, &view))
    }

    /// The totals since the last reset over every factory, as `lifters simulate --json`
    /// prints them (a JSON object).
    fn summary(&self) -> PyResult<String> {
        let mut env = self.env();
        let s = env.scenario().clone();
        let w = env.env().world().map_err(value_error)?;
        serde_json::to_string(&Summary::of(&s, w)).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Factory `factory` as `uint8[height, width, 3]`.
    #[pyo3(signature = (factory = 0, width = 640, full = false))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        factory: usize,
        width: u32,
        full: bool,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let mut env = self.env();
        let s = env.scenario().clone();
        let w = env.env().world().map_err(value_error)?;
        let view = if full { View::Full } else { View::Work };
        let title =
            format!("{} · factory {factory} · step {}", s.config.name, w.clock.get(factory).map_or(0, |c| c.step));
        let (pw, ph, rgb) = lifters::render::rgb(&s, w, factory, view, width, &title).map_err(value_error)?;
        let flat = PyArray1::from_vec(py, rgb);
        flat.reshape([ph as usize, pw as usize, 3])
    }
}

#[pyclass(module = "lifters._lifters", name = "CorePolicy", frozen)]
struct CorePolicy {
    policy: Policy,
    state: Mutex<PolicyState>,
    #[pyo3(get)]
    obs_len: usize,
    #[pyo3(get)]
    action_dim: usize,
    #[pyo3(get)]
    continuous: bool,
    /// The scenario the policy was trained on.
    #[pyo3(get)]
    scenario: String,
    #[pyo3(get)]
    recurrent: bool,
}

struct PolicyState {
    memory: Option<Memory>,
    agents: usize,
    rng: Rng,
}

#[pymethods]
impl CorePolicy {
    #[staticmethod]
    /// `seed` seeds the action sampling as the command line's `--seed` does.
    #[pyo3(signature = (path, seed = 0))]
    fn load(path: PathBuf, seed: u32) -> PyResult<Self> {
        if !path.exists() {
            return Err(PyFileNotFoundError::new_err(format!("no policy file at {}", path.display())));
        }
        let device = lifters::learn::nn::device::device(Backend::Cpu).map_err(value_error)?;
        let (policy, scenario) = Policy::load(&path, &device).map_err(value_error)?;
        let c = policy.config.clone();
        Ok(CorePolicy {
            obs_len: c.obs_len,
            action_dim: c.action_dim,
            continuous: c.continuous,
            recurrent: c.memory_size > 0,
            scenario,
            state: Mutex::new(PolicyState { memory: None, agents: 0, rng: Rng::new(sampling_seed(seed)) }),
            policy,
        })
    }

    /// Actions for `float32[n, obs_len]`: `uint32[n]`, or `float32[n, 2]` for continuous
    /// actions. A recurrent policy keeps its memory per row between calls; `ended`
    /// (bool per row) forgets the rows whose episode has just ended.
    /// A policy trained with `mask_unsafe_moves` needs `action_masks` (`bool[n, actions]`,
    /// `VecEnv.action_masks()`).
    #[pyo3(signature = (obs, deterministic = true, ended = None, action_masks = None))]
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
        deterministic: bool,
        ended: Option<PyReadonlyArray1<'py, bool>>,
        action_masks: Option<PyReadonlyArray2<'py, bool>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let shape = obs.shape();
        if shape[1] != self.obs_len {
            return Err(PyValueError::new_err(format!(
                "the policy takes {} observation floats per agent, got {}",
                self.obs_len, shape[1]
            )));
        }
        let n = shape[0];
        let rows = obs.as_slice().map_err(|e| PyValueError::new_err(format!("observations: {e}")))?;
        let unsafe_moves = match &action_masks {
            None => None,
            Some(m) if m.shape() != [n, self.action_dim] => {
                return Err(PyValueError::new_err(format!(
                    "action_masks must be bool[{n}, {}], got {:?}",
                    self.action_dim,
                    m.shape()
                )));
            }
            Some(m) => {
                let allowed = m.as_slice().map_err(|e| PyValueError::new_err(format!("action_masks: {e}")))?;
                let bits = allowed
                    .chunks(self.action_dim)
                    .map(|row| row.iter().enumerate().fold(0u32, |b, (a, &ok)| if ok { b } else { b | 1 << a }));
                Some(bits.collect::<Vec<u32>>())
            }
        };
        let ended = ended
            .map(|e| e.as_slice().map(|s| s.to_vec()))
            .transpose()
            .map_err(|e| PyValueError::new_err(format!("ended: {e}")))?;
        let decision = py
            .detach(|| -> anyhow::Result<_> {
                let mut st = self.state.lock().unwrap_or_else(|p| p.into_inner());
                if st.agents != n {
                    st.memory = self.policy.model.zero_memory(n, &self.policy.device);
                    st.agents = n;
                }
                // Without `ended` the memory carries on as it is.
                if let Some(ended) = &ended
                    && let Some(mem) = st.memory.take()
                {
                    anyhow::ensure!(ended.len() == n, "ended has {} entries for {n} agents", ended.len());
                    st.memory = Some(self.policy.reset_memory(mem, ended));
                }
                let mode = if deterministic { Mode::Greedy } else { Mode::Sample };
                let PolicyState { memory, rng, .. } = &mut *st;
                let (d, next) = self.policy.act(rows, unsafe_moves.as_deref(), memory.as_ref(), rng, mode, false)?;
                *memory = next;
                Ok(d)
            })
            .map_err(value_error)?;
        if self.continuous {
            let view = ArrayView2::from_shape((n, self.action_dim), &decision.actions_continuous[..])
                .map_err(|e| PyValueError::new_err(format!("actions: {e}")))?;
            Ok(PyArray2::from_array(py, &view).into_any())
        } else {
            Ok(PyArray1::from_array(py, &ArrayView1::from(&decision.actions[..])).into_any())
        }
    }

    /// Forgets every row's memory.
    fn reset(&self) {
        let mut st = self.state.lock().unwrap_or_else(|p| p.into_inner());
        st.memory = None;
        st.agents = 0;
    }
}

#[pymodule]
fn _lifters(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<CoreVecEnv>()?;
    m.add_class::<CorePolicy>()?;
    m.add("EVENT_COLUMNS", EVENT_COLUMNS.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
