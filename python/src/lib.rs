//! `skyfollow._skyfollow`: the Rust side of the Python package.
//!
//! [`Env`] is one follow-task env, [`VecEnv`] N of them stepped on a rayon
//! pool with the GIL released; the Gymnasium classes in `skyfollow/` wrap
//! them. Every failure is a Python exception (`ValueError` for bad input,
//! `RuntimeError` for misuse such as stepping a finished episode): nothing
//! here panics on input, and PyO3 turns any panic into an exception rather
//! than letting it unwind across the FFI boundary.

mod config;
mod slot;

use config::{build_env, merge, parse, EnvConfig, TRAINER_KEYS};
use numpy::{PyArray1, PyArray2, PyArray3, PyArray4, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use rayon::prelude::*;
use skyfollow_sim::{ImageType, Simulator};
use skyfollow_task::EnvError;
use slot::{Row, Slot};

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Misuse (stepping a finished episode) is a `RuntimeError`, like
/// Gymnasium's own order checks; everything else the caller passed in.
fn env_error(e: EnvError) -> PyErr {
    match e {
        EnvError::EpisodeOver => PyRuntimeError::new_err(e.to_string()),
        e => PyValueError::new_err(e.to_string()),
    }
}

/// A Python value as TOML; `key` names it in errors.
fn to_toml(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    // bool before int: Python's bool is an int.
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return v
            .extract::<i64>()
            .map(toml::Value::Integer)
            .map_err(|_| value_error(format!("config key `{key}`: {v} does not fit in 64 bits")));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        return Ok(toml::Value::Table(dict_to_table(Some(key), d)?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items = v
            .try_iter()?
            .enumerate()
            .map(|(i, x)| to_toml(&format!("{key}[{i}]"), &x?))
            .collect::<PyResult<_>>()?;
        return Ok(toml::Value::Array(items));
    }
    // NumPy scalars and other numbers: by their __index__ / __float__.
    if v.hasattr("__index__")? {
        return Ok(toml::Value::Integer(v.extract()?));
    }
    if v.hasattr("__float__")? {
        return Ok(toml::Value::Float(v.extract()?));
    }
    Err(PyTypeError::new_err(format!(
        "config key `{key}`: cannot use a value of type {} (expected bool, int, float, str, list or dict)",
        v.get_type().name()?
    )))
}

/// Overrides as a TOML table; keys may be nested dicts or dotted paths
/// (`{"task": {"max_steps": 100}}` or `{"task.max_steps": 100}`).
fn dict_to_table(prefix: Option<&str>, d: &Bound<'_, PyDict>) -> PyResult<toml::Table> {
    let mut out = toml::Table::new();
    for (k, v) in d.iter() {
        let k: String = k
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("config keys must be strings, got {k}")))?;
        let full = prefix.map_or(k.clone(), |p| format!("{p}.{k}"));
        let mut parts: Vec<&str> = k.split('.').collect();
        let leaf = parts.pop().unwrap_or_default();
        let mut value = to_toml(&full, &v)?;
        // "a.b.c": v  ->  {a: {b: {c: v}}}
        value = {
            let mut t = toml::Table::new();
            t.insert(leaf.to_string(), value);
            toml::Value::Table(t)
        };
        for p in parts.into_iter().rev() {
            let mut t = toml::Table::new();
            t.insert(p.to_string(), value);
            value = toml::Value::Table(t);
        }
        if let toml::Value::Table(t) = value {
            merge(&mut out, t);
        }
    }
    Ok(out)
}

/// The env's config: the file (if any), then the overrides, then `world`.
fn load_config(
    path: Option<&str>,
    overrides: Option<&Bound<'_, PyDict>>,
    world: Option<&str>,
) -> PyResult<EnvConfig> {
    let (mut tree, mut origin) = match path {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| value_error(format!("cannot read config {p}: {e}")))?;
            let tree: toml::Table =
                toml::from_str(&text).map_err(|e| value_error(format!("{p}: {e}")))?;
            (tree, p.to_string())
        }
        None => (toml::Table::new(), "the defaults".to_string()),
    };
    if let Some(d) = overrides {
        let over = dict_to_table(None, d)?;
        // The trainer's sections would be silently ignored: refuse them.
        if let Some(k) = over.keys().find(|k| TRAINER_KEYS.contains(&k.as_str())) {
            return Err(value_error(format!(
                "config key `{k}` configures skyfollow's trainer, not the env \
                 (the env reads `world`, `worlds`, `sim`, `task` and `detector`)"
            )));
        }
        merge(&mut tree, over);
        origin.push_str(" with the overrides");
    }
    if let Some(w) = world {
        tree.insert("world".into(), toml::Value::String(w.into()));
    }
    parse(tree, &origin).map_err(value_error)
}

