//! The pose of an identified robot, refined: a least-squares rigid fit
//! (2-D Kabsch) of the team patch's and the identification patches'
//! barycentres to where the blobs of those colours lie. The template
//! (`template.rs`) tells which robot it is and roughly how it stands; where
//! its patches make separate blobs, their barycentres place it to a
//! fraction of a pixel.

/// The rigid transform (rotation `theta`, translation `t`) that best maps
/// `model` onto `observed`, and its RMS residual (2-D Kabsch).
pub fn rigid_fit(model: &[(f64, f64)], observed: &[(f64, f64)]) -> (f64, (f64, f64), f64) {
    let n = model.len() as f64;
    let mean = |pts: &[(f64, f64)]| {
        let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
        (sx / n, sy / n)
    };
    let (mp, mq) = (mean(model), mean(observed));
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (p, q) in model.iter().zip(observed) {
        let (px, py, qx, qy) = (p.0 - mp.0, p.1 - mp.1, q.0 - mq.0, q.1 - mq.1);
        sxx += px * qx + py * qy;
        sxy += px * qy - py * qx;
    }
    let theta = sxy.atan2(sxx);
    let (s, c) = theta.sin_cos();
    let t = (mq.0 - (c * mp.0 - s * mp.1), mq.1 - (s * mp.0 + c * mp.1));
    let sq: f64 = model
        .iter()
        .zip(observed)
        .map(|(p, q)| {
            let (x, y) = (c * p.0 - s * p.1 + t.0, s * p.0 + c * p.1 + t.1);
            (x - q.0).powi(2) + (y - q.1).powi(2)
        })
        .sum();
    (theta, t, (sq / n).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rigid_fit_recovers_a_rotation_and_translation() {
        let model = [(-20.0, 0.0), (20.0, 20.0), (20.0, -20.0)];
        let (s, c) = 0.7f64.sin_cos();
        let obs: Vec<(f64, f64)> = model.iter().map(|(x, y)| (c * x - s * y + 100.0, s * x + c * y - 50.0)).collect();
        let (theta, t, err) = rigid_fit(&model, &obs);
        assert!((theta - 0.7).abs() < 1e-12 && (t.0 - 100.0).abs() < 1e-9 && (t.1 + 50.0).abs() < 1e-9 && err < 1e-9);
    }
}
