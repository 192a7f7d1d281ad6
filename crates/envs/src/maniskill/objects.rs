//! Procedural graspable objects: stand-ins for the YCB models that PickSingleYCB and
//! PickClutterYCB download at run time (not reachable here).
//!
//! Each object is one convex shape (box, cylinder, capsule, ellipsoid or the convex hull of
//! random points) with YCB-like sizes (3–16 cm) and masses (20 g – 0.8 kg), drawn from a
//! seeded RNG so an episode's object is reproducible. Every shape keeps its narrowest
//! horizontal side at most 7 cm across so the 8 cm Panda gripper can close on it, as on the
//! graspable YCB subset.
//!
//! Real models: when [`super::ManiSkillOptions::ycb_dir`] or the environment variable
//! [`YCB_DIR_ENV`] names a folder, its meshes are used instead (layouts in [`real_models`]):
//! each object of a collision OBJ is one convex part, as ManiSkill loads YCB's
//! decompositions; metres, z up, resting on z = 0 after its own origin. The folder is read when
//! the environment is made, and a bad one is an error.

use std::collections::HashMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rand::Rng;
use rand_distr::{Distribution, Uniform};

use super::math::{self, V3};
use super::LoadOnce;
use crate::TaskRng;

/// Folder of real object meshes (see the module documentation).
pub const YCB_DIR_ENV: &str = "S2V_YCB_DIR";

/// Full widths (m) the generator draws from.
pub const MIN_SIZE: f64 = 0.03;
pub const MAX_GRASP_WIDTH: f64 = 0.07;
pub const MAX_LENGTH: f64 = 0.12;
pub const MAX_HEIGHT: f64 = 0.16;
/// Mass bounds (kg) and the density range (kg/m³) masses come from.
pub const MIN_MASS: f64 = 0.02;
pub const MAX_MASS: f64 = 0.8;
const DENSITY: (f64, f64) = (250.0, 1000.0);

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum Shape {
    Box {
        half: V3,
    },
    /// Upright along z.
    Cylinder {
        radius: f64,
        half_height: f64,
    },
    /// Upright along z; `half_height` excludes the caps.
    Capsule {
        radius: f64,
        half_height: f64,
    },
    Ellipsoid {
        half: V3,
    },
    /// Convex hull of these body-frame points.
    Hull {
        points: Vec<V3>,
    },
    /// A mesh file loaded from disk (real assets): each object of the file is one convex
    /// part (hull vertices and volume), as ManiSkill loads YCB's decompositions.
    Mesh {
        file: PathBuf,
        points: Vec<V3>,
        #[serde(skip)]
        parts: Vec<(Vec<V3>, f64)>,
    },
}

/// One graspable object: shape in its body frame, mass and colour.
#[derive(Clone, Debug, serde::Serialize)]
pub struct GraspObject {
    pub model_id: String,
    pub shape: Shape,
    pub mass: f64,
    pub rgba: [f64; 4],
}

fn ellipsoid_volume(h: V3) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * h[0] * h[1] * h[2]
}

impl GraspObject {
    /// A random stand-in object.
    pub fn random(rng: &mut TaskRng, model_id: &str) -> Self {
        let width = Uniform::new(MIN_SIZE, MAX_GRASP_WIDTH);
        let length = Uniform::new(MIN_SIZE, MAX_LENGTH);
        let height = Uniform::new(MIN_SIZE, MAX_HEIGHT);
        let kind = rng.gen_range(0..5);
        let (w, l, h) = {
            let a = width.sample(rng);
            let b = length.sample(rng).max(a);
            (a / 2.0, b / 2.0, height.sample(rng) / 2.0)
        };
        let shape = match kind {
            0 => Shape::Box { half: [w, l, h] },
            1 => Shape::Cylinder {
                radius: w,
                half_height: h.max(w * 0.6),
            },
            2 => Shape::Capsule {
                radius: w,
                half_height: (h - w).max(0.005),
            },
            3 => Shape::Ellipsoid {
                // A flat-bottomed-enough ellipsoid rests upright: height at most its length.
                half: [w, l, h.min(l).max(w)],
            },
            _ => {
                let n = rng.gen_range(10..=20);
                let mut points = Vec::with_capacity(n + 4);
                // Four points on the base plane keep the hull standing on a facet.
                for k in 0..4 {
                    let angle = std::f64::consts::FRAC_PI_2 * k as f64 + rng.gen_range(-0.3..0.3);
                    points.push([0.9 * w * angle.cos(), 0.9 * l * angle.sin(), -h]);
                }
                for _ in 0..n {
                    let theta = rng.gen_range(0.0..std::f64::consts::TAU);
                    let z: f64 = rng.gen_range(-1.0..1.0);
                    let ring = (1.0 - z * z).sqrt() * rng.gen_range(0.7..1.0);
                    points.push([w * ring * theta.cos(), l * ring * theta.sin(), h * z]);
                }
                Shape::Hull { points }
            }
        };
        let density = Uniform::new(DENSITY.0, DENSITY.1).sample(rng);
        let mut object = Self {
            model_id: model_id.to_string(),
            shape,
            mass: 0.0,
            rgba: [
                rng.gen_range(0.2..1.0),
                rng.gen_range(0.2..1.0),
                rng.gen_range(0.2..1.0),
                1.0,
            ],
        };
        object.mass = (density * object.volume_estimate()).clamp(MIN_MASS, MAX_MASS);
        object
    }

