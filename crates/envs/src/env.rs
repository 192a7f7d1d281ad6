use crate::{EnvError, PhysicsState, Pixels, TaskSpec, TimeStep};

/// The contract every environment, wrapper and suite implements.
///
/// Environments are not required to be `Send`: a renderer is bound to its thread, so
/// [`crate::VecEnv`] builds each environment on the worker thread that steps it.
pub trait Env {
    fn spec(&self) -> &TaskSpec;

    /// Starts an episode. The same seed gives the same initial state and task randomness.
    fn reset(&mut self, seed: u64) -> Result<TimeStep, EnvError>;

    /// Applies one agent action; pixels (if enabled) show the state after it.
    fn step(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        let mut ts = self.step_state_only(action)?;
        ts.obs.pixels = self.render()?;
        Ok(ts)
    }

    /// Like [`Env::step`] but never renders; action repeat uses it for the inner steps.
    fn step_state_only(&mut self, action: &[f64]) -> Result<TimeStep, EnvError>;

    /// Pixels of the current state, or `None` when pixels are disabled.
    fn render(&mut self) -> Result<Option<Pixels>, EnvError>;

    /// The physics state after the last reset/step.
    fn physics_state(&self) -> PhysicsState;

    /// What the task randomised at reset (targets, object poses), as JSON.
    fn task_state(&self) -> serde_json::Value;

    /// The simulation behind the environment, for benchmarks and diagnostics.
    fn physics(&self) -> Option<&s2v_sim::Data> {
        None
    }
}

impl<E: Env + ?Sized> Env for Box<E> {
    fn spec(&self) -> &TaskSpec {
        (**self).spec()
    }
    fn reset(&mut self, seed: u64) -> Result<TimeStep, EnvError> {
        (**self).reset(seed)
    }
    fn step(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        (**self).step(action)
    }
    fn step_state_only(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        (**self).step_state_only(action)
    }
    fn render(&mut self) -> Result<Option<Pixels>, EnvError> {
        (**self).render()
    }
    fn physics_state(&self) -> PhysicsState {
        (**self).physics_state()
    }
    fn task_state(&self) -> serde_json::Value {
        (**self).task_state()
    }
    fn physics(&self) -> Option<&s2v_sim::Data> {
        (**self).physics()
    }
}

/// Rejects actions of the wrong length or with non-finite entries, naming the task.
/// Values outside the bounds are passed on: the simulator clamps controls to their range,
/// as the reference implementations do.
pub fn validate_action(spec: &TaskSpec, action: &[f64]) -> Result<(), EnvError> {
    if action.len() != spec.action_dim {
        return Err(EnvError::InvalidAction {
            task: spec.id.clone(),
            reason: format!("expected {} numbers, got {}", spec.action_dim, action.len()),
        });
    }
    if let Some(i) = action.iter().position(|a| !a.is_finite()) {
        return Err(EnvError::InvalidAction {
            task: spec.id.clone(),
            reason: format!("entry {i} is {}", action[i]),
        });
    }
    Ok(())
}
