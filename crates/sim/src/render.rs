//! Headless rendering: an EGL context on the first usable device (Mesa's llvmpipe on a
//! machine without a GPU), MuJoCo's own offscreen framebuffer, RGB u8 and depth in metres.
//!
//! A [`Renderer`] is bound to the thread that made it (EGL contexts are per thread), so it is
//! deliberately `!Send`: each environment thread creates its own.

use std::marker::PhantomData;
use std::num::NonZeroU32;
use std::sync::Arc;

use glutin::api::egl::context::PossiblyCurrentContext;
use glutin::api::egl::device::Device;
use glutin::api::egl::display::Display;
use glutin::api::egl::surface::Surface;
use glutin::config::{ConfigSurfaceTypes, ConfigTemplateBuilder};
use glutin::context::{ContextApi, ContextAttributesBuilder, GlProfile, Version};
use glutin::prelude::*;
use glutin::surface::{PbufferSurface, SurfaceAttributesBuilder};
use mujoco_rs::mujoco_c as ffi;
use serde::{Deserialize, Serialize};

use crate::{Data, Model, ObjKind, SimError};

/// Visual quality settings. The choice is recorded in every run's metadata.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VisualPreset {
    /// The model's own visual settings, exactly as dm_control renders them (for alignment
    /// checks and figures).
    Reference,
    /// Shadow map 512, no floor reflection, no multisampling: about 5x faster on llvmpipe with
    /// nearly identical images (see `docs/benchmarks.md`). The default for learning.
    #[default]
    Fast,
    /// `Fast` with the model's multisampling kept: thin geometry (a cartpole's pole) moves by
    /// sub-pixel amounts in smooth grey levels instead of jumping a pixel at a time, which a
    /// visual policy needs for fine balance at 64–84 px.
    #[serde(rename = "fast-aa")]
    FastAa,
    /// `Fast` without shadows. On llvmpipe the shadow pass (a 512x512 depth map and a second
    /// lit pass, drawn every frame whatever the frame's size) is most of a small frame's
    /// cost (`docs/benchmarks.md`, issue 33). Shadows carry no state a policy needs; without
    /// the shadow pass MuJoCo also lights the scene a little differently (a darker floor).
    #[serde(rename = "fast-noshadow")]
    FastNoShadow,
    /// `FastAa` without shadows: at 48x48 a frame costs about 0.3 of `FastAa`'s.
    #[serde(rename = "fast-aa-noshadow")]
    FastAaNoShadow,
}

impl VisualPreset {
    pub const ALL: [VisualPreset; 5] = [
        VisualPreset::Reference,
        VisualPreset::Fast,
        VisualPreset::FastAa,
        VisualPreset::FastNoShadow,
        VisualPreset::FastAaNoShadow,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            VisualPreset::Reference => "reference",
            VisualPreset::Fast => "fast",
            VisualPreset::FastAa => "fast-aa",
            VisualPreset::FastNoShadow => "fast-noshadow",
            VisualPreset::FastAaNoShadow => "fast-aa-noshadow",
        }
    }

    /// Whether shadow-casting lights draw their shadows.
    fn shadows(self) -> bool {
        !matches!(
            self,
            VisualPreset::FastNoShadow | VisualPreset::FastAaNoShadow
        )
    }

    /// Whether MuJoCo's multisampling is kept.
    fn multisampled(self) -> bool {
        !matches!(self, VisualPreset::Fast | VisualPreset::FastNoShadow)
    }
}

impl std::str::FromStr for VisualPreset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|p| p.as_str() == s)
            .ok_or_else(|| {
                let names: Vec<String> = Self::ALL
                    .iter()
                    .map(|p| format!("'{}'", p.as_str()))
                    .collect();
                format!(
                    "unknown visual preset '{s}' (expected one of {})",
                    names.join(", ")
                )
            })
    }
}

const FAST_SHADOW_SIZE: i32 = 512;

