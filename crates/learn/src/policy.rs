//! Loaded policies: a [`Sidecar`]'s `PolicySpec` made into a network that acts, state
//! ([`PolicyCheckpoint`], [`StatePolicy`]: what a DAgger teacher loads) and visual
//! ([`VisualCheckpoint`]); what `s2v eval` loads. The checkpoint format itself
//! ([`crate::checkpoint`]) knows no agent; this module is where a format meets the agents.

use std::path::{Path, PathBuf};

use tch::{Device, Kind, Tensor};

use crate::checkpoint::{CheckpointError, CheckpointKind, Loaded, PolicySpec, Sidecar};
use crate::config::PixelEnvConfig;
use crate::nets::visual::{VisualInput, VisualPolicy};
use crate::nets::{init_rng, GaussianActor};
use s2v_envs::{BatchStep, TaskSpec};

/// A trained state policy, ready to act: what `s2v eval` and a DAgger teacher load.
pub struct PolicyCheckpoint {
    pub sidecar: Sidecar,
    pub path: PathBuf,
    pub actor: GaussianActor,
    pub device: Device,
}

impl PolicyCheckpoint {
    /// Loads a state SAC teacher (any other kind is refused with what it is).
    pub fn load(path: &Path, device: Device) -> Result<Self, CheckpointError> {
        let loaded = Loaded::open_kind(path, &[CheckpointKind::SacTeacher], "a state SAC teacher")?;
        Self::from_loaded(&loaded, device)
    }

    /// The policy of an opened state SAC checkpoint.
    pub fn from_loaded(loaded: &Loaded, device: Device) -> Result<Self, CheckpointError> {
        let s = &loaded.sidecar;
        let PolicySpec::StateSac { network } = &s.policy else {
            return Err(loaded.corrupt("a SAC teacher without a state_sac policy".into()));
        };
        if s.action_low.len() != s.action_dim || s.action_high.len() != s.action_dim {
            return Err(loaded.corrupt("action bounds do not match action_dim".into()));
        }
        let mut rng = init_rng(0, "actor");
        let actor = GaussianActor::new(
            s.state_dim,
            &s.action_low,
            &s.action_high,
            &network.actor,
            (network.log_std_min, network.log_std_max),
            &mut rng,
            device,
        );
        loaded.copy_into(&actor.params)?;
        Ok(Self {
            sidecar: loaded.sidecar.clone(),
            path: loaded.sidecar_path.clone(),
            actor,
            device,
        })
    }

    /// Deterministic actions (tanh of the mean) for `[n, state_dim]` states.
    pub fn act(&self, states: &Tensor) -> Tensor {
        tch::no_grad(|| {
            self.actor
                .deterministic(&states.to_device(self.device).to_kind(Kind::Float))
        })
    }

    pub fn check_task(&self, spec: &TaskSpec) -> Result<(), CheckpointError> {
        self.sidecar.check_task(spec, &self.path)
    }
}

/// Any stage-1 state policy (SAC or PPO), ready to act deterministically: what a DAgger
/// teacher and `s2v eval` load. PPO's observation normalisation is applied when it acts.
pub struct StatePolicy {
    pub sidecar: Sidecar,
    pub path: PathBuf,
    policy: StateNet,
}

enum StateNet {
    Sac(Box<PolicyCheckpoint>),
    Ppo(Box<crate::algos::ppo::PpoAgent>),
}

impl StatePolicy {
    pub fn load(path: &Path, device: Device) -> Result<Self, CheckpointError> {
        let loaded = Loaded::open_kind(
            path,
            &[CheckpointKind::SacTeacher, CheckpointKind::PpoTeacher],
            "a state teacher (SAC or PPO)",
        )?;
        Self::from_loaded(&loaded, device)
    }

    /// The policy of an opened state checkpoint (SAC or PPO).
    pub fn from_loaded(loaded: &Loaded, device: Device) -> Result<Self, CheckpointError> {
        match loaded.sidecar.kind {
            CheckpointKind::SacTeacher => {
                let p = PolicyCheckpoint::from_loaded(loaded, device)?;
                Ok(Self {
                    sidecar: p.sidecar.clone(),
                    path: p.path.clone(),
                    policy: StateNet::Sac(Box::new(p)),
                })
            }
            CheckpointKind::PpoTeacher => {
                let s = &loaded.sidecar;
                let PolicySpec::StatePpo { params } = &s.policy else {
                    return Err(loaded.corrupt("a PPO teacher without a state_ppo policy".into()));
                };
                let params: crate::algos::ppo::PpoParams =
                    serde_json::from_value(params.clone())
                        .map_err(|e| loaded.corrupt(format!("policy.params: {e}")))?;
                let shape = crate::algos::sac::AgentShape {
                    obs_dim: s.state_dim,
                    action_low: s.action_low.clone(),
                    action_high: s.action_high.clone(),
                };
                let mut agent = crate::algos::ppo::PpoAgent::new(&shape, &params, 0, device);
                agent
                    .load_policy(&|n, shape| loaded.get(n, shape))
                    .map_err(|r| loaded.corrupt(r))?;
                Ok(Self {
                    sidecar: loaded.sidecar.clone(),
                    path: loaded.sidecar_path.clone(),
                    policy: StateNet::Ppo(Box::new(agent)),
                })
            }
            other => Err(CheckpointError::WrongKind {
                path: loaded.sidecar_path.display().to_string(),
                found: other.describe().to_string(),
                wanted: "a state teacher (SAC or PPO)".into(),
            }),
        }
    }

