//! How PPO's rollout and its update fit the device they run on: the bytes each holds,
//! how many training units a minibatch and each of its passes take, and the refusal,
//! before anything is allocated, of a run that cannot fit, with the fix that would.

use super::{Ppo, PpoHyper, rollout_steps};
use crate::sim::layout::Clock;

impl Ppo {
    /// Refuses, before anything is allocated, a run whose rollout or update on `factories`
    /// factories of `lifters` would make a tensor larger than one can be on the device
    /// ([`DeviceLimits::largest_tensor`]), or whose rollout and one training unit of its
    /// update are more than the device's memory ([`DeviceLimits::memory`]): past either,
    /// burn's allocator fails with a chain of errors that names neither the tensor nor a
    /// fix. Each case names its fix. The observations of the whole rollout are not one
    /// tensor ([`RowBlocks`]), so only one step of them must fit, and a minibatch too large
    /// for one tensor or for the memory the rollout leaves is taken in passes
    /// ([`Ppo::units_per_pass`]). The update's working set is an estimate
    /// ([`NetworkConfig::update_floats_per_row`]), and the model and optimiser are not
    /// counted.
    ///
    /// [`DeviceLimits::largest_tensor`]: crate::learn::nn::device::DeviceLimits::largest_tensor
    /// [`DeviceLimits::memory`]: crate::learn::nn::device::DeviceLimits::memory
    /// [`RowBlocks`]: crate::learn::rollout::row_blocks::RowBlocks
    /// [`NetworkConfig::update_floats_per_row`]: crate::learn::nn::model::NetworkConfig::update_floats_per_row
    pub fn ensure_tensors_fit(&self, factories: usize, lifters: usize) -> anyhow::Result<()> {
        let limit = self.limits.largest_tensor;
        let float = size_of::<f32>() as u64;
        let (n, widest) = (factories * lifters, self.network.widest_row() as u64);
        let holds = format!("more than one tensor can hold on this device ({:.2} GB)", limit as f64 * 1e-9);
        let step = n as u64 * widest * float;
        anyhow::ensure!(
            step <= limit,
            "one step of {n} lifters makes tensors of {:.2} GB ({widest} floats a lifter), {}: use at most {} factories",
            step as f64 * 1e-9,
            holds,
            limit / (lifters as u64 * widest * float).max(1)
        );
        let buffer = self.hyper.buffer_size;
        let rows = |f: usize, buffer: usize| {
            rollout_steps(buffer, f * lifters, self.sequence_length) as u64 * (f * lifters) as u64
        };
        // Every other column of a rollout is one tensor; the widest are the actions and
        // masks (a float per action) or the values (one per head), and the clocks, four
        // words a factory.
        let per_agent = self.network.action_dim.max(self.network.value_heads) as u64 * float;
        let columns = |f: usize, buffer: usize| {
            (rows(f, buffer) * per_agent).max(rows(f, buffer) / lifters as u64 * size_of::<Clock>() as u64)
        };
        let need = columns(factories, buffer);
        if need > limit {
            anyhow::bail!(
                "a rollout of {} steps × {n} lifters makes {:.2} GB columns (actions, values), {}: {}",
                self.rollout_steps(n),
                need as f64 * 1e-9,
                holds,
                fix_that_fits(factories, buffer, |f, b| columns(f, b) <= limit)
            );
        }
        if let Some(memory) = self.limits.memory {
            // The update takes a minibatch in passes as small as one training unit where
            // the memory the rollout leaves is short (`units_per_pass`), so that unit is
            // what must fit beside the rollout.
            let unit = self.unit_pass_bytes(self.sequence_length);
            let held = |f: usize, b: usize| self.rollout_bytes(rows(f, b), f * lifters);
            let need = held(factories, buffer);
            anyhow::ensure!(
                need + unit <= memory,
                "a rollout of {} steps × {n} lifters holds {:.2} GB on the device (observations, actions, values, \
                 advantages) and its update at least {:.1} MB more, more than its memory ({:.2} GB): {}",
                self.rollout_steps(n),
                need as f64 * 1e-9,
                unit as f64 * 1e-6,
                memory as f64 * 1e-9,
                fix_that_fits(factories, buffer, |f, b| held(f, b) + unit <= memory)
            );
        }
        Ok(())
    }

