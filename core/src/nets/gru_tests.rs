//! Tests of the GRU: the fused sequence op and gate op against the
//! step-by-step reference and finite differences, and its shape checks.

use super::*;
use crate::nets::test_util::{max_abs, seeded_normal as seeded};
use candle_core::{DType, Device, Var};
use candle_nn::VarMap;

#[test]
fn unroll_matches_stepping_and_resets() {
    let dev = Device::Cpu;
    let vm = VarMap::new();
    let gru = Gru::new(3, 5, VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
    let (t_len, b) = (4, 2);
    let x = Tensor::randn(0f32, 1.0, (t_len * b, 3), &dev).unwrap();
    // Env 1 starts a new episode at t = 2.
    let keep = Tensor::new(&[[1f32], [1.], [1.], [1.], [1.], [0.], [1.], [1.]], &dev).unwrap();
    let h0 = Tensor::ones((b, 5), DType::F32, &dev).unwrap();
    let (all, last) = gru.unroll(&gru.project_input(&x).unwrap(), &keep, &h0, t_len).unwrap();
    let mut h = h0.clone();
    for t in 0..t_len {
        let mut hs = h.to_vec2::<f32>().unwrap();
        if t == 2 {
            hs[1] = vec![0.0; 5];
        }
        h = gru
            .step(&x.narrow(0, t * b, b).unwrap(), &Tensor::new(hs, &dev).unwrap())
            .unwrap();
        let got = all.narrow(0, t * b, b).unwrap();
        let diff = max_abs(&(got - &h).unwrap());
        assert!(diff < 1e-6, "step {t}: {diff}");
    }
    let diff = max_abs(&(last - h).unwrap());
    assert!(diff < 1e-6);
}

#[test]
fn fused_gates_match_the_composed_reference_forward_and_backward() {
    let dev = Device::Cpu;
    let vm = VarMap::new();
    let gru = Gru::new(3, 4, VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
    let x = candle_core::Var::from_tensor(&Tensor::randn(0f32, 1.0, (5, 3), &dev).unwrap()).unwrap();
    let h = candle_core::Var::from_tensor(&Tensor::randn(0f32, 1.0, (5, 4), &dev).unwrap()).unwrap();
    let w = Tensor::randn(0f32, 1.0, (5, 4), &dev).unwrap();
    let xi = gru.project_input(x.as_tensor()).unwrap();
    let a = gru.step_projected(&xi, h.as_tensor()).unwrap();
    let b = gru.step_projected_reference(&xi, h.as_tensor()).unwrap();
    let d = max_abs(&(&a - &b).unwrap());
    assert!(d < 1e-6, "forward {d}");
    let ga = (a * &w).unwrap().sum_all().unwrap().backward().unwrap();
    let gb = (b * &w).unwrap().sum_all().unwrap().backward().unwrap();
    let data = vm.data().lock().unwrap();
    let params: Vec<&Tensor> = vec![
        x.as_tensor(),
        h.as_tensor(),
        data["w_hh"].as_tensor(),
        data["b_ih"].as_tensor(),
    ];
    for t in params {
        let d = max_abs(&(ga.get(t).unwrap() - gb.get(t).unwrap()).unwrap());
        assert!(d < 1e-5, "gradient mismatch");
    }
}

fn max_rel_diff(a: &Tensor, b: &Tensor) -> f32 {
    max_abs(&(a - b).unwrap()) / max_abs(b).max(1e-3)
}

#[test]
fn fused_sequence_matches_stepwise_forward_and_gradients() {
    let dev = Device::Cpu;
    let mut rng = crate::rng::Rng::new(11);
    let vm = VarMap::new();
    let (input, hd, t_len, b) = (5, 7, 6, 4);
    let gru = Gru::new(input, hd, VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
    // Non-trivial weights and biases (the init's uniform range is small).
    for (name, v) in vm.data().lock().unwrap().iter() {
        v.set(&seeded(&mut rng, v.dims(), 0.5))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    let x = Var::from_tensor(&seeded(&mut rng, &[t_len * b, input], 1.0)).unwrap();
    let h0 = Var::from_tensor(&seeded(&mut rng, &[b, hd], 1.0)).unwrap();
    // Resets mid-sequence (env 1 at t = 2, env 3 at t = 1 and 4), one at
    // t = 0 (env 2: h0 is ignored there) and a fractional keep.
    let mut keep = vec![1f32; t_len * b];
    for (t, e) in [(2, 1), (1, 3), (4, 3), (0, 2)] {
        keep[t * b + e] = 0.0;
    }
    keep[3 * b] = 0.5;
    let keep = Tensor::from_vec(keep, (t_len * b, 1), &dev).unwrap();
    let w_all = seeded(&mut rng, &[t_len * b, hd], 1.0);
    let w_last = seeded(&mut rng, &[b, hd], 1.0);
    let run = |fused: bool| {
        let xi = gru.project_input(x.as_tensor()).unwrap();
        let (all, last) = if fused {
            gru.unroll(&xi, &keep, h0.as_tensor(), t_len).unwrap()
        } else {
            gru.unroll_stepwise(&xi, &keep, h0.as_tensor(), t_len).unwrap()
        };
        // Both outputs carry gradient, as when the last state feeds on.
        let loss =
            ((&all * &w_all).unwrap().sum_all().unwrap() + (&last * &w_last).unwrap().sum_all().unwrap()).unwrap();
        (all, last, loss.backward().unwrap())
    };
    let (fa, fl, fg) = run(true);
    let (sa, sl, sg) = run(false);
    assert_eq!(fa.dims(), &[t_len * b, hd]);
    assert_eq!(fl.dims(), &[b, hd]);
    assert!(max_rel_diff(&fa, &sa) < 1e-4, "states {}", max_rel_diff(&fa, &sa));
    assert!(max_rel_diff(&fl, &sl) < 1e-4, "last state {}", max_rel_diff(&fl, &sl));
    let data = vm.data().lock().unwrap();
    let mut wrt: Vec<(&str, &Tensor)> = vec![("x", x.as_tensor()), ("h0", h0.as_tensor())];
    for name in ["w_ih", "b_ih", "w_hh", "b_hh"] {
        wrt.push((name, data[name].as_tensor()));
    }
    for (name, t) in wrt {
        let (a, s) = (fg.get(t).unwrap(), sg.get(t).unwrap());
        let d = max_rel_diff(a, s);
        assert!(d < 1e-4, "gradient of {name}: relative difference {d}");
    }
    // h0 of the env reset at t = 0 gets no gradient.
    let dh0 = fg.get(h0.as_tensor()).unwrap().to_vec2::<f32>().unwrap();
    assert!(dh0[2].iter().all(|&v| v == 0.0));
}

#[test]
fn fused_sequence_rejects_mismatched_shapes() {
    let dev = Device::Cpu;
    let vm = VarMap::new();
    let gru = Gru::new(2, 3, VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
    let xi = Tensor::zeros((6, 9), DType::F32, &dev).unwrap();
    let h0 = Tensor::zeros((2, 3), DType::F32, &dev).unwrap();
    let keep = Tensor::ones((6, 1), DType::F32, &dev).unwrap();
    assert!(gru.unroll(&xi, &keep, &h0, 3).is_ok());
    assert!(gru.unroll(&xi, &keep, &h0, 2).is_err());
    assert!(gru.unroll(&xi, &keep, &h0, 0).is_err());
    assert!(gru.unroll(&xi.narrow(1, 0, 6).unwrap(), &keep, &h0, 3).is_err());
    assert!(gru.unroll(&xi, &keep.narrow(0, 0, 4).unwrap(), &h0, 3).is_err());
}

#[test]
fn fused_sequence_gradients_match_finite_differences() {
    let dev = Device::Cpu;
    let mut rng = crate::rng::Rng::new(5);
    let (t_len, b, hd) = (3, 2, 2);
    // Every entry of every differentiable input, on a tiny case with a
    // reset of env 0 at t = 1.
    let keep = vec![1f32, 1., 0., 1., 1., 1.];
    let inputs = [
        seeded(&mut rng, &[t_len * b, 3 * hd], 1.0),
        seeded(&mut rng, &[b, hd], 1.0),
        seeded(&mut rng, &[hd + 1, 3 * hd], 0.7),
    ];
    let w = seeded(&mut rng, &[t_len * b, hd], 1.0);
    let loss = |ts: &[Tensor]| -> Tensor {
        let op = GruSeq {
            keep: keep.clone(),
            t_len,
        };
        let out = ts[0].apply_op3(&ts[1], &ts[2], op).unwrap();
        let all = out.narrow(0, SLOT_H, 1).unwrap().squeeze(0).unwrap();
        (all * &w).unwrap().sum_all().unwrap()
    };
    let vars: Vec<Var> = inputs.iter().map(|t| Var::from_tensor(t).unwrap()).collect();
    let ts: Vec<Tensor> = vars.iter().map(|v| v.as_tensor().clone()).collect();
    let grads = loss(&ts).backward().unwrap();
    let eps = 1e-2f32;
    for (a, v) in vars.iter().enumerate() {
        let analytic = grads
            .get(v.as_tensor())
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let base = inputs[a].flatten_all().unwrap().to_vec1::<f32>().unwrap();
        for idx in 0..base.len() {
            let eval = |delta: f32| {
                let mut moved = inputs.clone();
                let mut x = base.clone();
                x[idx] += delta;
                moved[a] = Tensor::from_vec(x, inputs[a].dims(), &dev).unwrap();
                loss(&moved).to_scalar::<f32>().unwrap()
            };
            let numeric = (eval(eps) - eval(-eps)) / (2.0 * eps);
            assert!(
                (numeric - analytic[idx]).abs() < 2e-3,
                "input {a} entry {idx}: {numeric} vs {}",
                analytic[idx]
            );
        }
    }
}

#[test]
fn gradient_matches_finite_differences() {
    let dev = Device::Cpu;
    let vm = VarMap::new();
    let gru = Gru::new(2, 3, VarBuilder::from_varmap(&vm, DType::F32, &dev)).unwrap();
    let x = Tensor::new(&[[0.3f32, -0.7], [1.1, 0.2], [-0.4, 0.9], [0.5, 0.5]], &dev).unwrap();
    let keep = Tensor::new(&[[1f32], [1.], [1.], [0.]], &dev).unwrap();
    let h0 = Tensor::new(&[[0.1f32, -0.2, 0.3], [0.0, 0.4, -0.1]], &dev).unwrap();
    let loss = |g: &Gru| -> Tensor {
        let (all, _) = g.unroll(&g.project_input(&x).unwrap(), &keep, &h0, 2).unwrap();
        all.sqr().unwrap().sum_all().unwrap()
    };
    let grads = loss(&gru).backward().unwrap();
    let var = vm.data().lock().unwrap()["w_hh"].clone();
    let analytic = grads.get(var.as_tensor()).unwrap().to_vec2::<f32>().unwrap();
    let base = var.as_tensor().to_vec2::<f32>().unwrap();
    let eps = 1e-2f32;
    for (i, j) in [(0, 0), (1, 4), (2, 8), (0, 6)] {
        let mut plus = base.clone();
        plus[i][j] += eps;
        var.set(&Tensor::new(plus, &dev).unwrap()).unwrap();
        let lp = loss(&gru).to_scalar::<f32>().unwrap();
        let mut minus = base.clone();
        minus[i][j] -= eps;
        var.set(&Tensor::new(minus, &dev).unwrap()).unwrap();
        let lm = loss(&gru).to_scalar::<f32>().unwrap();
        var.set(&Tensor::new(base.clone(), &dev).unwrap()).unwrap();
        let numeric = (lp - lm) / (2.0 * eps);
        assert!(
            (numeric - analytic[i][j]).abs() < 2e-3,
            "({i},{j}): {numeric} vs {}",
            analytic[i][j]
        );
    }
}
