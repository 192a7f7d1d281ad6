//! Safe handles over `mjModel` and `mjData`.
//!
//! Accessors hand out slices sized from the model, so tasks read physics with no `unsafe`.
//! The model is immutable once shared (`Arc<Model>`); tasks that patch a model (actuator
//! gains, generated bodies) do so on an owned `Model` before sharing it.

use std::ffi::{CStr, CString};
use std::path::Path;
use std::ptr::NonNull;
use std::sync::Arc;

use mujoco_rs::mujoco_c as ffi;

use crate::SimError;

/// The kinds of named MuJoCo objects that tasks look up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjKind {
    Body,
    Joint,
    Geom,
    Site,
    Camera,
    Actuator,
    Sensor,
}

impl ObjKind {
    fn raw(self) -> ffi::mjtObj {
        match self {
            ObjKind::Body => ffi::mjtObj::mjOBJ_BODY,
            ObjKind::Joint => ffi::mjtObj::mjOBJ_JOINT,
            ObjKind::Geom => ffi::mjtObj::mjOBJ_GEOM,
            ObjKind::Site => ffi::mjtObj::mjOBJ_SITE,
            ObjKind::Camera => ffi::mjtObj::mjOBJ_CAMERA,
            ObjKind::Actuator => ffi::mjtObj::mjOBJ_ACTUATOR,
            ObjKind::Sensor => ffi::mjtObj::mjOBJ_SENSOR,
        }
    }

    fn label(self) -> &'static str {
        match self {
            ObjKind::Body => "body",
            ObjKind::Joint => "joint",
            ObjKind::Geom => "geom",
            ObjKind::Site => "site",
            ObjKind::Camera => "camera",
            ObjKind::Actuator => "actuator",
            ObjKind::Sensor => "sensor",
        }
    }
}

/// A compiled MuJoCo model.
pub struct Model {
    ptr: NonNull<ffi::mjModel>,
    name: String,
}

// SAFETY: an `mjModel` is plain memory; MuJoCo only reads it during simulation, and mutation
// requires `&mut Model`, which an `Arc`-shared model never hands out.
unsafe impl Send for Model {}
unsafe impl Sync for Model {}

impl Drop for Model {
    fn drop(&mut self) {
        // SAFETY: we own the pointer, created by MuJoCo.
        unsafe { ffi::mj_deleteModel(self.ptr.as_ptr()) }
    }
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Model({}, nq={}, nv={}, nu={})",
            self.name,
            self.nq(),
            self.nv(),
            self.nu()
        )
    }
}

