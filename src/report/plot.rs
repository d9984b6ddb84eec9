//! SVG plots for the HTML report, drawn with plotters' SVG backend.
//!
//! plotters is built without its font features (no `ttf`, no `ab_glyph`): its SVG backend writes
//! every label as an SVG `<text>` element that the browser lays out, and plotters only
//! estimates the label sizes for its layout, which is all an SVG needs.
//!
//! Long traces are thinned before plotting ([`downsample`]) so that a report of 80 000-step
//! runs stays small: a plot is ~450 px wide, and keeping the minimum and the maximum of each of
//! a few hundred buckets draws the same picture as every point (peaks are never cut).

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Text safe in HTML content and in a quoted attribute; control characters (other than line
/// breaks and tabs) replaced by U+FFFD.
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            '\n' | '\t' => out.push(ch),
            // Terminal escape codes from an engine's stderr.
            c if c.is_control() => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

/// Points kept per plotted series.
pub const MAX_POINTS: usize = 1200;

pub const WIDTH: u32 = 440;
pub const HEIGHT: u32 = 270;

/// Keeps the smallest and the largest sample of each of `max / 2` equal index buckets (in
/// their order), the first and the last sample; drops non-finite values.
pub fn downsample(t: &[f64], y: &[f64], max: usize) -> Vec<(f64, f64)> {
    let n = t.len().min(y.len());
    let finite = |i: usize| t[i].is_finite() && y[i].is_finite();
    if n <= max.max(4) {
        return (0..n)
            .filter(|&i| finite(i))
            .map(|i| (t[i], y[i]))
            .collect();
    }
    let buckets = (max / 2).max(2);
    let mut out = Vec::with_capacity(buckets * 2 + 2);
    let push = |i: usize, out: &mut Vec<(f64, f64)>| {
        if finite(i) {
            out.push((t[i], y[i]));
        }
    };
    push(0, &mut out);
    for b in 0..buckets {
        let (lo, hi) = (b * n / buckets, ((b + 1) * n / buckets).min(n));
        let (lo, hi) = (lo.max(1), hi.min(n - 1));
        if lo >= hi {
            continue;
        }
        let (mut imin, mut imax) = (None::<usize>, None::<usize>);
        for i in lo..hi {
            if !finite(i) {
                continue;
            }
            if imin.is_none_or(|k| y[i] < y[k]) {
                imin = Some(i);
            }
            if imax.is_none_or(|k| y[i] > y[k]) {
                imax = Some(i);
            }
        }
        match (imin, imax) {
            (Some(a), Some(b)) if a == b => push(a, &mut out),
            (Some(a), Some(b)) => {
                push(a.min(b), &mut out);
                push(a.max(b), &mut out);
            }
            _ => {}
        }
    }
    push(n - 1, &mut out);
    out
}

/// The largest sample of each of `max` equal index buckets: the upper envelope, which is what
/// a difference plot on a log scale is read for.
pub fn envelope(t: &[f64], y: &[f64], max: usize) -> Vec<(f64, f64)> {
    let n = t.len().min(y.len());
    if n <= max {
        return (0..n).map(|i| (t[i], y[i])).collect();
    }
    (0..max)
        .filter_map(|b| {
            let (lo, hi) = (b * n / max, ((b + 1) * n / max).min(n));
            (lo..hi)
                .filter(|&i| y[i].is_finite())
                .max_by(|&a, &b| y[a].total_cmp(&y[b]))
                .map(|i| (t[i], y[i]))
        })
        .collect()
}

/// How an engine is drawn, the same in every plot and in the legend: the core wide and
/// translucent underneath, the exact solution thin and black on top, so that curves that
/// coincide stay visible.
pub fn engine_style(engine: &str) -> (RGBColor, u32, f64) {
    match engine {
        "crossdem" => (RGBColor(31, 119, 180), 5, 0.4),
        "analytic" => (RGBColor(0, 0, 0), 1, 1.0),
        "yade" => (RGBColor(230, 115, 0), 1, 1.0),
        "liggghts" => (RGBColor(44, 160, 44), 1, 1.0),
        _ => (RGBColor(148, 103, 189), 2, 0.9),
    }
}

/// Drawing order: the core first (underneath), the exact solution last (on top).
fn draw_rank(engine: &str) -> u8 {
    match engine {
        "crossdem" => 0,
        "analytic" => 2,
        _ => 1,
    }
}

pub fn css_color(engine: &str) -> String {
    let (c, _, _) = engine_style(engine);
    format!("rgb({},{},{})", c.0, c.1, c.2)
}

/// One engine's curve.
#[derive(Debug, Clone)]
pub struct Curve {
    pub engine: String,
    pub points: Vec<(f64, f64)>,
}

/// Tick labels with as many digits as the tick spacing needs.
fn ticks(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    let m = lo.abs().max(hi.abs());
    let step = (hi - lo) / 5.0;
    move |v: &f64| {
        if !(m > 0.0 && step > 0.0) {
            return format!("{v}");
        }
        if *v == 0.0 {
            return "0".into();
        }
        if !(1e-2..1e6).contains(&m) {
            let sig = ((m / step).log10().ceil() as usize).clamp(1, 9);
            format!("{:.*e}", sig, v)
        } else {
            let dec = ((-step.log10()).ceil().max(0.0) as usize).min(10);
            format!("{:.*}", dec, v)
        }
    }
}

fn range_of(curves: &[Curve], axis: impl Fn(&(f64, f64)) -> f64) -> Option<(f64, f64)> {
    let mut it = curves.iter().flat_map(|c| c.points.iter().map(&axis));
    let first = it.next()?;
    Some(it.fold((first, first), |(a, b), v| (a.min(v), b.max(v))))
}

/// A range with room around the data; a flat series gets a small band around its value.
fn padded((lo, hi): (f64, f64)) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 && span > 1e-12 * lo.abs().max(hi.abs()) {
        (lo - 0.05 * span, hi + 0.05 * span)
    } else {
        let d = if lo == 0.0 { 1.0 } else { 1e-6 * lo.abs() };
        (lo - d, hi + d)
    }
}

