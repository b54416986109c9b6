//! Host data to burn tensors and back, for every room of the learning stack.

use burn::prelude::*;

/// A `[rows, cols]` float tensor from a row-major host slice.
pub fn tensor2(data: &[f32], rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    debug_assert_eq!(data.len(), rows * cols);
    Tensor::from_data(TensorData::new(data.to_vec(), [rows, cols]), device)
}

/// A `[len]` float tensor from a host slice.
pub fn tensor1(data: &[f32], device: &Device) -> Tensor<1> {
    Tensor::from_data(TensorData::new(data.to_vec(), [data.len()]), device)
}

/// A tensor's values on the host, row-major.
pub fn to_vec<const D: usize>(t: Tensor<D>) -> anyhow::Result<Vec<f32>> {
    t.into_data().try_into_vec::<f32>().map_err(|e| anyhow::anyhow!("reading a tensor back: {e:?}"))
}

/// Int tensor values on the host.
pub fn to_ints<const D: usize>(t: Tensor<D, Int>) -> anyhow::Result<Vec<i64>> {
    Ok(t.into_data().iter::<i64>().collect())
}

/// A scalar tensor's value on the host.
pub fn scalar(t: Tensor<1>) -> anyhow::Result<f32> {
    Ok(to_vec(t)?.first().copied().unwrap_or(f32::NAN))
}

/// One-hot rows for discrete actions.
pub fn one_hot(actions: &[u32], n: usize) -> Vec<f32> {
    let mut out = vec![0.0; actions.len() * n];
    for (row, &a) in out.chunks_mut(n).zip(actions) {
        row[a as usize] = 1.0;
    }
    out
}
