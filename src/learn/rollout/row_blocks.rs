//! A rollout's observations as blocks of whole steps, one tensor each.
//!
//! On wgpu a tensor can be no larger than one storage binding: cubecl caps its memory
//! pages there (`learn::nn::device::DeviceLimits::largest_tensor`), 128 MiB on lavapipe
//! and 4 GiB on NVIDIA's Vulkan driver. The observations are by far a rollout's widest column (157 floats a row
//! on paper-6, against at most 9 for any other), and at scale far larger than one binding:
//! 15.8 GB at 65 536 paper-6 factories with the LSTM's sequences of 64. So they are held
//! as blocks of whole steps, each within one binding. The other columns stay one tensor
//! each; `Ppo::ensure_tensors_fit` checks that they and one step fit, and `Ppo::update`
//! takes a minibatch too large for one tensor in passes.

use crate::learn::nn::tensor;
use burn::prelude::*;

#[derive(Clone, Debug)]
pub struct RowBlocks {
    blocks: Vec<Tensor<2>>,
    /// Rows of every block but the last, which may hold fewer.
    block_rows: usize,
}

/// How many whole steps of `agents` rows of `row_bytes` bytes one block holds, within
/// `largest` bytes: at least one (a step larger than that is refused before anything is
/// allocated, by `Ppo::ensure_tensors_fit`), at most the rollout's `steps`.
pub fn steps_per_block(steps: usize, agents: usize, row_bytes: usize, largest: u64) -> usize {
    let step_bytes = (agents * row_bytes).max(1) as u64;
    ((largest / step_bytes) as usize).clamp(1, steps.max(1))
}

fn index_tensor(idx: Vec<i64>, device: &Device) -> Tensor<1, Int> {
    let len = idx.len();
    Tensor::from_data(TensorData::new(idx, [len]), device)
}

impl RowBlocks {
    /// Blocks of `block_rows` rows each but the last, which may hold fewer.
    pub fn from_blocks(blocks: Vec<Tensor<2>>) -> Self {
        let sizes: Vec<usize> = blocks.iter().map(|b| b.dims()[0]).collect();
        let block_rows = sizes.first().copied().unwrap_or(0);
        debug_assert!(
            sizes.iter().rev().skip(1).all(|&s| s == block_rows) && sizes.last().is_none_or(|&s| s <= block_rows),
            "blocks of {sizes:?} rows"
        );
        RowBlocks { blocks, block_rows }
    }

    /// `rows` row-major rows of `cols` floats from the host, in blocks of `block_rows`.
    pub fn upload(data: &[f32], rows: usize, cols: usize, block_rows: usize, device: &Device) -> Self {
        debug_assert_eq!(data.len(), rows * cols);
        let block_rows = block_rows.max(1);
        let blocks = data
            .chunks((block_rows * cols).max(1))
            .map(|b| tensor::tensor2(b, b.len() / cols.max(1), cols, device))
            .collect();
        RowBlocks::from_blocks(blocks)
    }

    /// Rows of every block but the last.
    pub fn block_rows(&self) -> usize {
        self.block_rows
    }

    pub fn blocks(&self) -> &[Tensor<2>] {
        &self.blocks
    }

    /// Rows `start..start + len`, which lie in one block (a step's rows always do).
    pub fn narrow(&self, start: usize, len: usize) -> Tensor<2> {
        let b = start / self.block_rows;
        let local = start - b * self.block_rows;
        debug_assert!(local + len <= self.blocks[b].dims()[0], "rows {start}..{} span two blocks", start + len);
        self.blocks[b].clone().narrow(0, local, len)
    }

    /// The rows `idx` (repeats allowed), in that order, as one tensor on the blocks' device:
    /// each block gives its rows in one `select`, and one more puts them in order.
    pub fn select(&self, idx: &[i64]) -> Tensor<2> {
        let device = self.blocks[0].device();
        if self.blocks.len() == 1 {
            return self.blocks[0].clone().select(0, index_tensor(idx.to_vec(), &device));
        }
        let br = self.block_rows as i64;
        let mut local = vec![Vec::<i64>::new(); self.blocks.len()];
        for &i in idx {
            local[(i / br) as usize].push(i % br);
        }
        // Where row k of the request lands in the blocks' concatenation.
        let mut start = vec![0i64; local.len()];
        for b in 1..local.len() {
            start[b] = start[b - 1] + local[b - 1].len() as i64;
        }
        let order: Vec<i64> = idx
            .iter()
            .map(|&i| {
                let b = (i / br) as usize;
                start[b] += 1;
                start[b] - 1
            })
            .collect();
        let parts: Vec<Tensor<2>> = self
            .blocks
            .iter()
            .zip(local)
            .filter(|(_, l)| !l.is_empty())
            .map(|(block, l)| block.clone().select(0, index_tensor(l, &device)))
            .collect();
        Tensor::cat(parts, 0).select(0, index_tensor(order, &device))
    }

    /// Every row on the host, row-major, in order.
    pub fn to_vec(&self) -> anyhow::Result<Vec<f32>> {
        let mut out = Vec::new();
        for b in &self.blocks {
            out.extend(tensor::to_vec(b.clone())?);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::nn::rand::Rng;

    /// Rows selected across blocks (repeats, every block, an uneven last block) are the
    /// rows a single tensor gives, in the order asked for.
    #[test]
    fn selecting_across_blocks_is_selecting_from_one_tensor() {
        let device = crate::learn::nn::device::cpu_device(crate::learn::nn::device::DEFAULT_CPU);
        let (rows, cols) = (23, 3);
        let data: Vec<f32> = (0..rows * cols).map(|k| k as f32 * 0.5 - 7.0).collect();
        let whole = tensor::tensor2(&data, rows, cols, &device);
        let mut rng = Rng::new(9);
        for block_rows in [1, 5, 6, 23, 40] {
            let blocks = RowBlocks::upload(&data, rows, cols, block_rows, &device);
            assert_eq!(blocks.blocks().len(), rows.div_ceil(block_rows.min(rows)));
            assert_eq!(blocks.to_vec().unwrap(), data, "blocks of {block_rows}: read back");
            for _ in 0..4 {
                let idx: Vec<i64> = (0..17).map(|_| rng.below(rows) as i64).collect();
                let want = tensor::to_vec(whole.clone().select(0, index_tensor(idx.clone(), &device))).unwrap();
                let got = tensor::to_vec(blocks.select(&idx)).unwrap();
                assert_eq!(got, want, "blocks of {block_rows}, rows {idx:?}");
            }
            let step = tensor::to_vec(blocks.narrow(block_rows.min(rows) - 1, 1)).unwrap();
            let r = block_rows.min(rows) - 1;
            assert_eq!(step, data[r * cols..(r + 1) * cols], "blocks of {block_rows}: narrow");
        }
    }

    #[test]
    fn a_block_holds_whole_steps_within_the_limit() {
        // 10 agents × 100 bytes a step: 1000 bytes.
        assert_eq!(steps_per_block(64, 10, 100, 4500), 4);
        assert_eq!(steps_per_block(64, 10, 100, 999), 1, "at least one step");
        assert_eq!(steps_per_block(3, 10, 100, u64::MAX), 3, "at most the rollout");
    }
}