/// The env's fixed facts, shared by [`Env`] and [`VecEnv`].
fn describe(env: &config::RustEnv, cfg: &EnvConfig) -> (usize, [usize; 3], Vec<(f32, f32, f32)>) {
    let actions = cfg
        .task
        .actions
        .iter()
        .map(|a| (a.forward, a.vertical, a.yaw_rate_deg))
        .collect();
    (env.action_count(), env.observation_space().shape, actions)
}

/// The RGB scene from the drone's camera (`render()`): one extra ray cast,
/// which leaves the episode's state as it was.
fn render_scene<'py>(
    py: Python<'py>,
    env: &mut config::RustEnv,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let frame = env
        .sim_mut()
        .capture(&[ImageType::Scene])
        .map_err(value_error)?;
    let img = frame
        .scene
        .ok_or_else(|| PyRuntimeError::new_err("the simulator rendered no scene image"))?;
    PyArray1::from_vec(py, img.data).reshape([img.height, img.width, img.channels])
}

/// One follow-task env (`skyfollow.SkyfollowEnv` wraps it).
#[pyclass(module = "skyfollow._skyfollow")]
struct Env {
    slot: Slot,
    cfg: EnvConfig,
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (config_path=None, overrides=None, world=None))]
    fn new(
        config_path: Option<&str>,
        overrides: Option<&Bound<'_, PyDict>>,
        world: Option<&str>,
    ) -> PyResult<Self> {
        let cfg = load_config(config_path, overrides, world)?;
        let env = build_env(&cfg).map_err(value_error)?;
        Ok(Self {
            slot: Slot::new(env),
            cfg,
        })
    }

    /// `(n_actions, (k, H, W), [(forward, vertical, yaw_rate_deg), ...])`.
    fn spec(&self) -> (usize, [usize; 3], Vec<(f32, f32, f32)>) {
        describe(&self.slot.env, &self.cfg)
    }

    #[getter]
    fn world(&self) -> String {
        self.cfg.world.clone()
    }

    #[getter]
    fn max_steps(&self) -> usize {
        self.cfg.task.max_steps
    }

    #[getter]
    fn started(&self) -> bool {
        self.slot.started()
    }

    /// `(obs, row)`; `seed=None` continues the sequence of the last seed.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray3<u8>>, PyRow)> {
        self.run(py, |slot, obs| slot.reset(seed, obs))
    }

    /// `(obs, row)` after `action`; the row carries reward and end flags.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: usize,
    ) -> PyResult<(Bound<'py, PyArray3<u8>>, PyRow)> {
        self.run(py, |slot, obs| slot.step(action, obs))
    }

    fn render<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        render_scene(py, &mut self.slot.env)
    }
}

impl Env {
    /// Runs `f` with the GIL released, writing into a new `(k, H, W)` array
    /// (other Python threads run meanwhile).
    fn run<'py, F>(&mut self, py: Python<'py>, f: F) -> PyResult<(Bound<'py, PyArray3<u8>>, PyRow)>
    where
        F: FnOnce(&mut Slot, &mut [u8]) -> Result<Row, EnvError> + Send,
    {
        let obs = PyArray3::<u8>::zeros(py, self.slot.env.observation_space().shape, false);
        // SAFETY: `obs` is new and not yet shared with Python.
        let buf = unsafe { obs.as_slice_mut() }.map_err(value_error)?;
        let slot = &mut self.slot;
        let row = py.detach(|| f(slot, buf)).map_err(env_error)?;
        Ok((obs, PyRow(row)))
    }
}

/// A [`Row`] as Python sees it: a tuple-like record read by the wrapper.
struct PyRow(Row);

impl<'py> IntoPyObject<'py> for PyRow {
    type Target = PyDict;
    type Output = Bound<'py, PyDict>;
    type Error = PyErr;

