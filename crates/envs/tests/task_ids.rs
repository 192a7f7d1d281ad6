//! Ids are declared once per suite: every registered id and alias builds an env that reports
//! the canonical id, and unknown ids fail with a suggestion.

use std::collections::HashSet;

use s2v_envs::maniskill::{self, scripted::policy_for};
use s2v_envs::{canonical_id, make, make_with, registry, EnvError, EnvOptions};

#[test]
fn every_id_and_alias_builds_an_env_that_reports_its_canonical_id() {
    let mut aliases = 0;
    for entry in registry() {
        assert_eq!(canonical_id(entry.id).unwrap(), entry.id);
        assert_eq!(make(entry.id).unwrap().spec().id, entry.id);
        for &alias in entry.aliases {
            aliases += 1;
            assert_eq!(canonical_id(alias).unwrap(), entry.id, "alias {alias}");
            let env = make(alias).unwrap_or_else(|e| panic!("{alias}: {e}"));
            assert_eq!(env.spec().id, entry.id, "make({alias})");
        }
    }
    assert!(aliases >= 4, "the adroit/<task> aliases are registered");
}

#[test]
fn aliases_resolve_through_the_wrappers_too() {
    let options = EnvOptions {
        action_repeat: 2,
        ..EnvOptions::default()
    };
    let env = make_with("adroit/hammer", &options).unwrap();
    assert_eq!(env.spec().id, "adroit/hammer-v1");
}

#[test]
fn no_name_is_declared_twice() {
    let mut seen = HashSet::new();
    for entry in registry() {
        for name in std::iter::once(entry.id).chain(entry.aliases.iter().copied()) {
            assert!(seen.insert(name), "{name} is declared twice");
        }
    }
}

#[test]
fn unknown_ids_suggest_the_nearest_task_and_list_the_known_ones() {
    let err = canonical_id("adroit/hamer").unwrap_err();
    let EnvError::UnknownTask { suggestion, .. } = &err else {
        panic!("unexpected error {err}");
    };
    assert_eq!(suggestion.as_deref(), Some("adroit/hammer-v1"));
    let text = err.to_string();
    assert!(text.contains("did you mean 'adroit/hammer-v1'?"), "{text}");
    assert!(text.contains("dmc/cartpole-swingup"), "{text}");
    assert!(text.contains("maniskill/pick-cube-v1"), "{text}");

    match make("nothing-like-any-registered-task") {
        Err(EnvError::UnknownTask { suggestion, .. }) => assert_eq!(suggestion, None),
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("an unknown id built an env"),
    }
}

#[test]
fn the_maniskill_table_is_the_registry_s_maniskill_part() {
    let registered: Vec<&str> = registry()
        .iter()
        .map(|e| e.id)
        .filter(|id| id.starts_with("maniskill/"))
        .collect();
    let table: Vec<&str> = maniskill::TASKS
        .iter()
        .flat_map(|t| t.ids.iter().map(|&(_, id)| id))
        .collect();
    assert_eq!(registered, table);
    for task in maniskill::TASKS {
        for &(version, id) in task.ids {
            let (found, v, canonical) = maniskill::lookup(id).unwrap();
            assert_eq!((found.name, v, canonical), (task.name, version, id));
            assert_eq!(maniskill::id_of(task.name, version), Some(id));
            assert_eq!(maniskill::is_mobile(id), task.mobile, "{id}");
            assert_eq!(policy_for(id).is_some(), task.script.is_some(), "{id}");
        }
    }
    assert!(maniskill::is_mobile("maniskill/move-bucket-v1"));
    assert!(!maniskill::is_mobile("maniskill/pick-cube-v0"));
    assert!(!maniskill::is_mobile("adroit/hammer"));
    // The table's reward versions are the only ones: no v1 of turn-faucet.
    assert!(canonical_id("maniskill/turn-faucet-v1").is_err());
}
