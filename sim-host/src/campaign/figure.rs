//! The report's SVG figures, drawn with plotters: a plot with its axes
//! and, at its right, outside the data, a legend panel that shows each
//! series as it is drawn (solid line, dashed line or marker) and the
//! figure's notes. Text is at least 12 px; tick labels carry no spurious
//! decimals (`500`, `-60`, `0.25`).

use plotters::prelude::*;

/// A series of a figure.
pub struct Series {
    /// Its legend entry.
    pub name: String,
    /// Its colour.
    pub color: RGBColor,
    /// Its points; a non-finite one breaks a line.
    pub points: Vec<(f64, f64)>,
    /// Drawn dashed.
    pub dashed: bool,
}

/// The plot's size, px.
const PLOT: (u32, u32) = (560, 380);
/// The legend panel's width, px.
const LEGEND_W: u32 = 250;
/// Tick, legend and note text, in plotters' size (its SVG writes
/// `font-size` as this / 1.24: 15 is 12.1 px).
const TEXT_PX: u32 = 15;
/// Line height in the legend panel, px.
const LINE_PX: i32 = 18;
/// Characters of a note line in the legend panel.
const NOTE_CHARS: usize = 30;

fn bounds(points: impl Iterator<Item = (f64, f64)>) -> Option<(f64, f64, f64, f64)> {
    let mut b: Option<(f64, f64, f64, f64)> = None;
    for (x, y) in points.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        b = Some(b.map_or((x, x, y, y), |(a, bx, c, d)| (a.min(x), bx.max(x), c.min(y), d.max(y))));
    }
    b.map(|(a, b, c, d)| {
        let (px, py) = ((b - a).max(1e-12) * 0.03, (d - c).max(1e-12) * 0.05);
        (a - px, b + px, c.min(0.0), d + py)
    })
}

/// A tick label: six significant digits at most, trailing zeros and a
/// trailing point dropped.
pub fn tick(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v.is_finite() { "0".into() } else { v.to_string() };
    }
    let decimals = (5 - v.abs().log10().floor() as i32).clamp(0, 12) as usize;
    let text = format!("{v:.decimals$}");
    let text = if text.contains('.') { text.trim_end_matches('0').trim_end_matches('.') } else { &text };
    if text == "-0" {
        "0".into()
    } else {
        text.to_string()
    }
}

/// `text` cut into lines of at most `width` characters at spaces.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split_whitespace() {
        match lines.last_mut() {
            Some(l) if l.chars().count() + 1 + word.chars().count() <= width => {
                l.push(' ');
                l.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
}

/// The notes of a figure: the caller's, then each pair of series of
/// identical points, the earlier drawn under the later, which a reader
/// would otherwise take for a missing series.
fn notes_of(series: &[Series], notes: &[String]) -> Vec<String> {
    let mut out = notes.to_vec();
    for (i, a) in series.iter().enumerate() {
        if let Some(b) = series[i + 1..].iter().find(|b| !a.points.is_empty() && b.points == a.points) {
            out.push(format!("{} is drawn under {}: the two are identical here.", a.name, b.name));
        }
    }
    out
}

/// An SVG figure; `scatter` draws markers instead of lines; `notes` go
/// into the legend panel, below the entries. Empty if nothing is finite.
pub fn figure(title: &str, x_label: &str, y_label: &str, series: &[Series], scatter: bool, notes: &[String]) -> String {
    let mut svg = String::new();
    let Some((x0, x1, mut y0, y1)) = bounds(series.iter().flat_map(|s| s.points.iter().copied())) else {
        return String::new();
    };
    if scatter {
        y0 = series.iter().flat_map(|s| s.points.iter().map(|p| p.1)).filter(|v| v.is_finite()).fold(f64::INFINITY, f64::min);
        y0 -= (y1 - y0).abs() * 0.05 + 1e-12;
    }
    let notes = notes_of(series, notes);
    {
        let root = SVGBackend::with_string(&mut svg, (PLOT.0 + LEGEND_W, PLOT.1)).into_drawing_area();
        let draw = || -> Result<(), Box<dyn std::error::Error + '_>> {
            root.fill(&WHITE)?;
            let (plot, panel) = root.split_horizontally(PLOT.0);
            let text = ("sans-serif", TEXT_PX);
            let mut chart = ChartBuilder::on(&plot)
                .caption(title, ("sans-serif", 19))
                .margin(10)
                .x_label_area_size(48)
                .y_label_area_size(72)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .label_style(text)
                .axis_desc_style(("sans-serif", TEXT_PX + 1))
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .light_line_style(WHITE.mix(0.0))
                .draw()?;
            for s in series {
                let c = s.color;
                let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
                if scatter {
                    chart.draw_series(s.points.iter().filter(finite).map(|p| Circle::new(*p, 2, c.mix(0.5).filled())))?;
                    continue;
                }
                // A line breaks where a point is not finite.
                for run in s.points.split(|p| !finite(&p)).filter(|r| !r.is_empty()) {
                    if s.dashed {
                        chart.draw_series(DashedLineSeries::new(run.to_vec(), 6, 4, c.stroke_width(2)))?;
                    } else {
                        chart.draw_series(LineSeries::new(run.to_vec(), c.stroke_width(2)))?;
                    }
                }
            }
            // The legend panel: each entry as it is drawn, then the notes.
            let mut y = 44;
            for s in series.iter().filter(|s| s.points.iter().any(|p| p.0.is_finite() && p.1.is_finite())) {
                let c = s.color;
                if scatter {
                    panel.draw(&Circle::new((17, y), 4, c.mix(0.7).filled()))?;
                } else if s.dashed {
                    for x in [4, 16] {
                        panel.draw(&PathElement::new(vec![(x, y), (x + 8, y)], c.stroke_width(2)))?;
                    }
                } else {
                    panel.draw(&PathElement::new(vec![(4, y), (28, y)], c.stroke_width(2)))?;
                }
                for (k, line) in wrap(&s.name, NOTE_CHARS - 4).iter().enumerate() {
                    panel.draw(&Text::new(line.clone(), (36, y - 8 + LINE_PX * k as i32), text))?;
                    if k > 0 {
                        y += LINE_PX;
                    }
                }
                y += LINE_PX + 4;
            }
            y += 8;
            for note in &notes {
                for line in wrap(note, NOTE_CHARS) {
                    panel.draw(&Text::new(line, (4, y - 8), text.into_font().color(&RGBColor(90, 90, 90))))?;
                    y += LINE_PX;
                }
                y += 6;
            }
            root.present()?;
            Ok(())
        };
        if draw().is_err() {
            return String::new();
        }
    }
    svg
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_have_no_spurious_decimals() {
        assert_eq!(tick(500.0), "500");
        assert_eq!(tick(-60.0), "-60");
        assert_eq!(tick(0.25), "0.25");
        assert_eq!(tick(1.5e-7), "0.00000015");
        assert_eq!(tick(-0.0), "0");
        assert_eq!(tick(1234567.0), "1234567");
        assert_eq!(tick(0.1 + 0.2), "0.3");
    }

    #[test]
    fn notes_wrap_at_spaces_and_identical_series_are_noted() {
        assert_eq!(wrap("a bb ccc dddd", 6), ["a bb", "ccc", "dddd"]);
        let s = |name: &str, y: f64| Series { name: name.into(), color: BLACK, points: vec![(0.0, y), (1.0, y)], dashed: false };
        let notes = notes_of(&[s("DG", 1.0), s("TG", 1.0), s("other", 2.0)], &[]);
        assert_eq!(notes, ["DG is drawn under TG: the two are identical here."]);
    }
}
