//! The preset files: each loads, and each kind of bad value is rejected with an error
//! that names the file, the field and the bound.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use standstill_dynamics::{BikeParams, DynamicsError, Preset, builtin_preset, preset_names};

fn preset_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../presets")
}

fn text(name: &str) -> String {
    std::fs::read_to_string(preset_dir().join(format!("{name}.toml"))).unwrap()
}

/// Replaces exactly one line starting with `key =` inside `[table]` by `key = value`.
fn set(text: &str, table: &str, key: &str, value: &str) -> String {
    let mut current = String::new();
    let mut done = false;
    let lines: Vec<String> = text
        .lines()
        .map(|line| {
            let trimmed = line.trim_start();
            if trimmed.starts_with('[') && !trimmed.starts_with("[[") && trimmed.ends_with(']') {
                current = trimmed.trim_matches(|c| c == '[' || c == ']').to_owned();
            }
            let is_key = trimmed
                .strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='));
            if current == table && is_key && !done {
                done = true;
                format!("{key} = {value}")
            } else {
                line.to_owned()
            }
        })
        .collect();
    assert!(done, "no `{key}` in [{table}]");
    lines.join("\n")
}

fn preset_error(text: &str) -> (String, String, String) {
    match Preset::from_toml_str(text, "edited.toml") {
        Err(DynamicsError::Preset {
            origin,
            field,
            reason,
        }) => (origin, field, reason),
        other => panic!("expected a preset error, got {other:?}"),
    }
}

#[test]
fn every_builtin_preset_loads_from_its_file_and_matches_the_compiled_copy() {
    assert_eq!(preset_names().len(), 3);
    for name in preset_names() {
        let path = preset_dir().join(format!("{name}.toml"));
        let from_file = Preset::load(&path).unwrap();
        let builtin = builtin_preset(name).unwrap();
        assert_eq!(from_file, builtin);
        assert_eq!(builtin.name, *name, "the name in the file is its stem");
        assert!(
            !builtin.assumed.is_empty(),
            "{name}: the paper gives no gravity"
        );
        // The paper's DC motor in every preset.
        assert_eq!(builtin.motor.resistance_ohm, 14.5657);
        assert_eq!(builtin.motor.inductance_h, 0.9650);
        assert_eq!(builtin.motor.torque_constant_nm_per_a, 5.5);
        assert_eq!(builtin.motor.voltage_limit_v, 30.0);
        assert_eq!(builtin.design.torque_limit_nm, 6.0);
    }
}

#[test]
fn presets_hold_the_papers_values() {
    let small = builtin_preset("small-bike-lateral").unwrap();
    let BikeParams::Lateral(p) = small.bike else {
        panic!()
    };
    assert_eq!(
        (
            p.bike_mass_kg,
            p.bike_com_height_m,
            p.bike_roll_inertia_kg_m2
        ),
        (9.0, 0.2667, 0.9)
    );
    assert_eq!(small.design.initial_roll_rate_deg_s, 30.0);
    let dlqr = small.dlqr.unwrap();
    assert_eq!(
        dlqr.q_diag,
        vec![5.9619e6, 2.4446, 3.4464, 7.8203e5, 9.7913e7]
    );
    assert_eq!(
        (dlqr.r, dlqr.dt_s, dlqr.initial_roll_rate_deg_s),
        (2.2404, 0.01, 20.0)
    );

    let vertical = builtin_preset("small-bike-vertical").unwrap();
    let BikeParams::Vertical(v) = vertical.bike else {
        panic!()
    };
    assert_eq!((v.pendulum_mass_kg, v.pendulum_length_m), (0.3739, 0.3354));
    // I1 about the centre of mass from I_r about the ground line (parallel axes).
    assert!((v.bike_inertia_com_kg_m2 - (0.9 - 9.0 * 0.2667f64.powi(2))).abs() < 1e-12);
    for field in [
        "bike.pendulum_hinge_height_m",
        "bike.pendulum_inertia_kg_m2",
    ] {
        assert!(
            vertical.assumed.iter().any(|a| a == field),
            "{field} not marked assumed"
        );
    }
    assert!(vertical.dlqr.is_none());

    let large = builtin_preset("large-bike-lateral").unwrap();
    let BikeParams::Lateral(l) = large.bike else {
        panic!()
    };
    assert_eq!(l.pendulum_inertia_xx_kg_m2, 0.0551);
    assert_eq!(l.pendulum_inertia_yy_kg_m2, 0.0551);
    assert_eq!(l.pendulum_inertia_zz_kg_m2, 0.0551);
    assert_eq!(large.design.initial_roll_deg, 6.0);
}

