//! Triangle meshes read from OBJ and STL files, split into the parts a file holds.
//!
//! PartNet-Mobility's `mobility_cvx.urdf` stores a link's convex decomposition as several
//! objects in one OBJ file, and SAPIEN loads each object as its own convex shape
//! (`load_multiple_collisions_from_file`). MuJoCo would take the whole file as one hull, so
//! the parts are kept apart here.

use std::path::Path;

use parry3d_f64::na::Point3;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::ConvexPolyhedron;
use rand::Rng;

use super::math::{self, Pose, V3};
use crate::TaskRng;

/// One connected piece: vertices and triangles indexing them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Part {
    pub vertices: Vec<V3>,
    pub triangles: Vec<[usize; 3]>,
}

impl Part {
    /// The part with every vertex mapped through `pose` after a per-axis `scale`.
    pub fn transformed(&self, pose: &Pose, scale: V3) -> Part {
        Part {
            vertices: self
                .vertices
                .iter()
                .map(|v| pose.to_world([v[0] * scale[0], v[1] * scale[1], v[2] * scale[2]]))
                .collect(),
            triangles: self.triangles.clone(),
        }
    }

    fn triangle(&self, t: usize) -> [V3; 3] {
        self.triangles[t].map(|i| self.vertices[i])
    }

    pub fn triangle_area(&self, t: usize) -> f64 {
        let [a, b, c] = self.triangle(t);
        0.5 * math::norm(math::cross(math::sub(b, a), math::sub(c, a)))
    }

    /// A box as 8 corners and 12 triangles.
    pub fn cuboid(half: V3) -> Part {
        let vertices = (0..8)
            .map(|k| {
                let s = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
                [s(1) * half[0], s(2) * half[1], s(4) * half[2]]
            })
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let triangles = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        Part {
            vertices,
            triangles,
        }
    }

    /// A z-aligned cylinder as a 24-sided prism.
    pub fn cylinder(radius: f64, length: f64) -> Part {
        let n = 24;
        let mut vertices = Vec::with_capacity(2 * n + 2);
        for k in 0..n {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            for z in [-length / 2.0, length / 2.0] {
                vertices.push([radius * a.cos(), radius * a.sin(), z]);
            }
        }
        vertices.push([0.0, 0.0, -length / 2.0]);
        vertices.push([0.0, 0.0, length / 2.0]);
        let mut triangles = Vec::new();
        for k in 0..n {
            let (a0, a1) = (2 * k, 2 * k + 1);
            let (b0, b1) = (2 * ((k + 1) % n), 2 * ((k + 1) % n) + 1);
            triangles.extend([
                [a0, b0, b1],
                [a0, b1, a1],
                [2 * n, b0, a0],
                [2 * n + 1, a1, b1],
            ]);
        }
        Part {
            vertices,
            triangles,
        }
    }

    /// A sphere as a latitude-longitude polyhedron.
    pub fn sphere(radius: f64) -> Part {
        let (rings, sectors) = (8, 16);
        let mut vertices = vec![[0.0, 0.0, radius], [0.0, 0.0, -radius]];
        for i in 1..rings {
            let polar = std::f64::consts::PI * i as f64 / rings as f64;
            for k in 0..sectors {
                let a = std::f64::consts::TAU * k as f64 / sectors as f64;
                vertices.push([
                    radius * polar.sin() * a.cos(),
                    radius * polar.sin() * a.sin(),
                    radius * polar.cos(),
                ]);
            }
        }
        let at = |i: usize, k: usize| 2 + (i - 1) * sectors + k % sectors;
        let mut triangles = Vec::new();
        for k in 0..sectors {
            triangles.push([0, at(1, k), at(1, k + 1)]);
            triangles.push([1, at(rings - 1, k + 1), at(rings - 1, k)]);
            for i in 1..rings - 1 {
                triangles.push([at(i, k), at(i + 1, k), at(i + 1, k + 1)]);
                triangles.push([at(i, k), at(i + 1, k + 1), at(i, k + 1)]);
            }
        }
        Part {
            vertices,
            triangles,
        }
    }
}

