//! Image encoders: the paper's four (plus the AAC ManiSkill variant) and a tiny one for tests
//! and CPU demos. Every encoder maps `[B, C, H, W]` floats to `[B, 256]` features (the tiny one
//! to `[B, 64]`).
//!
//! **Input scaling** (done by [`pixels_to_input`]): RGB bytes / 255 → [0, 1]; depth in metres
//! is clipped to [0, `DEPTH_CLIP_M`] and divided by it, so RGBD inputs share the [0, 1] range.
//! Channels are ordered as the replay stores them: all RGB channels (frames oldest first,
//! cameras in order), then all depth channels.
//!
//! **Architectures** (the paper's appendix; conv 3x3 with ReLU after each unless noted):
//! * `maniskill_rgbd64`: conv16 pad1 → pool2, then conv16/32/64/128 pad1 each → pool2 (five
//!   pools, 64 → 2), conv1x1 128, flatten 128·2·2, linear 256, ReLU;
//! * `maniskill_panoramic`: as above with four pools (50x125 → 3x7), flatten 128·3·7;
//! * `dmc84`: conv32 stride 2, three conv32 stride 1 (84 → 35), flatten 32·35·35, linear 256,
//!   LayerNorm (DrQ's trunk without its tanh);
//! * `adroit128`: conv16/16/32/64/128 pad1 each → pool2 (128 → 4), conv1x1 128, flatten
//!   128·4·4, linear 256, ReLU;
//! * `aac_maniskill`: five stride-2 pad-1 convs 16-16-32-64-128, adaptive max-pool to 1x1,
//!   linear 256, ReLU;
//! * `tiny`: conv16 and conv32, stride 2 pad 1, flatten, linear 64, ReLU — for tests and the
//!   CPU demo (32x32 inputs: 132k parameters, most in the linear layer);
//! * `drqv2`: DrQ-v2's encoder (facebookresearch/drqv2 `Encoder`): the input shifted to
//!   [-0.5, 0.5], conv32 stride 2, three conv32 stride 1, no padding, flattened — **no linear
//!   layer**: its output (32·35·35 at 84x84, 32·17·17 at 48x48) feeds the actor's and the
//!   critics' own trunks ([`crate::nets::visual::VisualPolicyConfig::trunk`]). Any size ≥ 15x15.
//!
//! Parameters are initialised like the MLPs in [`crate::nets`]: U(±1/√fan_in), PyTorch's
//! `nn.Conv2d`/`nn.Linear` default.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use crate::nets::{Linear, Params};

/// Depth beyond this is clipped before scaling to [0, 1].
pub const DEPTH_CLIP_M: f32 = 4.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EncoderKind {
    ManiskillRgbd64,
    ManiskillPanoramic,
    Dmc84,
    Adroit128,
    AacManiskill,
    Tiny,
    Drqv2,
}

impl EncoderKind {
    /// Width of the linear projection, or `None` for an encoder without one (`drqv2`, whose
    /// width follows the input size: [`Encoder::out_dim`]).
    pub fn projection_dim(self) -> Option<usize> {
        match self {
            EncoderKind::Tiny => Some(64),
            EncoderKind::Drqv2 => None,
            _ => Some(256),
        }
    }
}

struct Conv {
    weight: Tensor,
    bias: Tensor,
    stride: i64,
    padding: i64,
}

impl Conv {
    #[allow(clippy::too_many_arguments)]
    fn new(
        params: &mut Params,
        name: &str,
        c_in: i64,
        c_out: i64,
        k: i64,
        stride: i64,
        padding: i64,
        rng: &mut ChaCha8Rng,
        device: Device,
    ) -> Self {
        let fan_in = (c_in * k * k) as f32;
        let bound = 1.0 / fan_in.sqrt();
        let mut draw =
            |n: i64| -> Vec<f32> { (0..n).map(|_| rng.gen_range(-bound..bound)).collect() };
        let w = channels_last(
            &Tensor::from_slice(&draw(c_out * c_in * k * k))
                .reshape([c_out, c_in, k, k])
                .to_device(device),
        )
        .set_requires_grad(true);
        let b = Tensor::from_slice(&draw(c_out))
            .to_device(device)
            .set_requires_grad(true);
        Self {
            weight: params.push(format!("{name}.weight"), w),
            bias: params.push(format!("{name}.bias"), b),
            stride,
            padding,
        }
    }
    fn forward(&self, x: &Tensor) -> Tensor {
        x.conv2d(
            &self.weight,
            Some(&self.bias),
            [self.stride],
            [self.padding],
            [1],
            1,
        )
        .relu()
    }
}