    /// Bytes a rollout of `rows` rows of `agents` agents holds on the device through its
    /// update: its rows, and the observation after its last step.
    pub fn rollout_bytes(&self, rows: u64, agents: usize) -> u64 {
        rows * self.rollout_row_bytes() + (agents * self.network.obs_len * size_of::<f32>()) as u64
    }

    /// Bytes one training unit of `len` steps holds in a pass of the update at its peak:
    /// its gathered rows ([`Ppo::rollout_row_bytes`]) and what the networks make of them
    /// ([`NetworkConfig::update_floats_per_row`]).
    ///
    /// [`NetworkConfig::update_floats_per_row`]: crate::learn::nn::model::NetworkConfig::update_floats_per_row
    pub fn unit_pass_bytes(&self, len: usize) -> u64 {
        len as u64 * (self.rollout_row_bytes() + (self.network.update_floats_per_row() * size_of::<f32>()) as u64)
    }

    /// Bytes the update of a rollout of `steps` steps of `agents` agents is planned to hold
    /// on the device at its peak: the rollout, and one pass of a minibatch
    /// ([`Ppo::units_per_pass`]).
    pub fn planned_update_bytes(&self, steps: usize, agents: usize) -> u64 {
        let (_, per_pass) = self.minibatch_plan(steps, agents);
        self.rollout_bytes((steps * agents) as u64, agents)
            + per_pass as u64 * self.unit_pass_bytes(self.sequence_length)
    }

    /// Training units (of `sequence_length` steps) a minibatch and a pass of the update of
    /// a rollout of `steps` steps of `agents` agents: what [`Ppo::update`] takes and
    /// [`Ppo::planned_update_bytes`] counts. The update takes whole minibatches only, so
    /// every one has this size: `batch_size`'s share, or the whole rollout where that is
    /// smaller.
    pub(super) fn minibatch_plan(&self, steps: usize, agents: usize) -> (usize, usize) {
        let (len, rows) = (self.sequence_length, steps * agents);
        let per_batch = minibatch_units(rows, agents, len, &self.hyper).min(steps.div_ceil(len) * agents);
        (per_batch, balanced_pass(per_batch, self.units_per_pass(len, rows, agents)))
    }

    /// Bytes one row of a rollout holds on the device through the update (`Columns`,
    /// `gpu_collect`'s step columns): its observation, action row, log-probability,
    /// advantage, reward and training-unit flag, a value and a return per head, and for a
    /// policy that masks, the mask's logits and the `unsafe_moves` bits.
    fn rollout_row_bytes(&self) -> u64 {
        let c = &self.network;
        let mask = if c.mask_unsafe_moves { c.action_dim + 1 } else { 0 };
        ((c.obs_len + c.action_dim + 4 + 2 * c.value_heads + mask) * size_of::<f32>()) as u64
    }

    /// Training units (of `len` steps) in one pass of the update of a rollout of `rows`
    /// rows of `agents` agents: as many as fit in the largest tensor the device holds (a
    /// row of each the widest the networks make) and, where the device's memory is
    /// known, in the memory the rollout leaves ([`Ppo::unit_pass_bytes`]). At least one,
    /// which [`Ppo::ensure_tensors_fit`] checks fits.
    pub fn units_per_pass(&self, len: usize, rows: usize, agents: usize) -> usize {
        let widest_unit = (len * self.network.widest_row() * size_of::<f32>()).max(1) as u64;
        let in_tensor = self.limits.largest_tensor / widest_unit;
        let in_memory = self.limits.memory.map_or(u64::MAX, |memory| {
            memory.saturating_sub(self.rollout_bytes(rows as u64, agents)) / self.unit_pass_bytes(len).max(1)
        });
        usize::try_from(in_tensor.min(in_memory)).unwrap_or(usize::MAX).max(1)
    }
}

