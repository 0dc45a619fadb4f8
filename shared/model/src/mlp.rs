//! Dense ReLU networks: parameters, Xavier initialisation, forward and forward + backward passes
//! on row-major f32 batches, and the Adam optimiser.
//!
//! All buffers live in a [`Workspace`] sized once for a maximum batch; the passes allocate nothing
//! (the matrix product itself keeps its packing buffer as `gemm` does, see `linalg`).

use crate::kernel::{Kernel, PackedLayer, padded_width};
use crate::linalg::{MatRef, matmul};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Layer widths of a network: input, hidden layers (ReLU), output (linear).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct MlpShape {
    pub input: usize,
    pub hidden: Vec<usize>,
    pub output: usize,
}

impl MlpShape {
    pub fn new(input: usize, hidden: Vec<usize>, output: usize) -> Self {
        Self { input, hidden, output }
    }

    /// `[input, hidden…, output]`.
    pub fn widths(&self) -> Vec<usize> {
        self.width_iter().collect()
    }

    /// [`Self::widths`] without collecting them: the forward passes check their workspace with it
    /// on every call, which must not allocate.
    pub fn width_iter(&self) -> impl Iterator<Item = usize> + '_ {
        std::iter::once(self.input).chain(self.hidden.iter().copied()).chain(std::iter::once(self.output))
    }

    pub fn layers(&self) -> usize {
        self.hidden.len() + 1
    }

    /// Weights and biases of every layer.
    pub fn parameter_count(&self) -> usize {
        self.widths().windows(2).map(|w| w[0] * w[1] + w[1]).sum()
    }

    /// Multiply-adds of one forward pass of one row.
    pub fn multiply_adds(&self) -> usize {
        self.widths().windows(2).map(|w| w[0] * w[1]).sum()
    }

    /// Every width must be positive.
    pub fn validate(&self) -> Result<(), String> {
        if self.input == 0 || self.output == 0 {
            return Err(format!("network input ({}) and output ({}) widths must be positive", self.input, self.output));
        }
        if let Some(i) = self.hidden.iter().position(|&w| w == 0) {
            return Err(format!("hidden layer {i} has width 0"));
        }
        Ok(())
    }
}

/// Where one layer's parameters sit in the flat parameter vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct LayerSpan {
    inputs: usize,
    outputs: usize,
    /// Offset of the row-major `inputs × outputs` weight matrix; the `outputs` biases follow it.
    offset: usize,
}

impl LayerSpan {
    fn weights<'a>(&self, params: &'a [f32]) -> &'a [f32] {
        &params[self.offset..self.offset + self.inputs * self.outputs]
    }
    fn biases<'a>(&self, params: &'a [f32]) -> &'a [f32] {
        let start = self.offset + self.inputs * self.outputs;
        &params[start..start + self.outputs]
    }
}

fn spans(shape: &MlpShape) -> Vec<LayerSpan> {
    let mut offset = 0;
    shape
        .widths()
        .windows(2)
        .map(|w| {
            let span = LayerSpan { inputs: w[0], outputs: w[1], offset };
            offset += w[0] * w[1] + w[1];
            span
        })
        .collect()
}

/// One network: a flat parameter vector (per layer: row-major `in × out` weights, then `out` biases).
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    shape: MlpShape,
    spans: Vec<LayerSpan>,
    params: Vec<f32>,
}

impl Mlp {
    /// Xavier (Glorot) uniform weights, U(±√(6 / (in + out))), and zero biases (as Glorot & Bengio;
    /// a bias has no fan-in/fan-out of its own), drawn from `rng` in layer order.
    pub fn xavier(shape: MlpShape, rng: &mut ChaCha8Rng) -> Self {
        let spans = spans(&shape);
        let mut params = vec![0.0f32; shape.parameter_count()];
        for span in &spans {
            let limit = (6.0 / (span.inputs + span.outputs) as f64).sqrt() as f32;
            for w in &mut params[span.offset..span.offset + span.inputs * span.outputs] {
                *w = rng.random_range(-limit..=limit);
            }
        }
        Self { shape, spans, params }
    }

