//! The extension module `quadsim._quadsim` (feature `python`): thin PyO3 classes over
//! [`crate::env::EnvCore`], [`crate::vector::VectorCore`] and the policy file. The Gymnasium
//! classes (`quadsim.QuadrupedEnv`, `quadsim.VectorEnv`) are Python, in `py/quadsim/__init__.py`.
//!
//! Errors: a bad argument (terrain string, observation space, action shape, NaN in an action,
//! policy file) raises `ValueError` with the message of the Rust error, which names the field or
//! index; stepping an ended episode raises `RuntimeError`.
//!
//! Actions are read as float64 without rounding (a float32 array converts exactly) and copied
//! under the GIL; the physics then runs with the GIL released, and results are written into
//! numpy arrays with the GIL held again.

use crate::env::{observation_bounds, ActionMode, EnvCore, EnvError, EnvOptions};
use crate::remote::{CallbackBackend, Driver, RemoteError, RemoteWorker, TrainSettings};
use crate::vector::{ObsElement, Outputs, VectorCore, VectorError};
use crate::view::{EnvScene, EnvView};
use ars::train::TrainError;
use numpy::prelude::*;
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArray3, PyArrayLikeDyn, PyReadwriteArray1};
use policy_runtime::{GaitConfig, Policy, PolicyFile, Provenance, NUM_ACTIONS};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyTuple};
use quadsim_render::RenderOptions;
use shared_types::config::SimConfig;
use shared_types::hash;
use shared_types::observation::ObservationSpace;
use shared_types::robot::RobotDescription;
use shared_types::scenario::Terrain;
use std::path::{Path, PathBuf};

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A `ValueError` with the error's message and its causes (a file's OS error, say).
fn cause_error(e: impl std::error::Error) -> PyErr {
    PyValueError::new_err(shared_types::fs::error_chain(&e))
}

fn env_error(e: EnvError) -> PyErr {
    match e {
        EnvError::EpisodeOver { .. } => PyRuntimeError::new_err(e.to_string()),
        e => cause_error(e),
    }
}

fn vector_error(e: VectorError) -> PyErr {
    match e {
        VectorError::Env {
            source: EnvError::EpisodeOver { .. },
            ..
        }
        | VectorError::WorkerPanicked(_)
        | VectorError::Spawn(_) => PyRuntimeError::new_err(e.to_string()),
        e => cause_error(e),
    }
}

fn parse_space(obs: &str) -> PyResult<ObservationSpace> {
    obs.parse::<ObservationSpace>()
        .map_err(|e| value_error(format!("obs: {e}")))
}

/// A policy file and its runtime policy.
#[pyclass(name = "Policy", module = "quadsim._quadsim", frozen)]
pub struct PyPolicy {
    file: PolicyFile,
    policy: Policy,
    name: String,
}

impl PyPolicy {
    fn from_file(file: PolicyFile, name: String) -> PyResult<Self> {
        let policy = file.to_policy(&name).map_err(value_error)?;
        Ok(Self { file, policy, name })
    }
}

/// What an env is built from, checked (the single and the vector env take one).
#[pyclass(name = "_EnvOptions", module = "quadsim._quadsim", frozen)]
pub struct PyEnvOptions(EnvOptions);

#[pymethods]
impl PyEnvOptions {
    /// See `quadsim.QuadrupedEnv`'s arguments.
    #[new]
    #[pyo3(signature = (obs = None, terrain = "flat", horizon = 1000, action = "policy", gait_from = None, urdf = None, config = None))]
    fn new(
        obs: Option<&str>,
        terrain: &str,
        horizon: u64,
        action: &str,
        gait_from: Option<&Bound<'_, PyAny>>,
        urdf: Option<PathBuf>,
        config: Option<PathBuf>,
    ) -> PyResult<Self> {
        let terrain: Terrain = terrain
            .parse()
            .map_err(|e| value_error(format!("terrain: {e}")))?;
        let action_mode: ActionMode = action.parse().map_err(env_error)?;
        let wanted = obs.map(parse_space).transpose()?;
        let (policy, policy_name) = match gait_from {
            None => (
                PolicyFile::zero(
                    wanted.unwrap_or(ObservationSpace::ImuContacts),
                    GaitConfig::default(),
                ),
                "zero".to_string(),
            ),
            Some(g) => {
                let (file, name) = if let Ok(p) = g.cast::<PyPolicy>() {
                    let p = p.get();
                    (p.file.clone(), p.name.clone())
                } else {
                    let path: PathBuf = g.extract().map_err(|_| {
                        value_error("gait_from: expected a quadsim.Policy or a policy file path")
                    })?;
                    let name = path.display().to_string();
                    (PolicyFile::load(&path).map_err(cause_error)?, name)
                };
                if let Some(w) = wanted.filter(|w| *w != file.observation_space) {
                    return Err(env_error(EnvError::SpaceMismatch {
                        file: name,
                        found: file.observation_space,
                        wanted: w,
                    }));
                }
                (file, name)
            }
        };
        let robot = RobotDescription::load(urdf.as_deref()).map_err(cause_error)?;
        let config = SimConfig::load(config.as_deref()).map_err(cause_error)?;
        Ok(Self(EnvOptions {
            terrain,
            horizon_steps: horizon,
            action_mode,
            policy,
            policy_name,
            robot,
            config,
        }))
    }
}