    /// The info dict of Gymnasium's single env, plus `reward`,
    /// `terminated`, `truncated` (popped by the wrapper).
    fn into_pyobject(self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = self.0;
        let d = PyDict::new(py);
        d.set_item("reward", r.reward as f64)?;
        d.set_item("terminated", r.terminated)?;
        d.set_item("truncated", r.truncated)?;
        d.set_item("detected", r.detected)?;
        d.set_item("collision", r.collision)?;
        d.set_item("step", r.step)?;
        d.set_item("episode_seed", r.episode_seed)?;
        if !r.person_distance.is_nan() {
            d.set_item("person_distance", r.person_distance as f64)?;
        }
        if r.detected {
            d.set_item("box", PyArray1::from_slice(py, &r.bbox))?;
            d.set_item("centring_error", r.centring_error as f64)?;
        }
        Ok(d)
    }
}

/// N envs stepped in parallel (`skyfollow.SkyfollowVectorEnv` wraps it).
#[pyclass(module = "skyfollow._skyfollow")]
struct VecEnv {
    slots: Vec<Slot>,
    cfg: EnvConfig,
    /// `None` for one env or one thread: no pool to hand work to.
    pool: Option<rayon::ThreadPool>,
}

#[pymethods]
impl VecEnv {
    #[new]
    #[pyo3(signature = (num_envs, config_path=None, overrides=None, world=None, num_threads=None))]
    fn new(
        num_envs: usize,
        config_path: Option<&str>,
        overrides: Option<&Bound<'_, PyDict>>,
        world: Option<&str>,
        num_threads: Option<usize>,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(value_error("num_envs: expected at least 1 env"));
        }
        let cfg = load_config(config_path, overrides, world)?;
        let slots = (0..num_envs)
            .map(|_| build_env(&cfg).map(Slot::new))
            .collect::<Result<Vec<_>, _>>()
            .map_err(value_error)?;
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let threads = num_threads.unwrap_or(cores).min(num_envs);
        if threads == 0 {
            return Err(value_error("num_threads: expected at least 1 thread"));
        }
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .thread_name(|i| format!("skyfollow-vec-{i}"))
                    .build()
                    .map_err(|e| {
                        PyRuntimeError::new_err(format!("cannot start the thread pool: {e}"))
                    })?,
            )
        } else {
            None
        };
        Ok(Self { slots, cfg, pool })
    }

    fn spec(&self) -> (usize, [usize; 3], Vec<(f32, f32, f32)>) {
        describe(&self.slots[0].env, &self.cfg)
    }

    #[getter]
    fn num_threads(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.current_num_threads())
    }

    #[getter]
    fn started(&self) -> bool {
        self.slots.iter().all(Slot::started)
    }

    /// Resets every env, env k with `seeds[k]` (`None`: its next seed).
    fn reset<'py>(&mut self, py: Python<'py>, seeds: Vec<Option<u64>>) -> PyResult<Batch<'py>> {
        if seeds.len() != self.slots.len() {
            return Err(value_error(format!(
                "seeds: expected {} seeds (one per env), got {}",
                self.slots.len(),
                seeds.len()
            )));
        }
        self.run(py, |slot, k, obs| slot.reset(seeds[k], obs))
    }

    /// Steps every env (next-step autoreset for those that had finished).
    /// `actions`: int64, one per env (the wrapper converts other integers).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Batch<'py>> {
        let actions = actions.as_slice().map_err(value_error)?;
        if actions.len() != self.slots.len() {
            return Err(value_error(format!(
                "actions: expected {} actions (one per env), got {}",
                self.slots.len(),
                actions.len()
            )));
        }
        let n = self.slots[0].env.action_count();
        if let Some((k, &a)) = actions
            .iter()
            .enumerate()
            .find(|(_, &a)| a < 0 || a as usize >= n)
        {
            return Err(value_error(format!(
                "actions[{k}] = {a} is out of range: the action space has {n} actions (0..{n})"
            )));
        }
        self.run(py, |slot, k, obs| {
            slot.step_or_reset(actions[k] as usize, obs)
        })
    }

    /// The scene of env `index`.
    #[pyo3(signature = (index=0))]
    fn render<'py>(&mut self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let n = self.slots.len();
        let slot = self
            .slots
            .get_mut(index)
            .ok_or_else(|| value_error(format!("render: env {index} of {n} does not exist")))?;
        render_scene(py, &mut slot.env)
    }
}

