//! A convolution's epilogue.

/// `relu?(row + bias + residual?)` in place: a convolution's epilogue on a run of one output
/// channel.
pub fn bias_residual_relu(row: &mut [f32], bias: f32, residual: Option<&[f32]>, relu: bool) {
    match residual {
        Some(r) => row.iter_mut().zip(r).for_each(|(v, &r)| *v += bias + r),
        None => row.iter_mut().for_each(|v| *v += bias),
    }
    if relu {
        row.iter_mut().for_each(|v| *v = v.max(0.0));
    }
}