/// Reads an action array as float64 (exact from float32 and ints) and checks its shape.
fn action_slice<'a>(
    a: &'a PyArrayLikeDyn<'_, f64, AllowTypeChange>,
    want: &[usize],
) -> PyResult<std::borrow::Cow<'a, [f64]>> {
    let shape = a.shape();
    if shape != want {
        return Err(value_error(format!(
            "action has shape {}; expected {}",
            shape_str(shape),
            shape_str(want)
        )));
    }
    Ok(match a.as_slice() {
        Ok(s) => std::borrow::Cow::Borrowed(s),
        Err(_) => std::borrow::Cow::Owned(a.as_array().iter().copied().collect()),
    })
}

fn shape_str(s: &[usize]) -> String {
    match s {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            s.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

#[pymethods]
impl PyPolicy {
    /// Reads and validates a policy file (`trainer train` writes them).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let file = PolicyFile::load(&path).map_err(cause_error)?;
        Self::from_file(file, path.display().to_string())
    }

    /// θ = 0 in `obs`: the open-loop gait (`trainer rollout --policy zero --obs OBS`).
    #[staticmethod]
    #[pyo3(signature = (obs = "imu-contacts"))]
    fn zero(obs: &str) -> PyResult<Self> {
        let file = PolicyFile::zero(parse_space(obs)?, GaitConfig::default());
        Self::from_file(file, "zero".into())
    }

    /// This policy with θ replaced (a (14, n) array; normalizer, gait and scaling kept).
    fn with_theta(&self, theta: PyArrayLikeDyn<'_, f64, AllowTypeChange>) -> PyResult<Self> {
        let n = self.file.observation_space.dim();
        if theta.shape() != [NUM_ACTIONS, n] {
            return Err(value_error(format!(
                "theta has shape {}; expected (14, {n}) for observation space {}",
                shape_str(theta.shape()),
                self.file.observation_space
            )));
        }
        let mut file = self.file.clone();
        file.theta.values = theta.as_array().iter().copied().collect();
        if let Some(i) = file.theta.values.iter().position(|v| !v.is_finite()) {
            return Err(value_error(format!(
                "theta[{}, {}] is {}: every value must be finite",
                i / n,
                i % n,
                file.theta.values[i]
            )));
        }
        file.provenance = Provenance::new(0, 0);
        let base = self.name.trim_end_matches(" (new theta)");
        Self::from_file(file, format!("{base} (new theta)"))
    }

    /// This policy with the normalizer's statistics replaced: `count` observations, the
    /// `mean` of each slot and `m2`, the sum of squared deviations from it (variance =
    /// m2 / count; ε and the std floor kept). Welford/Chan statistics, as `trainer train` keeps.
    fn with_normalizer(
        &self,
        count: u64,
        mean: PyArrayLikeDyn<'_, f64, AllowTypeChange>,
        m2: PyArrayLikeDyn<'_, f64, AllowTypeChange>,
    ) -> PyResult<Self> {
        let n = self.file.observation_space.dim();
        for (name, a) in [("mean", &mean), ("m2", &m2)] {
            if a.shape() != [n] {
                return Err(value_error(format!(
                    "{name} has shape {}; expected ({n},) for observation space {}",
                    shape_str(a.shape()),
                    self.file.observation_space
                )));
            }
        }
        let mut file = self.file.clone();
        file.normalizer.count = count;
        file.normalizer.mean = mean.as_array().iter().copied().collect();
        file.normalizer.m2 = m2.as_array().iter().copied().collect();
        file.validate(&self.name).map_err(value_error)?;
        Self::from_file(file, self.name.clone())
    }

    /// The normalizer's statistics: `(count, mean, m2)` (see `with_normalizer`).
    #[getter]
    #[allow(clippy::type_complexity)]
    fn normalizer<'py>(
        &self,
        py: Python<'py>,
    ) -> (u64, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let nz = &self.policy.normalizer;
        (
            nz.count,
            PyArray1::from_slice(py, &nz.mean),
            PyArray1::from_slice(py, &nz.m2),
        )
    }

    /// Raw actions `θ · normalize(o)` (float64, unclipped: the env clips to [−1, 1] exactly as
    /// the controller does) for one observation (n,) or a batch (B, n). Pass the env's float64
    /// observation (`obs_dtype=numpy.float64`) for the bits of `trainer rollout`.
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let n = self.file.observation_space.dim();
        let shape = obs.shape().to_vec();
        let view = obs.as_array();
        let one = |row: &[f64]| {
            let mut raw = [0.0; NUM_ACTIONS];
            self.policy.raw_actions(row, &mut raw);
            raw
        };
        match shape.as_slice() {
            [m] if *m == n => {
                let row: Vec<f64> = view.iter().copied().collect();
                Ok(PyArray1::from_slice(py, &one(&row)).into_any())
            }
            [b, m] if *m == n => {
                let mut out = Vec::with_capacity(b * NUM_ACTIONS);
                let mut row = vec![0.0; n];
                for r in view.rows() {
                    row.iter_mut().zip(r.iter()).for_each(|(d, s)| *d = *s);
                    out.extend_from_slice(&one(&row));
                }
                let a = PyArray1::from_vec(py, out);
                Ok(a.reshape([*b, NUM_ACTIONS])?.into_any())
            }
            _ => Err(value_error(format!(
                "obs has shape {}; expected ({n},) or (batch, {n}) for observation space {}",
                shape_str(&shape),
                self.file.observation_space
            ))),
        }
    }

    /// Writes the policy file (shortest round-trip floats: loads back to the same bits).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.file.save(Path::new(&path)).map_err(cause_error)
    }

    /// θ as a (14, n) float64 array (a copy).
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.file.observation_space.dim();
        PyArray1::from_slice(py, &self.file.theta.values).reshape([NUM_ACTIONS, n])
    }

    /// The observation space's name (`imu`, `imu-force`, `imu-contacts`).
    #[getter]
    fn observation_space(&self) -> &'static str {
        self.file.observation_space.name()
    }

    /// The observation slot names, in order.
    #[getter]
    fn slot_names(&self) -> Vec<&'static str> {
        self.file.observation_space.slot_names().to_vec()
    }

    /// Mean of each observation slot in the normalizer.
    #[getter]
    fn normalizer_mean<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.policy.normalizer.mean)
    }

    /// The divisor of each slot in the normalizer (`max(√(var + ε), min_std)`; 1 when empty).
    #[getter]
    fn normalizer_std<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let n = self.policy.normalizer.dim();
        let std: Vec<f64> = (0..n).map(|i| self.policy.normalizer.std(i)).collect();
        PyArray1::from_vec(py, std)
    }

    /// Where the policy came from: its file path, `zero`, or `… (new theta)`.
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// The policy file's JSON text.
    fn to_json(&self) -> PyResult<String> {
        self.file.to_json_string().map_err(value_error)
    }

    /// A policy from a policy file's JSON text; `name` names it in errors.
    #[staticmethod]
    fn from_json(text: &str, name: &str) -> PyResult<Self> {
        let file = PolicyFile::from_json_str(text, name).map_err(value_error)?;
        Self::from_file(file, name.to_string())
    }

    /// Pickling: the policy file's JSON text (shortest round-trip floats: the same bits back).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = slf.get();
        let from_json = py.get_type::<PyPolicy>().getattr("from_json")?;
        let args = (
            me.file.to_json_string().map_err(value_error)?,
            me.name.clone(),
        );
        (from_json, args).into_pyobject(py)
    }

    fn __repr__(&self) -> String {
        format!(
            "quadsim.Policy({}, obs={}, iteration {})",
            self.name, self.file.observation_space, self.file.provenance.iteration
        )
    }
}

