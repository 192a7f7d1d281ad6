//! A URDF reader for the articulated models users bring (PartNet-Mobility faucets, cabinets,
//! buckets): links with their visual and collision geometry, joints with origin, axis and
//! limits, inertials. The Panda's MJCF and the PartNet-Mobility models are both built from
//! it.

use std::path::{Path, PathBuf};

use super::math::{self, Pose, Q, V3};

/// An `<origin>`: position and the quaternion of its `rpy` (kept as written so the MJCF
/// carries the URDF's rotation without a matrix round trip).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub pos: V3,
    pub quat: Q,
}

impl Frame {
    pub fn pose(&self) -> Pose {
        Pose::from_quat(self.pos, self.quat)
    }
}

/// A link's `<inertial>`: COM, mass and `[ixx, iyy, izz, ixy, ixz, iyz]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    pub pos: V3,
    pub mass: f64,
    pub inertia: [f64; 6],
}

/// One `<visual>` or `<collision>` element.
#[derive(Clone, Debug)]
pub struct Geometry {
    /// The element's `name` attribute (PartNet names handle visuals "handle-…").
    pub name: String,
    /// Pose in the link frame.
    pub origin: Frame,
    pub shape: GeometryShape,
}

#[derive(Clone, Debug)]
pub enum GeometryShape {
    /// A mesh file (absolute path) and its per-axis scale.
    Mesh {
        file: PathBuf,
        scale: V3,
    },
    Box {
        half: V3,
    },
    Cylinder {
        radius: f64,
        length: f64,
    },
    Sphere {
        radius: f64,
    },
}

#[derive(Clone, Debug)]
pub struct Link {
    pub name: String,
    pub inertial: Option<Inertial>,
    pub visuals: Vec<Geometry>,
    pub collisions: Vec<Geometry>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum JointKind {
    Fixed,
    Revolute,
    /// A revolute joint without limits.
    Continuous,
    Prismatic,
}

#[derive(Clone, Debug)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// Link indices.
    pub parent: usize,
    pub child: usize,
    /// Child-link frame in the parent-link frame at q = 0.
    pub origin: Frame,
    /// Unit axis in the child frame.
    pub axis: V3,
    /// `(lower, upper)`; infinite for continuous joints.
    pub limits: (f64, f64),
}

/// A parsed URDF: links, joints (each non-root link is the child of exactly one) and the root.
#[derive(Clone, Debug)]
pub struct Urdf {
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
    pub root: usize,
}

fn parse_v3(text: Option<&str>, default: V3) -> Result<V3, String> {
    let Some(text) = text else {
        return Ok(default);
    };
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|t| t.parse::<f64>().map_err(|e| format!("'{text}': {e}")))
        .collect::<Result<_, _>>()?;
    v.try_into()
        .map_err(|_| format!("'{text}' is not 3 numbers"))
}

fn child<'a, 'i>(node: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    node.children().find(|c| c.has_tag_name(tag))
}

fn origin(node: roxmltree::Node) -> Result<Frame, String> {
    match child(node, "origin") {
        None => Ok(Frame {
            pos: [0.0; 3],
            quat: [1.0, 0.0, 0.0, 0.0],
        }),
        Some(o) => Ok(Frame {
            pos: parse_v3(o.attribute("xyz"), [0.0; 3])?,
            quat: math::rpy_to_quat(parse_v3(o.attribute("rpy"), [0.0; 3])?),
        }),
    }
}

fn inertial(node: roxmltree::Node) -> Result<Option<Inertial>, String> {
    let Some(i) = child(node, "inertial") else {
        return Ok(None);
    };
    let mass = number(
        child(i, "mass").ok_or("<inertial> without <mass>")?,
        "value",
    )?;
    let t = child(i, "inertia").ok_or("<inertial> without <inertia>")?;
    let inertia = [
        number(t, "ixx")?,
        number(t, "iyy")?,
        number(t, "izz")?,
        number(t, "ixy")?,
        number(t, "ixz")?,
        number(t, "iyz")?,
    ];
    Ok(Some(Inertial {
        pos: origin(i)?.pos,
        mass,
        inertia,
    }))
}

fn number(node: roxmltree::Node, attr: &str) -> Result<f64, String> {
    node.attribute(attr)
        .ok_or_else(|| format!("<{}> lacks '{attr}'", node.tag_name().name()))?
        .parse::<f64>()
        .map_err(|e| format!("<{}> {attr}: {e}", node.tag_name().name()))
}