#[test]
fn non_physical_values_name_file_field_and_bound() {
    let cases = [
        (
            "small-bike-lateral",
            "bike",
            "pendulum_mass_kg",
            "-1.0",
            "must be > 0, got -1",
        ),
        (
            "small-bike-lateral",
            "bike",
            "bike_mass_kg",
            "0.0",
            "must be > 0, got 0",
        ),
        (
            "small-bike-lateral",
            "bike",
            "pendulum_length_m",
            "-0.15",
            "must be > 0, got -0.15",
        ),
        (
            "small-bike-lateral",
            "bike",
            "pendulum_inertia_yy_kg_m2",
            "-0.0055",
            "must be > 0",
        ),
        (
            "small-bike-lateral",
            "bike",
            "bike_roll_inertia_kg_m2",
            "nan",
            "must be finite, got NaN",
        ),
        (
            "small-bike-lateral",
            "bike",
            "gravity_m_s2",
            "inf",
            "must be finite, got inf",
        ),
        (
            "small-bike-vertical",
            "bike",
            "pendulum_hinge_height_m",
            "0.0",
            "must be > 0, got 0",
        ),
        (
            "small-bike-vertical",
            "bike",
            "pendulum_inertia_kg_m2",
            "-inf",
            "must be finite",
        ),
        (
            "large-bike-lateral",
            "motor",
            "inductance_h",
            "0.0",
            "must be > 0, got 0",
        ),
        (
            "large-bike-lateral",
            "motor",
            "resistance_ohm",
            "-14.5",
            "must be > 0, got -14.5",
        ),
        (
            "small-bike-lateral",
            "design",
            "torque_limit_nm",
            "-6.0",
            "must be > 0, got -6",
        ),
        (
            "small-bike-lateral",
            "design",
            "initial_roll_rate_deg_s",
            "nan",
            "must be finite",
        ),
        (
            "small-bike-lateral",
            "dlqr",
            "dt_s",
            "0.0",
            "must be > 0, got 0",
        ),
        (
            "small-bike-lateral",
            "dlqr",
            "r",
            "-2.0",
            "must be > 0, got -2",
        ),
    ];
    for (preset, table, key, value, reason_start) in cases {
        let edited = set(&text(preset), table, key, value);
        let (origin, field, reason) = preset_error(&edited);
        assert_eq!(origin, "edited.toml");
        assert_eq!(field, format!("{table}.{key}"));
        assert!(reason.starts_with(reason_start), "{field}: {reason}");
        // And the message a user reads has all three.
        let message = Preset::from_toml_str(&edited, "edited.toml")
            .unwrap_err()
            .to_string();
        assert!(
            message.contains("edited.toml")
                && message.contains(&field)
                && message.contains(reason_start),
            "{message}"
        );
    }
}

#[test]
fn list_values_are_checked_entry_by_entry() {
    let base = text("small-bike-lateral");
    let edited = set(&base, "dlqr", "q_diag", "[1.0, 2.0, -3.0, 4.0, 5.0]");
    let (_, field, reason) = preset_error(&edited);
    assert_eq!(
        (field.as_str(), reason.as_str()),
        ("dlqr.q_diag[2]", "must be >= 0, got -3")
    );

    let edited = set(&base, "dlqr", "q_diag", "[1.0, 2.0]");
    let (_, field, reason) = preset_error(&edited);
    assert_eq!(field, "dlqr.q_diag");
    assert!(reason.contains("5 entries"), "{reason}");

    let edited = set(&base, "design", "poles", "[-1.0, nan]");
    let (_, field, _) = preset_error(&edited);
    assert_eq!(field, "design.poles[1]");

    let edited = set(&base, "design", "poles", "[]");
    let (_, field, _) = preset_error(&edited);
    assert_eq!(field, "design.poles");
}