    /// A network with the given parameters; `None` if their count does not fit the shape.
    pub fn from_parameters(shape: MlpShape, params: Vec<f32>) -> Option<Self> {
        (shape.validate().is_ok() && params.len() == shape.parameter_count()).then(|| Self {
            spans: spans(&shape),
            shape,
            params,
        })
    }

    pub fn shape(&self) -> &MlpShape {
        &self.shape
    }
    pub fn parameters(&self) -> &[f32] {
        &self.params
    }
    pub fn parameters_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// Forward pass of `batch` rows of `input` (row-major `batch × input`); returns the output rows
    /// (row-major `batch × output`), which live in `ws`.
    pub fn forward<'w>(&self, input: &[f32], batch: usize, ws: &'w mut Workspace) -> &'w [f32] {
        self.check(input, batch, ws);
        for (l, span) in self.spans.iter().enumerate() {
            let (done, rest) = ws.activations.split_at_mut(l);
            let x = if l == 0 { &input[..batch * span.inputs] } else { &done[l - 1][..batch * span.inputs] };
            let y = &mut rest[0][..batch * span.outputs];
            matmul(
                y,
                MatRef::row_major(x, batch, span.inputs),
                MatRef::row_major(span.weights(&self.params), span.inputs, span.outputs),
                false,
            );
            add_bias(y, span.biases(&self.params), l + 1 < self.spans.len());
        }
        &ws.activations[self.spans.len() - 1][..batch * self.shape.output]
    }

    /// This network's layers packed for inference by [`PackedMlp`] (the rollouts' path on x86-64
    /// CPUs). The last `shared_inputs` inputs (< input) are the same in every row of a batch (a
    /// rollout step's environment): [`PackedMlp::forward`] folds their product into the first
    /// layer's bias once per batch instead of multiplying them row by row.
    pub fn packed(&self, shared_inputs: usize) -> PackedMlp {
        assert!(
            shared_inputs < self.shape.input,
            "{shared_inputs} shared inputs leave none of {} per row",
            self.shape.input
        );
        let first = self.spans[0];
        let own = first.inputs - shared_inputs;
        let weights = first.weights(&self.params);
        let mut layers =
            vec![PackedLayer::pack(&weights[..own * first.outputs], first.biases(&self.params), own, first.outputs)];
        layers.extend(self.spans[1..].iter().map(|span| {
            PackedLayer::pack(span.weights(&self.params), span.biases(&self.params), span.inputs, span.outputs)
        }));
        PackedMlp {
            shape: self.shape.clone(),
            layers,
            shared_weights: weights[own * first.outputs..].to_vec(),
            kernel: Kernel::best(),
        }
    }

    /// Forward and backward pass of the loss ε = (1/B) Σ_rows ½‖y − target‖² (the paper's training
    /// objective). Leaves dε/dθ in `ws.gradient()` and returns ε (summed in f64, in row order).
    pub fn forward_backward(&self, input: &[f32], target: &[f32], batch: usize, ws: &mut Workspace) -> f64 {
        assert!(ws.deltas.len() == self.spans.len(), "workspace was made for inference only");
        self.forward(input, batch, ws);
        let last = self.spans.len() - 1;
        let out_width = self.shape.output;
        let target = &target[..batch * out_width];
        let scale = 1.0 / batch as f32;
        let mut loss = 0.0f64;
        {
            let y = &ws.activations[last][..batch * out_width];
            let d = &mut ws.deltas[last][..batch * out_width];
            for ((d, &y), &t) in d.iter_mut().zip(y).zip(target) {
                let e = y - t;
                loss += 0.5 * (e as f64) * (e as f64);
                *d = e * scale;
            }
        }
        self.backward_delta(input, batch, ws, None);
        loss / batch as f64
    }

    /// The backward pass of any loss of the output: `output_gradient` (row-major `batch × output`)
    /// is dL/dy of the rows [`Mlp::forward`] last computed in `ws` from `input`; leaves dL/dθ in
    /// `ws.gradient()`. Losses other than the squared error (a policy's surrogate, a value head's)
    /// compute their dL/dy from the forward output themselves.
    pub fn backward(&self, input: &[f32], output_gradient: &[f32], batch: usize, ws: &mut Workspace) {
        let n = batch * self.shape.output;
        self.output_delta_mut(batch, ws).copy_from_slice(&output_gradient[..n]);
        self.backward_delta(input, batch, ws, None);
    }

    /// The output rows of the last [`Self::forward`] on `ws` (`batch × output`).
    pub fn output<'w>(&self, batch: usize, ws: &'w Workspace) -> &'w [f32] {
        &ws.activations[self.spans.len() - 1][..batch * self.shape.output]
    }

    /// Where the caller puts dε/dy of the output rows before [`Self::backward_delta`] (`batch × output`).
    pub fn output_delta_mut<'w>(&self, batch: usize, ws: &'w mut Workspace) -> &'w mut [f32] {
        assert!(ws.deltas.len() == self.spans.len(), "workspace was made for inference only");
        &mut ws.deltas[self.spans.len() - 1][..batch * self.shape.output]
    }

    /// Backward pass of the last [`Self::forward`] of `input` on `ws`, from the output δ in
    /// [`Self::output_delta_mut`]: writes dε/dθ into `ws.gradient()` and, if asked, dε/dinput
    /// (`batch × input`) into `input_delta` (what a multi-step loss feeds back through the state).
    pub fn backward_delta(&self, input: &[f32], batch: usize, ws: &mut Workspace, input_delta: Option<&mut [f32]>) {
        assert!(ws.deltas.len() == self.spans.len(), "workspace was made for inference only");
        self.check(input, batch, ws);
        for (l, span) in self.spans.iter().enumerate().rev() {
            let x = if l == 0 { &input[..batch * span.inputs] } else { &ws.activations[l - 1][..batch * span.inputs] };
            let (deltas_below, deltas_here) = ws.deltas.split_at_mut(l);
            let delta = &deltas_here[0][..batch * span.outputs];
            let grad = &mut ws.gradient[span.offset..span.offset + span.inputs * span.outputs + span.outputs];
            let (grad_w, grad_b) = grad.split_at_mut(span.inputs * span.outputs);
            // dW = xᵀ · δ
            matmul(
                grad_w,
                MatRef::transposed(x, span.inputs, batch),
                MatRef::row_major(delta, batch, span.outputs),
                false,
            );
            // db = Σ_rows δ, in row order.
            grad_b.copy_from_slice(&delta[..span.outputs]);
            for row in delta.chunks_exact(span.outputs).skip(1) {
                for (g, &d) in grad_b.iter_mut().zip(row) {
                    *g += d;
                }
            }
            let weights_t = MatRef::transposed(span.weights(&self.params), span.outputs, span.inputs);
            if l > 0 {
                // δ_below = (δ · Wᵀ) ⊙ relu'(a_below); a ReLU output is positive exactly where its
                // derivative is 1.
                let below = &mut deltas_below[l - 1][..batch * span.inputs];
                matmul(below, MatRef::row_major(delta, batch, span.outputs), weights_t, false);
                for (d, &a) in below.iter_mut().zip(&ws.activations[l - 1][..batch * span.inputs]) {
                    if a <= 0.0 {
                        *d = 0.0;
                    }
                }
            }
        }
        if let Some(out) = input_delta {
            let span = &self.spans[0];
            let delta = &ws.deltas[0][..batch * span.outputs];
            let weights_t = MatRef::transposed(span.weights(&self.params), span.outputs, span.inputs);
            matmul(&mut out[..batch * span.inputs], MatRef::row_major(delta, batch, span.outputs), weights_t, false);
        }
    }

    /// Multiplies the last layer's weights and biases by `factor` (a policy head starts near zero,
    /// as Stable-Baselines3 initialises its action layer with gain 0.01).
    pub fn scale_output_layer(&mut self, factor: f32) {
        let span = self.spans[self.spans.len() - 1];
        for p in &mut self.params[span.offset..span.offset + span.inputs * span.outputs + span.outputs] {
            *p *= factor;
        }
    }

    fn check(&self, input: &[f32], batch: usize, ws: &Workspace) {
        check_forward(&self.shape, input, batch, ws);
    }
}

