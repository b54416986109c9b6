//! The networks and what they are computed with: the actor-critic and its LSTM and Swish
//! ops, Adam, the tensor helpers, the trainer's random numbers, and the burn device.

pub mod adam;
pub mod device;
pub mod lstm;
pub mod model;
pub mod rand;
pub mod swish;
pub mod tensor;