/// On the CPU, the same `[B, C, H, W]` values stored channels-last (NHWC strides); elsewhere
/// `x` unchanged. libtorch's CPU convolutions pick their NHWC kernels from the strides, and
/// with few channels on small frames those are faster (issue 33; `docs/benchmarks.md`).
/// Values, shapes and indexing are unchanged; only the memory order is. CUDA keeps the default
/// layout: cuDNN's fp32 NHWC kernels are not measured here. The Python loader (`policy.py`)
/// uses the same layout, so both run the same kernels.
pub fn channels_last(x: &Tensor) -> Tensor {
    if x.device() != Device::Cpu {
        return x.shallow_clone();
    }
    x.permute([0, 2, 3, 1]).contiguous().permute([0, 3, 1, 2])
}

enum Stage {
    Conv(Conv),
    MaxPool2,
    AdaptiveMax1,
}

/// A CNN trunk + linear projection (none for `drqv2`).
pub struct Encoder {
    pub kind: EncoderKind,
    stages: Vec<Stage>,
    head: Option<Linear>,
    norm: Option<(Tensor, Tensor)>,
    out_dim: usize,
    pub in_channels: usize,
    pub height: usize,
    pub width: usize,
}

#[derive(Debug, thiserror::Error)]
#[error("encoder {kind:?} expects {expected}, got {got}")]
pub struct EncoderShapeError {
    pub kind: EncoderKind,
    pub expected: String,
    pub got: String,
}

impl Encoder {
    /// Builds an encoder for `[C, H, W]` inputs; the paper's encoders check their input size.
    pub fn new(
        params: &mut Params,
        kind: EncoderKind,
        (c, h, w): (usize, usize, usize),
        rng: &mut ChaCha8Rng,
        device: Device,
    ) -> Result<Self, EncoderShapeError> {
        let expect = |eh: usize, ew: usize| {
            if (h, w) == (eh, ew) {
                Ok(())
            } else {
                Err(EncoderShapeError {
                    kind,
                    expected: format!("{eh}x{ew} (HxW) images"),
                    got: format!("{h}x{w}"),
                })
            }
        };
        let ci = c as i64;
        let mut stages = Vec::new();
        let conv = |params: &mut Params,
                    i: usize,
                    a: i64,
                    b: i64,
                    k: i64,
                    s: i64,
                    p: i64,
                    rng: &mut ChaCha8Rng| {
            Stage::Conv(Conv::new(
                params,
                &format!("encoder.conv{i}"),
                a,
                b,
                k,
                s,
                p,
                rng,
                device,
            ))
        };
        let flat = match kind {
            EncoderKind::ManiskillRgbd64
            | EncoderKind::Adroit128
            | EncoderKind::ManiskillPanoramic => {
                let pools = match kind {
                    EncoderKind::ManiskillRgbd64 => {
                        expect(64, 64)?;
                        5
                    }
                    EncoderKind::Adroit128 => {
                        expect(128, 128)?;
                        5
                    }
                    _ => {
                        expect(50, 125)?;
                        4
                    }
                };
                let widths = [16, 16, 32, 64, 128];
                let mut prev = ci;
                for (i, &wd) in widths.iter().enumerate() {
                    stages.push(conv(params, i, prev, wd, 3, 1, 1, rng));
                    if i < pools {
                        stages.push(Stage::MaxPool2);
                    }
                    prev = wd;
                }
                stages.push(conv(params, 5, 128, 128, 1, 1, 0, rng));
                let (mut fh, mut fw) = (h, w);
                for _ in 0..pools {
                    fh /= 2;
                    fw /= 2;
                }
                128 * fh * fw
            }
            EncoderKind::Dmc84 => {
                expect(84, 84)?;
                stages.push(conv(params, 0, ci, 32, 3, 2, 0, rng));
                for i in 1..4 {
                    stages.push(conv(params, i, 32, 32, 3, 1, 0, rng));
                }
                32 * 35 * 35
            }
            EncoderKind::AacManiskill => {
                let mut prev = ci;
                for (i, &wd) in [16, 16, 32, 64, 128].iter().enumerate() {
                    stages.push(conv(params, i, prev, wd, 3, 2, 1, rng));
                    prev = wd;
                }
                stages.push(Stage::AdaptiveMax1);
                128
            }
            EncoderKind::Drqv2 => {
                if h < 15 || w < 15 {
                    return Err(EncoderShapeError {
                        kind,
                        expected: "images of at least 15x15 (HxW)".into(),
                        got: format!("{h}x{w}"),
                    });
                }
                stages.push(conv(params, 0, ci, 32, 3, 2, 0, rng));
                for i in 1..4 {
                    stages.push(conv(params, i, 32, 32, 3, 1, 0, rng));
                }
                let side = |n: usize| (n - 3) / 2 + 1 - 6;
                32 * side(h) * side(w)
            }
            EncoderKind::Tiny => {
                stages.push(conv(params, 0, ci, 16, 3, 2, 1, rng));
                stages.push(conv(params, 1, 16, 32, 3, 2, 1, rng));
                // Flattened at full resolution: small pole or cart displacements matter.
                32 * h.div_ceil(2).div_ceil(2) * w.div_ceil(2).div_ceil(2)
            }
        };
        let head = kind
            .projection_dim()
            .map(|d| Linear::new(params, "encoder.linear", flat, d, rng, device));
        let norm = (kind == EncoderKind::Dmc84).then(|| {
            let g = Tensor::ones([256], (Kind::Float, device)).set_requires_grad(true);
            let b = Tensor::zeros([256], (Kind::Float, device)).set_requires_grad(true);
            (
                params.push("encoder.norm.weight".into(), g),
                params.push("encoder.norm.bias".into(), b),
            )
        });
        Ok(Self {
            kind,
            stages,
            head,
            norm,
            out_dim: kind.projection_dim().unwrap_or(flat),
            in_channels: c,
            height: h,
            width: w,
        })
    }