/// One environment (the core of `quadsim.QuadrupedEnv`).
#[pyclass(name = "_Env", module = "quadsim._quadsim")]
pub struct PyEnv {
    core: EnvCore,
    obs_f64: bool,
    /// The renderer, with `render_mode="rgb_array"` only: without it nothing is drawn or held.
    view: Option<EnvView>,
    /// The scene, with `render_mode="rerun"` only (`scene_static`, `scene_frame`).
    scene: Option<EnvScene>,
    /// Hash of the gait's policy file (hex), as a recording's `policy_hash`.
    policy_hash: String,
}

impl PyEnv {
    fn obs_array<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let o = self.core.observation();
        if self.obs_f64 {
            PyArray1::from_slice(py, o).into_any()
        } else {
            let mut buf = [0f32; shared_types::observation::MAX_OBS_DIM];
            for (b, v) in buf.iter_mut().zip(o) {
                *b = *v as f32;
            }
            PyArray1::from_slice(py, &buf[..o.len()]).into_any()
        }
    }

    fn info_dict<'py>(&self, py: Python<'py>, with_hash: bool) -> PyResult<Bound<'py, PyDict>> {
        let c = &self.core;
        let s = c.sample();
        let d = PyDict::new(py);
        d.set_item("step", s.step)?;
        d.set_item("seed", c.seed())?;
        d.set_item("distance_m", c.distance_m())?;
        d.set_item("lateral_m", c.lateral_m())?;
        d.set_item("return_per_step", c.return_per_step())?;
        d.set_item("fallen", s.has_fallen())?;
        let grf = PyArray1::from_slice(py, s.grf_f_base.as_flattened()).reshape([4, 3])?;
        d.set_item("grf_f_base", grf)?;
        let contact: [u8; 4] = s.contact.map(|c| u8::from(c != 0));
        d.set_item("contact", PyArray1::from_slice(py, &contact))?;
        if with_hash {
            d.set_item("state_hash", hash::hex(c.state_hash()))?;
        }
        Ok(d)
    }
}

#[pymethods]
impl PyEnv {
    /// See `quadsim.QuadrupedEnv`.
    /// `render_size`: (width, height) of the pictures `render` draws (px), or None to draw none.
    #[new]
    /// `scene`: keep the scene of each step for `scene_frame` (`render_mode="rerun"`).
    #[pyo3(signature = (options, obs_f64, render_size = None, scene = false))]
    fn new(
        py: Python<'_>,
        options: &PyEnvOptions,
        obs_f64: bool,
        render_size: Option<(u32, u32)>,
        scene: bool,
    ) -> PyResult<Self> {
        let opts = options.0.clone();
        let policy_json = opts.policy.to_json_string().map_err(value_error)?;
        let policy_hash = hash::hex(hash::of_bytes(policy_json.as_bytes()));
        let scene = scene.then(|| EnvScene::new(&opts.robot));
        let view = render_size
            .map(|(width, height)| {
                let o = RenderOptions {
                    width,
                    height,
                    ..RenderOptions::default()
                };
                EnvView::new(&opts.robot, o)
            })
            .transpose()
            .map_err(value_error)?;
        let mut core = py.detach(|| EnvCore::new(opts)).map_err(env_error)?;
        core.set_scene_targets(scene.is_some());
        Ok(Self {
            core,
            obs_f64,
            view,
            scene,
            policy_hash,
        })
    }

