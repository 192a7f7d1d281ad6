//! Real PartNet-Mobility models for TurnFaucet, OpenCabinetDrawer and MoveBucket, for users
//! who have ManiSkill2's downloads on disk. The procedural stand-ins stay the default.
//!
//! Layout: [`PARTNET_DIR_ENV`] (or [`super::ManiSkillOptions::partnet_dir`]) names a folder
//! laid out like ManiSkill2's `{ASSET_DIR}/partnet_mobility`:
//!
//! ```text
//! <dir>/meta/info_faucet_train.json          # copied from the mani_skill2 wheel
//! <dir>/meta/info_cabinet_drawer_train.json  #   (mani_skill2/assets/partnet_mobility/meta)
//! <dir>/meta/info_bucket_train.json
//! <dir>/dataset/<model_id>/mobility_cvx.urdf # or mobility_fixed.urdf (cabinets, buckets)
//! <dir>/dataset/<model_id>/...               # the meshes the URDF names (OBJ or STL)
//! ```
//!
//! A task uses the ids its meta file lists, with the meta file's scale, as ManiSkill does.
//! Every listed model is read when the environment is made, so a missing or broken file is
//! reported then, by name; models are shared by all environments of a process.
//!
//! Conversion: each object of a collision OBJ becomes its own convex MuJoCo mesh (SAPIEN's
//! `load_multiple_collisions_from_file`); visual meshes are drawn but do not
//! collide (inline meshes: MuJoCo's OBJ reader keeps only a file's first object); masses
//! come from a density, not the URDF inertials (as in ManiSkill).

use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::math::{self, Pose, Q, V3};
use super::mesh_file::{self, Part};
use super::urdf::{GeometryShape, Joint, JointKind, Urdf};
use super::LoadOnce;

/// Folder of real PartNet-Mobility models (see the module documentation).
pub const PARTNET_DIR_ENV: &str = "S2V_PARTNET_DIR";

/// The model sets ManiSkill2 downloads, by the meta file that lists them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Category {
    Faucet,
    CabinetDrawer,
    Bucket,
}

impl Category {
    pub fn meta_file(self) -> &'static str {
        match self {
            Category::Faucet => "info_faucet_train.json",
            Category::CabinetDrawer => "info_cabinet_drawer_train.json",
            Category::Bucket => "info_bucket_train.json",
        }
    }
    /// URDF names tried in order (`find_urdf_path` of the ManiSkill2 env).
    fn urdf_names(self) -> &'static [&'static str] {
        match self {
            Category::Faucet => &["mobility_cvx.urdf"],
            _ => &["mobility_cvx.urdf", "mobility_fixed.urdf"],
        }
    }
    /// ManiSkill2's download id (`python -m mani_skill2.utils.download_asset <id>`).
    fn asset_uid(self) -> &'static str {
        match self {
            Category::Faucet => "partnet_mobility_faucet",
            Category::CabinetDrawer => "partnet_mobility_cabinet",
            Category::Bucket => "partnet_mobility_bucket",
        }
    }
}

/// A visual element's parts in its link's frame (scaled).
#[derive(Clone, Debug)]
pub struct Visual {
    pub name: String,
    pub parts: Vec<Part>,
}

/// One model, scaled: the URDF tree and each link's geometry in its own frame.
#[derive(Debug)]
pub struct PartNetModel {
    pub id: String,
    pub scale: f64,
    /// The model's entry in the meta file.
    pub info: serde_json::Value,
    /// Joint origins and prismatic limits already scaled.
    pub urdf: Urdf,
    /// Per link: convex collision parts, and each part's hull vertices (what MuJoCo gets;
    /// computed once here, not at every scene rebuild).
    pub collision: Vec<Vec<Part>>,
    collision_hulls: Vec<Vec<Vec<V3>>>,
    /// Per link: visual elements.
    pub visual: Vec<Vec<Visual>>,
}

/// MJCF pieces of a placed model.
#[derive(Clone, Debug, Default)]
pub struct ModelXml {
    pub assets: String,
    pub bodies: String,
    pub contact: String,
}

/// How a model goes into a scene.
pub struct Placement<'a> {
    /// Prefix of every body, joint, geom and mesh name: `<prefix>_<link or joint name>`.
    pub prefix: &'a str,
    pub pos: V3,
    pub quat: Q,
    /// A free root (buckets) or one welded to the world (faucets, cabinets).
    pub free_root: bool,
    pub density: f64,
    /// Disable all contacts between the model's links (cabinets), not just parent-child.
    pub no_self_collision: bool,
    /// Fraction of each limited joint's span trimmed at both ends (MoveBucket: 0.1).
    pub limit_margin: f64,
    pub rgba: [f64; 4],
}

