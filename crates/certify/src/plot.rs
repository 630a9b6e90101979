//! One SVG per mechanism of its (roll, roll-rate) plane: the bound, the certified
//! ellipse and the simulated recoverable set ([`crate::PlaneSlice`]), drawn with the
//! report's plot primitives (`standstill_report::svg`), so that these figures look like
//! the run reports' and share their transform.
//!
//! Each plot shows 1.5 times the bound's extent along each axis; the bound of one
//! unstable mode (a strip) leaves the plot, and the plotting area clips it.

use standstill_report::svg::{Frame, LegendEntry, Range, Svg, escape, tick_label, ticks};

use crate::MechanismRow;

/// The figure, px.
const WIDTH: f64 = 640.0;
const HEIGHT: f64 = 440.0;
/// The plot shows `[-RANGE, RANGE]` times the bound's extent on each axis.
const RANGE: f64 = 1.5;

/// The SVG of `row`'s plane (see the module docs).
pub fn plane_svg(row: &MechanismRow) -> String {
    let (roll, rate) = (row.bound.roll_deg, row.bound.roll_rate_deg_s);
    let x = Range {
        min: -RANGE * roll,
        max: RANGE * roll,
    };
    let y = Range {
        min: -RANGE * rate,
        max: RANGE * rate,
    };
    let frame = Frame {
        top: 62.0,
        ..Frame::new(WIDTH, HEIGHT, x, y)
    };
    let mut svg = Svg::open(frame, "recovery-plane", row.mechanism);
    let lines = [
        format!("{}; {}", row.bicycle, row.input),
        format!(
            "{}; the bound crosses the axes at {:.3} deg and {:.2} deg/s",
            row.plane.controller, roll, rate
        ),
    ];
    for (i, line) in lines.iter().enumerate() {
        svg.raw(&format!(
            r#"<text class="label" x="{:.2}" y="{:.2}">{}</text>"#,
            frame.left,
            34.0 + 15.0 * i as f64,
            escape(line)
        ));
    }
    let x_ticks = ticks(x, 5);
    let spacing = match x_ticks.as_slice() {
        [a, b, ..] => b - a,
        _ => roll,
    };
    svg.axes(&x_ticks, &|v| tick_label(v, spacing), "roll rate, deg/s");
    svg.x_label("roll, deg");
    // The curves leave the plot (the strip is unbounded): clip them to its area.
    svg.raw(&format!(
        r#"<defs><clipPath id="plot-area"><rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}"/></clipPath></defs><g clip-path="url(#plot-area)">"#,
        frame.left,
        frame.top,
        frame.right - frame.left,
        frame.bottom - frame.top
    ));
    let closed = |points: &[[f64; 2]]| -> Vec<(f64, f64)> {
        points
            .iter()
            .chain(points.first())
            .map(|p| (p[0], p[1]))
            .collect()
    };
    svg.polyline(&closed(&row.plane.bound), BOUND);
    svg.polyline(&closed(&row.plane.simulated), SIMULATED);
    svg.polyline(&closed(&row.plane.certified), CERTIFIED);
    svg.raw("</g>");
    let entry = |label: &str, attrs: &str| LegendEntry {
        label: label.to_owned(),
        attrs: attrs.to_owned(),
        swatch: false,
    };
    svg.legend(&[
        entry("bound", BOUND),
        entry("simulated (converges)", SIMULATED),
        entry("certified", CERTIFIED),
    ]);
    svg.close()
}

/// How each curve is drawn.
const BOUND: &str = r##"fill="#e4e4e4" stroke="#555" stroke-width="1.5""##;
const SIMULATED: &str = r##"fill="#9ecae1" fill-opacity="0.6" stroke="#1f77b4" stroke-width="2""##;
const CERTIFIED: &str = r##"fill="none" stroke="#d62728" stroke-width="2" stroke-dasharray="6 3""##;

/// A file name for `row`'s plot: the mechanism and bicycle, lower case, words joined by
/// `-`.
pub fn plane_file_name(row: &MechanismRow) -> String {
    let words: Vec<String> = format!("{} {}", row.mechanism, row.bicycle)
        .split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(str::to_ascii_lowercase)
        .collect();
    format!("{}.svg", words.join("-"))
}