    /// The static part of a recording of this episode (`render_mode="rerun"`): a dict with
    /// `robot_name`, `links` (description order; each a dict of `name`, `parent` and
    /// `geometry`, a list of dicts of `role`, `shape` ("box", "cylinder" or "sphere"),
    /// `half_extents_m` / `radius_m` / `half_length_m`, `translation_m`, `rotation_xyzw`,
    /// `color_rgba`), `terrain_vertices` ((n, 3) float64, m, world) and `terrain_triangles`
    /// ((k, 3) uint32) of the sim's terrain over `x_range` × `y_range` (m, world), with its
    /// `terrain_normals` ((n, 3) float64, unit) and `terrain_colors` ((n, 3) uint8), and the
    /// recording info `scenario`, `seed`, `policy_hash` (the gait file's), `config_hash`, as
    /// `trainer rollout --rerun` makes them.
    fn scene_static<'py>(
        &self,
        py: Python<'py>,
        x_range: (f64, f64),
        y_range: (f64, f64),
    ) -> PyResult<Bound<'py, PyDict>> {
        let Some(scene) = self.scene.as_ref() else {
            return Err(PyRuntimeError::new_err(
                "scene_static: this env was made without render_mode='rerun'",
            ));
        };
        let sim = self.core.sim();
        let mesh = sim_server::mesh::terrain_mesh(
            sim.terrain(),
            [x_range.0, x_range.1],
            [y_range.0, y_range.1],
        );
        let d = PyDict::new(py);
        let robot = scene.robot();
        d.set_item("robot_name", &robot.name)?;
        let links = PyList::empty(py);
        for l in &robot.links {
            let ld = PyDict::new(py);
            ld.set_item("name", &l.name)?;
            ld.set_item("parent", l.parent.as_deref())?;
            let geometry = PyList::empty(py);
            for g in &l.geometry {
                let gd = PyDict::new(py);
                gd.set_item(
                    "role",
                    match g.role {
                        quadsim_scene::GeometryRole::Visual => "visual",
                        quadsim_scene::GeometryRole::Collision => "collision",
                    },
                )?;
                match g.shape {
                    quadsim_scene::LinkShape::Box { half_extents_m } => {
                        gd.set_item("shape", "box")?;
                        gd.set_item("half_extents_m", half_extents_m)?;
                    }
                    quadsim_scene::LinkShape::Cylinder {
                        radius_m,
                        half_length_m,
                    } => {
                        gd.set_item("shape", "cylinder")?;
                        gd.set_item("radius_m", radius_m)?;
                        gd.set_item("half_length_m", half_length_m)?;
                    }
                    quadsim_scene::LinkShape::Sphere { radius_m } => {
                        gd.set_item("shape", "sphere")?;
                        gd.set_item("radius_m", radius_m)?;
                    }
                }
                gd.set_item("translation_m", g.pose_f_link.translation_m)?;
                gd.set_item("rotation_xyzw", g.pose_f_link.rotation_xyzw)?;
                gd.set_item("color_rgba", g.color_rgba)?;
                geometry.append(gd)?;
            }
            ld.set_item("geometry", geometry)?;
            links.append(ld)?;
        }
        d.set_item("links", links)?;
        let n = mesh.vertices_f_world.len();
        let v = PyArray1::from_slice(py, mesh.vertices_f_world.as_flattened()).reshape([n, 3])?;
        d.set_item("terrain_vertices", v)?;
        let k = mesh.triangles.len();
        let t = PyArray1::from_slice(py, mesh.triangles.as_flattened()).reshape([k, 3])?;
        d.set_item("terrain_triangles", t)?;
        let normals = mesh.vertex_normals();
        let v = PyArray1::from_slice(py, normals.as_flattened()).reshape([n, 3])?;
        d.set_item("terrain_normals", v)?;
        let colors = mesh.height_colors();
        let v = PyArray1::from_slice(py, colors.as_flattened()).reshape([n, 3])?;
        d.set_item("terrain_colors", v)?;
        d.set_item("scenario", self.core.scenario().name())?;
        d.set_item("seed", self.core.seed())?;
        d.set_item("policy_hash", &self.policy_hash)?;
        d.set_item("config_hash", sim.config().hash_hex())?;
        Ok(d)
    }

    /// The current step as a recording's frame (`render_mode="rerun"`), a dict of `step` (the
    /// recorder's index: 0 for the first step), `time_s`, `link_translations_m` ((links, 3)),
    /// `link_rotations_xyzw` ((links, 4)), `foot_pos_m`, `grf_n`, `foot_targets_m` ((4, 3),
    /// world; the targets None unless the step had policy actions), `contact` ((4,) bool),
    /// `roll_rad`, `pitch_rad`, `base_height_m`, `distance_m`, `reward` and `actions` (the
    /// step's, (action_dim,); zeros at reset), all float64 as the Rust recorder's input.
    fn scene_frame<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let Some(scene) = self.scene.as_mut() else {
            return Err(PyRuntimeError::new_err(
                "scene_frame: this env was made without render_mode='rerun'",
            ));
        };
        let core = &self.core;
        let f = scene.frame(core);
        let d = PyDict::new(py);
        d.set_item("step", f.step)?;
        d.set_item("time_s", f.time_s)?;
        let n = f.link_poses_f_world.len();
        let t: Vec<f64> = f
            .link_poses_f_world
            .iter()
            .flat_map(|p| p.translation_m)
            .collect();
        let q: Vec<f64> = f
            .link_poses_f_world
            .iter()
            .flat_map(|p| p.rotation_xyzw)
            .collect();
        d.set_item(
            "link_translations_m",
            PyArray1::from_vec(py, t).reshape([n, 3])?,
        )?;
        d.set_item(
            "link_rotations_xyzw",
            PyArray1::from_vec(py, q).reshape([n, 4])?,
        )?;
        let m43 = |a: &[[f64; 3]; 4]| PyArray1::from_slice(py, a.as_flattened()).reshape([4, 3]);
        d.set_item("foot_pos_m", m43(&f.foot_pos_f_world)?)?;
        d.set_item("grf_n", m43(&f.grf_f_world_n)?)?;
        if core.foot_targets_f_base().is_some() {
            d.set_item("foot_targets_m", m43(&f.foot_target_f_world)?)?;
        } else {
            d.set_item("foot_targets_m", py.None())?;
        }
        d.set_item("contact", PyArray1::from_slice(py, &f.contact))?;
        d.set_item("roll_rad", f.roll_rad)?;
        d.set_item("pitch_rad", f.pitch_rad)?;
        d.set_item("base_height_m", f.base_height_m)?;
        d.set_item("distance_m", f.distance_m)?;
        d.set_item("reward", f.reward)?;
        let dim = core.action_mode().dim();
        let a = core.actions();
        let last = if core.steps() > 0 {
            &a[a.len() - dim..]
        } else {
            &[0.0; NUM_ACTIONS][..dim]
        };
        d.set_item("actions", PyArray1::from_slice(py, last))?;
        Ok(d)
    }

    /// The picture of the current step: a (height, width, 3) uint8 RGB array, drawn with the
    /// GIL released. The sim is only read.
    fn render<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let Some(view) = self.view.as_mut() else {
            return Err(PyRuntimeError::new_err(
                "render: this env was made without render_mode='rgb_array'",
            ));
        };
        let core = &self.core;
        let (w, h) = view.size();
        let px = py
            .detach(|| view.render(core).map(|p| p.to_vec()))
            .map_err(value_error)?;
        PyArray1::from_vec(py, px).reshape([h as usize, w as usize, 3])
    }

    /// The picture of the current step as PNG bytes.
    fn render_png<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        self.render(py)?;
        let png = self
            .view
            .as_ref()
            .map(EnvView::png)
            .transpose()
            .map_err(value_error)?;
        Ok(PyBytes::new(py, &png.unwrap_or_default()))
    }

    /// The actions of this episode's steps, a (steps, action_dim) float64 array (a copy).
    fn actions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let dim = self.core.action_mode().dim();
        let a = self.core.actions();
        PyArray1::from_slice(py, a).reshape([a.len() / dim, dim])
    }

    /// Resets to `seed` and takes the steps of `actions` ((steps, action_dim), as `actions()`
    /// gives them), with the GIL released: the episode where it was, to the bit.
    fn replay(
        &mut self,
        py: Python<'_>,
        seed: u64,
        actions: PyArrayLikeDyn<'_, f64, AllowTypeChange>,
    ) -> PyResult<()> {
        let dim = self.core.action_mode().dim();
        let shape = actions.shape().to_vec();
        if shape.len() != 2 || shape[1] != dim {
            return Err(value_error(format!(
                "actions to replay have shape {}; expected (steps, {dim})",
                shape_str(&shape)
            )));
        }
        let a: Vec<f64> = actions.as_array().iter().copied().collect();
        let core = &mut self.core;
        py.detach(|| core.replay(seed, &a)).map_err(env_error)
    }

    /// The current episode's seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.core.seed()
    }

    /// Steps taken since reset.
    #[getter]
    fn steps(&self) -> u64 {
        self.core.steps()
    }

    /// Starts the episode of `seed`; returns (observation, info).
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
        let core = &mut self.core;
        py.detach(|| core.reset(seed)).map_err(env_error)?;
        Ok((self.obs_array(py), self.info_dict(py, true)?))
    }

    /// One step; returns (observation, reward, terminated, truncated, info). info carries the
    /// state hash at the episode's last step, and every step with `info_hash` (hashing the
    /// world costs about a tenth of a step).
    #[pyo3(signature = (action, info_hash = false))]
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
        info_hash: bool,
    ) -> PyResult<(Bound<'py, PyAny>, f64, bool, bool, Bound<'py, PyDict>)> {
        let dim = self.core.action_mode().dim();
        // Copied under the GIL: Python code may change the array while the physics runs.
        let mut buf = [0.0; NUM_ACTIONS];
        buf[..dim].copy_from_slice(&action_slice(&action, &[dim])?);
        let core = &mut self.core;
        let out = py.detach(|| core.step(&buf[..dim])).map_err(env_error)?;
        let info = self.info_dict(py, info_hash || out.terminated || out.truncated)?;
        Ok((
            self.obs_array(py),
            out.reward,
            out.terminated,
            out.truncated,
            info,
        ))
    }

    /// The sim's state hash now, as 16 hex digits (`trainer rollout`'s `state_hash`).
    fn state_hash(&self) -> String {
        hash::hex(self.core.state_hash())
    }

    /// The current observation as float64 (the controller's own values).
    fn observation_f64<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.core.observation())
    }

    /// (low, high) of the observation slots (float64; see `quadsim.QuadrupedEnv`).
    fn observation_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let (lo, hi) = observation_bounds(self.core.space());
        (PyArray1::from_vec(py, lo), PyArray1::from_vec(py, hi))
    }

    /// (low, high) of the action values.
    fn action_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let (lo, hi) = self.core.action_bounds();
        (PyArray1::from_slice(py, lo), PyArray1::from_slice(py, hi))
    }

    /// The observation space's name.
    #[getter]
    fn obs(&self) -> &'static str {
        self.core.space().name()
    }

    /// The observation slot names.
    #[getter]
    fn slot_names(&self) -> Vec<&'static str> {
        self.core.space().slot_names().to_vec()
    }

    /// The action mode's name.
    #[getter]
    fn action(&self) -> &'static str {
        self.core.action_mode().name()
    }

    /// The horizon (steps).
    #[getter]
    fn horizon(&self) -> u64 {
        self.core.horizon_steps()
    }

    /// The control period (s).
    #[getter]
    fn control_dt_s(&self) -> f64 {
        self.core.control_dt_s()
    }

    /// Policy actions clipped to [−1, 1] since reset.
    #[getter]
    fn action_clips(&self) -> u64 {
        self.core.action_clips()
    }
}

