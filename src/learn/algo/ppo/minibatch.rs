//! The rows of PPO's minibatches: every column the update reads, made once per update on
//! the device the rollout is on, and each minibatch selected from them by row number, so
//! that the host sends a minibatch only its rows' numbers.

use super::Ppo;
use crate::learn::nn::model::{Memory, mask_logits, mask_rows};
use crate::learn::nn::tensor::{tensor1, tensor2};
use crate::learn::rollout::Rollout;
use crate::learn::rollout::row_blocks::{RowBlocks, steps_per_block};
use burn::prelude::*;

impl Ppo {
    /// Every column the update reads, once per update, on the device the rollout is on:
    /// uploaded from the host, or left where a device rollout put it.
    pub(super) fn columns(&self, ro: &Rollout, units: &Units) -> Columns<RowBlocks> {
        let (rows, h, ad) = (ro.steps * ro.agents, ro.heads, ro.action_dim);
        match &ro.device {
            Some(on) => {
                let (adv, returns) = self.advantages_on_device(ro, on);
                Columns {
                    keep: tensor2(&units.keep(ro), rows, 1, &adv.device()),
                    obs: on.obs.clone(),
                    actions: on.actions.clone(),
                    old_logp: on.logp.clone(),
                    adv,
                    returns,
                    old_values: on.values.clone(),
                    move_mask: on.unsafe_moves.clone().map(|b| mask_logits(b, ad)),
                    seq_memory: on.seq_memory.clone(),
                }
            }
            None => {
                let d = &self.device;
                let (adv, returns) = self.advantages(ro);
                let mut actions = vec![];
                ro.action_rows(&(0..rows).collect::<Vec<_>>(), &mut actions);
                let block =
                    steps_per_block(ro.steps, ro.agents, ro.obs_len * size_of::<f32>(), self.limits.largest_tensor);
                Columns {
                    obs: RowBlocks::upload(&ro.obs, rows, ro.obs_len, block * ro.agents, d),
                    actions: tensor2(&actions, rows, ad, d),
                    old_logp: tensor1(&ro.logp, d),
                    adv: tensor1(&adv, d),
                    returns: tensor2(&returns, rows, h, d),
                    old_values: tensor2(&ro.values, rows, h, d),
                    keep: tensor2(&units.keep(ro), rows, 1, d),
                    move_mask: (!ro.unsafe_moves.is_empty())
                        .then(|| tensor2(&mask_rows(&ro.unsafe_moves, ad), rows, ad, d)),
                    seq_memory: ro.seq_memory_rows(d),
                }
            }
        }
    }
}

/// Training units: single steps, or sequences of `len` steps of one agent.
pub(super) struct Units {
    /// Steps per unit.
    pub(super) len: usize,
    pub(super) count: usize,
}

/// What the update reads of each step and agent, one row each, on one device: a whole
/// rollout's, made once per update (its observations in blocks), or a minibatch's,
/// selected from those (so the host sends a minibatch only its row numbers).
pub(super) struct Columns<Obs> {
    pub(super) obs: Obs,
    pub(super) actions: Tensor<2>,
    pub(super) old_logp: Tensor<1>,
    pub(super) adv: Tensor<1>,
    pub(super) returns: Tensor<2>,
    pub(super) old_values: Tensor<2>,
    /// `[rows, 1]`: 0 where the step before, in the same sequence, ended an episode (the
    /// memory is zeroed first).
    pub(super) keep: Tensor<2>,
    pub(super) move_mask: Option<Tensor<2>>,
    /// Per part, `[units, hidden]`: each sequence's starting memory.
    pub(super) seq_memory: Option<Memory>,
}

/// One minibatch (or one pass of one) on the training device: the rows of its units,
/// and which are real.
pub(super) struct Minibatch {
    pub(super) rows: Columns<Tensor<2>>,
    /// 1 for real steps, 0 for the padding at the end of a short last sequence.
    pub(super) mask: Tensor<1>,
}

impl Units {
    pub(super) fn new(ro: &Rollout, len: usize) -> Self {
        let chunks = ro.steps.div_ceil(len);
        Units { len, count: chunks * ro.agents }
    }