/// The parts of an OBJ (split at `o`/`g` statements) or STL file (one part).
pub fn read_parts(file: &Path) -> Result<Vec<Part>, String> {
    let bytes = std::fs::read(file).map_err(|e| format!("{}: {e}", file.display()))?;
    let bad = |why: String| format!("{}: {why}", file.display());
    let is_obj = file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("obj"));
    let parts = if is_obj {
        parse_obj(&String::from_utf8_lossy(&bytes)).map_err(bad)?
    } else if file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("stl"))
    {
        vec![parse_stl(&bytes).map_err(bad)?]
    } else {
        return Err(bad("unsupported mesh format (OBJ and STL are)".into()));
    };
    if parts.iter().all(|p| p.vertices.is_empty()) {
        return Err(bad("no vertices".into()));
    }
    Ok(parts)
}

fn parse_obj(text: &str) -> Result<Vec<Part>, String> {
    let mut positions: Vec<V3> = Vec::new();
    // Faces of each object, as global (0-based) vertex indices.
    let mut groups: Vec<Vec<[usize; 3]>> = vec![Vec::new()];
    for (n, line) in text.lines().enumerate() {
        let mut tokens = line.split_whitespace();
        match tokens.next() {
            Some("v") => {
                let v: Vec<f64> = tokens
                    .take(3)
                    .map(|t| t.parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|e| format!("line {}: {e}", n + 1))?;
                let v: V3 = v
                    .try_into()
                    .map_err(|_| format!("line {}: a vertex needs 3 numbers", n + 1))?;
                positions.push(v);
            }
            Some("o") | Some("g") if !groups.last().unwrap().is_empty() => {
                groups.push(Vec::new());
            }
            Some("f") => {
                let corners: Vec<usize> = tokens
                    .map(|t| {
                        let index = t.split('/').next().unwrap_or("");
                        let i: i64 = index
                            .parse()
                            .map_err(|_| format!("line {}: bad face index '{t}'", n + 1))?;
                        let resolved = if i < 0 {
                            positions.len() as i64 + i
                        } else {
                            i - 1
                        };
                        if resolved < 0 || resolved as usize >= positions.len() {
                            return Err(format!("line {}: face index {i} out of range", n + 1));
                        }
                        Ok(resolved as usize)
                    })
                    .collect::<Result<_, String>>()?;
                for k in 1..corners.len().saturating_sub(1) {
                    groups
                        .last_mut()
                        .unwrap()
                        .push([corners[0], corners[k], corners[k + 1]]);
                }
            }
            _ => {}
        }
    }
    let faced: Vec<Part> = groups
        .iter()
        .filter(|g| !g.is_empty())
        .map(|faces| {
            // Re-index each group's vertices from 0.
            let mut map = std::collections::HashMap::new();
            let mut part = Part::default();
            for f in faces {
                let t = f.map(|i| {
                    *map.entry(i).or_insert_with(|| {
                        part.vertices.push(positions[i]);
                        part.vertices.len() - 1
                    })
                });
                part.triangles.push(t);
            }
            part
        })
        .collect();
    if faced.is_empty() {
        // A point cloud: one part, hull only.
        return Ok(vec![Part {
            vertices: positions,
            triangles: Vec::new(),
        }]);
    }
    Ok(faced)
}

fn parse_stl(bytes: &[u8]) -> Result<Part, String> {
    let mut part = Part::default();
    let binary_len = |n: usize| 84 + 50 * n;
    let count =
        (bytes.len() >= 84).then(|| u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize);
    match count {
        Some(n) if bytes.len() == binary_len(n) => {
            let f = |at: usize| f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as f64;
            for t in 0..n {
                for v in 0..3 {
                    let at = 84 + 50 * t + 12 + 12 * v;
                    part.vertices.push([f(at), f(at + 4), f(at + 8)]);
                }
                part.triangles.push([3 * t, 3 * t + 1, 3 * t + 2]);
            }
        }
        _ => {
            let text = std::str::from_utf8(bytes)
                .map_err(|_| "neither a complete binary STL nor ASCII STL".to_string())?;
            for line in text.lines() {
                let mut tokens = line.split_whitespace();
                if tokens.next() != Some("vertex") {
                    continue;
                }
                let v: Vec<f64> = tokens
                    .map(|t| t.parse::<f64>().map_err(|e| format!("ASCII STL: {e}")))
                    .collect::<Result<_, _>>()?;
                part.vertices
                    .push(v.try_into().map_err(|_| "ASCII STL: bad vertex")?);
            }
            if part.vertices.len() % 3 != 0 || part.vertices.is_empty() {
                return Err("ASCII STL: vertices do not form triangles".into());
            }
            part.triangles = (0..part.vertices.len() / 3)
                .map(|t| [3 * t, 3 * t + 1, 3 * t + 2])
                .collect();
        }
    }
    Ok(part)
}

