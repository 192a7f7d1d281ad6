//! The little rigid-body algebra the ports need: 3-vectors, row-major 3x3 rotations and
//! SAPIEN-ordered (w, x, y, z) quaternions.

pub type V3 = [f64; 3];
/// Row-major rotation matrix, as MuJoCo stores `xmat`.
pub type M3 = [f64; 9];
/// Quaternion `[w, x, y, z]`.
pub type Q = [f64; 4];

pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
pub fn normalize(a: V3) -> V3 {
    scale(a, 1.0 / norm(a))
}

/// `R a`.
pub fn mat_vec(r: &M3, a: V3) -> V3 {
    [
        r[0] * a[0] + r[1] * a[1] + r[2] * a[2],
        r[3] * a[0] + r[4] * a[1] + r[5] * a[2],
        r[6] * a[0] + r[7] * a[1] + r[8] * a[2],
    ]
}
/// `Rᵀ a`.
pub fn mat_t_vec(r: &M3, a: V3) -> V3 {
    [
        r[0] * a[0] + r[3] * a[1] + r[6] * a[2],
        r[1] * a[0] + r[4] * a[1] + r[7] * a[2],
        r[2] * a[0] + r[5] * a[1] + r[8] * a[2],
    ]
}
pub fn mat_mul(a: &M3, b: &M3) -> M3 {
    let mut out = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = (0..3).map(|k| a[3 * i + k] * b[3 * k + j]).sum();
        }
    }
    out
}
pub fn transpose(a: &M3) -> M3 {
    [a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8]]
}
/// Column `j` of `R` (the body's j-th axis in world coordinates).
pub fn column(r: &M3, j: usize) -> V3 {
    [r[j], r[3 + j], r[6 + j]]
}

/// Rotation of `angle` about unit `axis` (Rodrigues).
pub fn axis_angle(rotvec: V3) -> M3 {
    let theta = norm(rotvec);
    if theta < 1e-12 {
        return [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    }
    let [x, y, z] = scale(rotvec, 1.0 / theta);
    let (s, c) = theta.sin_cos();
    let t = 1.0 - c;
    [
        c + x * x * t,
        x * y * t - z * s,
        x * z * t + y * s,
        y * x * t + z * s,
        c + y * y * t,
        y * z * t - x * s,
        z * x * t - y * s,
        z * y * t + x * s,
        c + z * z * t,
    ]
}

/// Rotation vector of `R` (inverse of [`axis_angle`]), robust near 0 and π.
pub fn rotvec(r: &M3) -> V3 {
    let q = mat_to_quat(r);
    let (w, v) = (q[0], [q[1], q[2], q[3]]);
    let (w, v) = if w < 0.0 {
        (-w, scale(v, -1.0))
    } else {
        (w, v)
    };
    let s = norm(v);
    if s < 1e-12 {
        return scale(v, 2.0);
    }
    let angle = 2.0 * s.atan2(w);
    scale(v, angle / s)
}

/// Rotation angle of `R` in [0, π].
pub fn rotation_angle(r: &M3) -> f64 {
    norm(rotvec(r))
}

pub fn mat_to_quat(r: &M3) -> Q {
    let trace = r[0] + r[4] + r[8];
    let q = if trace > 0.0 {
        let s = (trace + 1.0).sqrt() * 2.0;
        [
            0.25 * s,
            (r[7] - r[5]) / s,
            (r[2] - r[6]) / s,
            (r[3] - r[1]) / s,
        ]
    } else if r[0] > r[4] && r[0] > r[8] {
        let s = (1.0 + r[0] - r[4] - r[8]).sqrt() * 2.0;
        [
            (r[7] - r[5]) / s,
            0.25 * s,
            (r[1] + r[3]) / s,
            (r[2] + r[6]) / s,
        ]
    } else if r[4] > r[8] {
        let s = (1.0 + r[4] - r[0] - r[8]).sqrt() * 2.0;
        [
            (r[2] - r[6]) / s,
            (r[1] + r[3]) / s,
            0.25 * s,
            (r[5] + r[7]) / s,
        ]
    } else {
        let s = (1.0 + r[8] - r[0] - r[4]).sqrt() * 2.0;
        [
            (r[3] - r[1]) / s,
            (r[2] + r[6]) / s,
            (r[5] + r[7]) / s,
            0.25 * s,
        ]
    };
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
}

pub fn quat_to_mat(q: Q) -> M3 {
    let [w, x, y, z] = q;
    [
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - z * w),
        2.0 * (x * z + y * w),
        2.0 * (x * y + z * w),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - x * w),
        2.0 * (x * z - y * w),
        2.0 * (y * z + x * w),
        1.0 - 2.0 * (x * x + y * y),
    ]
}

