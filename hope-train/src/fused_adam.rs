//! [`FusedAdam`]: Burn's Adam, computed in one pass over each parameter, split over the threads.
//!
//! Burn's Adam updates a parameter with about a dozen whole-tensor operations (each moment's
//! scaling and sum, the square, the bias correction, the square root, the quotient, the step),
//! one after another on the calling thread while the pool's threads wait. For
//! HOPE-Net-ResNet10's 4.9 M weights that took 19–22 ms of the demo's ~200 ms encoder step
//! (batch 32, 64² px); this takes 4.2–5.0 ms (alternating runs of a timing loop around the
//! step, 2 threads, after [`crate::memory::reuse_freed_memory`]). Each element's update is the
//! same sequence of `f32` operations in the same order as Burn's, so the weights and moments
//! are **bit for bit** Burn's (NaN payloads aside: Burn may add a NaN's operands the other way
//! round); only the loop is fused, and parameters of at least `2 · CHUNK` values are split
//! over the threads (smaller ones, biases and BatchNorm, run on the calling thread). The state
//! is Burn's [`AdamState`], so checkpoints written with either optimizer resume with the other.
//!
//! Burn's own path takes what the fused one does not handle: tensors that are not `f32` on the
//! `flex` CPU backend (a GPU device, another float type), autodiff tensors, a gradient or a
//! state of another shape, and AMSGrad states.
//!
//! The parameter is updated in place when its storage is not shared; pass the module by value
//! (as hope-train does), since a clone kept elsewhere makes every step copy the weights first.

use burn::backend::flex::{Flex, FlexTensor};
use burn::optim::{
    AdamConfig, AdamState, AdaptiveMomentumState, LearningRate, ModuleOptimizer, Optimizer,
};
use burn::prelude::*;
use burn::tensor::DType;
use rayon::prelude::*;

/// Elements per parallel chunk (below two chunks a parameter is updated on the calling thread).
const CHUNK: usize = 32 * 1024;

/// Adam (PyTorch's `torch.optim.Adam`, L2 weight decay added to the gradient) with Burn's
/// arithmetic, fused; see the module docs.
#[derive(Clone)]
pub struct FusedAdam {
    beta_1: f32,
    beta_2: f32,
    epsilon: f32,
    /// L2 penalty, 0 for none.
    weight_decay: f32,
    /// Burn's Adam with the same settings, for tensors off the fused path.
    burn: burn::optim::Adam,
}

impl std::fmt::Debug for FusedAdam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FusedAdam")
            .field("beta_1", &self.beta_1)
            .field("beta_2", &self.beta_2)
            .field("epsilon", &self.epsilon)
            .field("weight_decay", &self.weight_decay)
            .finish()
    }
}

/// Burn's Adam's constants for one step.
#[derive(Clone, Copy, Debug)]
struct StepConstants {
    beta_1: f32,
    beta_2: f32,
    /// `1 − β₁`, `1 − β₂`.
    factor_1: f32,
    factor_2: f32,
    /// `√(1 − β₂ᵗ) / (1 − β₁ᵗ)`.
    combined: f32,
    /// `ε · √(1 − β₂ᵗ)`.
    epsilon: f32,
    weight_decay: f32,
    lr: f32,
}

impl FusedAdam {
    /// Adam with these hyper-parameters.
    pub fn new(beta_1: f32, beta_2: f32, epsilon: f32, weight_decay: f32) -> Self {
        let mut burn = AdamConfig::new()
            .with_beta_1(beta_1)
            .with_beta_2(beta_2)
            .with_epsilon(epsilon);
        if weight_decay > 0.0 {
            burn = burn.with_weight_decay(Some(burn::optim::decay::WeightDecayConfig::new(
                weight_decay,
            )));
        }
        Self {
            beta_1,
            beta_2,
            epsilon,
            weight_decay,
            burn: burn.build(),
        }
    }

    /// As a module optimizer (what `ModuleOptimizer::step` takes).
    pub fn init(self) -> ModuleOptimizer {
        ModuleOptimizer::from(self)
    }