    pub fn out_dim(&self) -> usize {
        self.out_dim
    }

    /// `[B, C, H, W]` scaled floats → `[B, out_dim]`.
    pub fn forward(&self, x: &Tensor) -> Tensor {
        let mut h = channels_last(&if self.kind == EncoderKind::Drqv2 {
            x - 0.5
        } else {
            x.shallow_clone()
        });
        for s in &self.stages {
            h = match s {
                Stage::Conv(c) => c.forward(&h),
                Stage::MaxPool2 => h.max_pool2d([2, 2], [2, 2], [0, 0], [1, 1], false),
                Stage::AdaptiveMax1 => h.adaptive_max_pool2d([1, 1]).0,
            };
        }
        let Some(head) = &self.head else {
            return h.flatten(1, -1);
        };
        let h = head.forward(&h.flatten(1, -1));
        match &self.norm {
            Some((g, b)) => h.layer_norm([256], Some(g), Some(b), 1e-5, false),
            None => h.relu(),
        }
    }
}

/// Builds the network input `[B, C_rgb + C_depth, H, W]` from replay or env bytes.
pub fn pixels_to_input(
    rgb: &[u8],
    depth_m: &[f32],
    batch: usize,
    height: usize,
    width: usize,
    device: Device,
) -> Tensor {
    let plane = (height * width) as i64;
    let b = batch as i64;
    let rgb_c = rgb.len() as i64 / (b * plane).max(1);
    let x = Tensor::from_slice(rgb)
        .to_device(device)
        .to_kind(Kind::Float)
        .reshape([b, rgb_c, height as i64, width as i64])
        / 255.0;
    if depth_m.is_empty() {
        return x;
    }
    let depth_c = depth_m.len() as i64 / (b * plane).max(1);
    let d = Tensor::from_slice(depth_m)
        .to_device(device)
        .reshape([b, depth_c, height as i64, width as i64])
        .clamp(0.0, DEPTH_CLIP_M as f64)
        / DEPTH_CLIP_M as f64;
    Tensor::cat(&[x, d], 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::init_rng;

    fn out_shape(kind: EncoderKind, c: usize, h: usize, w: usize) -> Vec<i64> {
        let mut params = Params::default();
        let enc = Encoder::new(
            &mut params,
            kind,
            (c, h, w),
            &mut init_rng(0, "enc"),
            Device::Cpu,
        )
        .unwrap();
        let x = Tensor::rand(
            [2, c as i64, h as i64, w as i64],
            (Kind::Float, Device::Cpu),
        );
        enc.forward(&x).size()
    }

    #[test]
    fn every_encoder_gives_its_feature_width_on_its_input_size() {
        assert_eq!(
            out_shape(EncoderKind::ManiskillRgbd64, 8, 64, 64),
            vec![2, 256]
        );
        assert_eq!(
            out_shape(EncoderKind::ManiskillPanoramic, 12, 50, 125),
            vec![2, 256]
        );
        assert_eq!(out_shape(EncoderKind::Dmc84, 9, 84, 84), vec![2, 256]);
        assert_eq!(out_shape(EncoderKind::Adroit128, 3, 128, 128), vec![2, 256]);
        assert_eq!(
            out_shape(EncoderKind::AacManiskill, 8, 64, 64),
            vec![2, 256]
        );
        assert_eq!(out_shape(EncoderKind::Tiny, 9, 32, 32), vec![2, 64]);
        assert_eq!(out_shape(EncoderKind::Tiny, 3, 20, 28), vec![2, 64]);
        // DrQ-v2: 84 → 41 → 35 (three unpadded 3x3 convs), 48 → 23 → 17.
        assert_eq!(
            out_shape(EncoderKind::Drqv2, 9, 84, 84),
            vec![2, 32 * 35 * 35]
        );
        assert_eq!(
            out_shape(EncoderKind::Drqv2, 3, 48, 48),
            vec![2, 32 * 17 * 17]
        );
    }

    #[test]
    fn channels_last_keeps_the_values_and_stores_them_nhwc() {
        let x = Tensor::rand([2, 3, 4, 5], (Kind::Float, Device::Cpu));
        let y = channels_last(&x);
        assert_eq!(y.size(), x.size());
        assert_eq!(y.stride(), vec![60, 1, 15, 3]);
        assert!(y.equal(&x));
    }

    /// Each encoder in the channels-last layout against the same weights run in libtorch's
    /// default (NCHW) layout: the layout changes only the order of float sums.
    #[test]
    fn every_encoder_computes_the_same_features_as_in_the_default_layout() {
        let cases = [
            (EncoderKind::Tiny, 9i64, 48i64, 48i64),
            (EncoderKind::Drqv2, 9, 48, 48),
            (EncoderKind::Dmc84, 9, 84, 84),
            (EncoderKind::AacManiskill, 8, 64, 64),
            (EncoderKind::ManiskillRgbd64, 8, 64, 64),
        ];
        for (kind, c, h, w) in cases {
            let mut params = Params::default();
            let enc = Encoder::new(
                &mut params,
                kind,
                (c as usize, h as usize, w as usize),
                &mut init_rng(0, "enc"),
                Device::Cpu,
            )
            .unwrap();
            let x = Tensor::rand([4, c, h, w], (Kind::Float, Device::Cpu));
            let ours = tch::no_grad(|| enc.forward(&x));
            // The same network with every 4-d tensor back in the default layout.
            let nchw: Vec<Tensor> = params
                .tensors()
                .iter()
                .map(|t| t.detach().contiguous())
                .collect();
            for (p, t) in params.tensors().iter().zip(&nchw) {
                assert!(p.equal(t));
            }
            let mut h_ = if kind == EncoderKind::Drqv2 {
                &x - 0.5
            } else {
                x.copy()
            };
            let mut convs = nchw.iter().filter(|t| t.dim() == 4);
            let mut biases = nchw.iter().filter(|t| t.dim() == 1);
            tch::no_grad(|| {
                for stage in &enc.stages {
                    h_ = match stage {
                        Stage::Conv(conv) => {
                            let (wt, b) = (convs.next().unwrap(), biases.next().unwrap());
                            assert!(wt.is_contiguous());
                            h_.conv2d(wt, Some(b), [conv.stride], [conv.padding], [1], 1)
                                .relu()
                        }
                        Stage::MaxPool2 => h_.max_pool2d([2, 2], [2, 2], [0, 0], [1, 1], false),
                        Stage::AdaptiveMax1 => h_.adaptive_max_pool2d([1, 1]).0,
                    };
                }
            });
            let mut flat = h_.flatten(1, -1);
            if let Some(head) = &enc.head {
                flat = tch::no_grad(|| head.forward(&flat));
                flat = match &enc.norm {
                    Some((g, b)) => flat.layer_norm([256], Some(g), Some(b), 1e-5, false),
                    None => flat.relu(),
                };
            }
            let diff = (&ours - &flat).abs().max().double_value(&[]);
            let scale = flat.abs().max().double_value(&[]).max(1e-3);
            assert!(
                diff <= 1e-5 * scale,
                "{kind:?}: max |NHWC - NCHW| = {diff:e} (features up to {scale})"
            );
        }
    }

    #[test]
    fn paper_encoders_refuse_other_sizes() {
        let mut params = Params::default();
        let err = Encoder::new(
            &mut params,
            EncoderKind::Dmc84,
            (9, 64, 64),
            &mut init_rng(0, "e"),
            Device::Cpu,
        )
        .err()
        .unwrap();
        assert!(err.to_string().contains("84x84"), "{err}");
    }

    #[test]
    fn input_scaling_maps_bytes_and_depth_to_unit_range() {
        let rgb = vec![0u8, 255, 51, 102];
        let depth = vec![0.0f32, 8.0, 2.0, 1.0];
        let x = pixels_to_input(&rgb, &depth, 1, 2, 2, Device::Cpu);
        assert_eq!(x.size(), vec![1, 2, 2, 2]);
        let v: Vec<f32> = Vec::try_from(x.flatten(0, -1)).unwrap();
        let expect = [0.0, 1.0, 0.2, 0.4, 0.0, 1.0, 0.5, 0.25];
        for (a, b) in v.iter().zip(expect) {
            assert!((a - b).abs() < 1e-6, "{v:?}");
        }
    }
}