/// The preconditions of a forward pass of `batch` rows of `input` through a network of `shape`
/// in `ws` (the same for the packed network).
fn check_forward(shape: &MlpShape, input: &[f32], batch: usize, ws: &Workspace) {
    assert!(batch <= ws.max_batch, "batch of {batch} rows exceeds the workspace's {}", ws.max_batch);
    assert!(ws.widths.iter().copied().eq(shape.width_iter()), "workspace was made for another network shape");
    assert!(input.len() >= batch * shape.input, "input holds {} values, needs {}", input.len(), batch * shape.input);
}

/// An [`Mlp`]'s layers packed once for [`PackedLayer`]'s kernel: inference only, the same
/// function as [`Mlp::forward`] up to rounding (the bias is the first term of each sum, and the
/// SIMD kernels fuse each multiply-add).
#[derive(Debug, Clone, PartialEq)]
pub struct PackedMlp {
    shape: MlpShape,
    /// The first layer covers the inputs of each row only; the others are whole.
    layers: Vec<PackedLayer>,
    /// Row-major `shared inputs × first hidden width`: the first layer's weights of the inputs
    /// every row shares.
    shared_weights: Vec<f32>,
    /// [`Kernel::best`] unless a bench or test chose another ([`Self::on`]).
    kernel: Kernel,
}