/// Which camera to render from.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Camera {
    /// MuJoCo's default free camera (dm_control's `camera_id=-1`).
    Free,
    /// A model camera by index.
    Index(usize),
    /// A model camera by name.
    Name(String),
}

impl Camera {
    /// Resolves to MuJoCo's camera id (-1 for the free camera), checking it exists.
    pub fn resolve(&self, model: &Model) -> Result<i32, SimError> {
        match self {
            Camera::Free => Ok(-1),
            Camera::Index(i) if *i < model.ncam() => Ok(*i as i32),
            Camera::Index(i) => Err(SimError::CameraOutOfRange {
                index: *i,
                count: model.ncam(),
                model: model.name().to_string(),
            }),
            Camera::Name(name) => Ok(model.require_id(ObjKind::Camera, name)? as i32),
        }
    }
}

/// One rendered image: RGB rows top to bottom, and z-depth in metres if requested.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
    pub depth_m: Option<Vec<f32>>,
}

struct Gl {
    context: PossiblyCurrentContext,
    surface: Surface<PbufferSurface>,
}

impl Gl {
    fn new() -> Result<Self, SimError> {
        // glutin's own message when libEGL.so.1 cannot be loaded is a bare "not found".
        let devices: Vec<Device> = Device::query_devices()
            .map_err(|e| SimError::Gl(format!("libEGL.so.1 could not be used ({e})")))?
            .collect();
        let candidates = match egl_device_choice()? {
            Some((var, index)) => {
                if index >= devices.len() {
                    return Err(SimError::EglDevice(format!(
                        "{var}={index}: must be an integer between 0 and {} (inclusive): this \
                         machine has {} EGL device(s)",
                        devices.len().saturating_sub(1),
                        devices.len()
                    )));
                }
                let device = devices.into_iter().nth(index).expect("checked above");
                // An explicit choice is used or refused, never replaced by another device.
                return Self::on_device(&device).map_err(|e| {
                    SimError::Gl(format!(
                        "{var}={index}: EGL device {index} is not usable: {e}"
                    ))
                });
            }
            None => devices,
        };
        let mut last = String::from("no EGL device found");
        for device in candidates {
            match Self::on_device(&device) {
                Ok(gl) => return Ok(gl),
                Err(e) => last = e.to_string(),
            }
        }
        Err(SimError::Gl(last))
    }

    fn on_device(device: &Device) -> Result<Self, glutin::error::Error> {
        // SAFETY: the device comes from EGL's own enumeration.
        let display = unsafe { Display::with_device(device, None)? };
        let template = ConfigTemplateBuilder::new()
            .with_surface_type(ConfigSurfaceTypes::PBUFFER)
            .with_alpha_size(0)
            .with_depth_size(24)
            .with_stencil_size(8)
            .build();
        // SAFETY: valid display and template.
        let config = unsafe { display.find_configs(template)? }
            .next()
            .ok_or_else(|| {
                glutin::error::Error::from(glutin::error::ErrorKind::NotSupported("no EGL config"))
            })?;
        // MuJoCo draws with the compatibility profile.
        let attributes = ContextAttributesBuilder::new()
            .with_profile(GlProfile::Compatibility)
            .with_context_api(ContextApi::OpenGl(Some(Version::new(2, 0))))
            .build(None);
        // SAFETY: valid display and config.
        let context = unsafe { display.create_context(&config, &attributes)? };
        // MuJoCo renders into its own offscreen framebuffer; this surface only makes the
        // context current, so it is tiny.
        let one = NonZeroU32::new(1).unwrap();
        let surface_attributes = SurfaceAttributesBuilder::<PbufferSurface>::new().build(one, one);
        // SAFETY: valid display, config and size.
        let surface = unsafe { display.create_pbuffer_surface(&config, &surface_attributes)? };
        let context = context.make_current(&surface)?;
        Ok(Self { context, surface })
    }

