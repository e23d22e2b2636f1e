//! The bounded calibration step: with an upper bound on `t_d` below the truth, the estimate stops at
//! the bound and the KKT conditions hold there: the cost's gradient pushes outward (a non-negative
//! multiplier), every other direction is stationary.

use vicalib_shared::sim::{simulate, SimConfig};
use vicalib_smoother::{CalibrationBounds, Smoother, SmootherConfig};

#[test]
fn an_active_bound_stops_the_time_offset_and_satisfies_kkt() {
    let data = simulate(&SimConfig {
        duration: Some(6.0),
        seed: 2,
        ..SimConfig::default()
    })
    .unwrap();
    let truth = data.sensor.calibration_truth.unwrap().t_d;
    let upper = truth - 0.01;
    let config = SmootherConfig {
        bounds: CalibrationBounds {
            t_d: Some([-0.1, upper]),
            p_ci: Some([[-0.2, 0.2]; 3]),
        },
        ..SmootherConfig::default()
    };
    // Enough iterations for every window to converge, so the last one is a KKT point.
    let config = SmootherConfig {
        max_iterations: 50,
        ..config
    };
    let mut last = Smoother::new(&data, &config).unwrap();
    let mut bounded_steps = 0;
    for frame in &data.frames {
        if last.add_frame(frame).unwrap() {
            bounded_steps += last.solve().unwrap().bounded_steps;
            last.marginalize_if_full().unwrap();
        }
    }
    last.solve().unwrap();
    assert!(bounded_steps > 0, "no step met the bound");
    let t_d = last.calibration().unwrap().t_d;
    assert!(
        (t_d - upper).abs() < 1e-12,
        "t_d {t_d} should stop at the bound {upper}"
    );
    let gradient = last.gradient().unwrap().unwrap();
    let td = gradient.len() - 1;
    // KKT at an upper bound: d cost / d t_d <= 0 (the cost would fall beyond it), multiplier -g.
    assert!(
        gradient[td] < 0.0,
        "gradient {} does not push outward",
        gradient[td]
    );
    // Stationarity of the free entries, relative to the active one's multiplier (per unit of each
    // entry's own curvature, so the units cancel).
    let h = last.information(true).unwrap().unwrap();
    let scaled = |i: usize| gradient[i].abs() / h[(i, i)].sqrt();
    let active = scaled(td);
    let worst_free = (0..td).map(scaled).fold(0.0, f64::max);
    assert!(
        worst_free < 1e-3 * active,
        "free gradient {worst_free:e} vs active {active:e}"
    );
}