    /// Deterministic actions for `[n, state_dim]` states: SAC's tanh of the mean, PPO's
    /// clipped mean on the normalised state.
    pub fn act(&self, states: &Tensor) -> Tensor {
        match &self.policy {
            StateNet::Sac(p) => p.act(states),
            StateNet::Ppo(a) => a.deterministic(&states.to_kind(Kind::Float)),
        }
    }

    pub fn check_task(&self, spec: &TaskSpec) -> Result<(), CheckpointError> {
        self.sidecar.check_task(spec, &self.path)
    }
}

/// A loaded visual policy (DAgger student or AAC actor), ready to act on pixel observations.
pub struct VisualCheckpoint {
    pub sidecar: Sidecar,
    pub path: PathBuf,
    pub policy: VisualPolicy,
    /// The pixels it was trained on.
    pub pixels: PixelEnvConfig,
    pub device: Device,
}

impl VisualCheckpoint {
    /// Loads a visual policy (a state teacher is refused with what it is).
    pub fn load(path: &Path, device: Device) -> Result<Self, CheckpointError> {
        let loaded = Loaded::open_kind(
            path,
            &[
                CheckpointKind::DaggerStudent,
                CheckpointKind::AacActor,
                CheckpointKind::Drqv2Actor,
            ],
            "a visual policy (DAgger student, AAC or DrQ-v2 actor)",
        )?;
        // The trainer's own rule (the task's default cameras where none are named), so a
        // policy is rebuilt with the input it was trained on.
        let spec = s2v_envs::make(&loaded.sidecar.task_id)
            .map_err(|e| loaded.corrupt(format!("its task: {e}")))?
            .spec()
            .clone();
        Self::from_loaded(&loaded, &spec, device)
    }

    /// The policy of an opened visual checkpoint, for `spec` (its task's).
    pub fn from_loaded(
        loaded: &Loaded,
        spec: &TaskSpec,
        device: Device,
    ) -> Result<Self, CheckpointError> {
        let PolicySpec::Visual {
            pixels,
            policy,
            gaussian,
            state_inputs,
        } = loaded.sidecar.policy.clone()
        else {
            return Err(loaded.corrupt("a visual policy without a visual policy spec".into()));
        };
        let input = pixels.input_shape(spec);
        let s = &loaded.sidecar;
        let net = VisualPolicy::new(
            &policy,
            input,
            state_inputs,
            &s.action_low,
            &s.action_high,
            gaussian,
            0,
            device,
        )
        .map_err(|e| loaded.corrupt(e.to_string()))?;
        loaded.copy_into(&net.params)?;
        Ok(Self {
            sidecar: loaded.sidecar.clone(),
            path: loaded.sidecar_path.clone(),
            policy: net,
            pixels,
            device,
        })
    }

    /// Refuses a checkpoint made for another task or other dims/bounds.
    pub fn check_task(&self, spec: &TaskSpec) -> Result<(), CheckpointError> {
        self.sidecar.check_task(spec, &self.path)
    }

    pub fn act(&self, batch: &BatchStep) -> Tensor {
        let x = VisualInput::of_step(
            batch,
            self.sidecar.state_dim,
            self.policy.state_inputs(),
            self.device,
        );
        tch::no_grad(|| self.policy.act(&x))
    }
}

/// Any trained policy, ready to act deterministically on a VecEnv's batch: a state teacher
/// reads the states, a visual policy its pixels (and state inputs).
pub enum ActingPolicy {
    State(Box<StatePolicy>),
    Visual(Box<VisualCheckpoint>),
}

impl ActingPolicy {
    /// The policy of an opened checkpoint of any kind, for `spec` (its task's).
    pub fn from_loaded(
        loaded: &Loaded,
        spec: &TaskSpec,
        device: Device,
    ) -> Result<Self, CheckpointError> {
        if loaded.sidecar.kind.is_state_policy() {
            StatePolicy::from_loaded(loaded, device).map(|p| Self::State(Box::new(p)))
        } else {
            VisualCheckpoint::from_loaded(loaded, spec, device).map(|v| Self::Visual(Box::new(v)))
        }
    }

    /// Deterministic actions (`[n, action_dim]`) for the batch's `n` observations.
    pub fn act(&self, batch: &BatchStep) -> Tensor {
        match self {
            Self::State(p) => {
                let n = batch.env_ids.len() as i64;
                p.act(&Tensor::from_slice(&batch.states).reshape([n, -1]))
            }
            Self::Visual(v) => v.act(batch),
        }
    }
}

/// Whether a checkpoint path holds a visual policy (as opposed to a state teacher).
pub fn is_visual_checkpoint(path: &Path) -> bool {
    crate::checkpoint::resolve(path)
        .and_then(|p| crate::checkpoint::read_sidecar(&p))
        .is_ok_and(|s| !s.kind.is_state_policy())
}
