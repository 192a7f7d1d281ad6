//! Helpers the real-asset tests share.

use s2v_envs::maniskill::mesh_file::Part;

/// An OBJ file holding one box object per `(name, centre, half extents)`, as PartNet and YCB
/// store convex decompositions.
pub fn boxes_obj(boxes: &[(&str, [f64; 3], [f64; 3])]) -> String {
    let mut out = String::new();
    let mut first = 1;
    for (name, c, h) in boxes {
        let part = Part::cuboid(*h);
        out.push_str(&format!("o {name}\n"));
        for v in &part.vertices {
            out.push_str(&format!(
                "v {} {} {}\n",
                v[0] + c[0],
                v[1] + c[1],
                v[2] + c[2]
            ));
        }
        for t in &part.triangles {
            out.push_str(&format!(
                "f {} {} {}\n",
                first + t[0],
                first + t[1],
                first + t[2]
            ));
        }
        first += part.vertices.len();
    }
    out
}
