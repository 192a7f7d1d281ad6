use serde::{Deserialize, Serialize};

/// Images of one agent step, channel-major (C, H, W) so they feed a CNN without a transpose.
///
/// `rgb` holds 3 channels per camera per stacked frame, oldest frame first; `depth_m` holds
/// one metric z-depth plane per camera per frame (empty unless RGBD was asked for).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pixels {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
    pub depth_m: Vec<f32>,
}

impl Pixels {
    pub fn rgb_channels(&self) -> usize {
        self.rgb.len() / (self.width * self.height).max(1)
    }
    pub fn depth_channels(&self) -> usize {
        self.depth_m.len() / (self.width * self.height).max(1)
    }
}

/// The dual observation: the state vector always, the images only when pixels are enabled.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Observation {
    pub state: Vec<f64>,
    pub pixels: Option<Pixels>,
}

/// The result of `reset` or `step`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TimeStep {
    pub obs: Observation,
    /// Zero on reset (the first observation carries no reward).
    pub reward: f64,
    /// The task reached a terminal state: do not bootstrap.
    pub terminated: bool,
    /// The time limit cut the episode: bootstrap from the final observation.
    pub truncated: bool,
    /// Task success at this step, for tasks that define it.
    pub success: Option<bool>,
}

impl TimeStep {
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// The full physics state, enough for an outside simulator to replay from it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PhysicsState {
    pub time: f64,
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
    pub act: Vec<f64>,
}

impl PhysicsState {
    /// The state of a MuJoCo simulation, as every suite reports it.
    pub fn of(data: &s2v_sim::Data) -> Self {
        Self {
            time: data.time(),
            qpos: data.qpos().to_vec(),
            qvel: data.qvel().to_vec(),
            act: data.act().to_vec(),
        }
    }
}
