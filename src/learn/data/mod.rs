//! What the learning stack keeps on disk besides a run: the checksummed binary file
//! format, and the demonstrations recorded in it.

pub mod binfile;
pub mod demos;
