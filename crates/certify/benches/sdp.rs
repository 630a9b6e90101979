//! Criterion bench: one certified ellipsoid of the paper's DLQR gain on the 5-state
//! motor-driven small bike at 10 ms (|V| <= 30 V), maximized along the roll rate: the
//! SDP set up, solved by clarabel and checked. The target is under 50 ms. Beside it,
//! the region-maximizing gain (the same LMIs with the gain a variable).
#![allow(missing_docs)]
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DVector;
use standstill_certify::{
    certified_ellipsoid, discrete_motor_plant, dlqr_gain, region_maximizing_gain,
};
use standstill_dynamics::builtin_preset;

fn bench_sdp(c: &mut Criterion) {
    let Ok(preset) = builtin_preset("small-bike-lateral") else {
        eprintln!("small-bike-lateral preset unavailable; skipping the SDP bench");
        return;
    };
    let (Ok(plant), Some(study)) = (discrete_motor_plant(&preset, 0.01), preset.dlqr.as_ref())
    else {
        eprintln!("no plant or DLQR study; skipping the SDP bench");
        return;
    };
    let Ok(k) = dlqr_gain(&plant.a, &plant.b, &study.q_diag, study.r) else {
        eprintln!("DLQR failed; skipping the SDP bench");
        return;
    };
    let direction = DVector::from_vec(vec![0.0, 1.0, 0.0, 0.0, 0.0]);
    c.bench_function(
        "certified_ellipsoid (5-state motor model, DLQR gain)",
        |bench| {
            bench.iter(|| {
                certified_ellipsoid(
                    black_box(&plant.a),
                    black_box(&plant.b),
                    black_box(&k),
                    plant.u_max,
                    black_box(&direction),
                )
            })
        },
    );
    c.bench_function("region_maximizing_gain (5-state motor model)", |bench| {
        bench.iter(|| {
            region_maximizing_gain(
                black_box(&plant.a),
                black_box(&plant.b),
                plant.u_max,
                black_box(&direction),
            )
        })
    });
}

criterion_group!(benches, bench_sdp);
criterion_main!(benches);