/// N environments stepped across threads (the core of `quadsim.VectorEnv`).
#[pyclass(name = "_VectorEnv", module = "quadsim._quadsim")]
pub struct PyVectorEnv {
    core: VectorCore,
}

fn with_outputs<O: numpy::Element + ObsElement, R>(
    obs: &Bound<'_, PyAny>,
    reward: &mut PyReadwriteArray1<'_, f64>,
    terminated: &mut PyReadwriteArray1<'_, bool>,
    truncated: &mut PyReadwriteArray1<'_, bool>,
    f: impl FnOnce(Outputs<'_, O>) -> R,
) -> PyResult<R> {
    let arr = obs.cast::<numpy::PyArray2<O>>()?;
    let mut rw = arr.try_readwrite().map_err(value_error)?;
    let out = Outputs {
        obs: rw.as_slice_mut().map_err(value_error)?,
        reward: reward.as_slice_mut().map_err(value_error)?,
        terminated: terminated.as_slice_mut().map_err(value_error)?,
        truncated: truncated.as_slice_mut().map_err(value_error)?,
    };
    Ok(f(out))
}

impl PyVectorEnv {
    /// Writes the last results into the caller's arrays, with the GIL held (Python code may
    /// touch them otherwise).
    fn write(
        &self,
        obs: &Bound<'_, PyAny>,
        reward: &mut PyReadwriteArray1<'_, f64>,
        terminated: &mut PyReadwriteArray1<'_, bool>,
        truncated: &mut PyReadwriteArray1<'_, bool>,
    ) -> PyResult<()> {
        let core = &self.core;
        let r = if obs.cast::<numpy::PyArray2<f32>>().is_ok() {
            with_outputs::<f32, _>(obs, reward, terminated, truncated, |o| {
                core.write_outputs(o)
            })?
        } else {
            with_outputs::<f64, _>(obs, reward, terminated, truncated, |o| {
                core.write_outputs(o)
            })?
        };
        r.map_err(vector_error)
    }
}

#[pymethods]
impl PyVectorEnv {
    /// See `quadsim.VectorEnv`.
    #[new]
    fn new(
        py: Python<'_>,
        num_envs: usize,
        threads: usize,
        options: &PyEnvOptions,
    ) -> PyResult<Self> {
        let opts = &options.0;
        let core = py
            .detach(|| VectorCore::new(opts, num_envs, threads))
            .map_err(vector_error)?;
        Ok(Self { core })
    }

    /// Resets every env (env i on `seed + i`, or on its next seed when `seed` is None) and
    /// writes the observations into `obs` (float32 or float64, (n, obs_dim), C-contiguous).
    #[pyo3(signature = (seed, obs, reward, terminated, truncated))]
    fn reset(
        &mut self,
        py: Python<'_>,
        seed: Option<u64>,
        obs: &Bound<'_, PyAny>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
    ) -> PyResult<()> {
        let core = &mut self.core;
        py.detach(|| core.run_reset(seed)).map_err(vector_error)?;
        self.write(obs, &mut reward, &mut terminated, &mut truncated)
    }

    /// Steps every env with `actions` ((n, action_dim), read as float64) and writes the
    /// results into the given arrays, with the GIL released.
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyArrayLikeDyn<'_, f64, AllowTypeChange>,
        obs: &Bound<'_, PyAny>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
    ) -> PyResult<()> {
        let a = action_slice(&actions, &[self.core.num_envs(), self.core.action_dim()])?;
        self.core.set_actions(&a).map_err(vector_error)?;
        let core = &mut self.core;
        py.detach(|| core.run_step()).map_err(vector_error)?;
        self.write(obs, &mut reward, &mut terminated, &mut truncated)
    }

    /// Writes each env's forward distance since its reset (m), steps and seed into the arrays.
    fn episode_stats(
        &self,
        mut distance_m: PyReadwriteArray1<'_, f64>,
        mut steps: PyReadwriteArray1<'_, u64>,
        mut seed: PyReadwriteArray1<'_, u64>,
    ) -> PyResult<()> {
        let d = distance_m.as_slice_mut().map_err(value_error)?;
        let st = steps.as_slice_mut().map_err(value_error)?;
        let se = seed.as_slice_mut().map_err(value_error)?;
        let n = self.core.num_envs();
        if d.len() != n || st.len() != n || se.len() != n {
            return Err(value_error(format!(
                "episode_stats: arrays of length {n} expected"
            )));
        }
        self.core.for_each_env(|i, e| {
            d[i] = e.distance_m();
            st[i] = e.steps();
            se[i] = e.seed();
        });
        Ok(())
    }

    /// (low, high) of one env's observation slots (float64).
    fn observation_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let mut space = None;
        self.core.for_each_env(|_, e| space = Some(e.space()));
        let (lo, hi) = observation_bounds(space.unwrap_or(ObservationSpace::Imu));
        (PyArray1::from_vec(py, lo), PyArray1::from_vec(py, hi))
    }

    /// (low, high) of one env's action values.
    fn action_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let mut b = (Vec::new(), Vec::new());
        self.core.for_each_env(|i, e| {
            if i == 0 {
                let (lo, hi) = e.action_bounds();
                b = (lo.to_vec(), hi.to_vec());
            }
        });
        (PyArray1::from_vec(py, b.0), PyArray1::from_vec(py, b.1))
    }

    /// Each env's state hash now (16 hex digits).
    fn state_hashes(&self) -> Vec<String> {
        let mut v = Vec::with_capacity(self.core.num_envs());
        self.core
            .for_each_env(|_, e| v.push(hash::hex(e.state_hash())));
        v
    }

    /// Number of envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.core.num_envs()
    }

    /// Threads stepping them.
    #[getter]
    fn threads(&self) -> usize {
        self.core.threads()
    }

    /// Observation values per env.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.core.obs_dim()
    }

    /// Action values per env.
    #[getter]
    fn action_dim(&self) -> usize {
        self.core.action_dim()
    }
}