/// Units in each pass of a minibatch of `units` taken in passes of at most `per_pass`: as
/// few passes as that allows, as even as they can be (24 576 units at most 12 028 a pass
/// are three of 8 192, not two and a remainder of 520), since a GPU does a pass's work at
/// once and a small pass wastes it.
fn balanced_pass(units: usize, per_pass: usize) -> usize {
    units.div_ceil(units.div_ceil(per_pass.max(1)).max(1))
}

/// The fix for a rollout that does not fit (`fits(factories, buffer_size)` false): the
/// most factories that fit, or else the largest `buffer_size`. Below `buffer_size /
/// (sequence_length · lifters)` factories a rollout grows longer as factories are taken
/// away, so the first scan may find none.
fn fix_that_fits(factories: usize, buffer: usize, fits: impl Fn(usize, usize) -> bool) -> String {
    match (1..factories).rev().find(|&f| fits(f, buffer)) {
        Some(f) => format!("use at most {f} factories"),
        None => match largest_fitting(buffer, |b| fits(factories, b)) {
            Some(b) => format!("make buffer_size at most {b}"),
            None => "use fewer factories".to_string(),
        },
    }
}

/// The largest `x` in `1..=max` for which `fits(x)`, where `fits` holds up to some `x`
/// and fails above it (a tensor that grows with `x`); `None` where it fails at 1.
fn largest_fitting(max: usize, fits: impl Fn(usize) -> bool) -> Option<usize> {
    let (mut yes, mut no) = (0, max + 1);
    while no - yes > 1 {
        let mid = yes + (no - yes) / 2;
        if fits(mid) { yes = mid } else { no = mid }
    }
    (yes > 0).then_some(yes)
}

/// Units per minibatch, for a rollout of `rows` steps of `agents` agents in units of
/// `unit_len` steps: `batch_size` steps, as ML-Agents. But when one step of every agent
/// already fills the buffer (at 4096 paper-6 factories 24 576 agents, against the shipped
/// configs' `buffer_size` of 16 384), a rollout holds k buffers' worth of steps (k = 96
/// with sequences of 64), and minibatches of `batch_size` would make an update of
/// thousands of small steps, each one dispatch-bound on a GPU. There, as large-batch PPO
/// does, minibatches are k times larger: an epoch stays `buffer_size / batch_size`
/// minibatch steps, each seeing k times the experience. Below that (up to 2730 paper-6
/// factories with the shipped configs, every CPU run so far) nothing changes.
pub(super) fn minibatch_units(rows: usize, agents: usize, unit_len: usize, h: &PpoHyper) -> usize {
    let buffer = h.buffer_size.max(1);
    let buffers = if agents >= buffer { (rows / buffer).max(1) } else { 1 };
    (h.batch_size * buffers / unit_len).max(1)
}

#[cfg(test)]
mod tests {
    use super::super::Signal;
    use super::super::tests::sized;
    use super::*;
    use crate::learn::nn::device::DeviceLimits;
    use crate::learn::nn::model::NetworkConfig;

    /// Minibatches are `batch_size` steps until one step of every agent fills the buffer;
    /// from there an epoch keeps `buffer_size / batch_size` minibatch steps.
    #[test]
    fn minibatches_grow_only_when_one_step_fills_the_buffer() {
        let h = sized(1024, 16384);
        // 64 paper-6 factories, sequences of 64: 64 steps of 384 agents, 1.5 buffers.
        assert_eq!(minibatch_units(64 * 384, 384, 64, &h), 16);
        // 2048 factories without memory: 2 steps of 12 288 agents, still batch_size.
        assert_eq!(minibatch_units(2 * 12_288, 12_288, 1, &h), 1024);
        // 4096 factories: one step of 24 576 agents is 1.5 buffers (k = 1); 64 steps
        // with memory are 96 buffers, so 96 times the sequences per minibatch.
        assert_eq!(minibatch_units(24_576, 24_576, 1, &h), 1024);
        assert_eq!(minibatch_units(64 * 24_576, 24_576, 64, &h), 96 * 16);
        let epoch = |rows: usize, agents: usize, len: usize| rows / len / minibatch_units(rows, agents, len, &h);
        assert_eq!(epoch(64 * 24_576, 24_576, 64), 16, "minibatch steps per epoch at 4096 factories");
        assert_eq!(epoch(16 * 393_216, 393_216, 16), 16, "minibatch steps per epoch at 65 536 factories");
    }

