use s2v_sim::VisualPreset;
use serde::{Deserialize, Serialize};

/// A camera a task offers for pixel observations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraInfo {
    pub name: String,
    pub index: usize,
}

/// The image a task produces by default (the paper's setting for its benchmark).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImageSpec {
    pub width: usize,
    pub height: usize,
    /// Camera names, stacked along channels in this order.
    pub cameras: Vec<String>,
    /// RGB plus metric depth per camera.
    pub depth: bool,
    /// DrQ-style defaults for visual learning; 1 where the benchmark uses none.
    pub frame_stack: usize,
    pub action_repeat: usize,
}

/// A benchmark suite: where a task comes from, and whose defaults its presets follow.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Suite {
    Dmc,
    Adroit,
    ManiSkill,
}

impl Suite {
    /// The id prefix (`dmc`, `adroit`, `maniskill`).
    pub fn as_str(self) -> &'static str {
        match self {
            Suite::Dmc => "dmc",
            Suite::Adroit => "adroit",
            Suite::ManiSkill => "maniskill",
        }
    }
    /// The range every episode return of the suite's tasks lies in, where the suite fixes
    /// one: DeepMind Control's rewards lie in [0, 1] per control step and its episodes are
    /// 1000 control steps (however many an action repeat groups), so returns lie in
    /// [0, 1000]. Adroit's shaped rewards and ManiSkill's have no such bound.
    pub fn return_range(self) -> Option<(f64, f64)> {
        match self {
            Suite::Dmc => Some((0.0, 1000.0)),
            Suite::Adroit | Suite::ManiSkill => None,
        }
    }
    /// The name reports show (`DMControl`, `Adroit`, `ManiSkill`).
    pub fn label(self) -> &'static str {
        match self {
            Suite::Dmc => "DMControl",
            Suite::Adroit => "Adroit",
            Suite::ManiSkill => "ManiSkill",
        }
    }
}

/// What an environment promises: everything a learner needs to size its networks and buffers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskSpec {
    /// `suite/name[-version]`, e.g. `dmc/cartpole-swingup`.
    pub id: String,
    pub state_dim: usize,
    pub action_dim: usize,
    /// Agent-facing action bounds (per dimension).
    pub action_low: Vec<f64>,
    pub action_high: Vec<f64>,
    /// Agent steps until truncation.
    pub episode_len: usize,
    /// Seconds of simulated time per agent step.
    pub control_timestep: f64,
    /// Physics steps (`mj_step`) per agent step.
    pub substeps: usize,
    pub cameras: Vec<CameraInfo>,
    pub default_image: ImageSpec,
    /// Whether steps carry a `success` flag.
    pub reports_success: bool,
    /// How many leading entries of the state the benchmark's visual observation mode also
    /// gives a policy beside its images: ManiSkill's `rgbd` mode keeps the agent (joint
    /// positions and velocities, base pose) and the task's reduced extra (TCP pose, goal), which
    /// are the first entries of the `state` mode's vector. 0 where visual policies see images
    /// only (DMC and Adroit, as in the paper, and the mobile ManiSkill tasks, whose image modes
    /// insert the base pose and so are not a prefix of the state).
    #[serde(default)]
    pub visual_state_dim: usize,
    /// One line for `s2v envs`.
    pub description: String,
}

/// Pixel observations to produce alongside the state. Absent = state only, no rendering.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PixelConfig {
    pub width: usize,
    pub height: usize,
    /// Camera names; empty = the task's default cameras.
    #[serde(default)]
    pub cameras: Vec<String>,
    /// RGBD instead of RGB.
    #[serde(default)]
    pub depth: bool,
    #[serde(default)]
    pub preset: VisualPreset,
}

impl PixelConfig {
    /// The task's default image with the given preset.
    pub fn task_default(spec: &TaskSpec, preset: VisualPreset) -> Self {
        Self {
            width: spec.default_image.width,
            height: spec.default_image.height,
            cameras: spec.default_image.cameras.clone(),
            depth: spec.default_image.depth,
            preset,
        }
    }
}
