//! One folder per method, each holding that method's config, maths and
//! [`crate::run_loop::Algorithm`] impl; each has a row in the method table
//! ([`crate::record::METHODS`]).

pub mod aac;
pub mod dagger;
pub mod drqv2;
pub mod ppo;
pub mod sac;