    /// Each tensor a rollout makes is checked against the largest the device holds (one
    /// step's and the rollout's other columns) and the whole rollout against the device's
    /// memory, each with its fix, and the fix each names is the largest that fits.
    #[test]
    fn tensors_larger_than_the_device_holds_are_refused_with_a_fix_that_fits() {
        let device = crate::learn::nn::device::cpu_device(crate::learn::nn::device::DEFAULT_CPU);
        // Rows of 100 floats (the observations are the widest), 5 actions.
        let network = NetworkConfig::new(100, 5).with_hidden_units(16);
        let trainer = |batch_size, largest| {
            let signals = vec![Signal { name: "extrinsic", gamma: 0.99 }];
            let mut ppo = Ppo::new(sized(batch_size, 256), signals, network.clone(), &device, 1).unwrap();
            assert_eq!(ppo.limits, DeviceLimits::UNBOUNDED, "the CPU backends hold any tensor, and any number");
            ppo.ensure_tensors_fit(1_000_000, 6).unwrap();
            ppo.limits.largest_tensor = largest;
            ppo
        };
        let refused = |ppo: &Ppo, factories| format!("{:#}", ppo.ensure_tensors_fit(factories, 6).unwrap_err());

        // One step of 100 factories × 6 lifters is 240 000 bytes (its minibatch 128 rows, 51 200).
        let ppo = trainer(64, 239_999);
        let e = refused(&ppo, 100);
        assert!(e.starts_with("one step of 600 lifters") && e.ends_with("use at most 99 factories"), "{e}");
        ppo.ensure_tensors_fit(99, 6).unwrap();

        // One factory: a rollout of 43 steps × 6 lifters, 258 rows of 5 floats (5 160
        // bytes), minibatches of 8 rows (3 200 bytes).
        let ppo = trainer(8, 5_000);
        let e = refused(&ppo, 1);
        assert!(e.contains("a rollout of 43 steps × 6 lifters") && e.ends_with("make buffer_size at most 246"), "{e}");
        let fits = |buffer_size| Ppo { hyper: PpoHyper { buffer_size, ..ppo.hyper.clone() }, ..trainer(8, 5_000) };
        fits(246).ensure_tensors_fit(1, 6).unwrap();
        assert!(fits(247).ensure_tensors_fit(1, 6).is_err(), "246 is not the largest buffer that fits");

        // Minibatches larger than a tensor can be are taken in passes.
        trainer(64, 20_000).ensure_tensors_fit(1, 6).unwrap();

        // The whole rollout and one training unit of its update against the device's
        // memory: a row holds 100 + 5 + 4 + 2 floats (444 bytes), the observation after the
        // last step 400 bytes a lifter, and a step of the update 444 bytes and 438 floats
        // more (2 196 bytes). 100 factories take one step of 600 rows: 506 400 + 2 196
        // bytes.
        let in_memory = |buffer_size, memory| {
            let mut ppo = trainer(64, u64::MAX);
            ppo.hyper.buffer_size = buffer_size;
            ppo.limits.memory = Some(memory);
            ppo
        };
        assert_eq!(in_memory(256, 0).unit_pass_bytes(1), 2_196);
        in_memory(256, 508_596).ensure_tensors_fit(100, 6).unwrap();
        let e = refused(&in_memory(256, 508_595), 100);
        assert!(
            e.starts_with("a rollout of 1 steps × 600 lifters holds 0.00 GB on the device")
                && e.contains("and its update at least 0.0 MB more")
                && e.ends_with("use at most 99 factories"),
            "{e}"
        );
        in_memory(256, 508_595).ensure_tensors_fit(99, 6).unwrap();
        // One factory: 17 steps of 6 rows fit 50 000 bytes (49 884 with the last
        // observation and the update's step), 18 do not, so a buffer of 102 fits and 103
        // does not.
        let e = refused(&in_memory(256, 50_000), 1);
        assert!(e.ends_with("make buffer_size at most 102"), "{e}");
        in_memory(102, 50_000).ensure_tensors_fit(1, 6).unwrap();
        assert!(in_memory(103, 50_000).ensure_tensors_fit(1, 6).is_err(), "102 is not the largest buffer that fits");
        // A policy that masks also holds a row's mask logits and bits: 6 floats more, so
        // 100 factories need 520 800 + 2 220 bytes.
        let mut masking = in_memory(256, 523_020);
        masking.network.mask_unsafe_moves = true;
        masking.ensure_tensors_fit(100, 6).unwrap();
        masking.limits.memory = Some(523_019);
        assert!(refused(&masking, 100).ends_with("use at most 99 factories"));
    }

