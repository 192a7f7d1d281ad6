//! DrQ's random-shift augmentation of replayed frames (Kostrikov et al. 2020; DrQ-v2's
//! `RandomShiftsAug`): pad each image by `pad` pixels, replicating its border, then crop back
//! to its size at a random integer offset in `[0, 2·pad]` on each axis. DrQ-v2 does the crop
//! with a bilinear `grid_sample` at the shifted pixel centres, which at integer offsets is an
//! exact crop up to its float rounding; here it is one `gather` of the clamped indices, the
//! same pixels at a fraction of the cost (a test holds it to the `grid_sample` version).
//!
//! The offsets are drawn from the caller's seeded RNG, not libtorch's global one, so that a
//! run's augmentation depends only on its seed. All channels of a sample — every frame of
//! a stack, every camera — share one offset.

use rand::Rng;
use tch::Tensor;

/// Randomly shifted copies of `x` (`[B, C, H, W]` floats), one offset per sample.
pub fn random_shift<R: Rng>(x: &Tensor, pad: usize, rng: &mut R) -> Tensor {
    let (b, h, w) = match x.size()[..] {
        [b, _, h, w] => (b, h, w),
        ref s => panic!("random_shift expects [B, C, H, W], got {s:?}"),
    };
    if pad == 0 {
        return x.shallow_clone();
    }
    let shifts: Vec<(i64, i64)> = (0..b)
        .map(|_| {
            (
                rng.gen_range(0..=2 * pad as i64),
                rng.gen_range(0..=2 * pad as i64),
            )
        })
        .collect();
    shift_by(x, pad, &shifts, h, w)
}

