//! Every ablation variant of the paper (Tables 1–3) trains: a few Adam steps on one fixed batch
//! lower the loss, on Burn's autodiff device, with the presets' optimizer.

use hope_model::adjacency::AdjacencyInit;
use hope_model::burn::module::Module;
use hope_model::burn::nn::loss::{MseLoss, Reduction};
use hope_model::burn::optim::GradientsParams;
use hope_model::burn::prelude::*;
use hope_model::burn::tensor::Distribution;
use hope_model::graph_net::GraphNetConfig;
use hope_model::graph_unet::GraphUNetConfig;
use hope_model::hopenet::HopeNetConfig;
use hope_model::lifter::{Lifter, LifterConfig};
use hope_model::mlp::FullyConnectedConfig;
use hope_model::node_pool::Pooling;
use hope_train::config::AdamSettings;

const STEPS: usize = 20;
/// The paper's initial learning rate.
const LEARNING_RATE: f64 = 1e-3;

/// Loss before the first and after the last of `STEPS` Adam steps.
fn train<M: Module>(mut model: M, forward: impl Fn(&M) -> Tensor<1>) -> (f32, f32, M) {
    // The presets' Adam: PyTorch's defaults (ε 1e-8).
    let mut opt = AdamSettings::new(LEARNING_RATE).init();
    let first = forward(&model).into_scalar::<f32>();
    for _ in 0..STEPS {
        let loss = forward(&model);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = opt.step(LEARNING_RATE, model, grads);
    }
    let last = forward(&model).into_scalar::<f32>();
    (first, last, model)
}

fn lifters() -> Vec<(String, LifterConfig)> {
    let mut out = vec![
        (
            "fully connected".to_string(),
            LifterConfig::FullyConnected(FullyConnectedConfig::new().with_hidden(64)),
        ),
        (
            "graph conv".to_string(),
            LifterConfig::GraphConv(GraphNetConfig::new(2, 3)),
        ),
    ];
    for pooling in [Pooling::Trainable, Pooling::Fixed, Pooling::GPool] {
        out.push((
            format!("graph u-net {pooling:?}"),
            LifterConfig::GraphUNet(GraphUNetConfig::new().with_pooling(pooling)),
        ));
    }
    for init in [
        AdjacencyInit::Ones,
        AdjacencyInit::Random,
        AdjacencyInit::Skeleton,
        AdjacencyInit::Identity,
    ] {
        out.push((
            format!("graph u-net {init:?}"),
            LifterConfig::GraphUNet(GraphUNetConfig::new().with_adjacency(init)),
        ));
        out.push((
            format!("graph conv {init:?}"),
            LifterConfig::GraphConv(GraphNetConfig::new(2, 3).with_adjacency(init)),
        ));
    }
    out
}

#[test]
fn every_lifter_variant_trains() {
    let dev = Device::flex().autodiff();
    dev.seed(5);
    let x = Tensor::<3>::random([8, 29, 2], Distribution::Normal(0.0, 1.0), &dev);
    let y = Tensor::<3>::random([8, 29, 3], Distribution::Normal(0.0, 1.0), &dev);
    for (name, config) in lifters() {
        let model = config.init(&dev);
        let (first, last, _) = train(model, |m: &Lifter| {
            MseLoss::new().forward(m.forward(x.clone()), y.clone(), Reduction::Mean)
        });
        assert!(
            last.is_finite() && last < first,
            "{name}: loss {first} -> {last}"
        );
    }
}

/// With the official normalisation an all-zero adjacency has degree ε, so the first Adam step
/// pushes some column sums below zero and `(Σ + ε)^-½` is NaN from then on. PyTorch does the same
/// with the official `GraphUNet` (`hope-model/tests/fixtures/parity/check_zeros_init.py`, torch 2.15: a
/// finite first loss, then NaN, at lr 1e-2, 1e-3 and 1e-4) — the paper's Table 3 reports this
/// initialisation as a failure (92805 mm).
/// The variant still runs: its first loss and gradients are finite.
#[test]
fn zeros_initialisation_diverges_as_in_pytorch() {
    let dev = Device::flex().autodiff();
    dev.seed(5);
    let x = Tensor::<3>::random([8, 29, 2], Distribution::Normal(0.0, 1.0), &dev);
    let y = Tensor::<3>::random([8, 29, 3], Distribution::Normal(0.0, 1.0), &dev);
    for config in [
        LifterConfig::GraphUNet(GraphUNetConfig::new().with_adjacency(AdjacencyInit::Zeros)),
        LifterConfig::GraphConv(GraphNetConfig::new(2, 3).with_adjacency(AdjacencyInit::Zeros)),
    ] {
        let (first, last, _) = train(config.init(&dev), |m: &Lifter| {
            MseLoss::new().forward(m.forward(x.clone()), y.clone(), Reduction::Mean)
        });
        assert!(first.is_finite(), "{config:?}: first loss {first}");
        assert!(
            last.is_nan(),
            "{config:?}: expected NaN after training, got {last}"
        );
    }
}

#[test]
fn fixed_pooling_stays_fixed_while_the_rest_learns() {
    let dev = Device::flex().autodiff();
    dev.seed(6);
    let x = Tensor::<3>::random([4, 29, 2], Distribution::Normal(0.0, 1.0), &dev);
    let y = Tensor::<3>::random([4, 29, 3], Distribution::Normal(0.0, 1.0), &dev);
    let net = GraphUNetConfig::new()
        .with_pooling(Pooling::Fixed)
        .init(&dev);
    let pool_before = net.pool1.as_ref().unwrap().fc.weight.val().into_data();
    let a_before = net.a_0.val().into_data();
    let (_, _, net) = train(net, |m| {
        MseLoss::new().forward(m.forward(x.clone()), y.clone(), Reduction::Mean)
    });
    assert_eq!(net.pool1.unwrap().fc.weight.val().into_data(), pool_before);
    assert_ne!(
        net.a_0.val().into_data(),
        a_before,
        "the adjacency is trained"
    );
}

#[test]
fn hopenet_trains_with_the_three_part_loss() {
    let dev = Device::flex().autodiff();
    dev.seed(7);
    // Small images keep the test fast; the encoder is size-agnostic.
    let images = Tensor::<4>::random([2, 3, 64, 64], Distribution::Default, &dev);
    let y2 = Tensor::<3>::random([2, 29, 2], Distribution::Normal(0.0, 1.0), &dev);
    let y3 = Tensor::<3>::random([2, 29, 3], Distribution::Normal(0.0, 1.0), &dev);
    let net = HopeNetConfig::new().init(&dev);
    let (first, last, _) = train(net, |m| {
        let out = m.forward(images.clone());
        let mse = |a, b| MseLoss::new().forward(a, b, Reduction::Mean);
        mse(out.points2d_init, y2.clone()).mul_scalar(0.01)
            + mse(out.points2d, y2.clone()).mul_scalar(0.01)
            + mse(out.points3d, y3.clone())
    });
    assert!(
        last.is_finite() && last < first,
        "hopenet: loss {first} -> {last}"
    );
}