pub fn quat_mul(a: Q, b: Q) -> Q {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// URDF `rpy` (fixed axes: roll about x, then pitch about y, then yaw about z).
pub fn rpy_to_quat(rpy: V3) -> Q {
    let half = |a: f64| ((a / 2.0).cos(), (a / 2.0).sin());
    let (cr, sr) = half(rpy[0]);
    let (cp, sp) = half(rpy[1]);
    let (cy, sy) = half(rpy[2]);
    let qx = [cr, sr, 0.0, 0.0];
    let qy = [cp, 0.0, sp, 0.0];
    let qz = [cy, 0.0, 0.0, sy];
    quat_mul(qz, quat_mul(qy, qx))
}

/// Rotation about world z.
pub fn yaw_quat(yaw: f64) -> Q {
    [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()]
}

/// A rigid transform: position and rotation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub p: V3,
    pub r: M3,
}

impl Pose {
    pub fn new(p: V3, r: M3) -> Self {
        Self { p, r }
    }
    pub fn from_quat(p: V3, q: Q) -> Self {
        Self::new(p, quat_to_mat(q))
    }
    pub fn translation(p: V3) -> Self {
        Self::new(p, quat_to_mat([1.0, 0.0, 0.0, 0.0]))
    }
    /// `self * other`.
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose::new(
            add(self.p, mat_vec(&self.r, other.p)),
            mat_mul(&self.r, &other.r),
        )
    }
    pub fn inverse(&self) -> Pose {
        let rt = transpose(&self.r);
        Pose::new(scale(mat_vec(&rt, self.p), -1.0), rt)
    }
    /// A world point expressed in this frame.
    pub fn to_local(&self, world: V3) -> V3 {
        mat_t_vec(&self.r, sub(world, self.p))
    }
    /// A local point in world coordinates.
    pub fn to_world(&self, local: V3) -> V3 {
        add(self.p, mat_vec(&self.r, local))
    }
    /// SAPIEN's 7-vector `[x, y, z, qw, qx, qy, qz]`.
    pub fn to_vec7(&self) -> [f64; 7] {
        let q = mat_to_quat(&self.r);
        [self.p[0], self.p[1], self.p[2], q[0], q[1], q[2], q[3]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotvec_inverts_axis_angle() {
        for v in [[0.1, -0.2, 0.3], [0.0, 0.0, 3.0], [1e-9, 0.0, 0.0]] {
            let back = rotvec(&axis_angle(v));
            for k in 0..3 {
                assert!((back[k] - v[k]).abs() < 1e-9, "{v:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn quaternion_round_trip_and_rpy() {
        let q = rpy_to_quat([0.3, -0.4, 1.2]);
        let back = mat_to_quat(&quat_to_mat(q));
        let sign = if back[0] * q[0] < 0.0 { -1.0 } else { 1.0 };
        for k in 0..4 {
            assert!((back[k] * sign - q[k]).abs() < 1e-12);
        }
        // Pure yaw of π/2 maps x to y.
        let r = quat_to_mat(rpy_to_quat([0.0, 0.0, std::f64::consts::FRAC_PI_2]));
        let x = mat_vec(&r, [1.0, 0.0, 0.0]);
        assert!((x[1] - 1.0).abs() < 1e-12);
    }
}