impl PackedMlp {
    /// The same network multiplied by `kernel` (which the CPU must have: [`Kernel::available`];
    /// each layer's product checks it); for the benches and tests that compare the kernels.
    pub fn on(mut self, kernel: Kernel) -> Self {
        self.kernel = kernel;
        self
    }

    /// Forward pass of `batch` rows of `input` (row-major `batch × input`) into the buffers of
    /// `ws` (made for this shape); returns the output rows (row-major `batch × output`). The
    /// shared inputs (see [`Mlp::packed`]) are read from the first row alone.
    pub fn forward<'w>(&self, input: &[f32], batch: usize, ws: &'w mut Workspace) -> &'w [f32] {
        check_forward(&self.shape, input, batch, ws);
        if batch == 0 {
            return &ws.activations[self.layers.len() - 1][..0];
        }
        let first = &self.layers[0];
        let n = first.outputs();
        // b + Σ_p e_p W_p over the shared inputs e, in input order, once for the whole batch.
        let fold = &mut ws.fold[..first.padded_bias().len()];
        fold.copy_from_slice(first.padded_bias());
        for (&e, w) in input[first.inputs()..self.shape.input].iter().zip(self.shared_weights.chunks_exact(n)) {
            for (f, &w) in fold.iter_mut().zip(w) {
                *f += e * w;
            }
        }
        first.forward_with(
            self.kernel,
            input,
            self.shape.input,
            fold,
            batch,
            &mut ws.activations[0][..batch * n],
            true,
        );
        let last = self.layers.len() - 1;
        for (l, layer) in self.layers.iter().enumerate().skip(1) {
            let (done, rest) = ws.activations.split_at_mut(l);
            let x = &done[l - 1][..batch * layer.inputs()];
            layer.forward_on(self.kernel, x, batch, &mut rest[0][..batch * layer.outputs()], l < last);
        }
        &ws.activations[last][..batch * self.shape.output]
    }
}

/// Adds the bias to every row and, for hidden layers, applies ReLU, in one pass over the output.
fn add_bias(y: &mut [f32], bias: &[f32], relu: bool) {
    for row in y.chunks_exact_mut(bias.len()) {
        if relu {
            for (v, &b) in row.iter_mut().zip(bias) {
                *v = (*v + b).max(0.0);
            }
        } else {
            for (v, &b) in row.iter_mut().zip(bias) {
                *v += b;
            }
        }
    }
}

/// Buffers of a forward (and optionally backward) pass for batches of up to `max_batch` rows.
#[derive(Debug, Clone)]
pub struct Workspace {
    max_batch: usize,
    widths: Vec<usize>,
    /// Output of every layer (after ReLU for hidden layers).
    activations: Vec<Vec<f32>>,
    /// dε/d(pre-activation) of every layer (training only).
    deltas: Vec<Vec<f32>>,
    /// dε/dθ, laid out like the parameters (training only).
    gradient: Vec<f32>,
    /// The first layer's bias with the shared inputs folded in ([`PackedMlp::forward`]).
    fold: Vec<f32>,
}

