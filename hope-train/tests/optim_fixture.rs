//! hope-train's optimizer and schedule against PyTorch (`fixtures/optim.json`, made by
//! `fixtures/gen_optim.py` with torch 2.15): StepLR stepped once per epoch, exactly; Adam with
//! PyTorch's defaults, step for step, to float32 rounding.

use hope_model::burn::module::Param;
use hope_model::burn::nn::{Linear, LinearConfig};
use hope_model::burn::optim::GradientsParams;
use hope_model::burn::prelude::*;
use hope_train::config::AdamSettings;
use hope_train::loss::mse;
use hope_train::schedule::StepLr;
use serde_json::Value;

fn fixture() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/optim.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn floats(v: &Value) -> Vec<f32> {
    match v {
        Value::Array(a) => a.iter().flat_map(floats).collect(),
        Value::Number(n) => vec![n.as_f64().unwrap() as f32],
        _ => panic!("not a number array: {v}"),
    }
}

/// `[out][in]` (PyTorch) → `[in, out]` (Burn's Linear).
fn transposed(v: &Value, rows: usize, cols: usize) -> Vec<f32> {
    let w = floats(v);
    (0..cols)
        .flat_map(|c| (0..rows).map(move |r| (r, c)))
        .map(|(r, c)| w[r * cols + c])
        .collect()
}

#[test]
fn step_lr_per_epoch_equals_pytorch_exactly() {
    let f = fixture();
    let official = StepLr::new(100, 0.9);
    for (epoch, lr) in f["official_schedule"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
    {
        assert_eq!(
            official.lr(1e-3, epoch),
            lr.as_f64().unwrap(),
            "epoch {epoch}"
        );
    }
    let small = StepLr::new(2, 0.5);
    for (epoch, lr) in f["epoch_lr"].as_array().unwrap().iter().enumerate() {
        assert_eq!(small.lr(0.1, epoch), lr.as_f64().unwrap());
    }
}

#[test]
fn adam_steps_equal_pytorch() {
    let f = fixture();
    let dev = Device::flex().autodiff();
    let (i, o) = (3, 2);
    let mut linear: Linear = LinearConfig::new(i, o).init(&dev);
    let w0 = transposed(&f["weight0"], o, i);
    linear.weight = Param::from_tensor(Tensor::from_data(TensorData::new(w0, [i, o]), &dev));
    linear.bias = Some(Param::from_tensor(Tensor::from_data(
        TensorData::new(floats(&f["bias0"]), [o]),
        &dev,
    )));
    let x = floats(&f["x"]);
    let y = floats(&f["y"]);
    let batch = |v: &[f32], b: usize, width: usize| {
        Tensor::<3>::from_data(
            TensorData::new(
                v[b * 4 * width..(b + 1) * 4 * width].to_vec(),
                [1, 4, width],
            ),
            &dev,
        )
    };
    let schedule = StepLr::new(2, 0.5);
    let mut opt = AdamSettings::new(0.1).init();
    let (losses, weights, biases) = (
        f["losses"].as_array().unwrap(),
        f["weights"].as_array().unwrap(),
        f["biases"].as_array().unwrap(),
    );
    let mut step = 0;
    for epoch in 0..5 {
        let lr = schedule.lr(0.1, epoch);
        for b in 0..2 {
            let loss = mse(linear.forward(batch(&x, b, 3)), batch(&y, b, 2));
            let value = loss.clone().into_scalar::<f32>();
            let expected = losses[step].as_f64().unwrap() as f32;
            assert!(
                (value - expected).abs() <= 1e-5 * expected.abs(),
                "step {step}: loss {value} vs {expected}"
            );
            let grads = loss.backward();
            if step == 0 {
                let g = linear.weight.val().grad(&grads).unwrap();
                let g: Vec<f32> = g.into_data().try_to_vec().unwrap();
                let expected = transposed(&f["grads_first_step"]["weight"], o, i);
                for (a, e) in g.iter().zip(&expected) {
                    assert!((a - e).abs() <= 1e-6, "first gradient {a} vs {e}");
                }
            }
            let grads = GradientsParams::from_grads(grads, &linear);
            linear = opt.step(lr, linear, grads);
            let w: Vec<f32> = linear.weight.val().into_data().try_to_vec().unwrap();
            let bias: Vec<f32> = linear
                .bias
                .as_ref()
                .unwrap()
                .val()
                .into_data()
                .try_to_vec()
                .unwrap();
            let ew = transposed(&weights[step], o, i);
            let eb = floats(&biases[step]);
            for (a, e) in w.iter().chain(&bias).zip(ew.iter().chain(&eb)) {
                // Adam in float32: PyTorch folds the bias corrections in float64, Burn in
                // float32; a few ulps of a parameter of magnitude ~0.5.
                assert!(
                    (a - e).abs() <= 2e-6,
                    "step {step}: parameter {a} vs PyTorch {e}"
                );
            }
            step += 1;
        }
    }
    assert_eq!(step, 10);
}