fn label_area(fmt: &dyn Fn(&f64) -> String, lo: f64, hi: f64) -> u32 {
    let len = fmt(&lo)
        .len()
        .max(fmt(&hi).len())
        .max(fmt(&((lo + hi) / 2.0)).len());
    (len as u32 * 7 + 26).clamp(48, 110)
}

type PlotResult = Result<(), Box<dyn std::error::Error>>;

fn svg_or_message(draw: impl FnOnce(&mut String) -> PlotResult) -> String {
    let mut svg = String::new();
    match draw(&mut svg) {
        Ok(()) => svg,
        Err(e) => format!(
            "<p class=\"plot-error\">plot failed: {}</p>",
            esc(&e.to_string())
        ),
    }
}

/// Engines' traces of one quantity overlaid, linear axes.
pub fn overlay(title: &str, x_desc: &str, y_desc: &str, curves: &[Curve]) -> String {
    let mut curves: Vec<&Curve> = curves.iter().filter(|c| !c.points.is_empty()).collect();
    curves.sort_by_key(|c| draw_rank(&c.engine));
    let owned: Vec<Curve> = curves.into_iter().cloned().collect();
    let (Some(xr), Some(yr)) = (range_of(&owned, |p| p.0), range_of(&owned, |p| p.1)) else {
        return String::new();
    };
    let (y0, y1) = padded(yr);
    let (x0, x1) = if xr.1 > xr.0 { xr } else { (xr.0, xr.0 + 1.0) };
    svg_or_message(|svg| {
        let root = SVGBackend::with_string(svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE)?;
        let yfmt = ticks(y0, y1);
        let xfmt = ticks(x0, x1);
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 14))
            .margin(6)
            .margin_right(14)
            .x_label_area_size(36)
            .y_label_area_size(label_area(&yfmt, y0, y1))
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .x_labels(6)
            .y_labels(6)
            .x_label_formatter(&xfmt)
            .y_label_formatter(&yfmt)
            .label_style(("sans-serif", 11))
            .axis_desc_style(("sans-serif", 12))
            .bold_line_style(RGBColor(225, 225, 225))
            .light_line_style(TRANSPARENT)
            .draw()?;
        for c in &owned {
            let (color, width, alpha) = engine_style(&c.engine);
            chart.draw_series(LineSeries::new(
                c.points.iter().copied(),
                color.mix(alpha).stroke_width(width),
            ))?;
        }
        root.present()?;
        Ok(())
    })
}

/// |Δ| of one quantity against time on a log scale, with the tolerance drawn in.
#[derive(Debug, Clone)]
pub struct DiffPlot {
    pub title: String,
    pub y_desc: String,
    pub curve: Curve,
    /// Time span of the run (the compared rows).
    pub span: (f64, f64),
    /// The bound on |Δ| over the checked window (two points: constant, or growing ×10 per
    /// decade, a straight line on the log scale); empty for none.
    pub tolerance: Vec<(f64, f64)>,
    /// Rows outside it are not checked; they are drawn on a grey background.
    pub window: Option<(f64, f64)>,
    /// First time |Δ| exceeded `allowed` inside the window.
    pub first_exceeded: Option<f64>,
}