    fn make_current(&self) -> Result<(), SimError> {
        self.context
            .make_current(&self.surface)
            .map_err(|e| SimError::Gl(e.to_string()))
    }
}

/// The EGL device asked for by `S2V_EGL_DEVICE` (or, as dm_control and MuJoCo's Python
/// bindings read it, `MUJOCO_EGL_DEVICE_ID`): an index into EGL's device list, so a GPU node
/// can render on the GPU its job was given. Unset: the first usable device. Not an integer,
/// or both set to different values: an error naming the variable.
fn egl_device_choice() -> Result<Option<(&'static str, usize)>, SimError> {
    let read = |var: &'static str| -> Result<Option<(&'static str, usize)>, SimError> {
        match std::env::var(var) {
            Err(std::env::VarError::NotPresent) => Ok(None),
            Ok(v) if v.trim().is_empty() => Ok(None),
            Ok(v) => v
                .trim()
                .parse::<usize>()
                .map(|i| Some((var, i)))
                .map_err(|_| {
                    SimError::EglDevice(format!(
                        "{var}='{v}': must be a non-negative integer, the index of an EGL device"
                    ))
                }),
            Err(e) => Err(SimError::EglDevice(format!("{var}: {e}"))),
        }
    };
    let ours = read("S2V_EGL_DEVICE")?;
    let mujoco = read("MUJOCO_EGL_DEVICE_ID")?;
    match (ours, mujoco) {
        (Some((_, a)), Some((_, b))) if a != b => Err(SimError::EglDevice(format!(
            "S2V_EGL_DEVICE={a} and MUJOCO_EGL_DEVICE_ID={b} disagree; set one of them"
        ))),
        (Some(c), _) | (None, Some(c)) => Ok(Some(c)),
        (None, None) => Ok(None),
    }
}

/// An offscreen renderer for one model, bound to the creating thread.
pub struct Renderer {
    // Field order matters: MuJoCo's GL objects are freed (in `Drop`) while the EGL context
    // is still alive, and the context is dropped last.
    context: Box<ffi::mjrContext>,
    scene: Box<ffi::mjvScene>,
    option: ffi::mjvOption,
    perturb: ffi::mjvPerturb,
    camera: ffi::mjvCamera,
    model: Arc<Model>,
    preset: VisualPreset,
    buffer: (usize, usize),
    near_m: f32,
    far_m: f32,
    scratch_rgb: Vec<u8>,
    scratch_depth: Vec<f32>,
    gl: Gl,
    _not_send: PhantomData<*const ()>,
}

impl Renderer {
    /// Creates a renderer for `model` with the given visual preset. Its offscreen buffer
    /// starts at the first frame's size and grows to the largest frame asked for: on
    /// llvmpipe a buffer of the model's own `offwidth` x `offheight` (640x480 by default,
    /// multisampled under `fast-aa`) costs every small frame about 0.5 ms more (measured,
    /// issue 33). The pixels are the same at any buffer size (tested).
    pub fn new(model: Arc<Model>, preset: VisualPreset) -> Result<Self, SimError> {
        Self::with_buffer(model, preset, None)
    }

    /// A renderer whose offscreen buffer starts at `width` x `height` (and grows from there
    /// as in [`Renderer::new`]): `new` with the model's `offwidth` x `offheight` is how s2v
    /// rendered before issue 33, which the pixel-equality test compares against.
    pub fn with_offscreen_buffer(
        model: Arc<Model>,
        preset: VisualPreset,
        width: usize,
        height: usize,
    ) -> Result<Self, SimError> {
        Self::with_buffer(model, preset, Some((width, height)))
    }

