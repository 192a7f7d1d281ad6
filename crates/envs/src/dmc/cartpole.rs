//! `dm_control/suite/cartpole.py`: a cart on a rail with one hinged pole.
//!
//! Observation (5): `position` = [cart x, pole zz, pole xz] (cosine and sine of the pole angle,
//! read from the pole's rotation matrix, row-major: zz = [8], xz = [2]), then `velocity` = qvel [cart, hinge].

use rand_distr::{Distribution, StandardNormal, Uniform};
use s2v_sim::{Data, Model, ObjKind, SimError};

use super::rewards::{tol, Sigmoid, DEFAULT_VALUE_AT_MARGIN};
use super::{DmcTask, EpisodeInit, ModelSource};
use crate::TaskRng;

/// `swingup` starts hanging down; `balance` starts near upright.
pub struct Cartpole {
    swing_up: bool,
    sparse: bool,
    slider_qpos: usize,
    hinge_qpos: usize,
    pole_body: usize,
}

const CART_RANGE: (f64, f64) = (-0.25, 0.25);
const ANGLE_COSINE_RANGE: (f64, f64) = (0.995, 1.0);

impl Cartpole {
    pub fn new(swing_up: bool, sparse: bool) -> Self {
        Self {
            swing_up,
            sparse,
            slider_qpos: 0,
            hinge_qpos: 1,
            pole_body: 2,
        }
    }

    fn cart_position(&self, data: &Data) -> f64 {
        data.qpos()[self.slider_qpos]
    }

    fn pole_angle_cosine(&self, data: &Data) -> f64 {
        data.body_xmat(self.pole_body)[8]
    }
}

fn randn(rng: &mut TaskRng) -> f64 {
    StandardNormal.sample(rng)
}

impl DmcTask for Cartpole {
    fn name(&self) -> String {
        let base = if self.swing_up {
            "cartpole-swingup"
        } else {
            "cartpole-balance"
        };
        if self.sparse {
            format!("{base}_sparse")
        } else {
            base.to_string()
        }
    }
    fn model(&self) -> Result<ModelSource, SimError> {
        Ok(ModelSource::File("cartpole.xml"))
    }
    fn time_limit(&self) -> f64 {
        10.0
    }
    fn pixel_action_repeat(&self) -> usize {
        8
    }
    fn bind(&mut self, model: &Model) -> Result<(), SimError> {
        let slider = model.require_id(ObjKind::Joint, "slider")?;
        let hinge = model.require_id(ObjKind::Joint, "hinge_1")?;
        self.slider_qpos = model.jnt_qposadr()[slider] as usize;
        self.hinge_qpos = model.jnt_qposadr()[hinge] as usize;
        self.pole_body = model.require_id(ObjKind::Body, "pole_1")?;
        Ok(())
    }
    fn initialize_episode(&mut self, init: &mut EpisodeInit<'_>, rng: &mut TaskRng) {
        let data = &mut *init.data;
        let nv = data.model().nv();
        if self.swing_up {
            data.qpos_mut()[self.slider_qpos] = 0.01 * randn(rng);
            data.qpos_mut()[self.hinge_qpos] = std::f64::consts::PI + 0.01 * randn(rng);
        } else {
            data.qpos_mut()[self.slider_qpos] = Uniform::new(-0.1, 0.1).sample(rng);
            let angle = Uniform::new(-0.034, 0.034);
            for q in &mut data.qpos_mut()[1..nv] {
                *q = angle.sample(rng);
            }
        }
        for v in data.qvel_mut() {
            *v = 0.01 * randn(rng);
        }
    }
    fn observation(&self, data: &Data, out: &mut Vec<f64>) {
        let xmat = data.body_xmat(self.pole_body);
        out.extend_from_slice(&[self.cart_position(data), xmat[8], xmat[2]]);
        out.extend_from_slice(data.qvel());
    }
    fn reward(&self, data: &Data) -> f64 {
        let cos = self.pole_angle_cosine(data);
        if self.sparse {
            let cart = tol(
                self.cart_position(data),
                CART_RANGE,
                0.0,
                Sigmoid::Gaussian,
                DEFAULT_VALUE_AT_MARGIN,
            );
            let angle = tol(
                cos,
                ANGLE_COSINE_RANGE,
                0.0,
                Sigmoid::Gaussian,
                DEFAULT_VALUE_AT_MARGIN,
            );
            return cart * angle;
        }
        let upright = (cos + 1.0) / 2.0;
        let centered =
            (1.0 + tol(
                self.cart_position(data),
                (0.0, 0.0),
                2.0,
                Sigmoid::Gaussian,
                DEFAULT_VALUE_AT_MARGIN,
            )) / 2.0;
        let small_control =
            (4.0 + tol(data.ctrl()[0], (0.0, 0.0), 1.0, Sigmoid::Quadratic, 0.0)) / 5.0;
        let small_velocity = data.qvel()[1..]
            .iter()
            .map(|&w| {
                tol(
                    w,
                    (0.0, 0.0),
                    5.0,
                    Sigmoid::Gaussian,
                    DEFAULT_VALUE_AT_MARGIN,
                )
            })
            .fold(f64::INFINITY, f64::min);
        let small_velocity = (1.0 + small_velocity) / 2.0;
        upright * small_control * small_velocity * centered
    }
}