pub fn diff(p: &DiffPlot) -> String {
    let positive = p
        .curve
        .points
        .iter()
        .map(|q| q.1)
        .filter(|v| *v > 0.0 && v.is_finite());
    let (mut lo, mut hi) = positive.fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    for &(_, a) in p.tolerance.iter().filter(|q| q.1 > 0.0 && q.1.is_finite()) {
        hi = hi.max(a);
        lo = lo.min(a);
    }
    if hi <= 0.0 {
        hi = 1.0;
    }
    if !lo.is_finite() || lo <= 0.0 {
        lo = hi * 1e-6;
    }
    // Whole decades, the top one above the data and the tolerance line, at most sixteen.
    let hi = 10f64.powf(hi.log10().floor() + 1.0);
    let lo = 10f64.powf(lo.log10().floor()).clamp(hi * 1e-16, hi * 1e-2);
    let (x0, x1) = if p.span.1 > p.span.0 {
        p.span
    } else {
        (p.span.0, p.span.0 + 1.0)
    };
    let points: Vec<(f64, f64)> = p
        .curve
        .points
        .iter()
        .map(|&(t, d)| (t, if d > lo { d } else { lo }))
        .collect();
    svg_or_message(|svg| {
        let root = SVGBackend::with_string(svg, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE)?;
        let xfmt = ticks(x0, x1);
        let mut chart = ChartBuilder::on(&root)
            .caption(&p.title, ("sans-serif", 14))
            .margin(6)
            .margin_right(14)
            .x_label_area_size(36)
            .y_label_area_size(62)
            .build_cartesian_2d(x0..x1, (lo..hi).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc(p.y_desc.as_str())
            .x_labels(6)
            .y_labels(8)
            .x_label_formatter(&xfmt)
            .y_label_formatter(&|v: &f64| format!("{v:.0e}"))
            .label_style(("sans-serif", 11))
            .axis_desc_style(("sans-serif", 12))
            .bold_line_style(RGBColor(225, 225, 225))
            .light_line_style(TRANSPARENT)
            .draw()?;
        if let Some((a, b)) = p.window {
            let grey = RGBColor(236, 236, 236).filled();
            for (s, e) in [(x0, a.max(x0)), (b.min(x1), x1)] {
                if e > s {
                    chart.draw_series(std::iter::once(Rectangle::new([(s, lo), (e, hi)], grey)))?;
                }
            }
        }
        let (color, _, _) = engine_style(&p.curve.engine);
        chart.draw_series(LineSeries::new(points, color.stroke_width(1)))?;
        if let (Some(&(s, a)), Some(_)) = (p.tolerance.first(), p.tolerance.get(1)) {
            let red = RGBColor(200, 0, 0);
            chart.draw_series(DashedLineSeries::new(
                p.tolerance.clone(),
                6,
                4,
                red.stroke_width(2),
            ))?;
            let style = ("sans-serif", 11)
                .into_font()
                .color(&red)
                .pos(Pos::new(HPos::Left, VPos::Bottom));
            chart.draw_series(std::iter::once(Text::new(
                format!("tolerance {a:.2e}"),
                (s + 0.01 * (x1 - x0), a),
                style,
            )))?;
        }
        if let Some(t) = p.first_exceeded {
            let red = RGBColor(200, 0, 0);
            chart.draw_series(LineSeries::new(vec![(t, lo), (t, hi)], red.stroke_width(1)))?;
            let style = ("sans-serif", 11)
                .into_font()
                .color(&red)
                .pos(Pos::new(HPos::Left, VPos::Top));
            chart.draw_series(std::iter::once(Text::new(
                format!("first exceeded t = {} s", super::table::time(t)),
                (t, hi),
                style,
            )))?;
        }
        root.present()?;
        Ok(())
    })
}

/// Error against dt or wall time of every engine/variant series of one metric, log–log; with
/// `pareto`, the front of the lowest error reached for a given time across all series drawn as
/// a dashed black staircase through ringed points.
pub fn convergence(
    title: &str,
    x_desc: &str,
    rows: &[&crate::converge::Row],
    x: impl Fn(&crate::converge::Row) -> f64,
    pareto: bool,
) -> String {
    let pts: Vec<(String, f64, f64, bool)> = rows
        .iter()
        .filter_map(|r| {
            let e = r.error?;
            let xv = x(r);
            (e > 0.0 && e.is_finite() && xv > 0.0 && xv.is_finite()).then(|| {
                let name = if r.variant == "default" {
                    r.engine.clone()
                } else {
                    format!("{}:{}", r.engine, r.variant)
                };
                (name, xv, e, r.pareto)
            })
        })
        .collect();
    if pts.is_empty() {
        return String::new();
    }
    let decades = |lo: f64, hi: f64| {
        let lo = 10f64.powf(lo.log10().floor());
        let hi = 10f64.powf(hi.log10().ceil());
        if hi > lo {
            (lo, hi)
        } else {
            (lo, lo * 10.0)
        }
    };
    let (xl, xh) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.1), b.max(p.1))
    });
    let (yl, yh) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.2), b.max(p.2))
    });
    let (x0, x1) = decades(xl, xh);
    let (y0, y1) = decades(yl, yh);
    let mut names: Vec<String> = Vec::new();
    for p in &pts {
        if !names.contains(&p.0) {
            names.push(p.0.clone());
        }
    }
    svg_or_message(|svg| {
        let root = SVGBackend::with_string(svg, (WIDTH + 40, HEIGHT + 30)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 14))
            .margin(6)
            .margin_right(14)
            .x_label_area_size(36)
            .y_label_area_size(62)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc("|error|")
            .x_labels(8)
            .y_labels(8)
            .x_label_formatter(&|v: &f64| format!("{v:.0e}"))
            .y_label_formatter(&|v: &f64| format!("{v:.0e}"))
            .label_style(("sans-serif", 11))
            .axis_desc_style(("sans-serif", 12))
            .bold_line_style(RGBColor(225, 225, 225))
            .light_line_style(TRANSPARENT)
            .draw()?;
        for (k, name) in names.iter().enumerate() {
            let mut line: Vec<(f64, f64)> = pts
                .iter()
                .filter(|p| &p.0 == name)
                .map(|p| (p.1, p.2))
                .collect();
            line.sort_by(|a, b| a.0.total_cmp(&b.0));
            let color = series_color(name, k);
            chart
                .draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
            chart.draw_series(line.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        }
        if pareto {
            let mut front: Vec<(f64, f64)> =
                pts.iter().filter(|p| p.3).map(|p| (p.1, p.2)).collect();
            front.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut stair = Vec::new();
            for (i, &p) in front.iter().enumerate() {
                if i > 0 {
                    stair.push((p.0, front[i - 1].1));
                }
                stair.push(p);
            }
            chart
                .draw_series(DashedLineSeries::new(stair, 5, 3, BLACK.stroke_width(1)))?
                .label("Pareto front")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(1))
                });
            chart.draw_series(
                front
                    .iter()
                    .map(|&p| Circle::new(p, 6, BLACK.stroke_width(1))),
            )?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(200, 200, 200))
            .label_font(("sans-serif", 11))
            .position(SeriesLabelPosition::LowerRight)
            .draw()?;
        root.present()?;
        Ok(())
    })
}

