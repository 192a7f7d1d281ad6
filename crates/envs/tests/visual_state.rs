//! `TaskSpec::visual_state_dim`: the state a visual policy may see beside its images. For the
//! stationary ManiSkill tasks it is ManiSkill's `rgbd`-mode state, which must be exactly the
//! first entries of the state vector (learners cut it from the stored state); everywhere else
//! it is 0.

use s2v_envs::{make, registry};

#[test]
fn the_visual_state_is_the_rgbd_state_and_a_prefix_of_the_state() {
    let mut with_visual_state = 0;
    for entry in registry() {
        let mut env = make(entry.id).unwrap();
        let k = env.spec().visual_state_dim;
        let rgbd = env.task_state().get("rgbd_state").cloned();
        let is_mobile = s2v_envs::maniskill::is_mobile(entry.id);
        if !entry.id.starts_with("maniskill/") || is_mobile {
            assert_eq!(k, 0, "{}: images only", entry.id);
            continue;
        }
        with_visual_state += 1;
        assert!(
            k > 0,
            "{}: a stationary ManiSkill task keeps its rgbd state",
            entry.id
        );
        assert!(
            k < env.spec().state_dim,
            "{}: the privileged extras are cut",
            entry.id
        );
        // After a reset and a few steps away from the initial pose, the rgbd state still is the
        // state's first k entries.
        let mut ts = env.reset(3).unwrap();
        let action: Vec<f64> = (0..env.spec().action_dim)
            .map(|i| if i % 2 == 0 { 0.5 } else { -0.5 })
            .collect();
        for _ in 0..5 {
            ts = env.step(&action).unwrap();
        }
        let rgbd: Vec<f64> = env.task_state()["rgbd_state"]
            .as_array()
            .unwrap_or_else(|| panic!("{}: task_state has rgbd_state ({rgbd:?})", entry.id))
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(rgbd.len(), k, "{}", entry.id);
        assert_eq!(&ts.obs.state[..k], &rgbd[..], "{}", entry.id);
    }
    assert!(with_visual_state >= 5, "found {with_visual_state}");
}