impl Workspace {
    /// Buffers for inference only.
    pub fn for_inference(shape: &MlpShape, max_batch: usize) -> Self {
        let widths = shape.widths();
        let activations = widths[1..].iter().map(|&w| vec![0.0; w * max_batch]).collect();
        let fold = vec![0.0; padded_width(widths[1])];
        Self { max_batch, widths, activations, deltas: Vec::new(), gradient: Vec::new(), fold }
    }

    /// Buffers for training (forward + backward).
    pub fn for_training(shape: &MlpShape, max_batch: usize) -> Self {
        let mut ws = Self::for_inference(shape, max_batch);
        ws.deltas = ws.widths[1..].iter().map(|&w| vec![0.0; w * max_batch]).collect();
        ws.gradient = vec![0.0; shape.parameter_count()];
        ws
    }

    pub fn max_batch(&self) -> usize {
        self.max_batch
    }

    /// The gradient left by the last [`Mlp::forward_backward`] or [`Mlp::backward`].
    pub fn gradient(&self) -> &[f32] {
        &self.gradient
    }

    /// The gradient, to scale (gradient-norm clipping) before the optimiser step.
    pub fn gradient_mut(&mut self) -> &mut [f32] {
        &mut self.gradient
    }
}

/// Adam hyper-parameters (Kingma & Ba; the paper's learning rate 1e-3 with the usual β and ε).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    pub learning_rate: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub epsilon: f32,
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self { learning_rate: 1e-3, beta1: 0.9, beta2: 0.999, epsilon: 1e-8 }
    }
}

/// Adam's moment estimates for one network.
#[derive(Debug, Clone)]
pub struct Adam {
    config: AdamConfig,
    first: Vec<f32>,
    second: Vec<f32>,
    steps: u32,
}

impl Adam {
    pub fn new(config: AdamConfig, parameters: usize) -> Self {
        Self { config, first: vec![0.0; parameters], second: vec![0.0; parameters], steps: 0 }
    }

