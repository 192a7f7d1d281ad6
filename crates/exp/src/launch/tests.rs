//! Tests of the launch plan, the Slurm scripts and `--status` (no Slurm needed: the real
//! one-node cluster is exercised in `tests/slurm.rs`).

use std::collections::BTreeMap;
use std::path::Path;

use super::{plan::*, queue::*, scripts::*};
use crate::compare::{plan, MethodSets};
use crate::compare::{Job, DONE_MARKER};
use crate::runs::Method;

#[test]
fn seeds_are_a_count_a_list_or_an_exclusive_range() {
    let p = |s: &str| s.parse::<SeedSpec>().map(|s| s.0);
    assert_eq!(p("3").unwrap(), vec![0, 1, 2]);
    assert_eq!(p("0,2,5").unwrap(), vec![0, 2, 5]);
    assert_eq!(p("3..6").unwrap(), vec![3, 4, 5]);
    assert!(p("0").unwrap_err().contains("at least 1"));
    assert!(p("6..3").unwrap_err().contains("empty"));
    assert!(p("3..3").is_err());
    assert!(p("1,1").unwrap_err().contains("twice"));
    assert!(p("a").is_err() && p("1,x").is_err() && p("-1").is_err());
}

#[test]
fn slurm_options_come_from_the_slurm_section_and_flags_win() {
    let tmp = tempfile::tempdir().unwrap();
    let f = tmp.path().join("c.toml");
    std::fs::write(
        &f,
        "[slurm]\npartition = \"gpu\"\ntime = \"1-02:00:00\"\ngpus = 1\nmem = \"16G\"\nextra = [\"--account=abc\"]\n",
    )
    .unwrap();
    let file = SlurmOptions::from_file(&f).unwrap();
    let merged = file.overlay(SlurmOptions {
        partition: Some("short".into()),
        extra: vec!["--qos=low".into()],
        ..Default::default()
    });
    assert_eq!(merged.partition.as_deref(), Some("short"));
    assert_eq!(merged.gpus, Some(1));
    assert_eq!(merged.extra, ["--account=abc", "--qos=low"]);
    for (text, key) in [
        ("[slurm]\npartion = \"x\"\n", "partion"),
        ("[slurm]\ntime = \"2h\"\n", "time"),
        ("[slurm]\nmem = \"lots\"\n", "mem"),
        ("[other]\nx = 1\n", "other"),
        ("[slurm]\nextra = [\"account=abc\"]\n", "extra"),
    ] {
        std::fs::write(&f, text).unwrap();
        let err = format!("{:#}", SlurmOptions::from_file(&f).unwrap_err());
        assert!(err.contains(key), "{text}: {err}");
    }
}

#[test]
fn students_follow_their_own_teacher_and_finished_or_queued_runs_are_not_resubmitted() {
    let tmp = tempfile::tempdir().unwrap();
    let jobs = plan(
        tmp.path(),
        &["dmc/cartpole-balance".into()],
        &[0, 1, 2],
        &MethodSets::default(),
    );
    // Fresh: three arrays, the students after the teachers task by task.
    let (actions, arrays) = slurm_plan(&jobs, &BTreeMap::new(), &BTreeMap::new());
    assert!(actions
        .iter()
        .all(|a| *a == SlurmAction::Submit { stale: None }));
    let shape: Vec<(Method, Dependency, String)> = arrays
        .iter()
        .map(|a| (a.method, a.dependency.clone(), array_spec(&a.tasks)))
        .collect();
    assert_eq!(
        shape,
        vec![
            (Method::Sac, Dependency::None, "0,1,2".into()),
            (Method::Aac, Dependency::None, "0,1,2".into()),
            (
                Method::Dagger,
                Dependency::ThisSubmission(0),
                "0,1,2".into()
            ),
        ]
    );
    // Seed 0 finished; seed 1's teacher still queued as 40_1, its student can never
    // start (41_1); seed 2 untouched.
    for j in &jobs[0..3] {
        std::fs::create_dir_all(&j.dir).unwrap();
        std::fs::write(j.dir.join(DONE_MARKER), "{}").unwrap();
    }
    let t = |a: &str, i| TaskId {
        array: a.into(),
        index: i,
    };
    let q = |state: &str, reason: &str| QueueEntry {
        state: state.into(),
        reason: reason.into(),
        node: String::new(),
    };
    let mut latest = BTreeMap::new();
    latest.insert(jobs[3].dir.clone(), t("40", 1));
    latest.insert(jobs[4].dir.clone(), t("41", 1));
    latest.insert(jobs[5].dir.clone(), t("42", 1));
    let mut queue = BTreeMap::new();
    queue.insert(t("40", 1), q("RUNNING", "None"));
    queue.insert(t("41", 1), q("PENDING", "DependencyNeverSatisfied"));
    queue.insert(t("42", 1), q("FAILED", "NonZeroExitCode"));
    let (actions, arrays) = slurm_plan(&jobs, &queue, &latest);
    assert_eq!(actions[0], SlurmAction::Finished);
    assert_eq!(actions[3], SlurmAction::Queued(t("40", 1)));
    assert_eq!(
        actions[4],
        SlurmAction::Submit {
            stale: Some(t("41", 1))
        }
    );
    assert_eq!(actions[5], SlurmAction::Submit { stale: None });
    let shape: Vec<(Method, Dependency, String)> = arrays
        .iter()
        .map(|a| (a.method, a.dependency.clone(), array_spec(&a.tasks)))
        .collect();
    assert_eq!(
        shape,
        vec![
            (Method::Sac, Dependency::None, "2".into()),
            (Method::Aac, Dependency::None, "1,2".into()),
            (Method::Dagger, Dependency::Earlier("40".into()), "1".into()),
            (Method::Dagger, Dependency::ThisSubmission(0), "2".into()),
        ]
    );
    assert_eq!(array_names(&arrays), ["sac", "aac", "dagger", "dagger-2"]);
}