/// `n` points uniformly on the parts' surfaces (area-weighted, as trimesh's
/// `sample_surface`); parts without triangles contribute their vertices.
pub fn sample_surface(parts: &[Part], n: usize, rng: &mut TaskRng) -> Vec<V3> {
    let triangles: Vec<(usize, usize, f64)> = parts
        .iter()
        .enumerate()
        .flat_map(|(p, part)| (0..part.triangles.len()).map(move |t| (p, t, part.triangle_area(t))))
        .collect();
    let total: f64 = triangles.iter().map(|t| t.2).sum();
    if total <= 0.0 {
        let all: Vec<V3> = parts.iter().flat_map(|p| p.vertices.clone()).collect();
        if all.is_empty() {
            return Vec::new();
        }
        return (0..n).map(|_| all[rng.gen_range(0..all.len())]).collect();
    }
    let mut cumulative = Vec::with_capacity(triangles.len());
    let mut sum = 0.0;
    for t in &triangles {
        sum += t.2;
        cumulative.push(sum);
    }
    (0..n)
        .map(|_| {
            let x = rng.gen_range(0.0..total);
            let k = cumulative
                .partition_point(|&c| c <= x)
                .min(triangles.len() - 1);
            let (p, t, _) = triangles[k];
            let [a, b, c] = parts[p].triangle(t);
            let (mut u, mut v): (f64, f64) = (rng.gen(), rng.gen());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            math::add(
                a,
                math::add(
                    math::scale(math::sub(b, a), u),
                    math::scale(math::sub(c, a), v),
                ),
            )
        })
        .collect()
}

/// Axis-aligned bounds of the parts' vertices.
pub fn bounds(parts: &[Part]) -> Option<(V3, V3)> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for v in parts.iter().flat_map(|p| &p.vertices) {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    lo[0].is_finite().then_some((lo, hi))
}

/// Hull vertices and volume of `points`, or `None` when they are (nearly) flat: MuJoCo
/// rejects flat hulls.
pub fn convex_part(points: &[V3]) -> Option<(Vec<V3>, f64)> {
    let hull = ConvexHull::of(points)?;
    let (lo, hi) = bounds(&[Part {
        vertices: points.to_vec(),
        triangles: vec![],
    }])?;
    let diag = math::norm(math::sub(hi, lo));
    let volume = parry3d_f64::shape::Shape::mass_properties(&hull.poly, 1.0).mass();
    (volume > 1e-9 * diag.powi(3).max(1e-12)).then_some((hull.surface.vertices, volume))
}

/// A convex hull with trimesh's signed distance (positive inside) and surface samples.
#[derive(Clone, Debug)]
pub struct ConvexHull {
    poly: ConvexPolyhedron,
    surface: Part,
    /// Outward unit normal and offset of each facet: inside, the depth is the smallest gap.
    planes: Vec<(V3, f64)>,
}

impl ConvexHull {
    pub fn of(points: &[V3]) -> Option<Self> {
        let pts: Vec<Point3<f64>> = points
            .iter()
            .map(|p| Point3::new(p[0], p[1], p[2]))
            .collect();
        if pts.len() < 4 {
            return None;
        }
        let (vertices, faces) = parry3d_f64::transformation::try_convex_hull(&pts).ok()?;
        let poly = ConvexPolyhedron::from_convex_mesh(vertices.clone(), &faces)?;
        let surface = Part {
            vertices: vertices.iter().map(|p| [p.x, p.y, p.z]).collect(),
            triangles: faces.iter().map(|f| f.map(|i| i as usize)).collect(),
        };
        let n = surface.vertices.len() as f64;
        let centroid = surface
            .vertices
            .iter()
            .fold([0.0; 3], |c, v| math::add(c, math::scale(*v, 1.0 / n)));
        let planes = surface
            .triangles
            .iter()
            .filter_map(|t| {
                let [a, b, c] = t.map(|i| surface.vertices[i]);
                let normal = math::cross(math::sub(b, a), math::sub(c, a));
                let len = math::norm(normal);
                (len > 1e-15).then(|| {
                    let mut n = math::scale(normal, 1.0 / len);
                    if math::dot(n, math::sub(centroid, a)) > 0.0 {
                        n = math::scale(n, -1.0);
                    }
                    (n, math::dot(n, a))
                })
            })
            .collect();
        Some(Self {
            poly,
            surface,
            planes,
        })
    }

