use crate::fastconv;
use candle_core::{Device, Tensor, Var};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rand_tensor(shape: &[usize], rng: &mut ChaCha8Rng) -> Tensor {
    let n: usize = shape.iter().product();
    let v: Vec<f32> = (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect();
    Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
}

fn abs_sum(t: &Tensor) -> f32 {
    crate::learner::host(t)
        .unwrap()
        .iter()
        .map(|v| v.abs())
        .sum()
}

fn assert_close(a: &Tensor, b: &Tensor, what: &str) {
    let a = a.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let b = b.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = b.iter().fold(0f32, |m, x| m.max(x.abs())).max(1e-6);
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert!(
            (x - y).abs() <= 1e-4 * scale,
            "{what}[{i}]: fast {x} vs candle {y} (scale {scale})"
        );
    }
}

/// Forward values and the gradients of x and w (through a random linear
/// read-out, so every output element matters) agree with candle's conv2d.
fn check(x_shape: [usize; 4], w_shape: [usize; 4], stride: usize, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x = Var::from_tensor(&rand_tensor(&x_shape, &mut rng)).unwrap();
    let w = Var::from_tensor(&rand_tensor(&w_shape, &mut rng)).unwrap();
    // candle's backward needs the crop when the stride does not divide the input (see conv.rs).
    let reference = crate::conv::crop_to_windows(&x, &w, stride)
        .unwrap()
        .conv2d(&w, 0, stride, 1, 1)
        .unwrap();
    let fast = fastconv::conv2d(&x, &w, stride, true).unwrap();
    assert_eq!(fast.dims(), reference.dims(), "output shape");
    assert_close(&fast, &reference, "forward");
    let probe = rand_tensor(reference.dims(), &mut rng);
    let gr = (&reference * &probe)
        .unwrap()
        .sum_all()
        .unwrap()
        .backward()
        .unwrap();
    let gf = (&fast * &probe)
        .unwrap()
        .sum_all()
        .unwrap()
        .backward()
        .unwrap();
    assert_close(gf.get(&w).unwrap(), gr.get(&w).unwrap(), "grad w");
    assert_close(gf.get(&x).unwrap(), gr.get(&x).unwrap(), "grad x");
    // Without the input gradient: same kernel gradient, none for x.
    let fast = fastconv::conv2d(&x, &w, stride, false).unwrap();
    let g = (&fast * &probe)
        .unwrap()
        .sum_all()
        .unwrap()
        .backward()
        .unwrap();
    assert_close(
        g.get(&w).unwrap(),
        gr.get(&w).unwrap(),
        "grad w (no input grad)",
    );
    assert!(g.get(&x).is_none(), "input gradient skipped");
}

#[test]
fn fast_conv_matches_candle_on_the_network_layers() {
    check([3, 4, 84, 84], [32, 4, 8, 8], 4, 1);
    check([3, 32, 20, 20], [64, 32, 4, 4], 2, 2);
    check([3, 64, 9, 9], [64, 64, 3, 3], 1, 3);
}

#[test]
fn candle_path_backward_works_where_candle_alone_fails() {
    // 42x42: conv2 sees 9x9 with kernel 4 stride 2, which candle's raw
    // backward rejects; through the seam both paths train and agree.
    use crate::conv::{conv2d, ConvImpl};
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let x = Var::from_tensor(&rand_tensor(&[2, 32, 9, 9], &mut rng)).unwrap();
    let w = Var::from_tensor(&rand_tensor(&[64, 32, 4, 4], &mut rng)).unwrap();
    let b = Var::from_tensor(&rand_tensor(&[64], &mut rng)).unwrap();
    let yc = conv2d(ConvImpl::Candle, &x, &w, &b, 2, true).unwrap();
    let yf = conv2d(ConvImpl::Fast, &x, &w, &b, 2, true).unwrap();
    assert_close(&yf, &yc, "forward with bias");
    let gc = yc.sqr().unwrap().sum_all().unwrap().backward().unwrap();
    let gf = yf.sqr().unwrap().sum_all().unwrap().backward().unwrap();
    for (v, n) in [(&x, "x"), (&w, "w"), (&b, "b")] {
        assert_close(gf.get(v).unwrap(), gc.get(v).unwrap(), n);
    }
    // The last row and column (reached by no window) get zero gradient.
    let gx = gf.get(&x).unwrap();
    let last_row = abs_sum(&gx.narrow(2, 8, 1).unwrap());
    let last_col = abs_sum(&gx.narrow(3, 8, 1).unwrap());
    assert_eq!((last_row, last_col), (0.0, 0.0));
    assert!(abs_sum(gx) > 0.0);
}

#[test]
fn fast_conv_matches_candle_on_odd_shapes() {
    // Stride not dividing the input, batch 1, non-square input, odd batch.
    check([1, 4, 42, 42], [32, 4, 8, 8], 4, 4);
    check([1, 3, 13, 11], [5, 3, 4, 4], 3, 5);
    check([5, 2, 10, 7], [3, 2, 3, 3], 2, 6);
}