#[test]
fn the_script_carries_the_options_and_gpus_only_for_gpu_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let jobs = plan(
        tmp.path(),
        &["dmc/cartpole-balance".into()],
        &[0],
        &MethodSets::default(),
    );
    let (_, arrays) = slurm_plan(&jobs, &BTreeMap::new(), &BTreeMap::new());
    let opts = SlurmOptions {
        partition: Some("gpu".into()),
        time: Some("02:00:00".into()),
        gpus: Some(1),
        cpus_per_task: Some(4),
        mem: Some("8G".into()),
        extra: vec!["--account=abc".into()],
        ..Default::default()
    };
    let gpu_if_visual = |j: &Job| j.method != Method::Sac;
    let ctx = ScriptContext {
        exe: Path::new("/opt/s2v/bin/s2v"),
        out: tmp.path(),
        submission_dir: &tmp.path().join("slurm/submission-1"),
        options: &opts,
        uses_gpu: &gpu_if_visual,
    };
    let sac = sbatch_script(&arrays[0], &jobs, "sac", None, &ctx).unwrap();
    let dagger = sbatch_script(&arrays[2], &jobs, "dagger", Some("aftercorr:7"), &ctx).unwrap();
    for line in [
        "#SBATCH --array=0",
        "#SBATCH --requeue",
        "#SBATCH --partition=gpu",
        "#SBATCH --time=02:00:00",
        "#SBATCH --signal=B:TERM@120",
        "#SBATCH --cpus-per-task=4",
        "#SBATCH --mem=8G",
        "#SBATCH --account=abc",
        "exec /opt/s2v/bin/s2v slurm-job --jobs",
    ] {
        assert!(sac.contains(line), "{line} missing:\n{sac}");
    }
    assert!(!sac.contains("--gres"), "{sac}");
    assert!(dagger.contains("#SBATCH --gres=gpu:1"), "{dagger}");
    assert!(
        dagger.contains("#SBATCH --dependency=aftercorr:7"),
        "{dagger}"
    );
    let entries = jobs_file_entries(&arrays[2], &jobs);
    assert_eq!(entries[0].teacher.as_ref(), Some(&jobs[0].dir));
}

#[test]
fn a_matched_aac_array_follows_its_students_and_is_resubmitted_with_them() {
    let tmp = tempfile::tempdir().unwrap();
    let task = "dmc/cartpole-balance".to_string();
    let budgets = [((Method::Aac, task.clone()), 128)].into_iter().collect();
    let jobs = crate::compare::plan_with_teacher(
        tmp.path(),
        &[task],
        &[0, 1],
        &MethodSets::default(),
        crate::compare::TeacherChoice::Sac,
        &[Method::Aac],
        Some(&budgets),
    );
    let (_, arrays) = slurm_plan(&jobs, &BTreeMap::new(), &BTreeMap::new());
    let shape: Vec<(Method, Dependency)> = arrays
        .iter()
        .map(|a| (a.method, a.dependency.clone()))
        .collect();
    assert_eq!(
        shape,
        vec![
            (Method::Sac, Dependency::None),
            (Method::Dagger, Dependency::ThisSubmission(0)),
            (Method::Aac, Dependency::ThisSubmission(1)),
        ]
    );
    let names = array_names(&arrays);
    let ids = vec!["40".to_string(), "41".to_string()];
    assert_eq!(
        dependency_value(&arrays[2].dependency, &ids, &names).as_deref(),
        Some("aftercorr:41")
    );
    assert_eq!(
        dependency_value(&arrays[2].dependency, &[], &names).as_deref(),
        Some("aftercorr:<the dagger array above>")
    );
    let entries = jobs_file_entries(&arrays[2], &jobs);
    assert_eq!(entries[0].teacher, None);
    assert_eq!(
        entries[0].matched.as_ref().map(|m| &m.student),
        Some(&jobs[1].dir)
    );
    // Seed 0's student waits on a teacher that failed (41_0 never runs) and its AAC on
    // that student (42_0, pending): both are submitted again, in that order.
    let t = |a: &str, i| TaskId {
        array: a.into(),
        index: i,
    };
    let q = |state: &str, reason: &str| QueueEntry {
        state: state.into(),
        reason: reason.into(),
        node: String::new(),
    };
    let mut latest = BTreeMap::new();
    latest.insert(jobs[0].dir.clone(), t("40", 0));
    latest.insert(jobs[1].dir.clone(), t("41", 0));
    latest.insert(jobs[2].dir.clone(), t("42", 0));
    let mut queue = BTreeMap::new();
    queue.insert(t("40", 0), q("FAILED", "NonZeroExitCode"));
    queue.insert(t("41", 0), q("PENDING", "DependencyNeverSatisfied"));
    queue.insert(t("42", 0), q("PENDING", "Dependency"));
    let (actions, _) = slurm_plan(&jobs[..3], &queue, &latest);
    assert_eq!(
        actions,
        vec![
            SlurmAction::Submit { stale: None },
            SlurmAction::Submit {
                stale: Some(t("41", 0))
            },
            SlurmAction::Submit {
                stale: Some(t("42", 0))
            },
        ]
    );
}

