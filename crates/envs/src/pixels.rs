use std::cell::Cell;
use std::sync::Arc;
use std::time::Instant;

use s2v_sim::{Camera, Data, Model, Renderer};

use crate::{EnvError, PixelConfig, Pixels, TaskSpec};

thread_local! {
    static RENDER_SECONDS: Cell<f64> = const { Cell::new(0.0) };
}

/// Seconds this thread has spent rendering so far. Environments live on one thread, so the
/// difference across a step is that step's rendering time — how [`crate::VecEnv`] splits
/// its step time into rendering and physics without any task reporting it.
pub fn render_seconds_on_this_thread() -> f64 {
    RENDER_SECONDS.with(Cell::get)
}

/// Renders a task's cameras into a [`Pixels`] observation.
///
/// The renderer (an EGL context) is created on first use, on the thread that renders, so a
/// state-only environment never pays for it.
pub struct PixelRenderer {
    config: PixelConfig,
    cameras: Vec<Camera>,
    model: Arc<Model>,
    renderer: Option<Renderer>,
    hwc: Vec<u8>,
    depth: Vec<f32>,
    task: String,
}

impl PixelRenderer {
    /// Checks the configuration against the task (cameras exist, size is sane).
    pub fn new(spec: &TaskSpec, model: Arc<Model>, config: PixelConfig) -> Result<Self, EnvError> {
        if config.width == 0 || config.height == 0 || config.width > 4096 || config.height > 4096 {
            return Err(EnvError::BadOption {
                task: spec.id.clone(),
                reason: format!(
                    "image size {}x{} is not in 1..=4096",
                    config.width, config.height
                ),
            });
        }
        let names = if config.cameras.is_empty() {
            spec.default_image.cameras.clone()
        } else {
            config.cameras.clone()
        };
        let mut cameras = Vec::with_capacity(names.len());
        for name in &names {
            let camera = match name.parse::<usize>() {
                Ok(index) => Camera::Index(index),
                Err(_) => Camera::Name(name.clone()),
            };
            camera
                .resolve(&model)
                .map_err(|e| EnvError::sim(&spec.id, e))?;
            cameras.push(camera);
        }
        Ok(Self {
            config: PixelConfig {
                cameras: names,
                ..config
            },
            cameras,
            model,
            renderer: None,
            hwc: Vec::new(),
            depth: Vec::new(),
            task: spec.id.clone(),
        })
    }

    pub fn config(&self) -> &PixelConfig {
        &self.config
    }

    /// Renders every configured camera of the current state.
    pub fn render(&mut self, data: &mut Data) -> Result<Pixels, EnvError> {
        let start = Instant::now();
        let result = self.render_untimed(data);
        RENDER_SECONDS.with(|t| t.set(t.get() + start.elapsed().as_secs_f64()));
        result
    }

    fn render_untimed(&mut self, data: &mut Data) -> Result<Pixels, EnvError> {
        let (w, h) = (self.config.width, self.config.height);
        if self.renderer.is_none() {
            let renderer = Renderer::new(self.model.clone(), self.config.preset)
                .map_err(|e| EnvError::sim(&self.task, e))?;
            self.renderer = Some(renderer);
        }
        let renderer = self.renderer.as_mut().unwrap();
        let plane = w * h;
        let mut pixels = Pixels {
            width: w,
            height: h,
            rgb: vec![0; self.cameras.len() * 3 * plane],
            depth_m: if self.config.depth {
                vec![0.0; self.cameras.len() * plane]
            } else {
                Vec::new()
            },
        };
        self.hwc.resize(3 * plane, 0);
        if self.config.depth {
            self.depth.resize(plane, 0.0);
        }
        for (c, camera) in self.cameras.iter().enumerate() {
            let depth = self.config.depth.then_some(self.depth.as_mut_slice());
            renderer
                .render_into(data, camera, w, h, &mut self.hwc, depth)
                .map_err(|e| EnvError::sim(&self.task, e))?;
            let out = &mut pixels.rgb[c * 3 * plane..(c + 1) * 3 * plane];
            for (i, px) in self.hwc.chunks_exact(3).enumerate() {
                out[i] = px[0];
                out[plane + i] = px[1];
                out[2 * plane + i] = px[2];
            }
            if self.config.depth {
                pixels.depth_m[c * plane..(c + 1) * plane].copy_from_slice(&self.depth);
            }
        }
        Ok(pixels)
    }
}
