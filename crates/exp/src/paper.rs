//! The paper's own results (mean over 3 seeds and 95% CI; success rate in percent or DMC
//! return), so reports can place them beside measured numbers.

/// One row of the paper's table: (mean, lo, hi) for each method.
pub struct PaperRow {
    /// s2v task id (without reward-version suffix).
    pub id: &'static str,
    /// The paper's name for the task.
    pub name: &'static str,
    pub s2v: (f64, f64, f64),
    pub aac: (f64, f64, f64),
}

const fn row(
    id: &'static str,
    name: &'static str,
    s2v: (f64, f64, f64),
    aac: (f64, f64, f64),
) -> PaperRow {
    PaperRow { id, name, s2v, aac }
}

pub const PAPER_RESULTS: &[PaperRow] = &[
    row(
        "maniskill/pick-cube",
        "PickCube",
        (98.09, 97.77, 98.41),
        (99.64, 99.07, 100.21),
    ),
    row(
        "maniskill/stack-cube",
        "StackCube",
        (95.82, 95.26, 96.38),
        (94.49, 92.20, 96.78),
    ),
    row(
        "maniskill/open-cabinet-drawer",
        "OpenDrawer",
        (95.66, 93.45, 97.87),
        (43.67, 31.29, 56.05),
    ),
    row(
        "maniskill/pick-clutter",
        "PickClutterYCB",
        (22.96, 20.59, 25.33),
        (6.27, 4.86, 7.68),
    ),
    row(
        "maniskill/turn-faucet",
        "TurnFaucet",
        (73.90, 73.63, 74.17),
        (71.62, 56.97, 86.27),
    ),
    row(
        "maniskill/pick-single",
        "PickSingleYCB",
        (59.69, 51.78, 67.60),
        (57.30, 55.93, 58.67),
    ),
    row(
        "maniskill/peg-insertion-side",
        "PegInsertion",
        (70.78, 69.37, 72.19),
        (0.0, 0.0, 0.0),
    ),
    row(
        "maniskill/move-bucket",
        "MoveBucket",
        (75.33, 73.17, 77.49),
        (20.19, 5.94, 34.44),
    ),
    row(
        "dmc/walker-run",
        "walker-run",
        (770.66, 767.29, 774.03),
        (812.00, 811.11, 812.89),
    ),
    row(
        "dmc/swimmer-swimmer6",
        "swimmer-6",
        (508.71, 487.61, 529.81),
        (593.67, 574.30, 613.04),
    ),
    row(
        "dmc/hopper-hop",
        "hopper-hop",
        (264.93, 254.93, 274.93),
        (260.59, 218.92, 302.26),
    ),
    row(
        "dmc/acrobot-swingup",
        "acrobot-swingup",
        (536.64, 520.04, 553.24),
        (535.50, 442.22, 628.78),
    ),
    row(
        "dmc/humanoid-walk",
        "humanoid-walk",
        (296.29, 269.78, 322.80),
        (91.58, -63.37, 246.53),
    ),
    row(
        "adroit/hammer",
        "Adroit hammer",
        (99.03, 98.38, 99.68),
        (76.15, 60.26, 92.04),
    ),
    row(
        "adroit/pen",
        "Adroit pen",
        (83.66, 81.53, 85.79),
        (10.47, 5.18, 15.76),
    ),
    row(
        "adroit/relocate",
        "Adroit relocate",
        (48.84, 47.23, 50.45),
        (0.0, 0.0, 0.0),
    ),
];

/// The paper's row for a task id: exact, or its `-v1` variant (the paper's reward), or `-v0`
/// where a ManiSkill task exists only in its original reward version.
pub fn paper_result(task: &str) -> Option<&'static PaperRow> {
    PAPER_RESULTS
        .iter()
        .find(|r| task == r.id || matches!(task.strip_prefix(r.id), Some("-v1") | Some("-v0")))
}