impl VecEnv {
    /// Runs `f` on every env with the GIL released, each writing its
    /// observation straight into its row of one new `(N, k, H, W)` array.
    fn run<'py, F>(&mut self, py: Python<'py>, f: F) -> PyResult<Batch<'py>>
    where
        F: Fn(&mut Slot, usize, &mut [u8]) -> Result<Row, EnvError> + Sync,
    {
        let [k, h, w] = self.slots[0].env.observation_space().shape;
        let n = self.slots.len();
        // SAFETY: every byte is written below before Python sees the array
        // (an error discards it).
        let obs = unsafe { PyArray4::<u8>::new(py, [n, k, h, w], false) };
        // SAFETY: `obs` is new and not yet shared with Python.
        let buf = unsafe { obs.as_slice_mut() }.map_err(value_error)?;
        let (slots, pool) = (&mut self.slots, &self.pool);
        let rows: Result<Vec<Row>, EnvError> = py.detach(|| {
            let work = || {
                slots
                    .par_iter_mut()
                    .zip(buf.par_chunks_mut(k * h * w))
                    .enumerate()
                    .map(|(i, (slot, o))| f(slot, i, o))
                    .collect()
            };
            match pool {
                Some(p) => p.install(work),
                None => slots
                    .iter_mut()
                    .zip(buf.chunks_mut(k * h * w))
                    .enumerate()
                    .map(|(i, (slot, o))| f(slot, i, o))
                    .collect(),
            }
        });
        let rows = rows.map_err(env_error)?;
        Batch::new(py, obs, &rows)
    }
}

/// A batch as Gymnasium's vector API wants it: `(obs, rewards, terminated,
/// truncated, info)`, info a dict of per-env arrays (`box` with its `_box`
/// mask, as Gymnasium marks keys that not every env has).
struct Batch<'py> {
    obs: Bound<'py, PyArray4<u8>>,
    rewards: Bound<'py, PyArray1<f64>>,
    terminated: Bound<'py, PyArray1<bool>>,
    truncated: Bound<'py, PyArray1<bool>>,
    info: Bound<'py, PyDict>,
}

impl<'py> Batch<'py> {
    fn new(py: Python<'py>, obs: Bound<'py, PyArray4<u8>>, rows: &[Row]) -> PyResult<Self> {
        let col = |f: fn(&Row) -> bool| PyArray1::from_iter(py, rows.iter().map(f));
        let detected = col(|r| r.detected);
        let info = PyDict::new(py);
        info.set_item("detected", &detected)?;
        info.set_item("_detected", col(|_| true))?;
        info.set_item("collision", col(|r| r.collision))?;
        info.set_item("_collision", col(|_| true))?;
        info.set_item(
            "box",
            PyArray2::from_vec2(
                py,
                &rows.iter().map(|r| r.bbox.to_vec()).collect::<Vec<_>>(),
            )
            .map_err(value_error)?,
        )?;
        info.set_item("_box", detected)?;
        info.set_item(
            "person_distance",
            PyArray1::from_iter(py, rows.iter().map(|r| r.person_distance)),
        )?;
        info.set_item("_person_distance", col(|r| !r.person_distance.is_nan()))?;
        info.set_item("step", PyArray1::from_iter(py, rows.iter().map(|r| r.step)))?;
        info.set_item("_step", col(|_| true))?;
        info.set_item(
            "episode_seed",
            PyArray1::from_iter(py, rows.iter().map(|r| r.episode_seed)),
        )?;
        info.set_item("_episode_seed", col(|_| true))?;
        Ok(Self {
            obs,
            rewards: PyArray1::from_iter(py, rows.iter().map(|r| r.reward as f64)),
            terminated: col(|r| r.terminated),
            truncated: col(|r| r.truncated),
            info,
        })
    }
}

impl<'py> IntoPyObject<'py> for Batch<'py> {
    type Target = PyTuple;
    type Output = Bound<'py, PyTuple>;
    type Error = PyErr;

    fn into_pyobject(self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        (
            self.obs,
            self.rewards,
            self.terminated,
            self.truncated,
            self.info,
        )
            .into_pyobject(py)
    }
}

#[pymodule]
fn _skyfollow(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    m.add_function(wrap_pyfunction!(next_episode_seed, m)?)?;
    Ok(())
}

/// `episode_seed(seed, episode)`: the seed of the `episode`-th unseeded
/// reset after `reset(seed=seed)` (for tests and for replaying episodes).
#[pyfunction]
fn next_episode_seed(seed: u64, episode: u64) -> u64 {
    skyfollow_task::episode_seed(seed, episode)
}
