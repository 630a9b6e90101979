//! The mechanism comparison against its oracles: on the benchmark bicycle's rows the
//! model is exactly linear, so no controller may recover beyond the null-controllable
//! region (the simulated figures are an independent lower bound on it, the region an
//! upper bound on them); on every row both certified regions (closed form and SDP) lie
//! inside what the same controller recovers, and the region-maximizing gain's
//! certificate is the row's largest; the table and JSON carry every row.

use standstill_certify::{PLANE_CAP, mechanism_comparison, plane_file_name, plane_svg};

#[test]
fn the_comparison_respects_the_bound_and_the_certificate() {
    let comparison = mechanism_comparison().expect("comparison");
    let mechanisms: Vec<_> = comparison
        .rows
        .iter()
        .map(|r| (r.mechanism, r.bicycle.as_str()))
        .collect();
    assert_eq!(comparison.rows.len(), 6, "{mechanisms:?}");
    for row in &comparison.rows {
        let bound = row.bound.roll_rate_deg_s;
        assert!(bound.is_finite() && bound > 0.0, "{}: {bound}", row.bicycle);
        let linear = row.bicycle.starts_with("Whipple");
        for c in &row.controllers {
            let label = format!("{} on {}, {}", row.mechanism, row.bicycle, c.controller);
            // Certified <= simulated: the ellipsoid is inside the region of attraction
            // (search tolerance 0.05 deg/s).
            assert!(
                c.certified_deg_s <= c.converges_deg_s + 0.05,
                "{label}: certified {} > converges {}",
                c.certified_deg_s,
                c.converges_deg_s
            );
            // Settled implies converges (the settle band lies inside the region the
            // "converges" horizon ends in, for these loops).
            assert!(c.settled_deg_s <= c.converges_deg_s + 0.05, "{label}");
            if linear {
                assert!(
                    c.converges_deg_s <= bound * 1.001,
                    "{label}: simulated {} beyond the bound {bound}",
                    c.converges_deg_s
                );
            }
            assert!((c.converges_fraction - c.converges_deg_s / bound).abs() < 1e-12);
            // The SDP's certificate of the saturated loop, inside the row's state
            // bounds, is also inside what the nonlinear simulation recovers.
            if let Some(sdp) = c.certified_sdp_deg_s {
                assert!(
                    sdp <= c.converges_deg_s + 0.05,
                    "{label}: SDP-certified {sdp} > converges {}",
                    c.converges_deg_s
                );
            } else {
                assert!(c.sdp_note.is_some(), "{label}: no SDP figure and no reason");
            }
            assert!(c.peak_input > 0.0 && c.energy_j > 0.0, "{label}");
        }
    }
    // The plane: along each direction the simulated set contains the certified ellipse,
    // and on the linear rows it lies inside the bound (search tolerance 0.005). The closed forms are sampled ten times as finely as the
    // simulations, on the same directions.
    for row in &comparison.rows {
        let plane = &row.plane;
        let scale =
            |p: &[f64; 2]| (p[0] / row.bound.roll_deg).hypot(p[1] / row.bound.roll_rate_deg_s);
        let fine = plane.bound.len() / plane.simulated.len();
        assert_eq!(plane.certified.len(), plane.bound.len());
        for (k, simulated) in plane.simulated.iter().enumerate() {
            let reach = scale(simulated);
            // Both are capped where the searches stop.
            let certified = scale(&plane.certified[k * fine]).min(PLANE_CAP);
            let bound = scale(&plane.bound[k * fine]);
            assert!(
                reach + 0.01 >= certified,
                "{}: direction {k}: {reach} < {certified}",
                row.bicycle
            );
            if row.bicycle.starts_with("Whipple") {
                assert!(
                    reach <= bound * 1.01,
                    "{}: direction {k}: {reach} > {bound}",
                    row.bicycle
                );
            }
        }
        let svg = plane_svg(row);
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert_eq!(svg.matches("<polyline").count(), 3, "the three curves");
        assert!(svg.contains("simulated (converges)"), "the legend");
        assert!(plane_file_name(row).ends_with(".svg"));
    }
    // The region-maximizing gain's certificate is at least every other gain's of its
    // row (it is the maximum over gains; 0.5 % for the solver's reduced accuracy).
    for row in &comparison.rows {
        let best = row
            .controllers
            .iter()
            .find(|c| c.controller.starts_with("region-maximizing"))
            .and_then(|c| c.certified_sdp_deg_s);
        let Some(best) = best else { continue };
        for c in &row.controllers {
            if let Some(sdp) = c.certified_sdp_deg_s {
                assert!(
                    sdp <= best * 1.005,
                    "{}: {} {sdp} > {best}",
                    row.bicycle,
                    c.controller
                );
            }
        }
    }
    assert!(
        comparison
            .rows
            .iter()
            .filter(|r| r
                .controllers
                .iter()
                .any(|c| c.controller.starts_with("region-maximizing")))
            .count()
            >= 4,
        "the region-maximizing gain on the single-input rows"
    );
    // The benchmark's handlebar and pendulum together reach at least as far as either
    // alone: the region of two inputs contains each one's.
    let on_benchmark: Vec<_> = comparison
        .rows
        .iter()
        .filter(|r| r.bicycle.starts_with("Whipple"))
        .collect();
    assert_eq!(on_benchmark.len(), 3);
    let both = on_benchmark[2].bound.roll_rate_deg_s;
    assert!(both >= on_benchmark[0].bound.roll_rate_deg_s);
    assert!(both >= on_benchmark[1].bound.roll_rate_deg_s);
    // The Markdown has one line per (row, controller), the JSON every row.
    let lines = comparison.to_markdown();
    let table_lines = lines
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| mechanism"))
        .count();
    let controllers: usize = comparison.rows.iter().map(|r| r.controllers.len()).sum();
    assert_eq!(table_lines, controllers);
    let json = serde_json::to_value(&comparison).expect("json");
    assert_eq!(json["rows"].as_array().map(Vec::len), Some(6));
}
