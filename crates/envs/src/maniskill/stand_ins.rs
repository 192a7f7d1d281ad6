//! The tasks whose ManiSkill2 assets are downloaded at run time (YCB objects, PartNet-Mobility
//! faucets, cabinets, buckets): here they run on procedural stand-ins, named as such in the
//! registry. Registry entries, builders and scripted solutions of those tasks.

use std::sync::Arc;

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
    let real = |category: Category| -> Result<Option<Arc<Vec<PartNetModel>>>, EnvError> {
        let Some(dir) = partnet::resolve_dir(options.partnet_dir.as_deref()) else {
            return Ok(None);
        };
        partnet::load_category(&dir, category)
            .map(Some)
            .map_err(|reason| EnvError::Assets {
                task: id.clone(),
                reason,
            })
    };
    Some(match name {
        "open-cabinet-drawer" => {
            use super::open_cabinet_drawer::OpenCabinetDrawer;
            let unified = version == RewardVersion::V1;
            real(Category::CabinetDrawer)
                .and_then(|models| match models {
                    None => Ok(OpenCabinetDrawer::new(unified)),
                    Some(models) => {
                        OpenCabinetDrawer::with_models(unified, models).map_err(|reason| {
                            EnvError::Assets {
                                task: id.clone(),
                                reason,
                            }
                        })
                    }
                })
                .and_then(|task| {
                    super::mobile::MobileEnv::new(task, &id, options.reward_mode, options.pixels)
                })
                .map(|e| Box::new(e) as Box<dyn Env>)
        }
        "move-bucket" => {
            use super::move_bucket::MoveBucket;
            let unified = version == RewardVersion::V1;
            real(Category::Bucket)
                .and_then(|models| match models {
                    None => Ok(MoveBucket::new(unified)),
                    Some(models) => MoveBucket::with_models(unified, models).map_err(|reason| {
                        EnvError::Assets {
                            task: id.clone(),
                            reason,
                        }
                    }),
                })
                .and_then(|task| {
                    super::mobile::MobileEnv::new(task, &id, options.reward_mode, options.pixels)
                })
                .map(|e| Box::new(e) as Box<dyn Env>)
        }
        "pick-single" | "pick-clutter" => {
            let real = match super::objects::resolve_dir(options.ycb_dir.as_deref()) {
                None => None,
                Some(dir) => match super::objects::load_real_models(&dir) {
                    Ok(models) => Some(models),
                    Err(reason) => {
                        return Some(Err(EnvError::Assets {
                            task: id.clone(),
                            reason,
                        }))
                    }
                },
            };
            if name == "pick-single" {
                let task = match real {
                    Some(models) => super::pick_single::PickSingle::with_models(models),
                    None => super::pick_single::PickSingle::new(),
                };
                boxed(task, version, options)
            } else {
                let task = match real {
                    Some(models) => super::pick_clutter::PickClutter::with_models(models),
                    None => super::pick_clutter::PickClutter::new(),
                };
                boxed(task, version, options)
            }
        }
        // ManiSkill_Baselines train TurnFaucet-v0 unchanged: one reward only.
        "turn-faucet" if version == RewardVersion::V0 => match real(Category::Faucet) {
            Err(e) => Err(e),
            Ok(None) => boxed(super::turn_faucet::TurnFaucet::new(), version, options),
            Ok(Some(models)) => super::turn_faucet::TurnFaucet::with_models(models)
                .map_err(|reason| EnvError::Assets {
                    task: id.clone(),
                    reason,
                })
                .and_then(|task| boxed(task, version, options)),
        },
        _ => return None,
    })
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