/// Steps/s of `trainer rollout --via inproc`'s loop (sim + controller with the policy, in
/// Rust, GIL released) over one episode of `steps` steps; the baseline of `python/bench.py`.
#[pyfunction]
#[pyo3(signature = (policy, terrain = "flat", steps = 2000, seed = 0))]
fn bench_rust_rollout(
    py: Python<'_>,
    policy: &Bound<'_, PyPolicy>,
    terrain: &str,
    steps: u64,
    seed: u64,
) -> PyResult<(f64, u64, String)> {
    let opts = PyEnvOptions::new(
        None,
        terrain,
        steps,
        "policy",
        Some(policy.as_any()),
        None,
        None,
    )?
    .0;
    let p = policy.get();
    let file = p.file.clone();
    let name = p.name.clone();
    py.detach(move || crate::bench::rust_rollout(&opts, &file, &name, seed))
        .map_err(value_error)
}

/// One sim and controller that run `quadsim.ray_ars`'s task messages (a Ray actor holds one).
#[pyclass(name = "_RolloutWorker", module = "quadsim._quadsim")]
pub struct PyRolloutWorker {
    inner: RemoteWorker,
}

#[pymethods]
impl PyRolloutWorker {
    /// A worker for `plan_json` (the driver's `plan_json()`).
    #[new]
    fn new(py: Python<'_>, plan_json: &str) -> PyResult<Self> {
        let inner = py
            .detach(|| RemoteWorker::from_plan_json(plan_json))
            .map_err(remote_error)?;
        Ok(Self { inner })
    }

