//! Plot primitives: one data-to-pixel transform ([`Frame`]) and the SVG elements drawn
//! through it. Nothing here knows what a log is.
//!
//! Every figure's root element carries its transform as `data-*` attributes (the data
//! ranges and the plot box in pixels), so that the page's script can place a marker at
//! a time and a test can map a drawn point back to the value it shows.

use std::fmt::Write as _;

/// A closed interval of data values on one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// The value at the axis' start (left or bottom).
    pub min: f64,
    /// The value at its end (right or top).
    pub max: f64,
}

impl Range {
    /// The smallest range holding every finite value, widened by `pad` of its span on
    /// both sides; `None` when there is no finite value. A single value gets a span of
    /// its own, so that the transform never divides by zero.
    pub fn covering(values: impl IntoIterator<Item = f64>, pad: f64) -> Option<Range> {
        let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.into_iter().filter(|v| v.is_finite()) {
            min = min.min(v);
            max = max.max(v);
        }
        if min > max {
            return None;
        }
        let span = max - min;
        if span <= f64::EPSILON * max.abs().max(1.0) {
            let half = (0.1 * min.abs())
                .max(1e-9)
                .max(if min == 0.0 { 1.0 } else { 0.0 });
            return Some(Range {
                min: min - half,
                max: max + half,
            });
        }
        Some(Range {
            min: min - pad * span,
            max: max + pad * span,
        })
    }

    /// This range grown to hold `other` too.
    pub fn union(self, other: Range) -> Range {
        Range {
            min: self.min.min(other.min),
            max: self.max.max(other.max),
        }
    }

    fn span(self) -> f64 {
        self.max - self.min
    }
}

/// A plot: the pixel size of the figure, the plotting area inside it, and the data
/// ranges that area shows. [`Frame::px`] and [`Frame::py`] are the only transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Figure width, px.
    pub width: f64,
    /// Figure height, px.
    pub height: f64,
    /// The plotting area's left edge, px.
    pub left: f64,
    /// Its right edge, px.
    pub right: f64,
    /// Its top edge, px.
    pub top: f64,
    /// Its bottom edge, px.
    pub bottom: f64,
    /// The data range across.
    pub x: Range,
    /// The data range up.
    pub y: Range,
}

impl Frame {
    /// A figure of `width` x `height` px with the usual margins for tick labels.
    pub fn new(width: f64, height: f64, x: Range, y: Range) -> Frame {
        Frame {
            width,
            height,
            left: 72.0,
            right: width - 16.0,
            top: 30.0,
            bottom: height - 34.0,
            x,
            y,
        }
    }

    /// The pixel column of data value `x`.
    pub fn px(&self, x: f64) -> f64 {
        self.left + (x - self.x.min) / self.x.span() * (self.right - self.left)
    }

    /// The pixel row of data value `y` (SVG rows grow downwards).
    pub fn py(&self, y: f64) -> f64 {
        self.bottom - (y - self.y.min) / self.y.span() * (self.bottom - self.top)
    }

    /// `px` clamped to the plotting area (for bands and markers that start or end
    /// outside it).
    pub fn px_clamped(&self, x: f64) -> f64 {
        self.px(x).clamp(self.left, self.right)
    }
}

/// `text` with the five characters that mean something in HTML and XML escaped.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// Tick positions at 1, 2 or 5 times a power of ten inside `range`: of those spacings,
/// the one whose count of intervals over the range is nearest `target` (the larger
/// spacing on a tie) among those that put at least two ticks inside.
///
/// The nearest, not the first spacing at least `span / target`: rounding up alone can
/// more than double the spacing (21 becomes 50), and a range of +-42 with a target of 4
/// then got the single tick 0.
pub fn ticks(range: Range, target: usize) -> Vec<f64> {
    let target = target.max(1) as f64;
    let raw = range.span() / target;
    if !(raw.is_finite() && raw > 0.0) {
        return Vec::new();
    }
    let magnitude = 10f64.powf(raw.log10().floor());
    let inside = |step: f64| {
        let first = (range.min / step).ceil() as i64;
        let last = (range.max / step).floor() as i64;
        (first, last)
    };
    // Candidates around the raw spacing, from the largest down (the smallest ones only
    // win where the larger put fewer than two ticks inside).
    let mut best: Option<(f64, f64)> = None;
    for step in [10.0, 5.0, 2.0, 1.0, 0.5, 0.2, 0.1].map(|m| m * magnitude) {
        let (first, last) = inside(step);
        if last - first < 1 {
            continue;
        }
        let miss = (range.span() / step - target).abs();
        if best.is_none_or(|(_, best_miss)| miss < best_miss) {
            best = Some((step, miss));
        }
    }
    let step = best.map_or(magnitude, |(step, _)| step);
    let (first, last) = inside(step);
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A tick label: as many decimals as the spacing of the ticks needs, and no `-0`.
pub fn tick_label(value: f64, spacing: f64) -> String {
    let decimals = if spacing > 0.0 {
        (-spacing.log10().floor()).clamp(0.0, 9.0) as usize
    } else {
        0
    };
    let text = format!("{value:.decimals$}");
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        text.trim_start_matches('-').to_owned()
    } else {
        text
    }
}

