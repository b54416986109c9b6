//! A small scenario for learning tests and quick experiments: one 12 m × 12 m room with
//! one lifter, a three-brick pallet 3.5 m north of its spawn point and a truck 1.5 m south
//! of it, eight rays and one neighbour slot (81 observation floats), no humans or
//! machines. Learning is visible within seconds of CPU here; the same file ships as
//! `configs/one-bay.toml` for the command line.

use crate::sim::scenario::{Edge, ObservationConfig, Scenario, ScenarioConfig, TruckConfig};

pub fn one_bay_config(max_steps: u32) -> ScenarioConfig {
    ScenarioConfig {
        name: "one-bay".into(),
        floor: crate::sim::scenario::Floor { width: 1200, height: 1200 },
        max_steps,
        collection_per_lifter: 3,
        spawns: vec![[600, 700]],
        stock: vec![[540, 1050], [600, 1050], [660, 1050]],
        trucks: vec![TruckConfig { min: [400, 50], max: [800, 250], loading_edge: Edge::North, zone_depth: 300 }],
        observations: ObservationConfig { neighbour_slots: 1, rays: 8, ray_length: 1000 },
        ..ScenarioConfig::default()
    }
}

/// The compiled testbed with episodes of `max_steps` steps, seed 0.
pub fn one_bay(max_steps: u32) -> Scenario {
    Scenario::compile(one_bay_config(max_steps), 0).expect("the built-in testbed is valid")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_toml_is_the_testbed() {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/one-bay.toml")).unwrap();
        let cfg = ScenarioConfig::from_toml(&text, "configs/one-bay.toml").unwrap();
        assert_eq!(cfg, one_bay_config(200));
        assert_eq!(one_bay(200).obs_len(), 81);
    }
}
