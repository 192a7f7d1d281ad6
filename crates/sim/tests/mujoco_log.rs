//! MuJoCo's warnings never create `MUJOCO_LOG.TXT` in the current directory. (Its own file: it
//! changes the process's working directory.)

use std::sync::Mutex;

use s2v_sim::Model;

/// MuJoCo's message handler and the queue are process-wide: the tests take turns.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

#[test]
fn warnings_do_not_write_mujoco_log_txt_into_the_working_directory() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    std::env::set_current_dir(dir.path()).unwrap();
    // A deprecated compiler attribute: MuJoCo 3.17 warns while compiling.
    let xml = r#"<mujoco><compiler settotalmass="2"/><worldbody>
        <body><freejoint/><geom type="sphere" size="0.1"/></body></worldbody></mujoco>"#;
    let model = Model::from_xml_string(xml, dir.path().join("warns.xml")).unwrap();
    assert_eq!(model.nv(), 6);
    mujoco_rs::wrappers::mj_logging::log_warning("a warning from the test");
    let written: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(written.is_empty(), "files written by MuJoCo: {written:?}");
}

/// With queueing on, a host gets MuJoCo's warnings (the Python package re-raises them); with it
/// off again, nothing is queued.
#[test]
fn queued_warnings_are_handed_over_once_and_only_while_queueing() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let xml = r#"<mujoco><compiler settotalmass="2"/><worldbody>
        <body><freejoint/><geom type="sphere" size="0.1"/></body></worldbody></mujoco>"#;
    s2v_sim::queue_warnings(true);
    Model::from_xml_string(xml, dir.path().join("q.xml")).unwrap();
    mujoco_rs::wrappers::mj_logging::log_warning("a warning from the test");
    let queued = s2v_sim::take_queued_warnings();
    assert!(
        queued.iter().any(|w| w.contains("settotalmass")),
        "{queued:?}"
    );
    assert!(
        queued.iter().any(|w| w.contains("a warning from the test")),
        "{queued:?}"
    );
    assert!(s2v_sim::take_queued_warnings().is_empty(), "taken twice");
    // A model that warns every step cannot grow the queue without bound: 100 are kept, the
    // rest counted in one last line.
    for i in 0..250 {
        mujoco_rs::wrappers::mj_logging::log_warning(&format!("step warning {i}"));
    }
    let queued = s2v_sim::take_queued_warnings();
    assert_eq!(queued.len(), 101, "{:?}", queued.last());
    assert!(queued[0].contains("step warning 0"), "{}", queued[0]);
    assert!(queued[99].contains("step warning 99"), "{}", queued[99]);
    assert!(
        queued[100].starts_with("150 more MuJoCo warning(s)"),
        "{}",
        queued[100]
    );
    assert!(s2v_sim::take_queued_warnings().is_empty());
    s2v_sim::queue_warnings(false);
    mujoco_rs::wrappers::mj_logging::log_warning("printed, not queued");
    assert!(s2v_sim::take_queued_warnings().is_empty());
}
