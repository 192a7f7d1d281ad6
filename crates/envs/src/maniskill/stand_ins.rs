//! The tasks whose ManiSkill2 assets are downloaded at run time (YCB objects, PartNet-Mobility
//! faucets, cabinets, buckets): here they run on procedural stand-ins, named as such in the
//! registry. Registry entries, builders and scripted solutions of those tasks.

use std::sync::Arc;

use super::objects;
use super::partnet::{self, Category, PartNetModel};
use super::scripted::ScriptedPolicy;
use super::{boxed, entry, ManiSkillOptions, RewardVersion};
use crate::registry::TaskEntry;
use crate::{Env, EnvError};

/// Builds a stand-in task by name (no `maniskill/` prefix, no version suffix).
pub fn build(
    name: &str,
    version: RewardVersion,
    options: ManiSkillOptions,
) -> Option<Result<Box<dyn Env>, EnvError>> {
    if MOBILE_TASKS.contains(&name) && options.control.is_some() {
        return Some(Err(EnvError::BadOption {
            task: format!("maniskill/{name}"),
            reason: "mobile tasks have one control mode, base_pd_joint_vel_arm_pd_joint_vel".into(),
        }));
    }
    let id = format!(
        "maniskill/{name}-{}",
        if version == RewardVersion::V0 {
            "v0"
        } else {
            "v1"
        }
    );
    build_task(name, &id, version, options).transpose()
}

/// `Ok(None)` for a name that is not a stand-in task.
fn build_task(
    name: &str,
    id: &str,
    version: RewardVersion,
    options: ManiSkillOptions,
) -> Result<Option<Box<dyn Env>>, EnvError> {
    use super::move_bucket::MoveBucket;
    use super::open_cabinet_drawer::OpenCabinetDrawer;
    use super::pick_clutter::PickClutter;
    use super::pick_single::PickSingle;
    use super::turn_faucet::TurnFaucet;

    let assets = |reason: String| EnvError::Assets {
        task: id.to_string(),
        reason,
    };
    // Real models of a category when a folder is given, `None` for the stand-ins.
    let partnet = |category: Category| -> Result<Option<Arc<Vec<PartNetModel>>>, EnvError> {
        partnet::resolve_dir(options.partnet_dir.as_deref())
            .map(|dir| partnet::load_category(&dir, category).map_err(assets))
            .transpose()
    };
    // The YCB folder and its models when one is given.
    type Ycb = (std::path::PathBuf, Arc<Vec<objects::RealObject>>);
    let ycb = || -> Result<Option<Ycb>, EnvError> {
        objects::resolve_dir(options.ycb_dir.as_deref())
            .map(|dir| {
                Ok((
                    dir.clone(),
                    objects::load_real_models(&dir).map_err(assets)?,
                ))
            })
            .transpose()
    };
    let unified = version == RewardVersion::V1;
    let env = match name {
        "open-cabinet-drawer" => {
            let task = match partnet(Category::CabinetDrawer)? {
                None => OpenCabinetDrawer::new(unified),
                Some(m) => OpenCabinetDrawer::with_models(unified, m).map_err(assets)?,
            };
            mobile_env(task, id, options)
        }
        "move-bucket" => {
            let task = match partnet(Category::Bucket)? {
                None => MoveBucket::new(unified),
                Some(m) => MoveBucket::with_models(unified, m).map_err(assets)?,
            };
            mobile_env(task, id, options)
        }
        "pick-single" => {
            let task = ycb()?.map_or_else(PickSingle::new, |(_, m)| PickSingle::with_models(m));
            boxed(task, version, options)
        }
        "pick-clutter" => {
            let task = match ycb()? {
                None => PickClutter::new(),
                Some((dir, models)) => match objects::clutter_episode_file(&dir) {
                    None => PickClutter::with_models(models),
                    Some(file) => {
                        let episodes = objects::clutter_episodes(&file, &models).map_err(assets)?;
                        PickClutter::with_episodes(models, episodes)
                    }
                },
            };
            boxed(task, version, options)
        }
        // ManiSkill_Baselines train TurnFaucet-v0 unchanged: one reward only.
        "turn-faucet" if version == RewardVersion::V0 => {
            let task = match partnet(Category::Faucet)? {
                None => TurnFaucet::new(),
                Some(m) => TurnFaucet::with_models(m).map_err(assets)?,
            };
            boxed(task, version, options)
        }
        _ => return Ok(None),
    };
    env.map(Some)
}

fn mobile_env<T: super::mobile::MobileTask>(
    task: T,
    id: &str,
    options: ManiSkillOptions,
) -> Result<Box<dyn Env>, EnvError> {
    let env = super::mobile::MobileEnv::new(task, id, options.reward_mode, options.pixels)?;
    Ok(Box::new(env))
}

/// Tasks on the mobile Panda (their only control mode is the MS1 one).
const MOBILE_TASKS: [&str; 2] = ["open-cabinet-drawer", "move-bucket"];

/// Whether a task id names a mobile-Panda task.
pub fn is_mobile(task_id: &str) -> bool {
    MOBILE_TASKS
        .iter()
        .any(|t| task_id.starts_with(&format!("maniskill/{t}-")))
}

/// Registry entries of the stand-in tasks.
pub fn tasks() -> Vec<TaskEntry> {
    vec![
        TaskEntry {
            id: "maniskill/pick-single-v0",
            build: |p| entry("maniskill/pick-single-v0", p),
        },
        TaskEntry {
            id: "maniskill/pick-single-v1",
            build: |p| entry("maniskill/pick-single-v1", p),
        },
        TaskEntry {
            id: "maniskill/pick-clutter-v0",
            build: |p| entry("maniskill/pick-clutter-v0", p),
        },
        TaskEntry {
            id: "maniskill/pick-clutter-v1",
            build: |p| entry("maniskill/pick-clutter-v1", p),
        },
        TaskEntry {
            id: "maniskill/open-cabinet-drawer-v0",
            build: |p| entry("maniskill/open-cabinet-drawer-v0", p),
        },
        TaskEntry {
            id: "maniskill/open-cabinet-drawer-v1",
            build: |p| entry("maniskill/open-cabinet-drawer-v1", p),
        },
        TaskEntry {
            id: "maniskill/move-bucket-v0",
            build: |p| entry("maniskill/move-bucket-v0", p),
        },
        TaskEntry {
            id: "maniskill/move-bucket-v1",
            build: |p| entry("maniskill/move-bucket-v1", p),
        },
        TaskEntry {
            id: "maniskill/turn-faucet-v0",
            build: |p| entry("maniskill/turn-faucet-v0", p),
        },
    ]
}

/// The script for a task name without its `maniskill/` prefix and version suffix.
pub fn policy_for(name: &str) -> Option<Box<dyn ScriptedPolicy>> {
    match name {
        "pick-single" => Some(Box::new(super::pick_single::PickSingleScript::new(38))),
        "pick-clutter" => Some(Box::new(super::pick_single::PickSingleScript::new(41))),
        "turn-faucet" => Some(Box::new(super::turn_faucet::TurnFaucetScript::default())),
        "open-cabinet-drawer" => Some(Box::new(
            super::open_cabinet_drawer::OpenDrawerScript::default(),
        )),
        _ => None,
    }
}
