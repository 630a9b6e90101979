//! One SVG per mechanism of its (roll, roll-rate) plane: the bound, the certified
//! ellipse and the simulated recoverable set ([`crate::PlaneSlice`]), written by hand
//! (a few dozen lines of SVG need no plotting library).
//!
//! The axes are scaled by the bound's extents along them, so that every plot shows the
//! bound crossing its axes at the same place and the other curves as fractions of it;
//! the ticks give the values in deg and deg/s.

use std::fmt::Write;

use crate::MechanismRow;

/// Canvas size and the plot area inside it, px.
const WIDTH: f64 = 520.0;
const HEIGHT: f64 = 430.0;
const LEFT: f64 = 70.0;
const RIGHT: f64 = 500.0;
const TOP: f64 = 50.0;
const BOTTOM: f64 = 370.0;
/// The plot shows `[-RANGE, RANGE]` times the bound's extent on each axis.
const RANGE: f64 = 1.5;

/// `text` with the characters SVG reserves escaped.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The SVG of `row`'s plane (see the module docs).
pub fn plane_svg(row: &MechanismRow) -> String {
    let (roll, rate) = (row.bound.roll_deg, row.bound.roll_rate_deg_s);
    let x = |roll_deg: f64| LEFT + (roll_deg / roll + RANGE) / (2.0 * RANGE) * (RIGHT - LEFT);
    let y = |rate_deg_s: f64| TOP + (RANGE - rate_deg_s / rate) / (2.0 * RANGE) * (BOTTOM - TOP);
    let polygon = |points: &[[f64; 2]]| -> String {
        points
            .iter()
            .map(|p| format!("{:.1},{:.1}", x(p[0]), y(p[1])))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let mut svg = String::new();
    // Writing to a String cannot fail: the results are ignored below for that reason.
    let _ = write!(
        svg,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" viewBox="0 0 {WIDTH} {HEIGHT}" font-family="sans-serif" font-size="12">
<rect width="{WIDTH}" height="{HEIGHT}" fill="white"/>
<text x="{mid}" y="20" text-anchor="middle" font-size="14">{title}</text>
<text x="{mid}" y="36" text-anchor="middle" fill="#555">{subtitle}</text>
<defs><clipPath id="area"><rect x="{LEFT}" y="{TOP}" width="{w}" height="{h}"/></clipPath></defs>
<g clip-path="url(#area)">
<polygon points="{bound}" fill="#e4e4e4" stroke="#555" stroke-width="1.5"/>
<polygon points="{simulated}" fill="#9ecae1" fill-opacity="0.6" stroke="#1f77b4" stroke-width="2"/>
<polygon points="{certified}" fill="none" stroke="#d62728" stroke-width="2" stroke-dasharray="6 3"/>
<line x1="{LEFT}" y1="{y0}" x2="{RIGHT}" y2="{y0}" stroke="#999"/>
<line x1="{x0}" y1="{TOP}" x2="{x0}" y2="{BOTTOM}" stroke="#999"/>
</g>
<rect x="{LEFT}" y="{TOP}" width="{w}" height="{h}" fill="none" stroke="#333"/>
"##,
        mid = 0.5 * WIDTH,
        title = escape(&format!("{}, {}", row.mechanism, row.bicycle)),
        subtitle = escape(&format!("{}; {}", row.input, row.plane.controller)),
        w = RIGHT - LEFT,
        h = BOTTOM - TOP,
        bound = polygon(&row.plane.bound),
        simulated = polygon(&row.plane.simulated),
        certified = polygon(&row.plane.certified),
        x0 = x(0.0),
        y0 = y(0.0),
    );
    for k in [-1.0, 0.0, 1.0] {
        let _ = writeln!(
            svg,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">{:.2}</text>"##,
            x(k * roll),
            BOTTOM + 16.0,
            k * roll
        );
        let _ = writeln!(
            svg,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="end">{:.1}</text>"##,
            LEFT - 6.0,
            y(k * rate) + 4.0,
            k * rate
        );
    }
    let _ = writeln!(
        svg,
        r##"<text x="{:.1}" y="{:.1}" text-anchor="middle">roll, deg</text>"##,
        0.5 * (LEFT + RIGHT),
        BOTTOM + 34.0
    );
    let _ = writeln!(
        svg,
        r##"<text transform="translate(16 {:.1}) rotate(-90)" text-anchor="middle">roll rate, deg/s</text>"##,
        0.5 * (TOP + BOTTOM)
    );
    let legend = [
        ("#555", "", "bound (null-controllable)"),
        ("#1f77b4", "", "simulated (converges)"),
        ("#d62728", " stroke-dasharray=\"6 3\"", "certified ellipse"),
    ];
    for (i, (colour, dash, label)) in legend.iter().enumerate() {
        let lx = LEFT - 50.0 + 180.0 * i as f64;
        let ly = HEIGHT - 14.0;
        let _ = writeln!(
            svg,
            r##"<line x1="{lx:.1}" y1="{ly:.1}" x2="{:.1}" y2="{ly:.1}" stroke="{colour}" stroke-width="2"{dash}/><text x="{:.1}" y="{:.1}">{label}</text>"##,
            lx + 18.0,
            lx + 22.0,
            ly + 4.0
        );
    }
    svg.push_str("</svg>\n");
    svg
}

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