#[test]
fn unknown_fields_are_rejected_everywhere() {
    for (preset, table, anchor) in [
        ("small-bike-lateral", "bike", "kind = \"lateral\""),
        ("small-bike-vertical", "bike", "kind = \"vertical\""),
        ("small-bike-lateral", "motor", "[motor]"),
        ("small-bike-lateral", "design", "[design]"),
        ("small-bike-lateral", "dlqr", "[dlqr]"),
    ] {
        let edited = text(preset).replacen(anchor, &format!("{anchor}\nwheel_radius_m = 0.3"), 1);
        let (_, field, reason) = preset_error(&edited);
        assert!(
            reason.contains("unknown field") && reason.contains("wheel_radius_m"),
            "[{table}]: field {field}, reason {reason}"
        );
    }
    // At the top level.
    let edited = format!("colour = \"red\"\n{}", text("large-bike-lateral"));
    let (_, _, reason) = preset_error(&edited);
    assert!(
        reason.contains("unknown field") && reason.contains("colour"),
        "{reason}"
    );
    // A vertical-bike field in a lateral bike is unknown there too.
    let edited = text("small-bike-lateral").replacen(
        "kind = \"lateral\"",
        "kind = \"lateral\"\npendulum_inertia_kg_m2 = 0.01",
        1,
    );
    let (_, _, reason) = preset_error(&edited);
    assert!(reason.contains("unknown field"), "{reason}");
}

#[test]
fn structural_mistakes_are_errors_not_panics() {
    let base = text("small-bike-lateral");
    // Unknown kind of bicycle.
    let (_, field, reason) =
        preset_error(&base.replacen("kind = \"lateral\"", "kind = \"tandem\"", 1));
    assert_eq!(field, "bike.kind");
    assert!(reason.contains("tandem"));
    // A missing field.
    let (_, field, reason) = preset_error(&base.replacen("pendulum_length_m = 0.15", "", 1));
    assert_eq!(field, "bike");
    assert!(reason.contains("pendulum_length_m"), "{reason}");
    // A string where a number belongs.
    let (_, _, reason) = preset_error(&set(&base, "motor", "inductance_h", "\"0.965 H\""));
    assert!(
        reason.contains("invalid type") || reason.contains("expected"),
        "{reason}"
    );
    // Not TOML at all.
    let (_, field, _) = preset_error("[bike\nkind = ");
    assert_eq!(field, "(document)");
    // An assumed entry must name a field of the preset.
    let edited = base.replacen("\"bike.gravity_m_s2\",", "\"bike.gravity\",", 1);
    let (_, field, reason) = preset_error(&edited);
    assert_eq!(field, "assumed[0]");
    assert!(reason.contains("bike.gravity"), "{reason}");
    // ... a value, not a whole table.
    let edited = base.replacen("\"bike.gravity_m_s2\",", "\"bike\",", 1);
    let (_, field, _) = preset_error(&edited);
    assert_eq!(field, "assumed[0]");
    // A file that does not exist.
    let err = Preset::load(&preset_dir().join("no-such-bike.toml")).unwrap_err();
    assert!(matches!(err, DynamicsError::Io { .. }));
    assert!(err.to_string().contains("no-such-bike.toml"));
    // An unknown built-in name lists the known ones.
    let err = builtin_preset("tandem").unwrap_err().to_string();
    assert!(
        err.contains("small-bike-lateral") && err.contains("tandem"),
        "{err}"
    );
}