    /// Volume (m³), exact for primitives, the bounding ellipsoid's for point clouds.
    pub fn volume_estimate(&self) -> f64 {
        use std::f64::consts::PI;
        match &self.shape {
            Shape::Box { half } => 8.0 * half[0] * half[1] * half[2],
            Shape::Cylinder {
                radius,
                half_height,
            } => PI * radius * radius * 2.0 * half_height,
            Shape::Capsule {
                radius,
                half_height,
            } => PI * radius * radius * (2.0 * half_height + 4.0 / 3.0 * radius),
            Shape::Ellipsoid { half } => ellipsoid_volume(*half),
            Shape::Mesh { parts, .. } => parts.iter().map(|p| p.1).sum(),
            Shape::Hull { .. } => {
                let (lo, hi) = self.local_aabb();
                0.5 * ellipsoid_volume(math::scale(math::sub(hi, lo), 0.5))
            }
        }
    }

    /// Points on the surface (or hull vertices) in the body frame; extents and reward
    /// distances use them.
    pub fn surface_points(&self) -> Vec<V3> {
        let ring = |r: f64, z: f64, out: &mut Vec<V3>| {
            for k in 0..16 {
                let a = std::f64::consts::TAU * k as f64 / 16.0;
                out.push([r * a.cos(), r * a.sin(), z]);
            }
        };
        let mut out = Vec::new();
        match &self.shape {
            Shape::Box { half } => {
                for sx in [-1.0, 1.0] {
                    for sy in [-1.0, 1.0] {
                        for sz in [-1.0, 1.0] {
                            out.push([sx * half[0], sy * half[1], sz * half[2]]);
                        }
                    }
                }
            }
            Shape::Cylinder {
                radius,
                half_height,
            } => {
                ring(*radius, -half_height, &mut out);
                ring(*radius, *half_height, &mut out);
            }
            Shape::Capsule {
                radius,
                half_height,
            } => {
                ring(*radius, -half_height, &mut out);
                ring(*radius, *half_height, &mut out);
                out.push([0.0, 0.0, half_height + radius]);
                out.push([0.0, 0.0, -half_height - radius]);
                for k in 0..16 {
                    let a = std::f64::consts::TAU * k as f64 / 16.0;
                    let r = radius * std::f64::consts::FRAC_1_SQRT_2;
                    out.push([r * a.cos(), r * a.sin(), half_height + r]);
                    out.push([r * a.cos(), r * a.sin(), -half_height - r]);
                }
            }
            Shape::Ellipsoid { half } => {
                for i in 0..8 {
                    let z = -1.0 + 2.0 * i as f64 / 7.0;
                    let r = (1.0 - z * z).max(0.0).sqrt();
                    for k in 0..12 {
                        let a = std::f64::consts::TAU * k as f64 / 12.0;
                        out.push([half[0] * r * a.cos(), half[1] * r * a.sin(), half[2] * z]);
                    }
                }
            }
            Shape::Hull { points } | Shape::Mesh { points, .. } => out.extend_from_slice(points),
        }
        out
    }

    /// Axis-aligned bounds in the body frame.
    pub fn local_aabb(&self) -> (V3, V3) {
        let points = match &self.shape {
            Shape::Hull { points } | Shape::Mesh { points, .. } => points.clone(),
            _ => self.surface_points(),
        };
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        (lo, hi)
    }

    /// ManiSkill's `bbox_size` (full extents of the model bounds).
    pub fn bbox_size(&self) -> V3 {
        let (lo, hi) = self.local_aabb();
        math::sub(hi, lo)
    }