    /// Runs a task message (bytes) with the GIL released; returns its outcome message.
    fn run<'py>(&mut self, py: Python<'py>, task: &[u8]) -> PyResult<Bound<'py, PyBytes>> {
        let inner = &mut self.inner;
        let outcome = py.detach(|| inner.run(task)).map_err(remote_error)?;
        Ok(PyBytes::new(py, &outcome))
    }
}

fn remote_error(e: RemoteError) -> PyErr {
    match e {
        RemoteError::Setting { .. }
        | RemoteError::Load { .. }
        | RemoteError::Plan(_)
        | RemoteError::Malformed { .. }
        | RemoteError::Train(TrainError::Config(_)) => value_error(e),
        e => PyRuntimeError::new_err(e.to_string()),
    }
}

/// `trainer train`'s loop and run folder with the batches run by a Python function (the core
/// of `quadsim.ray_ars`). Defaults are `trainer train`'s.
#[pyclass(name = "_TrainDriver", module = "quadsim._quadsim")]
pub struct PyTrainDriver {
    inner: Driver,
}

#[pymethods]
impl PyTrainDriver {
    /// Opens the run folder `out` (`trainer train --out OUT [--resume]`).
    #[new]
    #[pyo3(signature = (out, *, obs = "imu-contacts", iterations = 20, seed = 0, episode_steps = 2000, directions = 16, top_b = 16, step_size = 0.03, noise = 0.05, terrain = "rough:0.104", eval_episodes = 4, fall_scoring = "hold-last", randomize = true, urdf = None, config = None, resume = false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        out: PathBuf,
        obs: &str,
        iterations: u64,
        seed: u64,
        episode_steps: u64,
        directions: usize,
        top_b: usize,
        step_size: f64,
        noise: f64,
        terrain: &str,
        eval_episodes: usize,
        fall_scoring: &str,
        randomize: bool,
        urdf: Option<PathBuf>,
        config: Option<PathBuf>,
        resume: bool,
    ) -> PyResult<Self> {
        let settings = TrainSettings {
            obs: obs.into(),
            iterations,
            seed,
            episode_steps,
            directions,
            top_b,
            step_size,
            noise,
            terrain: terrain.into(),
            eval_episodes,
            fall_scoring: fall_scoring.into(),
            randomize,
            urdf,
            config,
        };
        let inner = Driver::open(&settings, &out, resume).map_err(remote_error)?;
        Ok(Self { inner })
    }

    /// The plan as JSON, for `_RolloutWorker(plan_json)`.
    fn plan_json(&self) -> String {
        self.inner.plan_json()
    }

    /// Runs the remaining iterations: `run_batch(tasks)` gets a list of task messages (bytes)
    /// and must return their outcome messages in the same order; `on_progress(done, total,
    /// eval_return_per_step)` is called after each checkpoint. An exception raised by either
    /// is raised again here, after the run folder was left at its last checkpoint.
    #[pyo3(signature = (run_batch, workers, stop_after = None, on_progress = None))]
    fn run(
        &mut self,
        py: Python<'_>,
        run_batch: Py<PyAny>,
        workers: usize,
        stop_after: Option<u64>,
        on_progress: Option<Py<PyAny>>,
    ) -> PyResult<()> {
        // The first Python exception, kept to be raised as itself (a KeyboardInterrupt stays
        // one) rather than as the batch error's text.
        let raised: std::sync::Mutex<Option<PyErr>> = std::sync::Mutex::new(None);
        let keep = |e: PyErr| {
            let text = e.to_string();
            if let Ok(mut r) = raised.lock() {
                r.get_or_insert(e);
            }
            text
        };
        let mut backend = CallbackBackend::new(workers, |tasks: Vec<Vec<u8>>| {
            Python::attach(|py| {
                let list = PyList::new(py, tasks.iter().map(|t| PyBytes::new(py, t)))?;
                let replies = run_batch.call1(py, (list,))?;
                replies
                    .bind(py)
                    .try_iter()?
                    .map(|r| Ok(r?.cast::<PyBytes>()?.as_bytes().to_vec()))
                    .collect::<PyResult<Vec<Vec<u8>>>>()
            })
            .map_err(|e| format!("run_batch: {}", keep(e)))
        });
        let inner = &mut self.inner;
        let ran = py.detach(|| {
            inner.run(&mut backend, stop_after, |p| {
                if let Some(f) = &on_progress {
                    Python::attach(|py| {
                        if let Err(e) = f.call1(py, (p.done, p.total, p.row.eval_return_per_step)) {
                            keep(e);
                        }
                    });
                }
            })
        });
        if let Some(e) = raised.lock().ok().and_then(|mut r| r.take()) {
            return Err(e);
        }
        ran.map_err(remote_error)
    }

    /// θ now as `trainer train --json`'s `theta_hash` (16 hex digits).
    fn theta_hash(&self) -> String {
        self.inner.theta_hash()
    }

    /// Completed iterations.
    #[getter]
    fn iterations_done(&self) -> u64 {
        self.inner.state().iterations_done
    }

    /// The iteration the run was opened at (0 unless resumed).
    #[getter]
    fn resumed_from(&self) -> u64 {
        self.inner.resumed_from()
    }

    /// The curve's rows as dicts (curve.csv's columns).
    fn curve<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.inner
            .state()
            .curve
            .iter()
            .map(|r| {
                let d = PyDict::new(py);
                d.set_item("iteration", r.iteration)?;
                d.set_item("eval_return_per_step", r.eval_return_per_step)?;
                d.set_item("eval_distance_m", r.eval_distance_m)?;
                d.set_item("eval_falls", r.eval_falls)?;
                d.set_item("mean_return_per_step", r.mean_return_per_step)?;
                d.set_item("max_return_per_step", r.max_return_per_step)?;
                d.set_item("steps", r.steps)?;
                d.set_item("wall_s", r.wall_s)?;
                Ok(d)
            })
            .collect()
    }
}

/// The extension module.
#[pymodule]
#[pyo3(name = "_quadsim")]
fn quadsim_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPolicy>()?;
    m.add_class::<PyEnvOptions>()?;
    m.add_class::<PyEnv>()?;
    m.add_class::<PyVectorEnv>()?;
    m.add_class::<PyRolloutWorker>()?;
    m.add_class::<PyTrainDriver>()?;
    m.add_function(wrap_pyfunction!(bench_rust_rollout, m)?)?;
    m.add("NUM_ACTIONS", NUM_ACTIONS)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