/// The serde derives round-trip (for users that store presets in other formats), and a
/// preset written back out as TOML reads back through the validating parser unchanged.
#[test]
fn presets_round_trip_through_serde() {
    for name in preset_names() {
        let preset = builtin_preset(name).unwrap();
        let json = serde_json::to_string(&preset).unwrap();
        let back: Preset = serde_json::from_str(&json).unwrap();
        assert_eq!(back, preset, "{name} via JSON");
        let toml_text = toml::to_string(&preset).unwrap();
        let back = Preset::from_toml_str(&toml_text, "written.toml").unwrap();
        assert_eq!(back, preset, "{name} via TOML");
    }
}

/// The derived `Deserialize` of an internally tagged enum: an unknown field inside the
/// bicycle must still be rejected by it (not only by `Preset::from_toml_str`).
#[test]
fn derived_deserialize_rejects_unknown_bike_fields_too() {
    let preset = builtin_preset("small-bike-lateral").unwrap();
    let mut value = serde_json::to_value(&preset).unwrap();
    value["bike"]["wheel_radius_m"] = serde_json::json!(0.3);
    let result: Result<Preset, _> = serde_json::from_value(value);
    assert!(result.is_err(), "unknown field accepted: {result:?}");
}

#[test]
fn the_printed_plant_is_read_and_its_shape_checked() {
    let plant = builtin_preset("small-bike-lateral")
        .unwrap()
        .dlqr
        .unwrap()
        .printed_plant
        .unwrap();
    assert_eq!(plant.a[1], vec![0.0223, 1.0011, -0.0517, -0.0037, 0.0211]);
    assert_eq!(plant.b, vec![0.0, 0.0006, 0.0, 0.0103, 0.0518]);
    // A row too short, and a B of the wrong length: named by field, not a panic.
    let short_row = text("small-bike-lateral").replace(
        "[0.1528, 0.0005, 0.0149, -0.2851, 0.8060]",
        "[0.1528, 0.0005, 0.0149, -0.2851]",
    );
    let (_, field, _) = preset_error(&short_row);
    assert_eq!(field, "dlqr.printed_plant.a");
    let long_b = text("small-bike-lateral").replace(
        "b = [0.0000, 0.0006, 0.0000, 0.0103, 0.0518]",
        "b = [0.0000, 0.0006, 0.0000, 0.0103, 0.0518, 1.0]",
    );
    let (_, field, reason) = preset_error(&long_b);
    assert_eq!(field, "dlqr.printed_plant.b");
    assert!(reason.contains("got 6"), "{reason}");
}

#[test]
fn the_reported_figures_are_read_and_checked() {
    let small = builtin_preset("small-bike-lateral").unwrap();
    let design = small.design.reported.unwrap();
    assert_eq!(design.peak_pendulum_rate_deg_s, Some(330.0));
    assert_eq!(design.failing_roll_rate_deg_s, None);
    let dlqr = small.dlqr.unwrap().reported.unwrap();
    assert_eq!(
        (dlqr.settling_time_s, dlqr.max_overshoot_deg),
        (Some(3.0), Some(1.0))
    );
    let vertical = builtin_preset("small-bike-vertical")
        .unwrap()
        .design
        .reported
        .unwrap();
    assert_eq!(
        (
            vertical.peak_pendulum_rate_deg_s,
            vertical.failing_roll_rate_deg_s
        ),
        (Some(450.0), Some(15.0))
    );
    let large = builtin_preset("large-bike-lateral")
        .unwrap()
        .design
        .reported
        .unwrap();
    assert_eq!(large.handlebar_max_roll_deg, Some(2.5));
    // A reported figure must be positive, and is named by its field.
    let bad = text("small-bike-vertical").replace(
        "failing_roll_rate_deg_s = 15.0",
        "failing_roll_rate_deg_s = -15.0",
    );
    let (_, field, reason) = preset_error(&bad);
    assert_eq!(field, "design.reported.failing_roll_rate_deg_s");
    assert!(reason.contains("> 0"), "{reason}");
}
