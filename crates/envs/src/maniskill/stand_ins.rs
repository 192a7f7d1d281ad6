//! The tasks whose ManiSkill2 assets are downloaded at run time (YCB objects, PartNet-Mobility
//! faucets, cabinets, buckets): here they run on procedural stand-ins unless a folder of real
//! models is given. Their builders; [`super::TASKS`] lists them with the other tasks.

use std::sync::Arc;

use super::move_bucket::MoveBucket;
use super::objects;
use super::open_cabinet_drawer::OpenCabinetDrawer;
use super::partnet::{self, Category, PartNetModel};
use super::pick_clutter::PickClutter;
use super::pick_single::PickSingle;
use super::turn_faucet::TurnFaucet;
use super::{boxed, ManiSkillOptions, RewardVersion};
use crate::{Env, EnvError};

fn assets_error(id: &str) -> impl Fn(String) -> EnvError + '_ {
    move |reason| EnvError::Assets {
        task: id.to_string(),
        reason,
    }
}

/// Real models of a category when a folder is given, `None` for the stand-ins.
fn partnet_models(
    id: &str,
    options: &ManiSkillOptions,
    category: Category,
) -> Result<Option<Arc<Vec<PartNetModel>>>, EnvError> {
    partnet::resolve_dir(options.partnet_dir.as_deref())
        .map(|dir| partnet::load_category(&dir, category).map_err(assets_error(id)))
        .transpose()
}

type Ycb = (std::path::PathBuf, Arc<Vec<objects::RealObject>>);

/// The YCB folder and its models when one is given.
fn ycb_models(id: &str, options: &ManiSkillOptions) -> Result<Option<Ycb>, EnvError> {
    objects::resolve_dir(options.ycb_dir.as_deref())
        .map(|dir| {
            let models = objects::load_real_models(&dir).map_err(assets_error(id))?;
            Ok((dir, models))
        })
        .transpose()
}

pub(super) fn open_cabinet_drawer(
    id: &'static str,
    version: RewardVersion,
    options: ManiSkillOptions,
) -> Result<Box<dyn Env>, EnvError> {
    let unified = version == RewardVersion::V1;
    let task = match partnet_models(id, &options, Category::CabinetDrawer)? {
        None => OpenCabinetDrawer::new(unified),
        Some(m) => OpenCabinetDrawer::with_models(unified, m).map_err(assets_error(id))?,
    };
    mobile_env(task, id, options)
}

pub(super) fn move_bucket(
    id: &'static str,
    version: RewardVersion,
    options: ManiSkillOptions,
) -> Result<Box<dyn Env>, EnvError> {
    let unified = version == RewardVersion::V1;
    let task = match partnet_models(id, &options, Category::Bucket)? {
        None => MoveBucket::new(unified),
        Some(m) => MoveBucket::with_models(unified, m).map_err(assets_error(id))?,
    };
    mobile_env(task, id, options)
}

pub(super) fn pick_single(
    id: &'static str,
    version: RewardVersion,
    options: ManiSkillOptions,
) -> Result<Box<dyn Env>, EnvError> {
    let task =
        ycb_models(id, &options)?.map_or_else(PickSingle::new, |(_, m)| PickSingle::with_models(m));
    boxed(task, id, version, options)
}

pub(super) fn pick_clutter(
    id: &'static str,
    version: RewardVersion,
    options: ManiSkillOptions,
) -> Result<Box<dyn Env>, EnvError> {
    let task = match ycb_models(id, &options)? {
        None => PickClutter::new(),
        Some((dir, models)) => match objects::clutter_episode_file(&dir) {
            None => PickClutter::with_models(models),
            Some(file) => {
                let episodes =
                    objects::clutter_episodes(&file, &models).map_err(assets_error(id))?;
                PickClutter::with_episodes(models, episodes)
            }
        },
    };
    boxed(task, id, version, options)
}

pub(super) fn turn_faucet(
    id: &'static str,
    version: RewardVersion,
    options: ManiSkillOptions,
) -> Result<Box<dyn Env>, EnvError> {
    let task = match partnet_models(id, &options, Category::Faucet)? {
        None => TurnFaucet::new(),
        Some(m) => TurnFaucet::with_models(m).map_err(assets_error(id))?,
    };
    boxed(task, id, version, options)
}

fn mobile_env<T: super::mobile::MobileTask>(
    task: T,
    id: &str,
    options: ManiSkillOptions,
) -> Result<Box<dyn Env>, EnvError> {
    let env = super::mobile::MobileEnv::new(task, id, options.reward_mode, options.pixels)?;
    Ok(Box::new(env))
}