fn geometry_parts(shape: &GeometryShape) -> Result<Vec<Part>, String> {
    Ok(match shape {
        GeometryShape::Mesh { file, .. } => mesh_file::read_parts(file)?,
        GeometryShape::Box { half } => vec![Part::cuboid(*half)],
        GeometryShape::Cylinder { radius, length } => vec![Part::cylinder(*radius, *length)],
        GeometryShape::Sphere { radius } => vec![Part::sphere(*radius)],
    })
}

fn mesh_scale(shape: &GeometryShape) -> V3 {
    match shape {
        GeometryShape::Mesh { scale, .. } => *scale,
        _ => [1.0; 3],
    }
}

impl PartNetModel {
    /// Reads one model's URDF and meshes at `scale`.
    pub fn load(
        id: &str,
        urdf_path: &Path,
        scale: f64,
        info: serde_json::Value,
    ) -> Result<Self, String> {
        let mut urdf = Urdf::load(urdf_path)?;
        for j in &mut urdf.joints {
            j.origin.pos = math::scale(j.origin.pos, scale);
            if j.kind == JointKind::Prismatic {
                j.limits = (j.limits.0 * scale, j.limits.1 * scale);
            }
        }
        let mut collision = Vec::with_capacity(urdf.links.len());
        let mut collision_hulls = Vec::with_capacity(urdf.links.len());
        let mut visual = Vec::with_capacity(urdf.links.len());
        for link in &urdf.links {
            let mut parts = Vec::new();
            let mut hulls = Vec::new();
            for g in &link.collisions {
                let pose = Pose::new(math::scale(g.origin.pos, scale), g.origin.pose().r);
                let s = math::scale(mesh_scale(&g.shape), scale);
                for part in geometry_parts(&g.shape)? {
                    let placed = part.transformed(&pose, s);
                    // Flat pieces cannot be convex collision shapes; SAPIEN drops them too.
                    if let Some((hull, _)) = mesh_file::convex_part(&placed.vertices) {
                        parts.push(placed);
                        hulls.push(hull);
                    }
                }
            }
            collision.push(parts);
            collision_hulls.push(hulls);
            let mut visuals = Vec::new();
            for g in &link.visuals {
                let pose = Pose::new(math::scale(g.origin.pos, scale), g.origin.pose().r);
                let s = math::scale(mesh_scale(&g.shape), scale);
                let parts: Vec<Part> = geometry_parts(&g.shape)?
                    .iter()
                    .map(|p| p.transformed(&pose, s))
                    .collect();
                visuals.push(Visual {
                    name: g.name.clone(),
                    parts,
                });
            }
            visual.push(visuals);
        }
        Ok(Self {
            id: id.to_string(),
            scale,
            info,
            urdf,
            collision,
            collision_hulls,
            visual,
        })
    }

    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.urdf.links.iter().position(|l| l.name == name)
    }

    /// MuJoCo name of link `l`'s body.
    pub fn body_name(&self, prefix: &str, l: usize) -> String {
        format!("{prefix}_{}", self.urdf.links[l].name)
    }

    /// MuJoCo name of joint `j`.
    pub fn joint_name(&self, prefix: &str, j: usize) -> String {
        format!("{prefix}_{}", self.urdf.joints[j].name)
    }

    /// All visual parts of link `l` (its collision parts when it has no visuals).
    pub fn visual_parts(&self, l: usize) -> Vec<Part> {
        let v: Vec<Part> = self.visual[l]
            .iter()
            .flat_map(|v| v.parts.clone())
            .collect();
        if v.is_empty() {
            self.collision[l].clone()
        } else {
            v
        }
    }

    /// Bounds of all collision parts with the joints at `q` (root frame).
    pub fn bounds_at(&self, q: &[f64]) -> Option<(V3, V3)> {
        let poses = self.urdf.link_poses(q);
        let placed: Vec<Part> = (0..self.urdf.links.len())
            .flat_map(|l| {
                self.collision[l]
                    .iter()
                    .map(|p| p.transformed(&poses[l], [1.0; 3]))
                    .collect::<Vec<_>>()
            })
            .collect();
        mesh_file::bounds(&placed)
    }

    /// Joint positions after loading: 0 clamped into each joint's limits.
    pub fn rest_qpos(&self) -> Vec<f64> {
        self.urdf
            .active_joints()
            .iter()
            .map(|&j| {
                let (lo, hi) = self.urdf.joints[j].limits;
                0.0f64.clamp(lo, hi)
            })
            .collect()
    }

    /// Lower joint limits (0 where unbounded).
    pub fn lower_limits(&self) -> Vec<f64> {
        self.urdf
            .active_joints()
            .iter()
            .map(|&j| {
                let lo = self.urdf.joints[j].limits.0;
                if lo.is_finite() {
                    lo
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// The model as MJCF; `joint_attrs` adds attributes (friction, damping) per joint.
    pub fn mjcf(&self, at: &Placement, joint_attrs: impl Fn(&Joint) -> String) -> ModelXml {
        let mut out = ModelXml::default();
        let prefix = at.prefix;
        let c = at.rgba;
        let rgba = format!("{} {} {} {}", c[0], c[1], c[2], c[3]);
        let write_link = |out: &mut ModelXml, l: usize, moving: bool| {
            let class = if moving { "object" } else { "static" };
            let body = self.body_name(prefix, l);
            for (k, hull) in self.collision_hulls[l].iter().enumerate() {
                let mesh = format!("{body}_c{k}");
                let mut v = String::new();
                for p in hull {
                    let _ = write!(v, "{} {} {} ", p[0], p[1], p[2]);
                }
                let _ = writeln!(
                    out.assets,
                    r#"<mesh name="{mesh}" vertex="{}"/>"#,
                    v.trim_end()
                );
                // Hidden (group 3) when the link has visual meshes to draw instead.
                let group = if self.visual[l].is_empty() { 0 } else { 3 };
                let _ = writeln!(
                    out.bodies,
                    r#"<geom name="{mesh}" class="{class}" type="mesh" mesh="{mesh}" density="{}" group="{group}" rgba="{rgba}"/>"#,
                    at.density
                );
            }
            // Inline meshes: MuJoCo's OBJ reader keeps only a file's first object.
            for (k, visual) in self.visual[l].iter().enumerate() {
                for (i, part) in visual.parts.iter().enumerate() {
                    if part.vertices.len() < 4 || part.triangles.is_empty() {
                        continue;
                    }
                    let mesh = format!("{body}_v{k}_{i}");
                    let mut v = String::new();
                    for p in &part.vertices {
                        let _ = write!(v, "{} {} {} ", p[0], p[1], p[2]);
                    }
                    let mut f = String::new();
                    for t in &part.triangles {
                        let _ = write!(f, "{} {} {} ", t[0], t[1], t[2]);
                    }
                    let _ = writeln!(
                        out.assets,
                        r#"<mesh name="{mesh}" vertex="{}" face="{}" inertia="shell"/>"#,
                        v.trim_end(),
                        f.trim_end()
                    );
                    let _ = writeln!(
                        out.bodies,
                        r#"<geom name="{mesh}" type="mesh" mesh="{mesh}" contype="0" conaffinity="0" density="0" rgba="{rgba}"/>"#
                    );
                }
            }
            if moving && self.collision[l].is_empty() {
                // MuJoCo needs mass on every moving body; a visual-only link gets a token one.
                out.bodies.push_str(
                    r#"<inertial pos="0 0 0" mass="0.001" diaginertia="1e-7 1e-7 1e-7"/>"#,
                );
                out.bodies.push('\n');
            }
        };
        let root = self.urdf.root;
        let q = at.quat;
        let _ = writeln!(
            out.bodies,
            r#"<body name="{}" pos="{} {} {}" quat="{} {} {} {}">"#,
            self.body_name(prefix, root),
            at.pos[0],
            at.pos[1],
            at.pos[2],
            q[0],
            q[1],
            q[2],
            q[3]
        );
        if at.free_root {
            let _ = writeln!(out.bodies, r#"<freejoint name="{prefix}_free"/>"#);
        }
        write_link(&mut out, root, at.free_root);
        // Depth-first, closing each body after its subtree.
        fn children(urdf: &Urdf, l: usize) -> Vec<usize> {
            (0..urdf.joints.len())
                .filter(|&j| urdf.joints[j].parent == l)
                .collect()
        }
        let mut stack: Vec<(usize, bool)> = children(&self.urdf, root)
            .into_iter()
            .rev()
            .map(|j| (j, false))
            .collect();
        while let Some((j, closing)) = stack.pop() {
            if closing {
                out.bodies.push_str("</body>\n");
                continue;
            }
            let joint = &self.urdf.joints[j];
            let l = joint.child;
            let p = joint.origin.pos;
            let q = joint.origin.quat;
            let _ = writeln!(
                out.bodies,
                r#"<body name="{}" pos="{} {} {}" quat="{} {} {} {}">"#,
                self.body_name(prefix, l),
                p[0],
                p[1],
                p[2],
                q[0],
                q[1],
                q[2],
                q[3]
            );
            let a = joint.axis;
            let kind = match joint.kind {
                JointKind::Fixed => None,
                JointKind::Prismatic => Some("slide"),
                JointKind::Revolute | JointKind::Continuous => Some("hinge"),
            };
            if let Some(kind) = kind {
                let range = if joint.limits.0.is_finite() && joint.limits.1.is_finite() {
                    let (lo, hi) = trimmed(joint.limits, at.limit_margin);
                    format!(r#" limited="true" range="{lo} {hi}" solreflimit="0.004 1""#)
                } else {
                    r#" limited="false""#.to_string()
                };
                let _ = writeln!(
                    out.bodies,
                    r#"<joint name="{}" type="{kind}" axis="{} {} {}"{range} {}/>"#,
                    self.joint_name(prefix, j),
                    a[0],
                    a[1],
                    a[2],
                    joint_attrs(joint)
                );
            }
            write_link(&mut out, l, true);
            stack.push((j, true));
            stack.extend(
                children(&self.urdf, l)
                    .into_iter()
                    .rev()
                    .map(|c| (c, false)),
            );
        }
        out.bodies.push_str("</body>\n");
        let n = self.urdf.links.len();
        for a in 0..n {
            for b in a + 1..n {
                let adjacent = self
                    .urdf
                    .joints
                    .iter()
                    .any(|j| (j.parent, j.child) == (a, b) || (j.parent, j.child) == (b, a));
                if adjacent || at.no_self_collision {
                    let _ = writeln!(
                        out.contact,
                        r#"<exclude body1="{}" body2="{}"/>"#,
                        self.body_name(prefix, a),
                        self.body_name(prefix, b)
                    );
                }
            }
        }
        out
    }
}

/// `limits` with `margin` of their span removed at each end.
pub fn trimmed(limits: (f64, f64), margin: f64) -> (f64, f64) {
    let cut = (limits.1 - limits.0) * margin;
    (limits.0 + cut, limits.1 - cut)
}

type ModelSet = Arc<Vec<PartNetModel>>;

/// Every model of `category` under `dir`, sorted by id (read once per process).
pub fn load_category(dir: &Path, category: Category) -> Result<ModelSet, String> {
    static MODELS: LoadOnce<(PathBuf, Category), Vec<PartNetModel>> = LoadOnce::new();
    MODELS.get_or_load((dir.to_path_buf(), category), || {
        read_category(dir, category)
    })
}

fn read_category(dir: &Path, category: Category) -> Result<Vec<PartNetModel>, String> {
    let meta_path = dir.join("meta").join(category.meta_file());
    let text = std::fs::read_to_string(&meta_path).map_err(|e| {
        format!(
            "{}: {e} (copy it from the mani_skill2 wheel's assets/partnet_mobility/meta)",
            meta_path.display()
        )
    })?;
    let meta: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", meta_path.display()))?;
    if meta.is_empty() {
        return Err(format!("{} lists no models", meta_path.display()));
    }
    let mut models = Vec::with_capacity(meta.len());
    let mut ids: Vec<&String> = meta.keys().collect();
    ids.sort();
    for id in ids {
        let info = meta[id].clone();
        let model_dir = dir.join("dataset").join(id);
        let urdf = category
            .urdf_names()
            .iter()
            .map(|n| model_dir.join(n))
            .find(|p| p.is_file())
            .ok_or_else(|| {
                format!(
                    "{}: no {} for model {id} (ManiSkill2 download: {})",
                    model_dir.display(),
                    category.urdf_names().join(" or "),
                    category.asset_uid()
                )
            })?;
        let scale = match info.get("scale").and_then(|s| s.as_f64()) {
            Some(s) => s,
            None if category == Category::Faucet => {
                // turn_faucet.py: 0.3 over the largest side of the unscaled bbox.
                let side = |k: usize| {
                    let at = |b: &str| info["bbox"][b][k].as_f64();
                    Some(at("max")? - at("min")?)
                };
                let largest = (0..3)
                    .map(side)
                    .collect::<Option<Vec<f64>>>()
                    .and_then(|v| v.into_iter().reduce(f64::max))
                    .ok_or_else(|| {
                        format!(
                            "{}: model {id} has neither scale nor bbox",
                            meta_path.display()
                        )
                    })?;
                0.3 / largest
            }
            None => 1.0,
        };
        if !(scale.is_finite() && scale > 0.0) {
            return Err(format!(
                "{}: model {id} has scale {scale}",
                meta_path.display()
            ));
        }
        models.push(PartNetModel::load(id, &urdf, scale, info)?);
    }
    Ok(models)
}

/// The folder a task reads real models from: the option, else [`PARTNET_DIR_ENV`].
pub fn resolve_dir(option: Option<&Path>) -> Option<PathBuf> {
    option
        .map(Path::to_path_buf)
        .or_else(|| std::env::var_os(PARTNET_DIR_ENV).map(PathBuf::from))
}