    fn with_buffer(
        model: Arc<Model>,
        preset: VisualPreset,
        buffer: Option<(usize, usize)>,
    ) -> Result<Self, SimError> {
        let gl = Gl::new()?;
        gl.make_current()?;
        let mut context_model = model.try_clone();
        if preset != VisualPreset::Reference {
            let quality = &mut context_model.raw_mut().vis.quality;
            quality.shadowsize = quality.shadowsize.min(FAST_SHADOW_SIZE);
            if !preset.multisampled() {
                quality.offsamples = 0;
            }
        }
        // No buffer asked for: 1x1, grown to the first frame's size in `render_into`.
        let (w, h) = buffer.unwrap_or((1, 1));
        let global = &mut context_model.raw_mut().vis.global;
        (global.offwidth, global.offheight) = (w.max(1) as i32, h.max(1) as i32);
        let buffer = (global.offwidth as usize, global.offheight as usize);
        // SAFETY: the GL context is current on this thread; MuJoCo initialises the structs
        // with its default functions before use.
        let (context, scene, option, perturb, camera) = unsafe {
            let mut context: Box<ffi::mjrContext> = Box::new(std::mem::zeroed());
            ffi::mjr_defaultContext(context.as_mut());
            ffi::mjr_makeContext(
                context_model.as_ptr(),
                context.as_mut(),
                ffi::mjtFontScale::mjFONTSCALE_150 as i32,
            );
            ffi::mjr_setBuffer(ffi::mjtFramebuffer::mjFB_OFFSCREEN as i32, context.as_mut());
            let mut scene: Box<ffi::mjvScene> = Box::new(std::mem::zeroed());
            ffi::mjv_defaultScene(scene.as_mut());
            let max_geom = 1000.max(2 * model.ngeom() as i32 + 100);
            ffi::mjv_makeScene(model.as_ptr(), scene.as_mut(), max_geom);
            if preset != VisualPreset::Reference {
                scene.flags[ffi::mjtRndFlag::mjRND_REFLECTION as usize] = 0;
            }
            if !preset.shadows() {
                scene.flags[ffi::mjtRndFlag::mjRND_SHADOW as usize] = 0;
            }
            let mut option: ffi::mjvOption = std::mem::zeroed();
            ffi::mjv_defaultOption(&mut option);
            let mut perturb: ffi::mjvPerturb = std::mem::zeroed();
            ffi::mjv_defaultPerturb(&mut perturb);
            let mut camera: ffi::mjvCamera = std::mem::zeroed();
            ffi::mjv_defaultCamera(&mut camera);
            (context, scene, option, perturb, camera)
        };
        let raw = model.raw();
        let extent = raw.stat.extent as f32;
        let near_m = raw.vis.map.znear * extent;
        let far_m = raw.vis.map.zfar * extent;
        Ok(Self {
            context,
            scene,
            option,
            perturb,
            camera,
            model,
            preset,
            buffer,
            near_m,
            far_m,
            scratch_rgb: Vec::new(),
            scratch_depth: Vec::new(),
            gl,
            _not_send: PhantomData,
        })
    }

    pub fn preset(&self) -> VisualPreset {
        self.preset
    }

    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// Renders `data` from `camera` into a new frame.
    pub fn render(
        &mut self,
        data: &mut Data,
        camera: &Camera,
        width: usize,
        height: usize,
        with_depth: bool,
    ) -> Result<Frame, SimError> {
        let mut rgb = vec![0u8; width * height * 3];
        let mut depth = with_depth.then(|| vec![0f32; width * height]);
        self.render_into(data, camera, width, height, &mut rgb, depth.as_deref_mut())?;
        Ok(Frame {
            width,
            height,
            rgb,
            depth_m: depth,
        })
    }