/// `x` padded by `pad` (replicating the border) and cropped at offsets `(dx, dy)` per
/// sample, as one `gather`: output pixel `(i, j)` of sample `b` is input pixel
/// `(clamp(i + dy − pad), clamp(j + dx − pad))`, the clamp being the replication. This is what
/// DrQ-v2's bilinear `grid_sample` at integer shifts computes (tested against it below), at a
/// fraction of its cost: the interpolation was a fifth of a CPU DrQ-v2 run's time.
fn shift_by(x: &Tensor, pad: usize, shifts: &[(i64, i64)], h: i64, w: i64) -> Tensor {
    let (b, c) = (x.size()[0], x.size()[1]);
    let p = pad as i64;
    let mut index = Vec::with_capacity(shifts.len() * (h * w) as usize);
    for &(dx, dy) in shifts {
        for i in 0..h {
            let row = (i + dy - p).clamp(0, h - 1);
            index.extend((0..w).map(|j| row * w + (j + dx - p).clamp(0, w - 1)));
        }
    }
    let index = Tensor::from_slice(&index)
        .to_device(x.device())
        .view([b, 1, h * w])
        .expand([b, c, h * w], false);
    x.contiguous()
        .view([b, c, h * w])
        .gather(2, &index, false)
        .view([b, c, h, w])
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use tch::{Device, Kind};

    /// An image whose every value encodes (sample, channel, row, column).
    fn coded(b: i64, c: i64, h: i64, w: i64) -> Tensor {
        Tensor::arange(b * c * h * w, (Kind::Float, Device::Cpu)).view([b, c, h, w])
    }

    fn close(a: &Tensor, b: &Tensor) -> bool {
        (a - b).abs().max().double_value(&[]) < 1e-3
    }

    /// DrQ-v2's own `RandomShiftsAug` (replication pad, then bilinear `grid_sample` at the
    /// shifted pixel centres, align_corners = false): the reference `shift_by` must equal.
    fn shift_by_grid_sample(x: &Tensor, pad: usize, shifts: &[(i64, i64)]) -> Tensor {
        let (h, w) = (x.size()[2], x.size()[3]);
        let p = pad as i64;
        let padded = x.replication_pad2d([p, p, p, p]);
        let axis = |n: i64| {
            let eps = 1.0 / (n + 2 * p) as f64;
            Tensor::linspace(-1.0 + eps, 1.0 - eps, n + 2 * p, (Kind::Float, Device::Cpu))
                .narrow(0, 0, n)
        };
        let xs = axis(w).view([1, 1, w, 1]).expand([1, h, w, 1], false);
        let ys = axis(h).view([1, h, 1, 1]).expand([1, h, w, 1], false);
        let base = Tensor::cat(&[xs, ys], 3);
        let offsets: Vec<f32> = shifts
            .iter()
            .flat_map(|&(dx, dy)| {
                [
                    dx as f32 * 2.0 / (w + 2 * p) as f32,
                    dy as f32 * 2.0 / (h + 2 * p) as f32,
                ]
            })
            .collect();
        let offsets = Tensor::from_slice(&offsets).view([shifts.len() as i64, 1, 1, 2]);
        padded.grid_sampler_2d(&(base + offsets), 0, 0, false)
    }

    #[test]
    fn the_crop_is_drqv2s_grid_sample_at_every_offset() {
        // Frames as s2v replays them (values 0-255, stacks of 3 RGB frames), at the CPU
        // presets' and the paper's sizes, every offset in range.
        for (h, pad) in [(48i64, 2usize), (64, 4), (84, 4)] {
            let n = 2 * pad as i64 + 1;
            let shifts: Vec<(i64, i64)> = (0..n * n).map(|k| (k % n, k / n)).collect();
            let b = shifts.len() as i64;
            let x = (Tensor::rand([b, 9, h, h], (Kind::Float, Device::Cpu)) * 255.0).round();
            let ours = shift_by(&x, pad, &shifts, h, h);
            let reference = shift_by_grid_sample(&x, pad, &shifts);
            // grid_sample's own float rounding (its interpolation weights are 1 and 0 only up
            // to about 1e-5) is the whole difference.
            let diff = (&ours - &reference).abs().max().double_value(&[]);
            assert!(diff < 0.01, "{h}x{h}, pad {pad}: max abs difference {diff}");
        }
    }

    #[test]
    fn the_shape_is_kept_and_each_sample_is_an_exact_crop_within_the_range() {
        let (b, c, h, w, pad) = (16, 9, 12, 10, 4usize);
        let x = coded(b, c, h, w);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let y = random_shift(&x, pad, &mut rng);
        assert_eq!(y.size(), vec![b, c, h, w]);
        let p = pad as i64;
        let padded = x.replication_pad2d([p, p, p, p]);
        let mut offsets = std::collections::BTreeSet::new();
        for i in 0..b {
            // Exactly one offset in [0, 2·pad]² reproduces the sample, for all its channels.
            let found: Vec<(i64, i64)> = (0..=2 * p)
                .flat_map(|dy| (0..=2 * p).map(move |dx| (dx, dy)))
                .filter(|&(dx, dy)| {
                    let crop = padded.get(i).narrow(1, dy, h).narrow(2, dx, w);
                    close(&crop, &y.get(i))
                })
                .collect();
            assert_eq!(found.len(), 1, "sample {i}: {found:?}");
            offsets.insert(found[0]);
        }
        assert!(
            offsets.len() > 4,
            "offsets vary across samples: {offsets:?}"
        );
    }

    #[test]
    fn the_frames_of_a_stack_share_one_shift() {
        // Three identical frames stacked as channels: they stay identical after the shift.
        let frame = coded(8, 3, 9, 9);
        let stack = Tensor::cat(&[&frame, &frame, &frame], 1);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let y = random_shift(&stack, 2, &mut rng);
        for k in 1..3 {
            assert!(
                close(&y.narrow(1, 0, 3), &y.narrow(1, 3 * k, 3)),
                "frame {k}"
            );
        }
    }

    #[test]
    fn known_offsets_move_the_image_and_replicate_its_border() {
        let x = coded(1, 1, 4, 4);
        // (dx, dy) = (pad, pad) is the identity; (0, 0) moves the image right and down by pad.
        let same = shift_by(&x, 2, &[(2, 2)], 4, 4);
        assert!(close(&same, &x));
        let moved = shift_by(&x, 1, &[(0, 0)], 4, 4);
        let expect = Tensor::from_slice(&[
            0f32, 0., 1., 2., 0., 0., 1., 2., 4., 4., 5., 6., 8., 8., 9., 10.,
        ])
        .view([1, 1, 4, 4]);
        assert!(close(&moved, &expect), "{moved}");
        assert!(random_shift(&x, 0, &mut rand_chacha::ChaCha8Rng::seed_from_u64(1)) == x);
    }

    #[test]
    fn the_same_seed_gives_the_same_shifts() {
        let x = coded(6, 3, 8, 8);
        let a = random_shift(&x, 2, &mut rand_chacha::ChaCha8Rng::seed_from_u64(9));
        let b = random_shift(&x, 2, &mut rand_chacha::ChaCha8Rng::seed_from_u64(9));
        assert!(a == b);
    }
}