    pub fn signed_distance(&self, p: V3) -> f64 {
        let depth = self
            .planes
            .iter()
            .map(|(n, d)| d - math::dot(*n, p))
            .fold(f64::INFINITY, f64::min);
        if depth >= 0.0 {
            return depth;
        }
        let q = Point3::new(p[0], p[1], p[2]);
        let proj = self.poly.project_local_point(&q, true);
        -(proj.point - q).norm()
    }

    pub fn sample_surface(&self, n: usize, rng: &mut TaskRng) -> Vec<V3> {
        sample_surface(std::slice::from_ref(&self.surface), n, rng)
    }

    pub fn vertices(&self) -> &[V3] {
        &self.surface.vertices
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_objects_become_separate_parts() {
        let text = "o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\no b\nv 0 0 5\nv 1 0 5\nv 0 1 5\nv 1 1 5\nf 4 5 7 6\n";
        let parts = parse_obj(text).unwrap();
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[0].vertices.len(), 3);
        assert_eq!(parts[1].triangles.len(), 2, "a quad is two triangles");
        assert!(parts[1].vertices.iter().all(|v| v[2] == 5.0));
        assert!(parse_obj("v 0 0\n").is_err());
        assert!(parse_obj("v 0 0 0\nf 1 2 3\n")
            .unwrap_err()
            .contains("out of range"));
    }

    #[test]
    fn surface_samples_lie_on_the_surface_and_follow_area() {
        let cube = Part::cuboid([0.5, 0.5, 0.5]);
        let total: f64 = (0..cube.triangles.len())
            .map(|t| cube.triangle_area(t))
            .sum();
        assert!((total - 6.0).abs() < 1e-12);
        let mut rng = crate::rng::task_rng(3);
        let pts = sample_surface(&[cube], 600, &mut rng);
        assert_eq!(pts.len(), 600);
        for p in &pts {
            let on_face = p.iter().any(|c| (c.abs() - 0.5).abs() < 1e-9);
            assert!(on_face && p.iter().all(|c| c.abs() <= 0.5 + 1e-9), "{p:?}");
        }
        let top = pts.iter().filter(|p| (p[2] - 0.5).abs() < 1e-9).count();
        assert!(
            (70..=130).contains(&top),
            "one face in six gets {top} of 600"
        );
    }

    #[test]
    fn hull_signed_distance_is_positive_inside() {
        let cube = Part::cuboid([0.1, 0.2, 0.3]);
        let hull = ConvexHull::of(&cube.vertices).unwrap();
        assert!((hull.signed_distance([0.0, 0.0, 0.0]) - 0.1).abs() < 1e-9);
        assert!((hull.signed_distance([0.15, 0.0, 0.0]) + 0.05).abs() < 1e-9);
        assert!((hull.signed_distance([0.0, 0.19, 0.0]) - 0.01).abs() < 1e-9);
        // Outside past an edge: the distance to the edge, not to either face plane.
        let edge = hull.signed_distance([0.13, 0.24, 0.0]);
        assert!((edge + 0.05).abs() < 1e-9, "{edge}");
        let mut rng = crate::rng::task_rng(0);
        for p in hull.sample_surface(50, &mut rng) {
            assert!(hull.signed_distance(p).abs() < 1e-9);
        }
    }

    #[test]
    fn flat_pieces_have_no_hull() {
        let flat = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ];
        assert!(convex_part(&flat).is_none());
        assert!(convex_part(&Part::cuboid([0.01; 3]).vertices).is_some());
    }
}