    /// One update θ ← θ − lr · m̂ / (√v̂ + ε) with bias-corrected moments.
    pub fn step(&mut self, params: &mut [f32], gradient: &[f32]) {
        assert_eq!(params.len(), self.first.len(), "optimiser made for another parameter count");
        self.steps += 1;
        let AdamConfig { learning_rate, beta1, beta2, epsilon } = self.config;
        let correction1 = (1.0 - (beta1 as f64).powi(self.steps as i32)) as f32;
        let correction2 = (1.0 - (beta2 as f64).powi(self.steps as i32)) as f32;
        let step_size = learning_rate / correction1;
        let inv_correction2 = 1.0 / correction2;
        for (((p, &g), m), v) in params.iter_mut().zip(gradient).zip(&mut self.first).zip(&mut self.second) {
            *m = beta1 * *m + (1.0 - beta1) * g;
            *v = beta2 * *v + (1.0 - beta2) * g * g;
            *p -= step_size * *m / ((*v * inv_correction2).sqrt() + epsilon);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn loss_f64(mlp: &Mlp, x: &[f32], t: &[f32], batch: usize, params: &[f64]) -> f64 {
        // An independent f64 reference forward pass over the same parameter layout.
        let mut act: Vec<f64> = x[..batch * mlp.shape.input].iter().map(|&v| v as f64).collect();
        for (l, span) in mlp.spans.iter().enumerate() {
            let mut out = vec![0.0f64; batch * span.outputs];
            for r in 0..batch {
                for o in 0..span.outputs {
                    let mut s = params[span.offset + span.inputs * span.outputs + o];
                    for i in 0..span.inputs {
                        s += act[r * span.inputs + i] * params[span.offset + i * span.outputs + o];
                    }
                    out[r * span.outputs + o] = if l + 1 < mlp.spans.len() { s.max(0.0) } else { s };
                }
            }
            act = out;
        }
        act.iter().zip(t).map(|(&y, &t)| 0.5 * (y - t as f64).powi(2)).sum::<f64>() / batch as f64
    }

    #[test]
    fn backward_pass_matches_finite_differences() {
        let shape = MlpShape::new(6, vec![9, 7], 4);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut mlp = Mlp::xavier(shape.clone(), &mut rng);
        // Non-zero biases so their gradients are exercised away from the ReLU kinks' symmetry.
        for span in mlp.spans.clone() {
            for b in &mut mlp.params[span.offset + span.inputs * span.outputs..][..span.outputs] {
                *b = rng.random_range(-0.3..0.3);
            }
        }
        let batch = 5;
        let x: Vec<f32> = (0..batch * 6).map(|_| rng.random_range(-1.5..1.5)).collect();
        let t: Vec<f32> = (0..batch * 4).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut ws = Workspace::for_training(&shape, 8);
        let loss = mlp.forward_backward(&x, &t, batch, &mut ws);
        let params64: Vec<f64> = mlp.params.iter().map(|&p| p as f64).collect();
        assert!((loss - loss_f64(&mlp, &x, &t, batch, &params64)).abs() < 1e-5);
        let h = 1e-6;
        let mut worst = 0.0f64;
        for i in 0..params64.len() {
            let mut plus = params64.clone();
            plus[i] += h;
            let mut minus = params64.clone();
            minus[i] -= h;
            let numeric = (loss_f64(&mlp, &x, &t, batch, &plus) - loss_f64(&mlp, &x, &t, batch, &minus)) / (2.0 * h);
            let analytic = ws.gradient()[i] as f64;
            let err = (numeric - analytic).abs() / (1e-3 + numeric.abs().max(analytic.abs()));
            worst = worst.max(err);
            assert!(err < 2e-3, "parameter {i}: analytic {analytic} vs numeric {numeric}");
        }
        assert!(worst.is_finite());
    }

    #[test]
    fn backward_from_an_output_gradient_is_the_squared_error_gradient() {
        // dε/dy of ε = (1/B) Σ ½‖y − t‖² is (y − t)/B: `backward` given it must reproduce
        // `forward_backward` bit for bit.
        let shape = MlpShape::new(4, vec![8], 3);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mlp = Mlp::xavier(shape.clone(), &mut rng);
        let batch = 6;
        let x: Vec<f32> = (0..batch * 4).map(|_| rng.random_range(-1.0..1.0)).collect();
        let t: Vec<f32> = (0..batch * 3).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut ws = Workspace::for_training(&shape, batch);
        mlp.forward_backward(&x, &t, batch, &mut ws);
        let expected = ws.gradient().to_vec();
        let y = mlp.forward(&x, batch, &mut ws).to_vec();
        let dy: Vec<f32> = y.iter().zip(&t).map(|(y, t)| (y - t) * (1.0 / batch as f32)).collect();
        mlp.backward(&x, &dy, batch, &mut ws);
        assert_eq!(ws.gradient(), &expected[..]);
    }

    #[test]
    fn forward_is_bias_relu_and_linear_output() {
        // 1 → 2 → 1 by hand: hidden = relu(x·[1, −1] + [0, 0.5]), y = hidden·[2, 3] + 1.
        let shape = MlpShape::new(1, vec![2], 1);
        let mlp = Mlp::from_parameters(shape.clone(), vec![1.0, -1.0, 0.0, 0.5, 2.0, 3.0, 1.0]).unwrap();
        let mut ws = Workspace::for_inference(&shape, 3);
        let y = mlp.forward(&[2.0, -2.0, 0.25], 3, &mut ws);
        // x = 2: h = [2, 0] → 5; x = −2: h = [0, 2.5] → 8.5; x = 0.25: h = [0.25, 0.25] → 2.25.
        assert_eq!(y, &[5.0, 8.5, 2.25]);
        assert!(Mlp::from_parameters(shape, vec![0.0; 3]).is_none());
    }

    #[test]
    fn the_packed_network_is_the_network_with_the_shared_inputs_folded_into_the_bias() {
        let shape = MlpShape::new(47, vec![200, 200], 25);
        let mlp = Mlp::xavier(shape.clone(), &mut ChaCha8Rng::seed_from_u64(3));
        let rows = 13;
        let mut input: Vec<f32> = (0..rows * 47).map(|i| ((i * 7 % 23) as f32 - 11.0) / 6.0).collect();
        let shared: Vec<f32> = (0..12).map(|i| (i as f32 - 5.0) / 4.0).collect();
        for row in input.chunks_exact_mut(47) {
            row[35..].copy_from_slice(&shared);
        }
        let mut ws = Workspace::for_inference(&shape, rows);
        let want = mlp.forward(&input, rows, &mut ws).to_vec();
        for tail in [0, 12] {
            let packed = mlp.packed(tail);
            let got = packed.forward(&input, rows, &mut ws);
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!((g - w).abs() <= 1e-4 * (1.0 + w.abs()), "shared {tail}, [{i}]: {g} vs {w}");
            }
            // One row alone gives the same bits as in the batch (rollouts' determinism).
            let alone = packed.forward(&input[5 * 47..6 * 47], 1, &mut ws).to_vec();
            assert_eq!(alone, packed.forward(&input, rows, &mut ws)[5 * 25..6 * 25]);
            // Every SIMD kernel this CPU has gives the network's bits of the best one: a recording
            // replays alike on AVX-512 and AVX2 CPUs.
            let best = packed.forward(&input, rows, &mut ws).to_vec();
            for kernel in [Kernel::Avx512, Kernel::Avx2].into_iter().filter(|k| k.available()) {
                let on = packed.clone().on(kernel);
                assert_eq!(on.forward(&input, rows, &mut ws), &best[..], "shared {tail}, {}", kernel.name());
            }
        }
    }

    #[test]
    fn xavier_respects_the_glorot_limit_and_the_seed() {
        let shape = MlpShape::new(47, vec![200, 200], 25);
        let a = Mlp::xavier(shape.clone(), &mut ChaCha8Rng::seed_from_u64(1));
        let b = Mlp::xavier(shape.clone(), &mut ChaCha8Rng::seed_from_u64(1));
        let c = Mlp::xavier(shape.clone(), &mut ChaCha8Rng::seed_from_u64(2));
        assert_eq!(a, b);
        assert_ne!(a, c);
        let first = &a.spans[0];
        let limit = (6.0f32 / (47.0 + 200.0)).sqrt();
        let w = first.weights(&a.params);
        assert!(w.iter().all(|v| v.abs() <= limit));
        // Uniform on ±limit has variance limit²/3; 9,400 draws land within a few percent.
        let var = w.iter().map(|v| (v * v) as f64).sum::<f64>() / w.len() as f64;
        assert!((var / (limit as f64 * limit as f64 / 3.0) - 1.0).abs() < 0.05, "variance {var}");
        assert!(first.biases(&a.params).iter().all(|&b| b == 0.0));
        assert_eq!(shape.parameter_count(), 47 * 200 + 200 + 200 * 200 + 200 + 200 * 25 + 25);
    }

    #[test]
    fn adam_minimises_a_quadratic() {
        // f(θ) = ½‖θ − c‖²: gradient θ − c.
        let c = [3.0f32, -2.0, 0.5];
        let mut theta = [0.0f32; 3];
        let mut adam = Adam::new(AdamConfig { learning_rate: 0.05, ..AdamConfig::default() }, 3);
        for _ in 0..2000 {
            let g: Vec<f32> = theta.iter().zip(&c).map(|(t, c)| t - c).collect();
            adam.step(&mut theta, &g);
        }
        for (t, c) in theta.iter().zip(&c) {
            assert!((t - c).abs() < 1e-2, "{t} vs {c}");
        }
        // The first step of Adam moves every parameter by the learning rate (m̂/√v̂ = ±1).
        let mut p = [1.0f32, 1.0];
        Adam::new(AdamConfig::default(), 2).step(&mut p, &[0.5, -4.0]);
        assert!((p[0] - (1.0 - 1e-3)).abs() < 1e-7 && (p[1] - (1.0 + 1e-3)).abs() < 1e-7, "{p:?}");
    }
}