    /// The proposed model (configs/proposed.yaml: LSTM sequences of 64, two value heads
    /// with GAIL) at 65 536 paper-6 factories fits the 4 GiB bindings of NVIDIA's Vulkan
    /// driver: only its rollout's observations (15.8 GB) do not, and they are blocks. On
    /// lavapipe's 128 MiB not even one step of it does (the LSTM's gates).
    #[test]
    fn the_proposed_model_at_65536_paper_6_factories_is_planned_to_fit_a_large_gpu() {
        let device = crate::learn::nn::device::cpu_device(crate::learn::nn::device::DEFAULT_CPU);
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/proposed.yaml");
        let cfg = crate::learn::train::config::TrainerConfig::load(&path).unwrap();
        let s = crate::sim::scenario::Scenario::compile(
            crate::sim::scenario::ScenarioConfig::builtin("paper-6", 0).unwrap().unwrap(),
            0,
        )
        .unwrap();
        let network = NetworkConfig::new(s.obs_len(), s.action_dim())
            .with_hidden_units(cfg.hidden_units)
            .with_memory_size(cfg.memory_size)
            .with_value_heads(2);
        let signals = vec![Signal { name: "extrinsic", gamma: 0.99 }, Signal { name: "gail", gamma: 0.99 }];
        let mut proposed = Ppo::new(cfg.ppo().unwrap().clone(), signals, network, &device, 1).unwrap();
        proposed.sequence_length = cfg.sequence_length;
        proposed.limits = DeviceLimits { largest_tensor: 4 << 30, memory: Some(80_000_000_000) };
        proposed.ensure_tensors_fit(65_536, 6).unwrap();
        // Its rollout is 17.26 GB: an 80 GB GPU holds it, a 16 GB one does not.
        proposed.limits.memory = Some(16_000_000_000);
        let e = format!("{:#}", proposed.ensure_tensors_fit(65_536, 6).unwrap_err());
        assert!(
            e.contains("holds 17.26 GB on the device")
                && e.contains("its update at least 1.9 MB more")
                && e.ends_with("use at most 60748 factories"),
            "{e}"
        );
        // An update of that rollout takes minibatches of 24 576 sequences (1.9 MB each
        // in a pass): whole on an 80 GB GPU, in passes on a 40 GB one.
        let rows = proposed.rollout_steps(65_536 * 6) * 65_536 * 6;
        let per_batch = minibatch_units(rows, 65_536 * 6, 64, &proposed.hyper);
        let per_pass = |p: &Ppo| p.units_per_pass(64, rows, 65_536 * 6);
        proposed.limits.memory = Some(80_000_000_000);
        assert_eq!((per_batch, per_pass(&proposed) >= per_batch), (24_576, true));
        proposed.limits.memory = Some(40_000_000_000);
        assert_eq!(per_pass(&proposed), 12_028, "sequences a pass on 40 GB");
        assert_eq!(balanced_pass(per_batch, per_pass(&proposed)), 8_192, "three passes of a third");
        proposed.limits.memory = None;
        let obs = (proposed.rollout_steps(65_536 * 6) * 65_536 * 6 * s.obs_len() * size_of::<f32>()) as f64;
        assert!((obs * 1e-9 - 15.8).abs() < 0.05, "{obs} bytes of observations");
        proposed.limits.largest_tensor = 128 << 20;
        let e = format!("{:#}", proposed.ensure_tensors_fit(65_536, 6).unwrap_err());
        assert!(e.starts_with("one step of 393216 lifters") && e.ends_with("use at most 21845 factories"), "{e}");
    }
}