macro_rules! model_arrays {
    ($( $(#[$doc:meta])* $name:ident, $name_mut:ident : $ty:ty = $field:ident [ $len:ident * $width:expr ] ;)*) => {
        $(
            $(#[$doc])*
            pub fn $name(&self) -> &[$ty] {
                let m = self.raw();
                // SAFETY: MuJoCo allocates `$len * $width` elements for this field.
                unsafe { slice(m.$field, m.$len as usize * $width) }
            }
            /// Mutable access, for patching a model before it is shared.
            pub fn $name_mut(&mut self) -> &mut [$ty] {
                let n = self.raw().$len as usize * $width;
                // SAFETY: as above, and `&mut self` gives exclusive access.
                unsafe { slice_mut(self.ptr.as_mut().$field, n) }
            }
        )*
    };
}

macro_rules! data_arrays {
    ($( $(#[$doc:meta])* $name:ident, $name_mut:ident : $ty:ty = $field:ident [ $len:ident * $width:expr ] ;)*) => {
        $(
            $(#[$doc])*
            pub fn $name(&self) -> &[$ty] {
                let n = self.model.raw().$len as usize * $width;
                // SAFETY: MuJoCo allocates this many elements for the field.
                unsafe { slice(self.raw().$field, n) }
            }
            #[allow(missing_docs)]
            pub fn $name_mut(&mut self) -> &mut [$ty] {
                let n = self.model.raw().$len as usize * $width;
                // SAFETY: as above, and `&mut self` gives exclusive access.
                unsafe { slice_mut(self.ptr.as_mut().$field, n) }
            }
        )*
    };
}

unsafe fn slice<'a, T>(ptr: *const T, len: usize) -> &'a [T] {
    if len == 0 || ptr.is_null() {
        &[]
    } else {
        std::slice::from_raw_parts(ptr, len)
    }
}

unsafe fn slice_mut<'a, T>(ptr: *mut T, len: usize) -> &'a mut [T] {
    if len == 0 || ptr.is_null() {
        &mut []
    } else {
        std::slice::from_raw_parts_mut(ptr, len)
    }
}

const ERROR_LEN: usize = 1024;

impl Model {
    /// Loads an MJCF file; `<include>`s and assets resolve relative to its folder.
    pub fn from_xml_file(path: impl AsRef<Path>) -> Result<Self, SimError> {
        let path = path.as_ref();
        if !path.is_file() {
            return Err(SimError::ModelNotFound {
                path: path.to_path_buf(),
            });
        }
        let name = path.display().to_string();
        let c_path = CString::new(name.clone()).map_err(|_| SimError::ModelLoad {
            source_name: name.clone(),
            message: "path contains a NUL byte".into(),
        })?;
        // SAFETY: a NUL-terminated path and no VFS.
        unsafe { Self::load(&c_path, std::ptr::null(), name) }
    }

    /// Compiles MJCF text as if it were the file `virtual_path` (which need not exist), so its
    /// includes and meshes resolve against that file's folder. Used for generated models.
    pub fn from_xml_string(xml: &str, virtual_path: impl AsRef<Path>) -> Result<Self, SimError> {
        let name = virtual_path.as_ref().display().to_string();
        let c_name = CString::new(name.clone()).map_err(|_| SimError::ModelLoad {
            source_name: name.clone(),
            message: "path contains a NUL byte".into(),
        })?;
        let mut vfs = std::mem::MaybeUninit::<ffi::mjVFS>::uninit();
        // SAFETY: mj_defaultVFS initialises the struct; the buffer outlives the load call.
        unsafe {
            ffi::mj_defaultVFS(vfs.as_mut_ptr());
            let mut vfs = vfs.assume_init();
            let added = ffi::mj_addBufferVFS(
                &mut vfs,
                c_name.as_ptr(),
                xml.as_ptr().cast(),
                xml.len() as i32,
            );
            let result = if added != 0 {
                Err(SimError::ModelLoad {
                    source_name: name.clone(),
                    message: format!("could not add the model text to MuJoCo's VFS ({added})"),
                })
            } else {
                Self::load(&c_name, &vfs, name)
            };
            ffi::mj_deleteVFS(&mut vfs);
            result
        }
    }

    unsafe fn load(path: &CStr, vfs: *const ffi::mjVFS, name: String) -> Result<Self, SimError> {
        crate::route_mujoco_messages();
        let mut error = vec![0 as std::os::raw::c_char; ERROR_LEN];
        let ptr = ffi::mj_loadXML(path.as_ptr(), vfs, error.as_mut_ptr(), ERROR_LEN as i32);
        match NonNull::new(ptr) {
            Some(ptr) => Ok(Self { ptr, name }),
            None => {
                let message = CStr::from_ptr(error.as_ptr())
                    .to_string_lossy()
                    .trim()
                    .to_string();
                Err(SimError::ModelLoad {
                    source_name: name,
                    message,
                })
            }
        }
    }

    /// A deep copy (e.g. to change visual settings for one renderer only).
    pub fn try_clone(&self) -> Self {
        // SAFETY: mj_copyModel with a null destination allocates a fresh model.
        let ptr = unsafe { ffi::mj_copyModel(std::ptr::null_mut(), self.ptr.as_ptr()) };
        Self {
            ptr: NonNull::new(ptr).expect("mj_copyModel failed"),
            name: self.name.clone(),
        }
    }

    /// A copy that simulates with actuator forces disabled (`mjDSBL_ACTUATION`). Shared
    /// beside the original, it gives race-free "forward without actuation" to every thread.
    pub fn without_actuation(&self) -> Self {
        let mut twin = self.try_clone();
        twin.raw_mut().opt.disableflags |= ffi::mjtDisableBit::mjDSBL_ACTUATION as i32;
        twin
    }

    /// Where the model came from, for error messages.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The raw struct, for fields without a safe accessor.
    pub fn raw(&self) -> &ffi::mjModel {
        // SAFETY: the pointer is valid for the model's lifetime.
        unsafe { self.ptr.as_ref() }
    }

    /// Mutable raw struct; only reachable before the model is shared.
    pub fn raw_mut(&mut self) -> &mut ffi::mjModel {
        // SAFETY: as above, with exclusive access.
        unsafe { self.ptr.as_mut() }
    }

    pub(crate) fn as_ptr(&self) -> *const ffi::mjModel {
        self.ptr.as_ptr()
    }

    pub fn nq(&self) -> usize {
        self.raw().nq as usize
    }
    pub fn nv(&self) -> usize {
        self.raw().nv as usize
    }
    pub fn nu(&self) -> usize {
        self.raw().nu as usize
    }
    pub fn na(&self) -> usize {
        self.raw().na as usize
    }
    pub fn nbody(&self) -> usize {
        self.raw().nbody as usize
    }
    pub fn njnt(&self) -> usize {
        self.raw().njnt as usize
    }
    pub fn ngeom(&self) -> usize {
        self.raw().ngeom as usize
    }
    pub fn nsite(&self) -> usize {
        self.raw().nsite as usize
    }
    pub fn ncam(&self) -> usize {
        self.raw().ncam as usize
    }
    pub fn nsensordata(&self) -> usize {
        self.raw().nsensordata as usize
    }
    /// Physics timestep in seconds.
    pub fn timestep(&self) -> f64 {
        self.raw().opt.timestep
    }
    /// Whether the model integrates with RK4 (dm_control steps such models differently).
    pub fn uses_rk4(&self) -> bool {
        self.raw().opt.integrator == ffi::mjtIntegrator::mjINT_RK4 as i32
    }

    /// Id of a named object, or `None`.
    pub fn id(&self, kind: ObjKind, name: &str) -> Option<usize> {
        let c_name = CString::new(name).ok()?;
        // SAFETY: valid model and NUL-terminated name.
        let id = unsafe { ffi::mj_name2id(self.as_ptr(), kind.raw() as i32, c_name.as_ptr()) };
        (id >= 0).then_some(id as usize)
    }

    /// Id of a named object, or an error naming the object and the model.
    pub fn require_id(&self, kind: ObjKind, name: &str) -> Result<usize, SimError> {
        self.id(kind, name).ok_or_else(|| SimError::UnknownName {
            kind: kind.label(),
            name: name.to_string(),
            model: self.name.clone(),
        })
    }

    /// Name of an object by id (empty when unnamed).
    pub fn name_of(&self, kind: ObjKind, id: usize) -> String {
        // SAFETY: valid model; MuJoCo returns null for out-of-range ids.
        let ptr = unsafe { ffi::mj_id2name(self.as_ptr(), kind.raw() as i32, id as i32) };
        if ptr.is_null() {
            String::new()
        } else {
            // SAFETY: non-null, NUL-terminated string owned by the model.
            unsafe { CStr::from_ptr(ptr) }
                .to_string_lossy()
                .into_owned()
        }
    }

    model_arrays! {
        /// Joint types (`mjtJoint`: 0 free, 1 ball, 2 slide, 3 hinge).
        jnt_type, jnt_type_mut: i32 = jnt_type[njnt * 1];
        jnt_qposadr, jnt_qposadr_mut: i32 = jnt_qposadr[njnt * 1];
        jnt_dofadr, jnt_dofadr_mut: i32 = jnt_dofadr[njnt * 1];
        jnt_bodyid, jnt_bodyid_mut: i32 = jnt_bodyid[njnt * 1];
        jnt_limited, jnt_limited_mut: bool = jnt_limited[njnt * 1];
        jnt_range, jnt_range_mut: f64 = jnt_range[njnt * 2];
        body_parentid, body_parentid_mut: i32 = body_parentid[nbody * 1];
        body_pos, body_pos_mut: f64 = body_pos[nbody * 3];
        body_quat, body_quat_mut: f64 = body_quat[nbody * 4];
        body_mass, body_mass_mut: f64 = body_mass[nbody * 1];
        body_inertia, body_inertia_mut: f64 = body_inertia[nbody * 3];
        body_ipos, body_ipos_mut: f64 = body_ipos[nbody * 3];
        body_iquat, body_iquat_mut: f64 = body_iquat[nbody * 4];
        geom_size, geom_size_mut: f64 = geom_size[ngeom * 3];
        geom_pos, geom_pos_mut: f64 = geom_pos[ngeom * 3];
        geom_rgba, geom_rgba_mut: f32 = geom_rgba[ngeom * 4];
        geom_bodyid, geom_bodyid_mut: i32 = geom_bodyid[ngeom * 1];
        geom_matid, geom_matid_mut: i32 = geom_matid[ngeom * 1];
        site_size, site_size_mut: f64 = site_size[nsite * 3];
        site_pos, site_pos_mut: f64 = site_pos[nsite * 3];
        site_rgba, site_rgba_mut: f32 = site_rgba[nsite * 4];
        site_matid, site_matid_mut: i32 = site_matid[nsite * 1];
        cam_pos, cam_pos_mut: f64 = cam_pos[ncam * 3];
        cam_fovy, cam_fovy_mut: f64 = cam_fovy[ncam * 1];
        actuator_ctrlrange, actuator_ctrlrange_mut: f64 = actuator_ctrlrange[nu * 2];
        actuator_ctrllimited, actuator_ctrllimited_mut: bool = actuator_ctrllimited[nu * 1];
        actuator_gainprm, actuator_gainprm_mut: f64 = actuator_gainprm[nu * 10];
        actuator_biasprm, actuator_biasprm_mut: f64 = actuator_biasprm[nu * 10];
        actuator_trnid, actuator_trnid_mut: i32 = actuator_trnid[nu * 2];
        sensor_adr, sensor_adr_mut: i32 = sensor_adr[nsensor * 1];
        sensor_dim, sensor_dim_mut: i32 = sensor_dim[nsensor * 1];
        qpos0, qpos0_mut: f64 = qpos0[nq * 1];
        mat_rgba, mat_rgba_mut: f32 = mat_rgba[nmat * 4];
        light_pos, light_pos_mut: f64 = light_pos[nlight * 3];
        light_bodyid, light_bodyid_mut: i32 = light_bodyid[nlight * 1];
        dof_damping, dof_damping_mut: f64 = dof_damping[nv * 1];
    }
}

/// Simulation state for one model; one per thread.
pub struct Data {
    ptr: NonNull<ffi::mjData>,
    model: Arc<Model>,
}

// SAFETY: an `mjData` is owned by exactly one `Data`; the shared model is `Sync`.
unsafe impl Send for Data {}

impl Drop for Data {
    fn drop(&mut self) {
        // SAFETY: we own the pointer.
        unsafe { ffi::mj_deleteData(self.ptr.as_ptr()) }
    }
}

impl Data {
    /// Allocates data for `model`, in MuJoCo's reset state.
    pub fn new(model: Arc<Model>) -> Self {
        // SAFETY: valid model.
        let ptr = unsafe { ffi::mj_makeData(model.as_ptr()) };
        Self {
            ptr: NonNull::new(ptr).expect("mj_makeData failed (out of memory?)"),
            model,
        }
    }

    pub fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// The model for per-episode edits (e.g. Gymnasium's reset writes `body_pos`), only while
    /// this data is its sole owner: a model shared with other threads is never changed.
    pub fn model_mut(&mut self) -> Option<&mut Model> {
        Arc::get_mut(&mut self.model)
    }

    /// The raw struct, for fields without a safe accessor.
    pub fn raw(&self) -> &ffi::mjData {
        // SAFETY: valid for our lifetime.
        unsafe { self.ptr.as_ref() }
    }

    pub(crate) fn as_mut_ptr(&mut self) -> *mut ffi::mjData {
        self.ptr.as_ptr()
    }

    /// `mj_step`: one full physics step.
    #[inline]
    pub fn step(&mut self) {
        // SAFETY: model and data match (the data was made from this model).
        unsafe { ffi::mj_step(self.model.as_ptr(), self.ptr.as_ptr()) }
    }
    /// `mj_step1`: position and velocity stages, before the control is read.
    #[inline]
    pub fn step1(&mut self) {
        // SAFETY: as in `step`.
        unsafe { ffi::mj_step1(self.model.as_ptr(), self.ptr.as_ptr()) }
    }
    /// `mj_step2`: actuation, acceleration and integration.
    #[inline]
    pub fn step2(&mut self) {
        // SAFETY: as in `step`.
        unsafe { ffi::mj_step2(self.model.as_ptr(), self.ptr.as_ptr()) }
    }
    /// `mj_forward`: recompute every derived quantity from the state.
    pub fn forward(&mut self) {
        // SAFETY: as in `step`.
        unsafe { ffi::mj_forward(self.model.as_ptr(), self.ptr.as_ptr()) }
    }
    /// `mj_forward` using a twin of this data's model, e.g. one from
    /// [`Model::without_actuation`] for dm_control's post-reset forward pass. The twin must be
    /// a copy of the same model (same sizes), which is checked.
    pub fn forward_with(&mut self, twin: &Model) {
        let (a, b) = (self.model.raw(), twin.raw());
        assert!(
            a.nbuffer == b.nbuffer && a.nq == b.nq && a.nv == b.nv && a.nu == b.nu,
            "forward_with: {} is not a copy of {}",
            twin.name(),
            self.model.name()
        );
        // SAFETY: identical layout (checked above), so the data fits the twin model.
        unsafe { ffi::mj_forward(twin.as_ptr(), self.ptr.as_ptr()) }
    }

    /// `mj_resetData`.
    pub fn reset(&mut self) {
        // SAFETY: as in `step`.
        unsafe { ffi::mj_resetData(self.model.as_ptr(), self.ptr.as_ptr()) }
    }

    /// Simulation time in seconds.
    pub fn time(&self) -> f64 {
        self.raw().time
    }
    pub fn set_time(&mut self, t: f64) {
        // SAFETY: plain field write with exclusive access.
        unsafe { self.ptr.as_mut().time = t }
    }
    /// Number of active contacts.
    pub fn ncon(&self) -> usize {
        self.raw().ncon as usize
    }
    /// `(geom1, geom2)` of contact `i < ncon()`.
    pub fn contact_geoms(&self, i: usize) -> (usize, usize) {
        assert!(i < self.ncon());
        // SAFETY: index checked against ncon.
        let c = unsafe { &*self.raw().contact.add(i) };
        (c.geom[0] as usize, c.geom[1] as usize)
    }

    /// Forward kinematics and the com-based quantities Jacobians need (`mj_kinematics` +
    /// `mj_comPos`), without collision or dynamics: the cheap inner loop of inverse kinematics.
    pub fn kinematics(&mut self) {
        // SAFETY: model and data match.
        unsafe {
            ffi::mj_kinematics(self.model.as_ptr(), self.ptr.as_ptr());
            ffi::mj_comPos(self.model.as_ptr(), self.ptr.as_ptr());
        }
    }

    /// Translational and rotational Jacobians (each 3 x nv, row-major) of site `site`.
    pub fn jac_site(&self, site: usize, jacp: &mut [f64], jacr: &mut [f64]) {
        let n = 3 * self.model.nv();
        assert!(site < self.model.nsite(), "site {site} out of range");
        assert!(
            jacp.len() == n && jacr.len() == n,
            "Jacobians must hold 3*nv numbers"
        );
        // SAFETY: valid ids and buffers of 3*nv numbers each.
        unsafe {
            ffi::mj_jacSite(
                self.model.as_ptr(),
                self.ptr.as_ptr(),
                jacp.as_mut_ptr(),
                jacr.as_mut_ptr(),
                site as i32,
            )
        }
    }

    /// Contact `i < ncon()`: its frame (row-major; row 0 is the normal, pointing from geom1 to
    /// geom2) and its force `[normal, tangent1, tangent2]` in that frame, as `mj_contactForce`.
    pub fn contact_frame_force(&self, i: usize) -> ([f64; 9], [f64; 3]) {
        assert!(i < self.ncon());
        // SAFETY: index checked against ncon.
        let c = unsafe { &*self.raw().contact.add(i) };
        let mut f = [0.0; 6];
        // SAFETY: valid contact id, 6 numbers written.
        unsafe { ffi::mj_contactForce(self.model.as_ptr(), self.ptr.as_ptr(), i as i32, &mut f) };
        (c.frame, [f[0], f[1], f[2]])
    }

    /// Velocity `[angular(3), linear(3)]` of an object, in its local frame if `local`.
    pub fn object_velocity(&self, kind: ObjKind, id: usize, local: bool) -> [f64; 6] {
        let mut out = [0.0; 6];
        // SAFETY: valid model/data; MuJoCo writes 6 numbers.
        unsafe {
            ffi::mj_objectVelocity(
                self.model.as_ptr(),
                self.ptr.as_ptr(),
                kind.raw() as i32,
                id as i32,
                &mut out,
                local as i32,
            )
        };
        out
    }

    /// Position (3) of body `id` in world coordinates.
    pub fn body_xpos(&self, id: usize) -> [f64; 3] {
        self.xpos()[3 * id..3 * id + 3].try_into().unwrap()
    }
    /// Rotation matrix (row-major 3x3) of body `id`.
    pub fn body_xmat(&self, id: usize) -> [f64; 9] {
        self.xmat()[9 * id..9 * id + 9].try_into().unwrap()
    }

    data_arrays! {
        /// Generalised positions.
        qpos, qpos_mut: f64 = qpos[nq * 1];
        /// Generalised velocities.
        qvel, qvel_mut: f64 = qvel[nv * 1];
        /// Actuator activations.
        act, act_mut: f64 = act[na * 1];
        /// Controls.
        ctrl, ctrl_mut: f64 = ctrl[nu * 1];
        qacc, qacc_mut: f64 = qacc[nv * 1];
        qacc_warmstart, qacc_warmstart_mut: f64 = qacc_warmstart[nv * 1];
        qfrc_applied, qfrc_applied_mut: f64 = qfrc_applied[nv * 1];
        /// Coriolis, centrifugal and gravity forces (valid after `step1`/`forward`).
        qfrc_bias, qfrc_bias_mut: f64 = qfrc_bias[nv * 1];
        xfrc_applied, xfrc_applied_mut: f64 = xfrc_applied[nbody * 6];
        actuator_force, actuator_force_mut: f64 = actuator_force[nu * 1];
        xpos, xpos_mut: f64 = xpos[nbody * 3];
        xquat, xquat_mut: f64 = xquat[nbody * 4];
        xmat, xmat_mut: f64 = xmat[nbody * 9];
        xipos, xipos_mut: f64 = xipos[nbody * 3];
        ximat, ximat_mut: f64 = ximat[nbody * 9];
        subtree_com, subtree_com_mut: f64 = subtree_com[nbody * 3];
        subtree_linvel, subtree_linvel_mut: f64 = subtree_linvel[nbody * 3];
        cvel, cvel_mut: f64 = cvel[nbody * 6];
        geom_xpos, geom_xpos_mut: f64 = geom_xpos[ngeom * 3];
        geom_xmat, geom_xmat_mut: f64 = geom_xmat[ngeom * 9];
        /// World joint axes (hinge and slide), valid after `forward`.
        xaxis, xaxis_mut: f64 = xaxis[njnt * 3];
        site_xpos, site_xpos_mut: f64 = site_xpos[nsite * 3];
        site_xmat, site_xmat_mut: f64 = site_xmat[nsite * 9];
        cam_xpos, cam_xpos_mut: f64 = cam_xpos[ncam * 3];
        cam_xmat, cam_xmat_mut: f64 = cam_xmat[ncam * 9];
        sensordata, sensordata_mut: f64 = sensordata[nsensordata * 1];
    }
}