/// At most about `2 * columns` of the points, keeping each pixel column's first, lowest,
/// highest and last point in their order: the drawn line looks the same, and every
/// point drawn is a point of the data. Fewer points than that come back as they are.
pub fn decimate(points: &[(f64, f64)], frame: &Frame, columns: usize) -> Vec<(f64, f64)> {
    if points.len() <= 4 * columns.max(1) {
        return points.to_vec();
    }
    let mut out = Vec::with_capacity(4 * columns);
    let mut bucket: Vec<(f64, f64)> = Vec::new();
    let mut current = None;
    let flush = |bucket: &mut Vec<(f64, f64)>, out: &mut Vec<(f64, f64)>| {
        let (Some(first), Some(last)) = (bucket.first().copied(), bucket.last().copied()) else {
            return;
        };
        let lowest = bucket
            .iter()
            .copied()
            .fold(first, |a, b| if b.1 < a.1 { b } else { a });
        let highest = bucket
            .iter()
            .copied()
            .fold(first, |a, b| if b.1 > a.1 { b } else { a });
        let mut keep = vec![first, lowest, highest, last];
        keep.sort_by(|a, b| a.0.total_cmp(&b.0));
        keep.dedup();
        out.extend(keep);
        bucket.clear();
    };
    let width = (frame.right - frame.left).max(1.0);
    for &(x, y) in points {
        let column = ((frame.px(x) - frame.left) / width * columns as f64).floor() as i64;
        if current != Some(column) {
            flush(&mut bucket, &mut out);
            current = Some(column);
        }
        bucket.push((x, y));
    }
    flush(&mut bucket, &mut out);
    out
}

