use crate::conv::conv2d;
use candle_core::{Device, Tensor, Var};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rand_vec(n: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..n).map(|_| rng.gen_range(-1.0..1.0)).collect()
}

fn assert_close(a: &[f32], b: &[f32], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = b.iter().fold(0f32, |m, x| m.max(x.abs())).max(1e-6);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= 1e-4 * scale,
            "{what}[{i}]: candle {x} vs direct {y} (scale {scale})"
        );
    }
}

/// Direct loops over `y = conv(x, w) + b` and the gradients of `sum(y^2)`:
/// the reference the cropped candle path is checked against.
struct Direct {
    y: Vec<f32>,
    dx: Vec<f32>,
    dw: Vec<f32>,
    db: Vec<f32>,
}

fn direct(x: &[f32], xd: [usize; 4], w: &[f32], wd: [usize; 4], b: &[f32], s: usize) -> Direct {
    let ([n, c, h, wi], [o, _, k, _]) = (xd, wd);
    let (oh, ow) = ((h - k) / s + 1, (wi - k) / s + 1);
    let xi = |bi: usize, ci: usize, i: usize, j: usize| ((bi * c + ci) * h + i) * wi + j;
    let wix = |oi: usize, ci: usize, ki: usize, kj: usize| ((oi * c + ci) * k + ki) * k + kj;
    let mut y = vec![0.0; n * o * oh * ow];
    for bi in 0..n {
        for oi in 0..o {
            for i in 0..oh {
                for j in 0..ow {
                    let mut acc = b[oi];
                    for ci in 0..c {
                        for ki in 0..k {
                            for kj in 0..k {
                                acc +=
                                    x[xi(bi, ci, i * s + ki, j * s + kj)] * w[wix(oi, ci, ki, kj)];
                            }
                        }
                    }
                    y[((bi * o + oi) * oh + i) * ow + j] = acc;
                }
            }
        }
    }
    let (mut dx, mut dw, mut db) = (vec![0.0; x.len()], vec![0.0; w.len()], vec![0.0; o]);
    for bi in 0..n {
        for oi in 0..o {
            for i in 0..oh {
                for j in 0..ow {
                    let dy = 2.0 * y[((bi * o + oi) * oh + i) * ow + j];
                    db[oi] += dy;
                    for ci in 0..c {
                        for ki in 0..k {
                            for kj in 0..k {
                                let (xa, wa) =
                                    (xi(bi, ci, i * s + ki, j * s + kj), wix(oi, ci, ki, kj));
                                dw[wa] += dy * x[xa];
                                dx[xa] += dy * w[wa];
                            }
                        }
                    }
                }
            }
        }
    }
    Direct { y, dx, dw, db }
}

#[test]
fn candle_path_backward_works_where_candle_alone_fails() {
    // 42x42: conv2 sees 9x9 with kernel 4 stride 2, which candle's raw
    // backward rejects; through the crop it trains and agrees with direct loops.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (xd, wd) = ([2, 32, 9, 9], [64, 32, 4, 4]);
    let (xv, wv, bv) = (
        rand_vec(xd.iter().product(), &mut rng),
        rand_vec(wd.iter().product(), &mut rng),
        rand_vec(64, &mut rng),
    );
    let var = |v: &[f32], d: &[usize]| {
        Var::from_tensor(&Tensor::from_slice(v, d, &Device::Cpu).unwrap()).unwrap()
    };
    let (x, w, b) = (var(&xv, &xd), var(&wv, &wd), var(&bv, &[64]));
    let y = conv2d(&x, &w, &b, 2).unwrap();
    let host = |t: &Tensor| crate::learner::host(t).unwrap();
    let want = direct(&xv, xd, &wv, wd, &bv, 2);
    assert_close(&host(&y), &want.y, "forward with bias");
    let g = y.sqr().unwrap().sum_all().unwrap().backward().unwrap();
    for (v, d, n) in [
        (&x, &want.dx, "x"),
        (&w, &want.dw, "w"),
        (&b, &want.db, "b"),
    ] {
        assert_close(&host(g.get(v).unwrap()), d, n);
    }
    // The last row and column (reached by no window) get zero gradient.
    let gx = g.get(&x).unwrap();
    let abs_sum = |t: &Tensor| host(t).iter().map(|v| v.abs()).sum::<f32>();
    let last_row = abs_sum(&gx.narrow(2, 8, 1).unwrap());
    let last_col = abs_sum(&gx.narrow(3, 8, 1).unwrap());
    assert_eq!((last_row, last_col), (0.0, 0.0));
    assert!(abs_sum(gx) > 0.0);
}