/// A series' colour: the engines' own, the core's variants in further colours.
pub fn series_color(name: &str, k: usize) -> RGBColor {
    match name {
        "crossdem" | "yade" | "liggghts" | "analytic" => engine_style(name).0,
        _ => [
            RGBColor(214, 39, 40),
            RGBColor(148, 103, 189),
            RGBColor(140, 86, 75),
            RGBColor(23, 190, 207),
        ][k % 4],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn downsampling_keeps_extremes_and_ends() {
        let n = 100_000;
        let t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let mut y: Vec<f64> = t.iter().map(|x| (x / 1000.0).sin()).collect();
        y[54_321] = 50.0;
        y[12_345] = -50.0;
        let d = downsample(&t, &y, 1000);
        assert!(d.len() <= 1002, "{}", d.len());
        assert!(d.contains(&(54_321.0, 50.0)) && d.contains(&(12_345.0, -50.0)));
        assert_eq!(d.first(), Some(&(0.0, 0.0)));
        assert_eq!(d.last().unwrap().0, (n - 1) as f64);
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
        let e = envelope(&t, &y, 500);
        assert!(e.len() <= 500 && e.contains(&(54_321.0, 50.0)));
        assert_eq!(downsample(&t[..10], &y[..10], 1000).len(), 10);
    }

    #[test]
    fn tick_labels_follow_the_spacing() {
        let f = ticks(10016.1, 10016.3);
        assert_eq!(f(&10016.15), "10016.15");
        let f = ticks(0.0, 2.5e-9);
        assert_eq!(f(&1e-9), "1.0e-9");
    }
}