fn geometry(node: roxmltree::Node, base_dir: &Path) -> Result<Geometry, String> {
    let g = child(node, "geometry").ok_or("an element without <geometry>")?;
    let shape = if let Some(m) = child(g, "mesh") {
        let file = m.attribute("filename").ok_or("<mesh> without filename")?;
        let file = file.strip_prefix("package://").unwrap_or(file);
        GeometryShape::Mesh {
            file: base_dir.join(file),
            scale: parse_v3(m.attribute("scale"), [1.0; 3])?,
        }
    } else if let Some(b) = child(g, "box") {
        GeometryShape::Box {
            half: math::scale(parse_v3(b.attribute("size"), [0.0; 3])?, 0.5),
        }
    } else if let Some(c) = child(g, "cylinder") {
        GeometryShape::Cylinder {
            radius: number(c, "radius")?,
            length: number(c, "length")?,
        }
    } else if let Some(s) = child(g, "sphere") {
        GeometryShape::Sphere {
            radius: number(s, "radius")?,
        }
    } else {
        return Err("unsupported <geometry> (mesh, box, cylinder and sphere are)".into());
    };
    Ok(Geometry {
        name: node.attribute("name").unwrap_or("").to_string(),
        origin: origin(node)?,
        shape,
    })
}

impl Urdf {
    /// Reads `path`; mesh file names resolve against its folder.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse(&text, path.parent().unwrap_or(Path::new(".")))
            .map_err(|e| format!("{}: {e}", path.display()))
    }

    pub fn parse(text: &str, base_dir: &Path) -> Result<Self, String> {
        let doc = roxmltree::Document::parse(text).map_err(|e| e.to_string())?;
        let robot = doc.root_element();
        if !robot.has_tag_name("robot") {
            return Err("the root element is not <robot>".into());
        }
        let mut links = Vec::new();
        for node in robot.children().filter(|n| n.has_tag_name("link")) {
            let name = node.attribute("name").ok_or("a link has no name")?;
            let all = |tag: &str| -> Result<Vec<Geometry>, String> {
                node.children()
                    .filter(|c| c.has_tag_name(tag))
                    .map(|c| geometry(c, base_dir).map_err(|e| format!("link {name}: {e}")))
                    .collect()
            };
            links.push(Link {
                name: name.to_string(),
                inertial: inertial(node).map_err(|e| format!("link {name}: {e}"))?,
                visuals: all("visual")?,
                collisions: all("collision")?,
            });
        }
        let index = |name: &str| links.iter().position(|l| l.name == name);
        let mut joints = Vec::new();
        for node in robot.children().filter(|n| n.has_tag_name("joint")) {
            let name = node.attribute("name").ok_or("a joint has no name")?;
            let link_of = |tag: &str| -> Result<usize, String> {
                let link = child(node, tag)
                    .and_then(|n| n.attribute("link"))
                    .ok_or(format!("joint {name} lacks <{tag}>"))?;
                index(link).ok_or(format!("joint {name}: no link named '{link}'"))
            };
            let kind = match node.attribute("type").unwrap_or("fixed") {
                "fixed" => JointKind::Fixed,
                "revolute" => JointKind::Revolute,
                "continuous" => JointKind::Continuous,
                "prismatic" => JointKind::Prismatic,
                other => return Err(format!("joint {name}: unsupported type '{other}'")),
            };
            let limits = match (kind, child(node, "limit")) {
                (JointKind::Continuous, _) => (f64::NEG_INFINITY, f64::INFINITY),
                (JointKind::Fixed, _) => (0.0, 0.0),
                (_, Some(l)) => (number(l, "lower")?, number(l, "upper")?),
                (_, None) => return Err(format!("joint {name}: a {kind:?} joint needs <limit>")),
            };
            if limits.0 > limits.1 {
                return Err(format!("joint {name}: lower limit above upper"));
            }
            let axis = parse_v3(
                child(node, "axis").and_then(|a| a.attribute("xyz")),
                [1.0, 0.0, 0.0],
            )?;
            if kind != JointKind::Fixed && math::norm(axis) < 1e-9 {
                return Err(format!("joint {name}: zero axis"));
            }
            joints.push(Joint {
                name: name.to_string(),
                kind,
                parent: link_of("parent")?,
                child: link_of("child")?,
                origin: origin(node)?,
                axis: if kind == JointKind::Fixed {
                    axis
                } else {
                    math::normalize(axis)
                },
                limits,
            });
        }
        let roots: Vec<usize> = (0..links.len())
            .filter(|&l| !joints.iter().any(|j| j.child == l))
            .collect();
        let [root] = roots[..] else {
            return Err(format!("expected one root link, found {}", roots.len()));
        };
        for (l, link) in links.iter().enumerate() {
            if joints.iter().filter(|j| j.child == l).count() > 1 {
                return Err(format!("link {} has two parent joints", link.name));
            }
        }
        let urdf = Self {
            links,
            joints,
            root,
        };
        if urdf.depth_first().len() != urdf.links.len() {
            return Err("the joints do not connect every link to the root".into());
        }
        Ok(urdf)
    }

    /// Joint whose child is `link`.
    pub fn parent_joint(&self, link: usize) -> Option<&Joint> {
        self.joints.iter().find(|j| j.child == link)
    }

    /// Links in depth-first order from the root.
    pub fn depth_first(&self) -> Vec<usize> {
        let mut order = Vec::new();
        let mut stack = vec![self.root];
        while let Some(l) = stack.pop() {
            if order.contains(&l) {
                break;
            }
            order.push(l);
            for j in self.joints.iter().rev().filter(|j| j.parent == l) {
                stack.push(j.child);
            }
        }
        order
    }

    /// Joints that move (not fixed), in URDF order: the articulation's qpos layout.
    pub fn active_joints(&self) -> Vec<usize> {
        (0..self.joints.len())
            .filter(|&j| self.joints[j].kind != JointKind::Fixed)
            .collect()
    }

    /// Link frames relative to the root for joint positions `q` (one per active joint).
    pub fn link_poses(&self, q: &[f64]) -> Vec<Pose> {
        let active = self.active_joints();
        let mut poses = vec![Pose::translation([0.0; 3]); self.links.len()];
        for l in self.depth_first() {
            let Some(j) = self.joints.iter().position(|j| j.child == l) else {
                continue;
            };
            let joint = &self.joints[j];
            let value = active
                .iter()
                .position(|&a| a == j)
                .and_then(|k| q.get(k))
                .copied()
                .unwrap_or(0.0);
            let motion = match joint.kind {
                JointKind::Fixed => Pose::translation([0.0; 3]),
                JointKind::Revolute | JointKind::Continuous => {
                    Pose::new([0.0; 3], math::axis_angle(math::scale(joint.axis, value)))
                }
                JointKind::Prismatic => Pose::translation(math::scale(joint.axis, value)),
            };
            poses[l] = poses[joint.parent]
                .compose(&joint.origin.pose())
                .compose(&motion);
        }
        poses
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_LINKS: &str = r#"<robot name="t">
      <link name="base"><collision><geometry><box size="0.2 0.2 0.2"/></geometry></collision></link>
      <link name="lid"><visual name="handle-1"><origin xyz="0 0 0.1"/><geometry><mesh filename="m/a.obj" scale="2 2 2"/></geometry></visual></link>
      <joint name="j" type="prismatic"><parent link="base"/><child link="lid"/>
        <origin xyz="0 0 0.5" rpy="0 0 1.5707963267948966"/><axis xyz="2 0 0"/><limit lower="0" upper="0.3"/></joint>
    </robot>"#;

    #[test]
    fn parses_links_joints_and_mesh_paths() {
        let u = Urdf::parse(TWO_LINKS, Path::new("/models/7")).unwrap();
        assert_eq!(u.root, 0);
        assert_eq!(u.joints[0].kind, JointKind::Prismatic);
        assert_eq!(u.joints[0].axis, [1.0, 0.0, 0.0]);
        assert_eq!(u.joints[0].limits, (0.0, 0.3));
        assert_eq!(u.links[1].visuals[0].name, "handle-1");
        match &u.links[1].visuals[0].shape {
            GeometryShape::Mesh { file, scale } => {
                assert_eq!(file, Path::new("/models/7/m/a.obj"));
                assert_eq!(*scale, [2.0; 3]);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn forward_kinematics_applies_origin_then_motion() {
        let u = Urdf::parse(TWO_LINKS, Path::new("/")).unwrap();
        let poses = u.link_poses(&[0.2]);
        // The joint frame is yawed 90°: sliding 0.2 along its x moves the lid along world y.
        let p = poses[1].p;
        assert!((p[0]).abs() < 1e-12 && (p[1] - 0.2).abs() < 1e-12 && (p[2] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn rejects_broken_trees() {
        let two_roots = r#"<robot name="t"><link name="a"/><link name="b"/></robot>"#;
        assert!(Urdf::parse(two_roots, Path::new("/"))
            .unwrap_err()
            .contains("one root"));
        let no_limit = r#"<robot name="t"><link name="a"/><link name="b"/>
          <joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint></robot>"#;
        assert!(Urdf::parse(no_limit, Path::new("/"))
            .unwrap_err()
            .contains("needs <limit>"));
        assert!(Urdf::parse("<robot", Path::new("/")).is_err());
    }
}