    /// Burn's constants at step `time` (1 on the first step), computed as Burn computes them.
    fn constants(&self, time: usize, lr: LearningRate) -> StepConstants {
        let t = time as i32;
        let bias_correction2_sqrt = (1.0 - self.beta_2.powi(t)).sqrt();
        StepConstants {
            beta_1: self.beta_1,
            beta_2: self.beta_2,
            factor_1: 1.0 - self.beta_1,
            factor_2: 1.0 - self.beta_2,
            combined: bias_correction2_sqrt / (1.0 - self.beta_1.powi(t)),
            epsilon: self.epsilon * bias_correction2_sqrt,
            weight_decay: self.weight_decay,
            lr: lr as f32,
        }
    }
}

/// A tensor for the fused path, or one for Burn's.
enum Operand<const D: usize> {
    Fused(Values),
    Burn(Tensor<D>),
}

impl<const D: usize> Operand<D> {
    /// `tensor` as [`Values`] if it is `f32` on flex, else as it is.
    fn of(tensor: Tensor<D>) -> Self {
        if tensor.dtype() != DType::F32 || tensor.is_autodiff() {
            return Self::Burn(tensor);
        }
        // The clone is converted so that a failed conversion still has the tensor; dropping the
        // original afterwards leaves the storage as shared as it was.
        let Ok(t) = tensor.clone().try_into_primitive::<Flex>() else {
            return Self::Burn(tensor);
        };
        drop(tensor);
        let compact = t.as_slice::<f32>().map(<[f32]>::len) == Some(t.storage::<f32>().len());
        let tensor = if compact {
            t
        } else {
            // A view (an offset, strides): its values in a tensor of their own.
            let shape = t.layout().shape().clone();
            let values = t
                .into_data()
                .try_to_vec::<f32>()
                .expect("checked f32 above");
            FlexTensor::from_data(TensorData::new(values, shape))
        };
        Self::Fused(Values { tensor })
    }

    fn into_tensor(self) -> Tensor<D> {
        match self {
            Self::Fused(values) => values.into_tensor(),
            Self::Burn(tensor) => tensor,
        }
    }
}

/// A contiguous `f32` flex tensor's values, with storage of their own.
struct Values {
    tensor: FlexTensor,
}

impl Values {
    fn shape(&self) -> Shape {
        self.tensor.layout().shape().clone()
    }

    /// The values, writable (copied first if another tensor shares them).
    fn slice_mut(&mut self) -> &mut [f32] {
        self.tensor.storage_mut::<f32>()
    }

    fn slice(&self) -> &[f32] {
        self.tensor
            .as_slice::<f32>()
            .expect("checked contiguous f32 in Operand::of")
    }

    fn into_tensor<const D: usize>(self) -> Tensor<D> {
        Tensor::from_primitive::<Flex>(self.tensor)
    }
}

/// One chunk's update, each element in Burn's order of operations (`adam.rs`:
/// `WeightDecay::transform`, `AdaptiveMomentum::transform`, `Adam::step`). `FIRST`: the step
/// without a state (Burn's moments start from the gradient, not from zeros); `DECAY`: an L2
/// penalty. Constant parameters, so that each combination is a loop of its own without
/// branches, which the compiler vectorises.
fn update<const FIRST: bool, const DECAY: bool>(
    c: &StepConstants,
    p: &mut [f32],
    g: &[f32],
    m: &mut [f32],
    v: &mut [f32],
) {
    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        let g = if DECAY { *p * c.weight_decay + g } else { g };
        if FIRST {
            *m = g * c.factor_1;
            *v = (g * g) * c.factor_2;
        } else {
            *m = *m * c.beta_1 + g * c.factor_1;
            *v = *v * c.beta_2 + (g * g) * c.factor_2;
        }
        let step = (*m * c.combined) / (v.sqrt() + c.epsilon);
        *p -= step * c.lr;
    }
}

/// Parameter, gradient, first and second moment: one chunk of each.
type Chunk<'a> = (((&'a mut [f32], &'a [f32]), &'a mut [f32]), &'a mut [f32]);

/// [`update`] over whole tensors, in parallel chunks.
fn update_all(
    c: &StepConstants,
    first: bool,
    p: &mut [f32],
    g: &[f32],
    m: &mut [f32],
    v: &mut [f32],
) {
    let run = |(((p, g), m), v): Chunk| match (first, c.weight_decay > 0.0) {
        (true, true) => update::<true, true>(c, p, g, m, v),
        (true, false) => update::<true, false>(c, p, g, m, v),
        (false, true) => update::<false, true>(c, p, g, m, v),
        (false, false) => update::<false, false>(c, p, g, m, v),
    };
    if p.len() < 2 * CHUNK {
        run((((p, g), m), v));
    } else {
        p.par_chunks_mut(CHUNK)
            .zip(g.par_chunks(CHUNK))
            .zip(m.par_chunks_mut(CHUNK))
            .zip(v.par_chunks_mut(CHUNK))
            .for_each(run);
    }
}

