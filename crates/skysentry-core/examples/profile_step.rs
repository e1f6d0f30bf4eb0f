//! Times the stages of the detector on a synthetic frame (`cargo run --release --example profile_step`;
//! `PROFILE_SIZE=WxH`, `PROFILE_REPS=N`).
use skysentry_core::detector::Detector;
use skysentry_core::hmm::{HmmBank, HmmParams, Patch};
use skysentry_core::morphology::{Polarity, StructuringElement, morphology};
use skysentry_core::rules::Thresholds;
use std::time::Instant;

fn main() -> Result<(), skysentry_core::CoreError> {
    // PROFILE_SIZE=WxH (default 3840x2160), PROFILE_REPS (default 20)
    let size = std::env::var("PROFILE_SIZE").unwrap_or_else(|_| "3840x2160".into());
    let (w, h) = size
        .split_once('x')
        .and_then(|(a, b)| Some((a.parse::<usize>().ok()?, b.parse::<usize>().ok()?)))
        .unwrap_or((3840, 2160));
    let mut s = 1u64;
    let frame: Vec<u8> = (0..h * w)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            90 + ((s >> 33) % 20) as u8
        })
        .collect();
    let y: Vec<f32> = frame.iter().map(|&v| (v - 90) as f32 * 0.3).collect();
    let params = HmmParams {
        p_enter: 0.01,
        p_exit: 0.01,
        scale: 1.0,
    };
    let se = StructuringElement::parse("rect:5")?;
    let n: usize = std::env::var("PROFILE_REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let view = ndarray::ArrayView2::from_shape((h, w), &frame[..])
        .map_err(|e| skysentry_core::CoreError::shape("f", e.to_string()))?;
    let t = Instant::now();
    for _ in 0..n {
        std::hint::black_box(morphology(view, se, Polarity::Dark)?);
    }
    println!(
        "morphology {:.2} ms",
        t.elapsed().as_secs_f64() * 1e3 / n as f64
    );
    let mut bank = HmmBank::new(h, w, vec![Patch::paper()], params, None)?;
    for rules in [false, true] {
        bank.set_rules(rules);
        let t = Instant::now();
        for _ in 0..n {
            bank.step(&y)?;
        }
        println!(
            "hmm (rules {rules}) {:.2} ms",
            t.elapsed().as_secs_f64() * 1e3 / n as f64
        );
    }
    let mut det = Detector::new(
        h,
        w,
        se,
        Polarity::Dark,
        vec![Patch::paper()],
        params,
        Thresholds::default(),
        None,
    )?;
    let t = Instant::now();
    for _ in 0..n {
        det.step(&frame, h, w)?;
    }
    println!(
        "detector {:.2} ms",
        t.elapsed().as_secs_f64() * 1e3 / n as f64
    );
    let a = vec![1.0f32; h * w];
    let mut b = vec![0.0f32; h * w];
    let t = Instant::now();
    for _ in 0..n {
        b.copy_from_slice(&a);
        std::hint::black_box(&b);
    }
    let dt = t.elapsed().as_secs_f64() / n as f64;
    println!(
        "copy {:.2} ms = {:.1} GB/s (read+write)",
        dt * 1e3,
        8.0 * (h * w) as f64 / dt / 1e9
    );
    Ok(())
}
