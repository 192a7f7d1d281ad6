//! What the learners train on: the state replay ([`replay`]), the image replay with its
//! n-step successor links ([`image_replay`]) and DrQ's random-shift augmentation
//! ([`augment`]), and the
//! collection side the off-policy pixel learners share ([`off_policy`]).

pub mod augment;
pub mod image_replay;
pub mod off_policy;
pub mod replay;
