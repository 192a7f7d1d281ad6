//! Camera images of the stand-in tasks: the paper's sizes, metric depth, distinct views.

use s2v_envs::{make_with, EnvOptions, PixelConfig};
use s2v_sim::VisualPreset;

fn render(id: &str, width: usize, height: usize) -> s2v_envs::Pixels {
    let mut env = make_with(
        id,
        &EnvOptions {
            pixels: Some(PixelConfig {
                width,
                height,
                cameras: vec![],
                depth: true,
                preset: VisualPreset::Fast,
            }),
            ..Default::default()
        },
    )
    .unwrap();
    env.reset(2).unwrap().obs.pixels.expect("pixels")
}

#[test]
fn mobile_tasks_render_three_overhead_cameras() {
    for id in [
        "maniskill/open-cabinet-drawer-v0",
        "maniskill/move-bucket-v1",
    ] {
        let px = render(id, 125, 50);
        let plane = 125 * 50;
        assert_eq!(px.rgb.len(), 9 * plane, "{id}: three RGB cameras");
        assert_eq!(px.depth_m.len(), 3 * plane, "{id}: three depth planes");
        // The forward camera (1.5 m up, 45° down) sees the ground and objects 1–5 m away.
        let front = &px.depth_m[..plane];
        let near = front.iter().filter(|d| (0.8..5.0).contains(*d)).count();
        assert!(
            near > plane / 2,
            "{id}: depth in metres ({near} pixels in 0.8–5 m)"
        );
        let views: Vec<&[u8]> = (0..3)
            .map(|c| &px.rgb[3 * c * plane..3 * (c + 1) * plane])
            .collect();
        assert!(
            views[0] != views[1] && views[1] != views[2],
            "{id}: distinct views"
        );
        let lo = *views[0].iter().min().unwrap();
        let hi = *views[0].iter().max().unwrap();
        assert!(
            hi > lo + 40,
            "{id}: something besides the ground is in view"
        );
    }
}

#[test]
fn stationary_stand_in_tasks_render_base_and_hand_cameras() {
    for id in [
        "maniskill/pick-single-v0",
        "maniskill/pick-clutter-v0",
        "maniskill/turn-faucet-v0",
    ] {
        let px = render(id, 64, 64);
        let plane = 64 * 64;
        assert_eq!(px.rgb.len(), 6 * plane, "{id}");
        let hand = &px.depth_m[plane..];
        let closest = hand.iter().cloned().fold(f32::INFINITY, f32::min);
        assert!(
            (0.005..0.6).contains(&closest),
            "{id}: hand camera depth {closest} m"
        );
    }
}