impl Optimizer for FusedAdam {
    type State<const D: usize> = AdamState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        let device = tensor.device();
        let (mut p, g) = match (Operand::of(tensor), Operand::of(grad)) {
            (Operand::Fused(p), Operand::Fused(g)) if p.shape() == g.shape() => (p, g),
            (p, g) => return self.burn.step(lr, p.into_tensor(), g.into_tensor(), state),
        };
        let first = state.is_none();
        let (time, mut m, mut v) = match state {
            None => {
                let zeros = || Operand::of(Tensor::<D>::zeros(p.shape(), &device));
                match (zeros(), zeros()) {
                    (Operand::Fused(m), Operand::Fused(v)) => (1, m, v),
                    _ => return self.burn.step(lr, p.into_tensor(), g.into_tensor(), None),
                }
            }
            Some(AdamState { momentum }) => {
                let time = momentum.time + 1;
                let amsgrad = momentum.max_moment_2.is_some();
                match (
                    Operand::of(momentum.moment_1),
                    Operand::of(momentum.moment_2),
                ) {
                    (Operand::Fused(m), Operand::Fused(v))
                        if !amsgrad && m.shape() == p.shape() && v.shape() == p.shape() =>
                    {
                        (time, m, v)
                    }
                    (m, v) => {
                        // A state from elsewhere (another device, AMSGrad, another shape):
                        // Burn's path.
                        let state = AdamState::new(AdaptiveMomentumState {
                            time: momentum.time,
                            moment_1: m.into_tensor(),
                            moment_2: v.into_tensor(),
                            max_moment_2: momentum.max_moment_2,
                        });
                        return self
                            .burn
                            .step(lr, p.into_tensor(), g.into_tensor(), Some(state));
                    }
                }
            }
        };
        let c = self.constants(time, lr);
        #[cfg(test)]
        tests::FUSED_STEPS.with(|n| n.set(n.get() + 1));
        update_all(
            &c,
            first,
            p.slice_mut(),
            g.slice(),
            m.slice_mut(),
            v.slice_mut(),
        );
        let state = AdamState::new(AdaptiveMomentumState::new(
            time,
            m.into_tensor(),
            v.into_tensor(),
        ));
        (p.into_tensor(), Some(state))
    }

    fn to_device<const D: usize>(state: Self::State<D>, device: &Device) -> Self::State<D> {
        <burn::optim::Adam as Optimizer>::to_device(state, device)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::{Module, Param};
    use burn::nn::{Linear, LinearConfig};
    use burn::optim::GradientsParams;
    use std::cell::Cell;

    thread_local! {
        /// Parameters this thread's `FusedAdam::step` updated on the fused path.
        pub(super) static FUSED_STEPS: Cell<usize> = const { Cell::new(0) };
    }

    /// Deterministic values in [-1, 1) (the device's RNG is shared by tests running at once).
    fn pseudo_random<const D: usize>(shape: [usize; D], seed: u64, device: &Device) -> Tensor<D> {
        let n = shape.iter().product::<usize>();
        let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let values = (0..n)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 40) as f32 / (1u64 << 23) as f32 - 1.0
            })
            .collect::<Vec<f32>>();
        Tensor::from_data(TensorData::new(values, shape), device)
    }

    /// A module with a parameter below and one above the parallel size.
    #[derive(Module, Debug)]
    struct Net {
        small: Linear,
        big: Param<Tensor<2>>,
    }

    fn net(device: &Device) -> Net {
        let mut small = LinearConfig::new(5, 3).init(device);
        small.weight = Param::from_tensor(pseudo_random([5, 3], 1, device));
        small.bias = Some(Param::from_tensor(pseudo_random([3], 2, device)));
        Net {
            small,
            big: Param::from_tensor(pseudo_random([3, 3 * CHUNK + 17], 3, device)),
        }
    }

    fn loss(net: &Net, step: usize, device: &Device) -> Tensor<1> {
        let x = pseudo_random([4, 5], 10 + step as u64, device).mul_scalar(1.0 + step as f32);
        let y = net.small.forward(x).sum();
        // Gradients 1e3·(3b² − 1)/n: of both signs and of all sizes down to 0.
        let b = net.big.val();
        let cubic = b.clone() * b.clone() * b.clone() - b.mul_scalar(1.0);
        (y + cubic.mean().mul_scalar(1e3)).reshape([1])
    }

    fn values(net: &Net) -> Vec<Vec<f32>> {
        let mut out = vec![net.big.val().into_data().try_to_vec::<f32>().unwrap()];
        out.push(
            net.small
                .weight
                .val()
                .into_data()
                .try_to_vec::<f32>()
                .unwrap(),
        );
        out.push(
            net.small
                .bias
                .as_ref()
                .unwrap()
                .val()
                .into_data()
                .try_to_vec::<f32>()
                .unwrap(),
        );
        out
    }

    /// Runs `steps` steps with `opt` (lr changing between steps, as StepLR does).
    fn run(mut opt: ModuleOptimizer, steps: usize) -> (Vec<Vec<f32>>, ModuleOptimizer) {
        let device = Device::flex().autodiff();
        let mut net = net(&device);
        for step in 0..steps {
            let grads = GradientsParams::from_grads(loss(&net, step, &device).backward(), &net);
            let lr = if step < 3 { 1e-2 } else { 3e-3 };
            net = opt.step(lr, net, grads);
        }
        (values(&net), opt)
    }

    fn burn_adam(weight_decay: f32) -> ModuleOptimizer {
        let mut c = AdamConfig::new()
            .with_beta_1(0.9)
            .with_beta_2(0.999)
            .with_epsilon(1e-8);
        if weight_decay > 0.0 {
            c = c.with_weight_decay(Some(burn::optim::decay::WeightDecayConfig::new(
                weight_decay,
            )));
        }
        c.init()
    }

    /// The number of values of `a` and `b` whose bits differ, per parameter.
    fn differing(a: &[Vec<f32>], b: &[Vec<f32>]) -> Vec<usize> {
        a.iter()
            .zip(b)
            .map(|(a, b)| {
                assert_eq!(a.len(), b.len());
                a.iter()
                    .zip(b)
                    .filter(|(a, b)| a.to_bits() != b.to_bits())
                    .count()
            })
            .collect()
    }

    #[test]
    fn fused_adam_equals_burns_adam_bit_for_bit() {
        for weight_decay in [0.0, 0.05] {
            let (burn, _) = run(burn_adam(weight_decay), 6);
            let before = FUSED_STEPS.with(Cell::get);
            let (fused, _) = run(FusedAdam::new(0.9, 0.999, 1e-8, weight_decay).init(), 6);
            // Three parameters (one above the parallel size) on the fused path, six steps.
            assert_eq!(FUSED_STEPS.with(Cell::get) - before, 3 * 6);
            assert_eq!(
                differing(&burn, &fused),
                [0, 0, 0],
                "weight decay {weight_decay}: values that differ, per parameter"
            );
            // The weights moved: the comparison is not of two untouched models.
            let device = Device::flex().autodiff();
            assert_ne!(values(&net(&device))[0], fused[0]);
        }
    }

    #[test]
    fn fused_adam_state_is_burns_and_resumes_either_way() {
        // Three steps with one optimizer, its record loaded into the other, three more: the
        // result is six steps of either.
        let (six, _) = run(burn_adam(0.0), 6);
        let device = Device::flex().autodiff();
        for fused_first in [true, false] {
            let first = if fused_first {
                FusedAdam::new(0.9, 0.999, 1e-8, 0.0).init()
            } else {
                burn_adam(0.0)
            };
            let mut net = net(&device);
            let mut opt = first;
            for step in 0..6 {
                if step == 3 {
                    let record = opt.to_record();
                    opt = if fused_first {
                        burn_adam(0.0)
                    } else {
                        FusedAdam::new(0.9, 0.999, 1e-8, 0.0).init()
                    }
                    .load_record(record);
                }
                let grads = GradientsParams::from_grads(loss(&net, step, &device).backward(), &net);
                let lr = if step < 3 { 1e-2 } else { 3e-3 };
                net = opt.step(lr, net, grads);
            }
            assert_eq!(
                differing(&values(&net), &six),
                [0, 0, 0],
                "fused first: {fused_first}"
            );
        }
    }
}
