//! The image replay's spare frames (room for the first frame of each episode) are sized from
//! the episode length in *agent* steps, which the action-repeat wrapper's spec already gives.

use s2v_learn::config::PixelEnvConfig;
use s2v_learn::data::image_replay::ImageReplayConfig;
use s2v_learn::data::off_policy::open_image_replay;

/// Spare frames of a config, from its public byte count: `required_bytes` is
/// `frames * frame_bytes + capacity * per_transition`, and a hint of `usize::MAX` leaves
/// exactly one spare frame, so the difference counts the others.
fn spare_frames(cfg: &ImageReplayConfig) -> u64 {
    let one_spare = ImageReplayConfig {
        episode_len_hint: usize::MAX,
        ..cfg.clone()
    };
    let extra = cfg.required_bytes() - one_spare.required_bytes();
    assert_eq!(extra % cfg.frame.bytes(), 0);
    extra / cfg.frame.bytes() + 1
}

#[test]
fn cartpole_with_action_repeat_8_reserves_one_spare_frame_per_125_step_episode() {
    let task = "dmc/cartpole-swingup";
    let raw = s2v_envs::make(task).unwrap().spec().clone();
    let mut pix = PixelEnvConfig::for_task(&raw);
    assert_eq!(pix.action_repeat, 8, "the paper's cartpole setting");
    // Tiny frames: the count, not the image size, is under test.
    (pix.width, pix.height) = (8, 8);
    // The spec the trainers pass: the wrapped env's (1000 physics-control steps / 8).
    let spec = pix.factory(task)(0).unwrap().spec().clone();
    assert_eq!(spec.episode_len, 125);

    let capacity = 100_000;
    let replay = open_image_replay(&pix, &spec, capacity, 1).unwrap();
    let cfg = replay.config();
    assert_eq!(cfg.episode_len_hint, 125);
    // 100k transitions / 125-step episodes = 800 first frames (not 100k / 16 = 6,250).
    assert_eq!(spare_frames(cfg), 800);
    assert_eq!(replay.allocated_bytes(), cfg.required_bytes());
}