/// sbatch's reading of one `#SBATCH` value (src/sbatch/opt.c, `_get_argument`, Slurm
/// 20.02 and later): a backslash takes the next character as it is, `"` or `'` quote up to
/// the same character, an unquoted space ends the word and an unquoted `#` the line.
fn sbatch_word(value: &str) -> String {
    let (mut word, mut quote, mut escaped) = (String::new(), None, false);
    for c in value.chars() {
        if escaped {
            escaped = false;
        } else if c == '\\' {
            escaped = true;
            continue;
        } else if let Some(q) = quote {
            if c == q {
                quote = None;
                continue;
            }
        } else if c == '"' || c == '\'' {
            quote = Some(c);
            continue;
        } else if c == '#' || c.is_whitespace() {
            break;
        }
        word.push(c);
    }
    assert!(quote.is_none(), "unmatched quote in {value}");
    word
}

#[test]
fn script_paths_are_quoted_for_sbatch_and_control_characters_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("my runs/it's a \"test\" #1 \\ 50%");
    let jobs = plan(
        &out,
        &["dmc/cartpole-balance".into()],
        &[0],
        &MethodSets::default(),
    );
    let (_, arrays) = slurm_plan(&jobs, &BTreeMap::new(), &BTreeMap::new());
    let opts = SlurmOptions::default();
    let submission = out.join("slurm/submission-1");
    let ctx = ScriptContext {
        exe: Path::new("/opt/my s2v/bin/s2v"),
        out: &out,
        submission_dir: &submission,
        options: &opts,
        uses_gpu: &|_| false,
    };
    let script = sbatch_script(&arrays[0], &jobs, "sac", None, &ctx).unwrap();
    let value = |option: &str| {
        let line = script
            .lines()
            .find_map(|l| l.strip_prefix(&format!("#SBATCH --{option}=")))
            .unwrap_or_else(|| panic!("no --{option} line:\n{script}"));
        sbatch_word(line)
    };
    assert_eq!(value("chdir"), out.display().to_string(), "{script}");
    assert_eq!(
        value("output"),
        format!(
            "{}/sac-%A_%a.out",
            submission
                .join("logs")
                .display()
                .to_string()
                .replace('%', "%%")
        ),
        "{script}"
    );
    // The header is one block of comments and #SBATCH lines, then the command.
    let body: Vec<&str> = script.lines().skip(1).collect();
    let first_command = body.iter().position(|l| !l.starts_with('#')).unwrap();
    assert_eq!(first_command, body.len() - 1, "{script}");
    assert!(body[first_command].starts_with("exec '/opt/my s2v/bin/s2v' slurm-job"));

    for bad in [
        "x\ntouch /tmp/PWNED\n#",
        "x\ry",
        "x\ty",
        "x\u{1}y",
        "x\u{7f}y",
    ] {
        let out = tmp.path().join(bad);
        let ctx = ScriptContext { out: &out, ..ctx };
        let err = sbatch_script(&arrays[0], &jobs, "sac", None, &ctx)
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("--out "), "{err}");
        assert!(
            err.contains(&format!("{:?}", out.display().to_string())),
            "{err}"
        );
    }
    for bad in ["gpu\u{1}", "a\rb"] {
        let o = SlurmOptions {
            partition: Some(bad.into()),
            ..Default::default()
        };
        assert!(o.validate().is_err(), "{bad:?}");
    }
    let o = SlurmOptions {
        extra: vec!["--account=abc\r--qos=x".into()],
        ..Default::default()
    };
    assert!(o.validate().is_err());
}