    /// Rollout indices of the steps of unit `u` (None: padding).
    fn steps(&self, ro: &Rollout, u: usize) -> impl Iterator<Item = Option<usize>> + '_ {
        let n = ro.agents;
        // Single steps are numbered like the rollout; sequence u is chunk u / n of agent u % n.
        let (chunk, agent) = (u / n, u % n);
        let steps = ro.steps;
        (0..self.len).map(move |k| {
            let t = chunk * self.len + k;
            (t < steps).then_some(t * n + agent)
        })
    }

    /// The `keep` column (see [`Columns::keep`]), per rollout row.
    fn keep(&self, ro: &Rollout) -> Vec<f32> {
        let n = ro.agents;
        (0..ro.steps * n)
            .map(|i| {
                let t = i / n;
                if !t.is_multiple_of(self.len) && ro.dones[i - n] { 0.0 } else { 1.0 }
            })
            .collect()
    }

    /// The real (not padding) steps of `units`, at least 1: what a minibatch's means divide by.
    pub(super) fn valid(&self, ro: &Rollout, units: &[usize]) -> f32 {
        let real: usize = units.iter().map(|&u| self.steps(ro, u).flatten().count()).sum();
        real.max(1) as f32
    }

    pub(super) fn gather(
        &self,
        ro: &Rollout,
        columns: &Columns<RowBlocks>,
        units: &[usize],
        device: &Device,
    ) -> Minibatch {
        let rows = units.len() * self.len;
        let mut idx = Vec::with_capacity(rows);
        let mut mask = Vec::with_capacity(rows);
        for &u in units {
            for s in self.steps(ro, u) {
                idx.push(s.unwrap_or(0) as i64);
                mask.push(if s.is_some() { 1.0f32 } else { 0.0 });
            }
        }
        let on = columns.actions.device();
        let obs = columns.obs.select(&idx).to_device(device);
        let at = Tensor::<1, Int>::from_data(TensorData::new(idx, [rows]), &on);
        let pick = |x: &Tensor<2>| x.clone().select(0, at.clone()).to_device(device);
        let pick1 = |x: &Tensor<1>| x.clone().select(0, at.clone()).to_device(device);
        let seq_memory = columns.seq_memory.as_ref().map(|m| {
            let starts: Vec<i64> = units.iter().map(|&u| u as i64).collect();
            let starts = Tensor::<1, Int>::from_data(TensorData::new(starts, [units.len()]), &on);
            m.clone().map(|part| part.select(0, starts.clone()).to_device(device))
        });
        Minibatch {
            rows: Columns {
                obs,
                actions: pick(&columns.actions),
                old_logp: pick1(&columns.old_logp),
                adv: pick1(&columns.adv),
                returns: pick(&columns.returns),
                old_values: pick(&columns.old_values),
                keep: pick(&columns.keep),
                move_mask: columns.move_mask.as_ref().map(pick),
                seq_memory,
            },
            mask: tensor1(&mask, device),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::lstm_rollout;
    use super::*;
    use crate::learn::nn::tensor::to_vec;

    /// A minibatch is the rollout's rows of the units it names, in order: observations,
    /// each sequence's starting memory, and `keep` 0 right after an episode end inside
    /// the sequence.
    #[test]
    fn a_minibatch_is_the_rows_of_its_units() {
        let (trainer, ro) = lstm_rollout();
        let ppo = trainer();
        let units = Units::new(&ro, 4);
        let columns = ppo.columns(&ro, &units);
        let (n, ol, hidden) = (ro.agents, ro.obs_len, ro.seq_memory[0].len() / (4 * ro.agents));
        let picked = [13, 2, 7, 8, 0];
        let mb = units.gather(&ro, &columns, &picked, &ppo.device).rows;
        let (obs, keep) = (to_vec(mb.obs).unwrap(), to_vec(mb.keep).unwrap());
        let memory = mb.seq_memory.unwrap().map(|m| to_vec(m).unwrap());
        let mut row = 0;
        for (j, &u) in picked.iter().enumerate() {
            let (chunk, agent) = (u / n, u % n);
            for (p, part) in memory.iter().enumerate() {
                let start = (p * n + agent) * hidden;
                assert_eq!(
                    part[j * hidden..(j + 1) * hidden],
                    ro.seq_memory[chunk][start..start + hidden],
                    "unit {u}: the starting memory, part {p}"
                );
            }
            let mut after_end = false;
            for k in 0..4 {
                let i = (chunk * 4 + k) * n + agent;
                assert_eq!(
                    obs[row * ol..(row + 1) * ol],
                    ro.obs[i * ol..(i + 1) * ol],
                    "unit {u}, step {k}: observation"
                );
                assert_eq!(keep[row], if after_end { 0.0 } else { 1.0 }, "unit {u}, step {k}: keep");
                after_end = ro.dones[i];
                row += 1;
            }
        }
        assert!(keep.contains(&0.0), "no episode ended inside a picked sequence: keep is untested");
    }
}