    /// Renders into caller-owned buffers (RGB `h*w*3`, depth `h*w` metres), rows top to
    /// bottom, so a hot loop allocates nothing.
    pub fn render_into(
        &mut self,
        data: &mut Data,
        camera: &Camera,
        width: usize,
        height: usize,
        rgb: &mut [u8],
        depth_m: Option<&mut [f32]>,
    ) -> Result<(), SimError> {
        if width == 0 || height == 0 {
            return Err(SimError::BadImageSize { width, height });
        }
        if rgb.len() != width * height * 3 {
            return Err(SimError::BadLength {
                what: "RGB image",
                expected: width * height * 3,
                got: rgb.len(),
            });
        }
        if let Some(d) = depth_m.as_deref() {
            if d.len() != width * height {
                return Err(SimError::BadLength {
                    what: "depth image",
                    expected: width * height,
                    got: d.len(),
                });
            }
        }
        // The data may belong to a copy of the renderer's model that differs only in
        // per-episode poses (body/site positions): the scene is built from the data's model.
        let (a, b) = (data.model().raw(), self.model.raw());
        assert!(
            Arc::ptr_eq(data.model(), &self.model)
                || (a.nbuffer == b.nbuffer && a.ngeom == b.ngeom && a.nmesh == b.nmesh),
            "renderer and data belong to different models"
        );
        let scene_model = data.model().clone();
        let camera_id = camera.resolve(&self.model)?;
        self.gl.make_current()?;
        if width > self.buffer.0 || height > self.buffer.1 {
            let (w, h) = (width.max(self.buffer.0), height.max(self.buffer.1));
            // SAFETY: current context; MuJoCo reallocates its offscreen buffers.
            unsafe {
                ffi::mjr_resizeOffscreen(w as i32, h as i32, self.context.as_mut());
                ffi::mjr_setBuffer(
                    ffi::mjtFramebuffer::mjFB_OFFSCREEN as i32,
                    self.context.as_mut(),
                );
            }
            self.buffer = (w, h);
        }
        // SAFETY: model, data, scene and context are valid and belong together; the viewport
        // fits the offscreen buffer (ensured above); output buffers have the checked sizes.
        unsafe {
            if camera_id < 0 {
                ffi::mjv_defaultFreeCamera(self.model.as_ptr(), &mut self.camera);
            } else {
                self.camera.type_ = ffi::mjtCamera::mjCAMERA_FIXED as i32;
                self.camera.fixedcamid = camera_id;
            }
            ffi::mjv_updateScene(
                scene_model.as_ptr(),
                data.as_mut_ptr(),
                &self.option,
                &self.perturb,
                &mut self.camera,
                ffi::mjtCatBit::mjCAT_ALL as i32,
                self.scene.as_mut(),
            );
            let viewport = ffi::mjrRect {
                left: 0,
                bottom: 0,
                width: width as i32,
                height: height as i32,
            };
            ffi::mjr_render(viewport, self.scene.as_mut(), self.context.as_ref());
            self.scratch_rgb.resize(width * height * 3, 0);
            let want_depth = depth_m.is_some();
            if want_depth {
                self.scratch_depth.resize(width * height, 0.0);
            }
            ffi::mjr_readPixels(
                self.scratch_rgb.as_mut_ptr(),
                if want_depth {
                    self.scratch_depth.as_mut_ptr()
                } else {
                    std::ptr::null_mut()
                },
                viewport,
                self.context.as_ref(),
            );
        }
        // OpenGL reads rows bottom-up.
        let row = width * 3;
        for (y, out) in rgb.chunks_exact_mut(row).enumerate() {
            let src = (height - 1 - y) * row;
            out.copy_from_slice(&self.scratch_rgb[src..src + row]);
        }
        if let Some(depth) = depth_m {
            let (near, far) = (self.near_m, self.far_m);
            for (y, out) in depth.chunks_exact_mut(width).enumerate() {
                let src = (height - 1 - y) * width;
                for (o, &z) in out.iter_mut().zip(&self.scratch_depth[src..src + width]) {
                    // Invert the perspective depth-buffer mapping to metric z-depth.
                    *o = near / (1.0 - z * (1.0 - near / far));
                }
            }
        }
        Ok(())
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        let _ = self.gl.make_current();
        // SAFETY: both were initialised by MuJoCo in `new`; the context is current.
        unsafe {
            ffi::mjr_freeContext(self.context.as_mut());
            ffi::mjv_freeScene(self.scene.as_mut());
        }
    }
}