/// Every figure's style, inside the figure: a figure shown on its own (an SVG file, a
/// notebook's `SVG(...)`) looks as it does in the page. Scoped to `svg.figure`,
/// because a `<style>` in an inline SVG applies to the whole HTML page.
const FIGURE_STYLE: &str = r#"
svg.figure { font: 11px system-ui, sans-serif; background: #fff; }
svg.figure .title { font-size: 13px; font-weight: 600; fill: #222; } svg.figure .tick, svg.figure .label, svg.figure .legend-label, svg.figure .limit-label { fill: #555; }
svg.figure .grid { stroke: #eee; } svg.figure .border { fill: none; stroke: #999; }
svg.figure .series { fill: none; stroke-width: 1.3; } svg.figure .run-0 { stroke: #1f5fbf; } svg.figure .run-1 { stroke: #d9661f; stroke-dasharray: 5 3; }
svg.figure .mode { stroke: none; } svg.figure .mode-waiting { fill: #8a8a8a; fill-opacity: .16; } svg.figure .mode-balancing { fill: #3c9d3c; fill-opacity: .12; }
svg.figure .mode-safe { fill: #d9534f; fill-opacity: .30; } svg.figure .mode-label { fill: #a02020; font-size: 11px; } svg.figure .mode-unknown { fill: #9467bd; fill-opacity: .2; }
svg.figure .limit { stroke: #b00; stroke-dasharray: 6 4; stroke-width: 1; } svg.figure .limit-label { fill: #b00; }
svg.figure .event-marker { stroke: #666; stroke-opacity: .45; stroke-width: 1; cursor: pointer; } svg.figure .event-marker.fault { stroke: #d00; stroke-opacity: .8; }
svg.figure .event-marker.outside { stroke-dasharray: 2 2; } svg.figure .event-marker.active { stroke: #000; stroke-opacity: 1; stroke-width: 2.5; }
svg.figure .cursor { stroke: #e0a000; stroke-width: 2; pointer-events: none; }
svg.figure .bar.run-0 { fill: #1f5fbf; fill-opacity: .55; stroke: none; } svg.figure .bar.run-1 { fill: #d9661f; fill-opacity: .35; stroke: #d9661f; stroke-dasharray: none; }
svg.figure .percentile { stroke-width: 1; } svg.figure .percentile.p50 { stroke-dasharray: 2 2; } svg.figure .percentile.p99 { stroke-dasharray: 6 3; }
"#;

/// An SVG figure being drawn.
#[derive(Debug)]
pub struct Svg {
    frame: Frame,
    out: String,
}

impl Svg {
    /// Opens a figure named `name` (its `data-figure`) with `title` above the plot.
    pub fn open(frame: Frame, name: &str, title: &str) -> Svg {
        let mut out = String::new();
        let _ = write!(
            out,
            r#"<svg xmlns="http://www.w3.org/2000/svg" class="figure" viewBox="0 0 {w} {h}" width="{w}" height="{h}" data-figure="{name}" data-x-min="{x0}" data-x-max="{x1}" data-y-min="{y0}" data-y-max="{y1}" data-left="{l}" data-right="{r}" data-top="{t}" data-bottom="{b}" role="img" aria-label="{title}">"#,
            w = frame.width,
            h = frame.height,
            name = escape(name),
            x0 = frame.x.min,
            x1 = frame.x.max,
            y0 = frame.y.min,
            y1 = frame.y.max,
            l = frame.left,
            r = frame.right,
            t = frame.top,
            b = frame.bottom,
            title = escape(title),
        );
        let _ = write!(out, "<style>{FIGURE_STYLE}</style>");
        let _ = write!(
            out,
            r#"<text class="title" x="{}" y="18">{}</text>"#,
            frame.left,
            escape(title)
        );
        Svg { frame, out }
    }

    /// The figure's transform.
    pub fn frame(&self) -> &Frame {
        &self.frame
    }

    /// The plotting area's border, grid lines and tick labels, and the axis labels.
    /// `x_label_of` turns an x tick's data value into its label (a log axis shows
    /// `10^v`).
    pub fn axes(&mut self, x_ticks: &[f64], x_label_of: &dyn Fn(f64) -> String, y_label: &str) {
        let f = self.frame;
        let y_ticks = ticks(f.y, 4);
        let y_spacing = match y_ticks.as_slice() {
            [a, b, ..] => b - a,
            _ => f.y.span(),
        };
        self.out.push_str(r#"<g class="axes">"#);
        for &y in &y_ticks {
            let py = f.py(y);
            let _ = write!(
                self.out,
                r#"<line class="grid" x1="{:.2}" y1="{py:.2}" x2="{:.2}" y2="{py:.2}"/><text class="tick" x="{:.2}" y="{:.2}" text-anchor="end">{}</text>"#,
                f.left,
                f.right,
                f.left - 6.0,
                py + 4.0,
                escape(&tick_label(y, y_spacing))
            );
        }
        for &x in x_ticks {
            let px = f.px(x);
            let _ = write!(
                self.out,
                r#"<line class="grid" x1="{px:.2}" y1="{:.2}" x2="{px:.2}" y2="{:.2}"/><text class="tick" x="{px:.2}" y="{:.2}" text-anchor="middle">{}</text>"#,
                f.top,
                f.bottom,
                f.bottom + 16.0,
                escape(&x_label_of(x))
            );
        }
        let _ = write!(
            self.out,
            r#"<rect class="border" x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}"/><text class="label" x="16" y="{:.2}" transform="rotate(-90 16 {:.2})" text-anchor="middle">{}</text></g>"#,
            f.left,
            f.top,
            f.right - f.left,
            f.bottom - f.top,
            (f.top + f.bottom) / 2.0,
            (f.top + f.bottom) / 2.0,
            escape(y_label)
        );
    }

    /// The x axis' label, under the tick labels at the right end.
    pub fn x_label(&mut self, label: &str) {
        let _ = write!(
            self.out,
            r#"<text class="label" x="{:.2}" y="{:.2}" text-anchor="end">{}</text>"#,
            self.frame.right,
            self.frame.height - 4.0,
            escape(label)
        );
    }

    /// A shaded band across the plot from `x0` to `x1` (data), `rows` of the plot's
    /// height from its top (`(0.0, 1.0)` is the full height), with a tooltip.
    pub fn band(&mut self, x0: f64, x1: f64, rows: (f64, f64), attrs: &str, tooltip: &str) {
        let f = self.frame;
        let (a, b) = (f.px_clamped(x0), f.px_clamped(x1));
        if b <= a {
            return;
        }
        let height = f.bottom - f.top;
        let _ = write!(
            self.out,
            r#"<rect {attrs} x="{a:.2}" y="{:.2}" width="{:.2}" height="{:.2}"><title>{}</title></rect>"#,
            f.top + rows.0 * height,
            b - a,
            (rows.1 - rows.0) * height,
            escape(tooltip)
        );
    }

    /// A horizontal line at data value `y` across the plot, labelled at its right end.
    pub fn hline(&mut self, y: f64, attrs: &str, label: &str) {
        let f = self.frame;
        let py = f.py(y);
        let _ = write!(
            self.out,
            r#"<line {attrs} x1="{:.2}" y1="{py:.2}" x2="{:.2}" y2="{py:.2}"/><text class="limit-label" x="{:.2}" y="{:.2}" text-anchor="end">{}</text>"#,
            f.left,
            f.right,
            f.right - 4.0,
            py - 3.0,
            escape(label)
        );
    }

    /// A vertical line at data value `x` over the plot's height, with a tooltip.
    pub fn vline(&mut self, x: f64, attrs: &str, tooltip: &str) {
        let f = self.frame;
        let px = f.px_clamped(x);
        let _ = write!(
            self.out,
            r#"<line {attrs} x1="{px:.2}" y1="{:.2}" x2="{px:.2}" y2="{:.2}"><title>{}</title></line>"#,
            f.top,
            f.bottom,
            escape(tooltip)
        );
    }

    /// The points as polylines through the transform; a non-finite value breaks the
    /// line (a NaN sample is a gap, not a zero).
    pub fn polyline(&mut self, points: &[(f64, f64)], attrs: &str) {
        let f = self.frame;
        let mut segment = String::new();
        let flush = |segment: &mut String, out: &mut String| {
            if !segment.is_empty() {
                let _ = write!(
                    out,
                    r#"<polyline {attrs} points="{}"/>"#,
                    segment.trim_end()
                );
                segment.clear();
            }
        };
        for &(x, y) in points {
            if x.is_finite() && y.is_finite() {
                let _ = write!(segment, "{:.2},{:.2} ", f.px(x), f.py(y));
            } else {
                flush(&mut segment, &mut self.out);
            }
        }
        flush(&mut segment, &mut self.out);
    }

    /// A bar from `x0` to `x1` (data) up to `y` from the x axis.
    pub fn bar(&mut self, x0: f64, x1: f64, y: f64, attrs: &str, tooltip: &str) {
        let f = self.frame;
        let (a, b) = (f.px_clamped(x0), f.px_clamped(x1));
        let top = f.py(y).clamp(f.top, f.bottom);
        let _ = write!(
            self.out,
            r#"<rect {attrs} x="{a:.2}" y="{top:.2}" width="{:.2}" height="{:.2}"><title>{}</title></rect>"#,
            (b - a).max(0.0),
            f.bottom - top,
            escape(tooltip)
        );
    }

    /// A legend in the top right corner: each entry a short line drawn with its
    /// attributes (or a swatch, for a shaded entry) and its label.
    pub fn legend(&mut self, entries: &[LegendEntry]) {
        let f = self.frame;
        let mut x = f.right;
        let y = 18.0;
        // Right to left, so that the legend ends at the plot's right edge.
        let mut items = Vec::new();
        for entry in entries.iter().rev() {
            let text_width = 6.5 * entry.label.chars().count() as f64;
            x -= text_width + 28.0;
            let mark = if entry.swatch {
                format!(
                    r#"<rect {} x="{:.2}" y="{:.2}" width="18" height="10"/>"#,
                    entry.attrs,
                    x,
                    y - 9.0
                )
            } else {
                format!(
                    r#"<line {} x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}"/>"#,
                    entry.attrs,
                    x,
                    y - 4.0,
                    x + 18.0,
                    y - 4.0
                )
            };
            items.push(format!(
                r#"{mark}<text class="legend-label" x="{:.2}" y="{y:.2}">{}</text>"#,
                x + 22.0,
                escape(&entry.label)
            ));
        }
        self.out.push_str(r#"<g class="legend">"#);
        for item in items.into_iter().rev() {
            self.out.push_str(&item);
        }
        self.out.push_str("</g>");
    }

    /// Raw SVG markup, for what the primitives do not cover.
    pub fn raw(&mut self, markup: &str) {
        self.out.push_str(markup);
    }

    /// The finished figure.
    pub fn close(mut self) -> String {
        self.out.push_str("</svg>");
        self.out
    }
}

/// One entry of a [`Svg::legend`].
#[derive(Debug, Clone, PartialEq)]
pub struct LegendEntry {
    /// What it stands for.
    pub label: String,
    /// The attributes its mark is drawn with (class and style, as in the plot).
    pub attrs: String,
    /// A filled swatch (a shaded band) rather than a line.
    pub swatch: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> Frame {
        Frame::new(
            1000.0,
            200.0,
            Range {
                min: 0.0,
                max: 10.0,
            },
            Range {
                min: -1.0,
                max: 1.0,
            },
        )
    }

    #[test]
    fn the_transform_maps_the_ranges_onto_the_plot_box() {
        let f = frame();
        assert_eq!(f.px(0.0), f.left);
        assert_eq!(f.px(10.0), f.right);
        assert_eq!(f.py(-1.0), f.bottom);
        assert_eq!(f.py(1.0), f.top);
        assert_eq!(f.py(0.0), (f.top + f.bottom) / 2.0);
    }

    #[test]
    fn ticks_are_round_and_inside() {
        let t = ticks(
            Range {
                min: -0.13,
                max: 0.41,
            },
            4,
        );
        // A step of 0.2: 2.7 intervals over the span, nearer 4 than the 5.4 of 0.1.
        assert_eq!(t.len(), 3, "{t:?}");
        assert!(t[0].abs() < 1e-12 && (t[2] - 0.4).abs() < 1e-12, "{t:?}");
        // +-42 with a target of 4: a spacing of 20 (4.2 intervals), not 50 (one tick).
        let t = ticks(
            Range {
                min: -42.0,
                max: 42.0,
            },
            4,
        );
        assert_eq!(t, vec![-40.0, -20.0, 0.0, 20.0, 40.0]);
        // A range narrower than the raw spacing's magnitude still gets two ticks.
        let t = ticks(
            Range {
                min: 0.95,
                max: 1.05,
            },
            1,
        );
        assert!(t.len() >= 2, "{t:?}");
        assert_eq!(tick_label(-0.0, 0.1), "0.0");
        assert_eq!(tick_label(2.0, 0.5), "2.0");
        assert_eq!(tick_label(20.0, 10.0), "20");
    }

    #[test]
    fn a_constant_gets_a_span_and_nothing_finite_no_range() {
        let r = Range::covering([3.0, 3.0, f64::NAN], 0.0).expect("a range");
        assert!(r.min < 3.0 && r.max > 3.0);
        let zero = Range::covering([0.0], 0.0).expect("a range");
        assert!(zero.min < 0.0 && zero.max > 0.0);
        assert_eq!(Range::covering([f64::NAN, f64::INFINITY], 0.1), None);
    }

    #[test]
    fn a_nan_breaks_the_line() {
        let mut svg = Svg::open(frame(), "f", "t");
        svg.polyline(
            &[
                (0.0, 0.0),
                (1.0, 0.5),
                (2.0, f64::NAN),
                (3.0, 0.0),
                (4.0, 0.1),
            ],
            "",
        );
        let out = svg.close();
        assert_eq!(out.matches("<polyline").count(), 2);
    }

    #[test]
    fn decimation_keeps_each_columns_extremes() {
        let f = frame();
        let points: Vec<(f64, f64)> = (0..100_000)
            .map(|i| {
                let x = i as f64 * 1e-4;
                (x, (x * 7.0).sin())
            })
            .collect();
        let kept = decimate(&points, &f, 500);
        assert!(
            kept.len() <= 4 * 500 + 4 && kept.len() > 500,
            "{}",
            kept.len()
        );
        let max = kept.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        let all_max = points.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        assert_eq!(max, all_max);
        assert!(kept.iter().all(|p| points.contains(p)));
        assert!(kept.windows(2).all(|w| w[0].0 <= w[1].0));
    }

    #[test]
    fn text_is_escaped() {
        assert_eq!(
            escape("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
    }
}
