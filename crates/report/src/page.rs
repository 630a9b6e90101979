//! The page: one self-contained HTML document (figures inline as SVG, style and script
//! inline), so that it opens anywhere, offline, and can be mailed as one file.
//!
//! The script links the events table to the plots: a row's anchor is its event's id,
//! and whenever the page's `#fragment` names an event (a row clicked, a link
//! followed, the page opened at `run.html#ev-0-3`) its markers are highlighted and a
//! cursor line is drawn at its time in every time figure. It records any script error
//! in the root element's `data-errors` and sets `data-ready` when it has run, so that a
//! headless browser can tell that the page works.

use std::fmt::Write as _;

use crate::figures::Figure;
use crate::identity::{config_json, identity};
use crate::run::{Event, Run};
use crate::svg::escape;
use crate::timing::Timing;

/// Everything the page shows.
pub struct Parts<'a> {
    /// The runs (the log, and the comparison).
    pub runs: &'a [Run],
    /// The time figures.
    pub time_figures: &'a [Figure],
    /// The timing histograms.
    pub histograms: &'a [Figure],
    /// Every run's events.
    pub events: &'a [Event],
    /// Every run's timing.
    pub timing: &'a [Timing],
    /// What is missing, over all runs.
    pub missing: &'a [String],
}

const STYLE: &str = r#"
body { font: 14px/1.45 system-ui, sans-serif; margin: 16px 24px; color: #222; max-width: 1160px; }
h1 { font-size: 20px; margin: 0 0 8px; } h2 { font-size: 16px; margin: 22px 0 8px; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; } td, th { padding: 2px 10px 2px 0; text-align: left; vertical-align: top; }
th { font-weight: 600; color: #555; } table.events tr { cursor: pointer; } table.events tr:hover { background: #f3f6fb; }
table.events tr.fault td { color: #b00; } table.events tr.active { background: #ffe9a8; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
.missing { background: #fff3f0; border: 1px solid #e9b1a8; padding: 6px 12px; }
.complete { color: #2a7a2a; }
dl.identity { display: grid; grid-template-columns: max-content 1fr max-content 1fr; gap: 1px 12px; margin: 0; }
dl.identity dt { font-weight: 600; color: #555; } dl.identity dd { margin: 0; overflow-wrap: anywhere; }
svg.figure { display: block; margin: 4px 0; max-width: 100%; height: auto; }
.histograms { display: flex; flex-wrap: wrap; gap: 8px; }
details pre { background: #f7f7f7; padding: 8px; overflow: auto; max-height: 400px; font-size: 12px; }
.note { color: #666; }
"#;

/// Installed first, in the head, so that it sees every later script error.
const ERROR_RECORDER: &str = r#"
window.reportErrors = [];
window.onerror = function (message, source, line, column) {
  window.reportErrors.push(String(message) + ' (line ' + line + ':' + column + ')');
  document.documentElement.setAttribute('data-errors', window.reportErrors.join(' | '));
};
"#;

const SCRIPT: &str = r#"
(function () {
  var SVGNS = 'http://www.w3.org/2000/svg';
  function number(element, name) { return parseFloat(element.getAttribute(name)); }
  function pixel(svg, t) {
    var x0 = number(svg, 'data-x-min'), x1 = number(svg, 'data-x-max');
    var left = number(svg, 'data-left'), right = number(svg, 'data-right');
    var px = left + (t - x0) / (x1 - x0) * (right - left);
    return Math.min(right, Math.max(left, px));
  }
  function clear() {
    var active = document.querySelectorAll('.active');
    for (var i = 0; i < active.length; i++) { active[i].classList.remove('active'); }
    var cursors = document.querySelectorAll('.cursor');
    for (var j = 0; j < cursors.length; j++) { cursors[j].parentNode.removeChild(cursors[j]); }
  }
  function show(id) {
    var row = document.getElementById(id);
    if (!row || !row.hasAttribute('data-event')) { return false; }
    clear();
    row.classList.add('active');
    var t = number(row, 'data-t');
    var markers = document.querySelectorAll('.event-marker[data-event="' + id + '"]');
    for (var i = 0; i < markers.length; i++) { markers[i].classList.add('active'); }
    var figures = document.querySelectorAll('.time svg.figure');
    for (var k = 0; k < figures.length; k++) {
      var svg = figures[k];
      if (!isFinite(t)) { continue; }
      var line = document.createElementNS(SVGNS, 'line');
      var px = pixel(svg, t);
      line.setAttribute('class', 'cursor');
      line.setAttribute('data-event', id);
      line.setAttribute('x1', px); line.setAttribute('x2', px);
      line.setAttribute('y1', svg.getAttribute('data-top'));
      line.setAttribute('y2', svg.getAttribute('data-bottom'));
      svg.appendChild(line);
    }
    document.documentElement.setAttribute('data-cursor', id);
    return true;
  }
  var rows = document.querySelectorAll('table.events tr[data-event]');
  for (var i = 0; i < rows.length; i++) {
    rows[i].addEventListener('click', function (e) {
      e.preventDefault();
      var id = this.id;
      if (history.replaceState) { history.replaceState(null, '', '#' + id); }
      show(id);
      var plots = document.getElementById('plots');
      if (plots) { plots.scrollIntoView({ behavior: 'smooth' }); }
    });
  }
  var markers = document.querySelectorAll('.event-marker');
  for (var m = 0; m < markers.length; m++) {
    markers[m].addEventListener('click', function () {
      location.hash = this.getAttribute('data-event');
    });
  }
  window.addEventListener('hashchange', function () { show(location.hash.slice(1)); });
  if (location.hash.length > 1) { show(location.hash.slice(1)); }
  document.documentElement.setAttribute('data-ready', '1');
})();
"#;

/// The page.
pub fn render(parts: &Parts<'_>) -> String {
    let runs = parts.runs;
    let mut out = String::new();
    let title = match runs {
        [one] => format!("standstill run: {}", one.label),
        [a, b, ..] => format!("standstill run: {} beside {}", a.label, b.label),
        [] => "standstill run".to_owned(),
    };
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>{t}</title><script>{ERROR_RECORDER}</script><style>{STYLE}</style></head>\n\
         <body data-runs=\"{n}\" data-figures=\"{f}\" data-events=\"{e}\">\n<h1>{t}</h1>\n",
        t = escape(&title),
        n = runs.len(),
        f = parts.time_figures.len() + parts.histograms.len(),
        e = parts.events.len(),
    );
    missing_section(&mut out, parts);
    identity_section(&mut out, runs);
    out.push_str("<section id=\"plots\"><h2>Against time</h2>\n<p class=\"note\">Seconds since each run's first tick (its <code>/timing</code> deadline). Shading: the controller's mode");
    if runs.len() > 1 {
        let _ = write!(
            out,
            " ({} across the plot, {} as the strip along the bottom); {} solid, {} dashed",
            escape(&runs[0].label),
            escape(&runs[1].label),
            escape(&runs[0].label),
            escape(&runs[1].label)
        );
    }
    out.push_str(". Dashed red: the limits the controller applied. Vertical lines: the events (red: faults); click a line or a row of the events table to mark its time in every plot.</p>\n");
    for figure in parts.time_figures {
        figure_box(&mut out, "time", figure);
    }
    out.push_str("</section>\n");
    events_section(&mut out, parts);
    timing_section(&mut out, parts);
    let _ = write!(out, "<script>{SCRIPT}</script>\n</body></html>\n");
    out
}

/// One figure in its box, its id the figure's name (the events' links point there).
fn figure_box(out: &mut String, class: &str, figure: &Figure) {
    let _ = writeln!(
        out,
        "<div class=\"figure-box {class}\" id=\"figure-{}\">{}</div>",
        escape(&figure.name),
        figure.svg
    );
}

fn missing_section(out: &mut String, parts: &Parts<'_>) {
    if parts.missing.is_empty() {
        out.push_str("<p id=\"missing\" class=\"complete\">Complete: every channel, the startup and the shutdown event are there.</p>\n");
        return;
    }
    out.push_str("<section id=\"missing\" class=\"missing\"><h2>What is missing</h2><ul>\n");
    for line in parts.missing {
        let _ = writeln!(out, "<li>{}</li>", escape(line));
    }
    out.push_str("</ul></section>\n");
}

fn identity_section(out: &mut String, runs: &[Run]) {
    out.push_str("<section id=\"identity\"><h2>The run</h2>\n");
    let rows: Vec<Vec<(String, String)>> = runs.iter().map(identity).collect();
    if let [one] = rows.as_slice() {
        // One run: two pairs to a line, so that the plots start higher up the page.
        out.push_str("<dl class=\"identity\">\n");
        for (what, value) in one {
            let _ = writeln!(
                out,
                "<dt data-field=\"{w}\">{w}</dt><dd>{}</dd>",
                escape(value),
                w = escape(what)
            );
        }
        out.push_str("</dl>\n");
    } else {
        identity_table(out, runs, &rows);
    }
    for run in runs {
        if let Some(config) = config_json(run) {
            let _ = writeln!(
                out,
                "<details><summary>configuration of {}</summary><pre>{}</pre></details>",
                escape(&run.label),
                escape(&config)
            );
        }
    }
    out.push_str("</section>\n");
}

/// Two runs side by side, a column each.
fn identity_table(out: &mut String, runs: &[Run], rows: &[Vec<(String, String)>]) {
    out.push_str("<table class=\"identity\">\n");
    if runs.len() > 1 {
        out.push_str("<tr><th></th>");
        for run in runs {
            let _ = write!(out, "<th>{}</th>", escape(&run.label));
        }
        out.push_str("</tr>\n");
    }
    if let Some(first) = rows.first() {
        for (i, (what, _)) in first.iter().enumerate() {
            let _ = write!(
                out,
                "<tr data-field=\"{}\"><th>{}</th>",
                escape(what),
                escape(what)
            );
            for run_rows in rows {
                let value = run_rows.get(i).map_or("", |r| r.1.as_str());
                let _ = write!(out, "<td>{}</td>", escape(value));
            }
            out.push_str("</tr>\n");
        }
    }
    out.push_str("</table>\n");
}

fn events_section(out: &mut String, parts: &Parts<'_>) {
    let faults = parts.events.iter().filter(|e| e.fault).count();
    let _ = write!(
        out,
        "<section id=\"events\"><h2>Events and faults ({} events, {faults} faults)</h2>\n<table class=\"events\"><tr><th>t [s]</th>",
        parts.events.len()
    );
    let compare = parts.runs.len() > 1;
    if compare {
        out.push_str("<th>run</th>");
    }
    out.push_str("<th>kind</th><th>what</th></tr>\n");
    for event in parts.events {
        let label = parts.runs.get(event.run).map_or("", |r| r.label.as_str());
        let _ = write!(
            out,
            "<tr id=\"{id}\" data-event=\"{id}\" data-t=\"{t}\" data-run=\"{run}\"{class}><td class=\"num\"><a href=\"#{id}\">{shown}</a></td>",
            id = escape(&event.id),
            t = event.t_s,
            run = event.run,
            class = if event.fault { " class=\"fault\"" } else { "" },
            shown = if event.t_s.is_finite() {
                format!("{:.3}", event.t_s)
            } else {
                "?".to_owned()
            },
        );
        if compare {
            let _ = write!(out, "<td>{}</td>", escape(label));
        }
        let _ = writeln!(
            out,
            "<td>{}</td><td>{}</td></tr>",
            escape(&event.kind),
            escape(&event.summary)
        );
    }
    out.push_str("</table></section>\n");
}

fn timing_section(out: &mut String, parts: &Parts<'_>) {
    out.push_str("<section id=\"timing\"><h2>Timing</h2>\n<table class=\"timing\"><tr><th></th>");
    for t in parts.timing {
        let _ = write!(out, "<th colspan=\"3\">{}</th>", escape(&t.label));
    }
    out.push_str("</tr>\n<tr><th>per tick, \u{b5}s</th>");
    for _ in parts.timing {
        out.push_str("<th>p50</th><th>p99</th><th>max</th>");
    }
    out.push_str("</tr>\n");
    let figures = parts.timing.first().map_or(0, |t| t.distributions.len());
    for i in 0..figures {
        let name = &parts.timing[0].distributions[i];
        let _ = write!(
            out,
            "<tr data-figure=\"{}\"><th>{}</th>",
            escape(&name.name),
            escape(&name.title)
        );
        for t in parts.timing {
            match t.distributions.get(i) {
                Some(d) if d.count > 0 => {
                    let _ = write!(
                        out,
                        "<td class=\"num\">{:.1}</td><td class=\"num\">{:.1}</td><td class=\"num\">{:.1}</td>",
                        d.p50_us, d.p99_us, d.max_us
                    );
                }
                _ => out.push_str("<td colspan=\"3\">no tick</td>"),
            }
        }
        out.push_str("</tr>\n");
    }
    let mut count_row = |what: &str, key: &str, value: &dyn Fn(&Timing) -> String| {
        let _ = write!(out, "<tr data-count=\"{key}\"><th>{}</th>", escape(what));
        for t in parts.timing {
            let _ = write!(
                out,
                "<td class=\"num\" colspan=\"3\">{}</td>",
                escape(&value(t))
            );
        }
        out.push_str("</tr>\n");
    };
    count_row("ticks", "ticks", &|t| t.ticks.to_string());
    count_row("missed deadlines", "missed_deadlines", &|t| {
        t.missed_deadlines.to_string()
    });
    count_row("dropped records", "dropped_records", &|t| {
        t.dropped_records.to_string()
    });
    if parts.timing.iter().any(|t| t.stats.is_some()) {
        count_row("/stats windows (1 s)", "stats_windows", &|t| {
            t.stats
                .as_ref()
                .map_or("none".into(), |s| s.windows.to_string())
        });
        count_row("loop allocations (/stats)", "loop_allocations", &|t| {
            t.stats
                .as_ref()
                .map_or("-".into(), |s| s.loop_allocations.to_string())
        });
        count_row(
            "allocations in IPC sends (/stats)",
            "send_allocations",
            &|t| {
                t.stats
                    .as_ref()
                    .map_or("-".into(), |s| s.send_allocations.to_string())
            },
        );
        for (k, figure) in ["wake latency", "ipc", "controller", "sample age"]
            .iter()
            .enumerate()
        {
            count_row(
                &format!("{figure}: worst window p99 / max, \u{b5}s (/stats)"),
                "stats_worst",
                &|t| {
                    t.stats
                        .as_ref()
                        .and_then(|s| s.worst.get(k))
                        .map_or("-".into(), |(_, p99, max)| format!("{p99:.1} / {max:.1}"))
                },
            );
        }
    }
    out.push_str("</table>\n<div class=\"histograms\">\n");
    for figure in parts.histograms {
        figure_box(out, "histogram", figure);
    }
    out.push_str("</div></section>\n");
}
