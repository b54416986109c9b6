//! The algorithms that train the policy (PPO, SAC, behavioural cloning with DAgger's
//! labels) and the reward signals added to PPO's rollouts (GAIL, curiosity, shaping).

pub mod bc;
pub mod curiosity;
pub mod dagger;
pub mod gail;
pub mod ppo;
pub mod sac;
pub mod schedule;
pub mod shaping;