    /// Height of the body origin above the ground when resting upright.
    pub fn rest_height(&self) -> f64 {
        -self.local_aabb().0[2]
    }

    /// MJCF assets this object needs (a mesh for hulls).
    pub fn asset_xml(&self, body: &str) -> String {
        match &self.shape {
            Shape::Hull { points } => {
                let mut v = String::new();
                for p in points {
                    let _ = write!(v, "{} {} {} ", p[0], p[1], p[2]);
                }
                format!("<mesh name=\"{body}_mesh\" vertex=\"{}\"/>\n", v.trim_end())
            }
            Shape::Mesh { parts, .. } => {
                let mut out = String::new();
                for (k, (hull, _)) in parts.iter().enumerate() {
                    let mut v = String::new();
                    for p in hull {
                        let _ = write!(v, "{} {} {} ", p[0], p[1], p[2]);
                    }
                    let _ = writeln!(
                        out,
                        "<mesh name=\"{body}_mesh_{k}\" vertex=\"{}\"/>",
                        v.trim_end()
                    );
                }
                out
            }
            _ => String::new(),
        }
    }

    /// MJCF body with a free joint `<body>_free`, linear/angular damping as in ManiSkill
    /// (0.1) approximated by joint damping.
    pub fn body_xml(&self, body: &str, pos: V3) -> String {
        let geom = match &self.shape {
            Shape::Box { half } => {
                format!(r#"type="box" size="{} {} {}""#, half[0], half[1], half[2])
            }
            Shape::Cylinder {
                radius,
                half_height,
            } => format!(r#"type="cylinder" size="{radius} {half_height}""#),
            Shape::Capsule {
                radius,
                half_height,
            } => format!(r#"type="capsule" size="{radius} {half_height}""#),
            Shape::Ellipsoid { half } => format!(
                r#"type="ellipsoid" size="{} {} {}""#,
                half[0], half[1], half[2]
            ),
            Shape::Hull { .. } => format!(r#"type="mesh" mesh="{body}_mesh""#),
            Shape::Mesh { parts, .. } => {
                // One geom per convex part, the mass shared by volume; the first is `{body}`.
                let total: f64 = parts.iter().map(|p| p.1).sum();
                let c = self.rgba;
                let mut geoms = String::new();
                for (k, (_, volume)) in parts.iter().enumerate() {
                    let name = if k == 0 {
                        body.to_string()
                    } else {
                        format!("{body}_{k}")
                    };
                    let _ = write!(
                        geoms,
                        r#"<geom name="{name}" class="object" type="mesh" mesh="{body}_mesh_{k}" mass="{}" rgba="{} {} {} {}"/>"#,
                        self.mass * volume / total,
                        c[0],
                        c[1],
                        c[2],
                        c[3]
                    );
                }
                return format!(
                    r#"<body name="{body}" pos="{} {} {}"><freejoint name="{body}_free"/>{geoms}</body>
"#,
                    pos[0], pos[1], pos[2]
                );
            }
        };
        let c = self.rgba;
        format!(
            r#"<body name="{body}" pos="{} {} {}"><freejoint name="{body}_free"/><geom name="{body}" class="object" {geom} mass="{}" rgba="{} {} {} {}"/></body>
"#,
            pos[0], pos[1], pos[2], self.mass, c[0], c[1], c[2], c[3]
        )
    }
}

/// A real model and what ManiSkill's `info_pick_v0.json` says of it.
#[derive(Clone, Debug)]
pub struct RealObject {
    /// At scale 1, density 1000.
    pub object: GraspObject,
    /// Scales an episode draws from uniformly (`[1.0]` without a meta file).
    pub scales: Vec<f64>,
    pub density: f64,
}

impl RealObject {
    /// The model at `scale`, its mass from the density.
    pub fn at_scale(&self, scale: f64) -> GraspObject {
        let mut object = self.object.clone();
        if let Shape::Mesh { points, parts, .. } = &mut object.shape {
            points.iter_mut().for_each(|p| *p = math::scale(*p, scale));
            for (hull, volume) in parts.iter_mut() {
                hull.iter_mut().for_each(|p| *p = math::scale(*p, scale));
                *volume *= scale.powi(3);
            }
        }
        object.mass = self.density * object.volume_estimate();
        object
    }
}

fn mesh_object(id: &str, file: PathBuf) -> Result<GraspObject, String> {
    let read = super::mesh_file::read_parts(&file)?;
    let points: Vec<V3> = read.iter().flat_map(|p| p.vertices.clone()).collect();
    let parts: Vec<(Vec<V3>, f64)> = read
        .iter()
        .filter_map(|p| super::mesh_file::convex_part(&p.vertices))
        .collect();
    if parts.is_empty() {
        return Err(format!("{}: no part spans a volume", file.display()));
    }
    let mut object = GraspObject {
        model_id: id.to_string(),
        shape: Shape::Mesh {
            file,
            points,
            parts,
        },
        mass: 0.0,
        rgba: [0.7, 0.6, 0.5, 1.0],
    };
    object.mass = 1000.0 * object.volume_estimate();
    Ok(object)
}

fn collision_file(folder: &Path) -> Option<PathBuf> {
    ["collision.obj", "collision.stl"]
        .iter()
        .map(|f| folder.join(f))
        .find(|f| f.is_file())
}

/// Loads the real models under `dir`, sorted by id. Two layouts:
/// - ManiSkill's `mani_skill2_ycb` folder: `info_pick_v0.json` (model ids, optional "scales"
///   and "density") and `models/<id>/collision.obj`; every listed model must be there;
/// - a bare folder of `<model_id>/collision.obj|stl` (scale 1, density 1000).
pub fn real_models(dir: &Path) -> Result<Vec<RealObject>, String> {
    let meta_path = dir.join("info_pick_v0.json");
    if meta_path.is_file() {
        let text = std::fs::read_to_string(&meta_path)
            .map_err(|e| format!("{}: {e}", meta_path.display()))?;
        let meta: serde_json::Map<String, serde_json::Value> =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", meta_path.display()))?;
        let mut ids: Vec<&String> = meta.keys().collect();
        ids.sort();
        let mut out = Vec::new();
        for id in ids {
            let folder = dir.join("models").join(id);
            let file = collision_file(&folder)
                .ok_or_else(|| format!("{}: no collision.obj for model {id}", folder.display()))?;
            let info = &meta[id];
            let scales = match info.get("scales") {
                None => vec![1.0],
                Some(v) => v
                    .as_array()
                    .map(|a| a.iter().filter_map(|x| x.as_f64()).collect::<Vec<_>>())
                    .filter(|a| !a.is_empty() && a.iter().all(|s| *s > 0.0))
                    .ok_or_else(|| {
                        format!("{}: model {id}: bad \"scales\"", meta_path.display())
                    })?,
            };
            let density = info
                .get("density")
                .and_then(|d| d.as_f64())
                .unwrap_or(1000.0);
            out.push(RealObject {
                object: mesh_object(id, file)?,
                scales,
                density,
            });
        }
        if out.is_empty() {
            return Err(format!("{} lists no models", meta_path.display()));
        }
        return Ok(out);
    }
    let mut ids: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    ids.sort();
    let mut out = Vec::new();
    for id in ids {
        let Some(file) = collision_file(&dir.join(&id)) else {
            continue;
        };
        out.push(RealObject {
            object: mesh_object(&id, file)?,
            scales: vec![1.0],
            density: 1000.0,
        });
    }
    if out.is_empty() {
        return Err(format!(
            "{} has neither info_pick_v0.json nor <model_id>/collision.obj|stl",
            dir.display()
        ));
    }
    Ok(out)
}

/// One episode of ManiSkill's PickClutter episode file: the objects and where they start.
#[derive(Clone, Debug)]
pub struct ClutterEpisode {
    pub actors: Vec<ClutterActor>,
}

#[derive(Clone, Debug)]
pub struct ClutterActor {
    /// Index into the real models.
    pub model: usize,
    pub scale: f64,
    /// `[x, y, z, qw, qx, qy, qz]` in ManiSkill's frame (robot base at x = −0.544).
    pub pose: [f64; 7],
    /// Visible surface points; `None` when the object cannot be seen (never a target).
    pub rep_pts: Option<Vec<V3>>,
}

/// Where ManiSkill keeps the PickClutter episodes, beside its `mani_skill2_ycb` folder.
pub fn clutter_episode_file(ycb_dir: &Path) -> Option<PathBuf> {
    let root = ycb_dir.parent()?.join("pick_clutter");
    ["ycb_train_5k.json.gz", "ycb_train_5k.json"]
        .iter()
        .map(|f| root.join(f))
        .find(|f| f.is_file())
}

/// The episodes of `file` (read once per process and shared).
pub fn clutter_episodes(
    file: &Path,
    models: &[RealObject],
) -> Result<Arc<Vec<ClutterEpisode>>, String> {
    static EPISODES: LoadOnce<PathBuf, Vec<ClutterEpisode>> = LoadOnce::new();
    EPISODES.get_or_load(file.to_path_buf(), || load_clutter_episodes(file, models))
}

/// Reads a PickClutter episode file (JSON, gzipped or not) against the loaded models.
pub fn load_clutter_episodes(
    file: &Path,
    models: &[RealObject],
) -> Result<Vec<ClutterEpisode>, String> {
    use std::io::Read;
    let bad = |why: String| format!("{}: {why}", file.display());
    let bytes = std::fs::read(file).map_err(|e| bad(e.to_string()))?;
    let text = if file.extension().is_some_and(|e| e == "gz") {
        let mut out = String::new();
        flate2::read::GzDecoder::new(&bytes[..])
            .read_to_string(&mut out)
            .map_err(|e| bad(e.to_string()))?;
        out
    } else {
        String::from_utf8(bytes).map_err(|e| bad(e.to_string()))?
    };
    let raw: Vec<serde_json::Value> =
        serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let index: HashMap<&str, usize> = models
        .iter()
        .enumerate()
        .map(|(k, m)| (m.object.model_id.as_str(), k))
        .collect();
    let v3 = |v: &serde_json::Value| -> Option<V3> {
        let a = v.as_array()?;
        Some([
            a.first()?.as_f64()?,
            a.get(1)?.as_f64()?,
            a.get(2)?.as_f64()?,
        ])
    };
    let mut episodes = Vec::with_capacity(raw.len());
    for (e, episode) in raw.iter().enumerate() {
        let actors = episode["actors"]
            .as_array()
            .ok_or_else(|| bad(format!("episode {e} has no actors")))?;
        let mut out = Vec::with_capacity(actors.len());
        for actor in actors {
            let id = actor["model_id"].as_str().unwrap_or("");
            let model = *index.get(id).ok_or_else(|| {
                bad(format!(
                    "episode {e}: model '{id}' is not in the YCB folder"
                ))
            })?;
            let pose: Vec<f64> = actor["pose"]
                .as_array()
                .map(|a| a.iter().filter_map(|x| x.as_f64()).collect())
                .unwrap_or_default();
            let pose: [f64; 7] = pose
                .try_into()
                .map_err(|_| bad(format!("episode {e}: a pose is not 7 numbers")))?;
            let rep_pts = match &actor["rep_pts"] {
                serde_json::Value::Null => None,
                pts => Some(
                    pts.as_array()
                        .and_then(|a| a.iter().map(v3).collect::<Option<Vec<V3>>>())
                        .filter(|p| !p.is_empty())
                        .ok_or_else(|| bad(format!("episode {e}: bad rep_pts")))?,
                ),
            };
            out.push(ClutterActor {
                model,
                scale: actor["scale"].as_f64().unwrap_or(1.0),
                pose,
                rep_pts,
            });
        }
        if !out.iter().any(|a| a.rep_pts.is_some()) {
            return Err(bad(format!("episode {e} has no visible object")));
        }
        episodes.push(ClutterEpisode { actors: out });
    }
    if episodes.is_empty() {
        return Err(bad("no episodes".into()));
    }
    Ok(episodes)
}

/// Every real model under `dir` (read once per process and shared).
pub fn load_real_models(dir: &Path) -> Result<Arc<Vec<RealObject>>, String> {
    static MODELS: LoadOnce<PathBuf, Vec<RealObject>> = LoadOnce::new();
    MODELS.get_or_load(dir.to_path_buf(), || real_models(dir))
}

/// The folder real models come from: the option, else [`YCB_DIR_ENV`].
pub fn resolve_dir(option: Option<&Path>) -> Option<PathBuf> {
    option
        .map(Path::to_path_buf)
        .or_else(|| std::env::var_os(YCB_DIR_ENV).map(PathBuf::from))
}

/// An episode's object: a real model uniformly, at one of its scales, when `real` is given;
/// else a stand-in.
pub fn draw_object(rng: &mut TaskRng, model_id: &str, real: Option<&[RealObject]>) -> GraspObject {
    match real {
        Some(models) => {
            let m = &models[rng.gen_range(0..models.len())];
            m.at_scale(m.scales[rng.gen_range(0..m.scales.len())])
        }
        None => GraspObject::random(rng, model_id),
    }
}
