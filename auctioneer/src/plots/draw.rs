//! Drawing a `Figure` with plotters, once per backend (SVG, PNG).

use super::Figure;
use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

const SIZE: (u32, u32) = (1280, 720);
const FONT: &str = "sans-serif";

fn fail<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// The embedded font under the family name plotters asks for.
pub(super) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/DejaVuSans.ttf");
        plotters::style::register_font(FONT, FontStyle::Normal, bytes)
            .map_err(|_| ())
            .expect("the embedded font is valid");
    });
}

pub fn figure(dir: &Path, f: &Figure) -> Result<(), String> {
    register_font();
    let name = match f {
        Figure::Boxes { name, .. }
        | Figure::Cdf { name, .. }
        | Figure::Lines { name, .. }
        | Figure::LogLines { name, .. }
        | Figure::Shortfall { name, .. }
        | Figure::Stacked { name, .. }
        | Figure::Bars { name, .. } => name,
    };
    let svg = dir.join(format!("{name}.svg"));
    render(SVGBackend::new(&svg, SIZE).into_drawing_area(), f)?;
    let png = dir.join(format!("{name}.png"));
    render(BitMapBackend::new(&png, SIZE).into_drawing_area(), f)
}

fn color(i: usize) -> RGBColor {
    // Colour-blind-safe (Okabe-Ito), then the palette's.
    const C: [RGBColor; 8] = [
        RGBColor(0, 114, 178),
        RGBColor(213, 94, 0),
        RGBColor(0, 158, 115),
        RGBColor(204, 121, 167),
        RGBColor(230, 159, 0),
        RGBColor(86, 180, 233),
        RGBColor(120, 120, 120),
        RGBColor(240, 228, 66),
    ];
    C[i % C.len()]
}

fn render<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, f: &Figure) -> Result<(), String> {
    root.fill(&WHITE).map_err(fail)?;
    match f {
        Figure::Boxes {
            title,
            y_label,
            groups,
            ..
        } => boxes(&root, title, y_label, groups)?,
        Figure::Cdf {
            title,
            x_label,
            series,
            ..
        } => cdf(&root, title, x_label, series)?,
        Figure::Lines {
            title,
            x_label,
            y_label,
            series,
            ..
        } => lines(&root, title, x_label, y_label, series)?,
        Figure::LogLines {
            title,
            x_label,
            y_label,
            series,
            ..
        } => log_lines(&root, title, x_label, y_label, series)?,
        Figure::Shortfall {
            title,
            x_label,
            series,
            ..
        } => shortfall(&root, title, x_label, series)?,
        Figure::Bars {
            title,
            y_label,
            categories,
            series,
            ..
        } => bars(&root, title, y_label, categories, series)?,
        Figure::Stacked {
            title,
            y_label,
            categories,
            series,
            ..
        } => stacked(&root, title, y_label, categories, series)?,
    }
    root.present().map_err(fail)
}

fn category_label(names: &[String]) -> impl Fn(&f64) -> String + '_ {
    move |x: &f64| {
        let k = x.round();
        if (x - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < names.len() {
            names[k as usize].clone()
        } else {
            String::new()
        }
    }
}

fn boxes<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    groups: &[(String, Vec<f64>)],
) -> Result<(), String> {
    let n = groups.len();
    let paired = groups.iter().any(|(g, _)| g.starts_with("paper "));
    // Paired figures say their point counts in the title; others per label.
    let names: Vec<String> = groups
        .iter()
        .map(|(g, v)| {
            if paired {
                g.clone()
            } else {
                format!("{g} ({})", v.len())
            }
        })
        .collect();
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 26))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5f64..n as f64 - 0.5, 0f64..1.02f64)
        .map_err(fail)?;
    let label = category_label(&names);
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&label)
        .x_label_style((FONT, 15))
        .y_label_style((FONT, 16))
        .y_desc(y_label)
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(fail)?;
    for (i, (_, values)) in groups.iter().enumerate() {
        if values.is_empty() {
            continue;
        }
        // Ours and the paper's side by side share a hue, the paper's lighter.
        let c = if paired { color(i / 2) } else { color(i) };
        let fill = if paired && i % 2 == 1 { 0.12 } else { 0.35 };
        draw_box(&mut chart, i as f64, values, c, fill)?;
    }
    Ok(())
}

/// One box at `x`: quartiles filled, the median black, whiskers to the extremes.
fn draw_box<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    x: f64,
    values: &[f64],
    c: RGBColor,
    fill: f64,
) -> Result<(), String> {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let w = 0.3;
    let [lo, q1, med, q3, hi] =
        [0.0, 0.25, 0.5, 0.75, 1.0].map(|p| rata_solvers::stats::quantile(&v, p));
    chart
        .draw_series([
            Rectangle::new([(x - w, q1), (x + w, q3)], c.mix(fill).filled()),
            Rectangle::new([(x - w, q1), (x + w, q3)], c.stroke_width(2)),
        ])
        .map_err(fail)?;
    let whisker =
        |y: f64| PathElement::new(vec![(x - w / 2.0, y), (x + w / 2.0, y)], c.stroke_width(2));
    chart
        .draw_series([
            PathElement::new(vec![(x - w, med), (x + w, med)], BLACK.stroke_width(3)),
            PathElement::new(vec![(x, lo), (x, q1)], c.stroke_width(2)),
            PathElement::new(vec![(x, q3), (x, hi)], c.stroke_width(2)),
            whisker(lo),
            whisker(hi),
        ])
        .map_err(fail)?;
    Ok(())
}

fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FONT, 17))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(fail)
}

fn cdf<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    series: &[(String, Vec<f64>)],
) -> Result<(), String> {
    let lowest = series
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .fold(1.0f64, f64::min);
    let x0 = (lowest - 0.02).clamp(0.0, 0.98);
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 26))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..1.005f64, 0f64..1.02f64)
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc("share of rows at or below")
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(fail)?;
    for (i, (name, values)) in series.iter().enumerate() {
        if values.is_empty() {
            continue;
        }
        let mut v = values.clone();
        v.sort_by(f64::total_cmp);
        let n = v.len() as f64;
        let mut pts = vec![(x0, 0.0)];
        for (k, &x) in v.iter().enumerate() {
            pts.push((x.max(x0), k as f64 / n));
            pts.push((x.max(x0), (k + 1) as f64 / n));
        }
        pts.push((1.005, 1.0));
        let c = color(i);
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(3)))
            .map_err(fail)?
            .label(format!("{name} ({} rows)", v.len()))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}

fn lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<(), String> {
    let xs = || series.iter().flat_map(|(_, p)| p.iter().map(|q| q.0));
    let xmax = xs().fold(0.0f64, f64::max).max(1e-3);
    let xmin = xs().fold(f64::INFINITY, f64::min);
    let ymax = series
        .iter()
        .flat_map(|(_, p)| p.iter().map(|q| q.1))
        .fold(0.0f64, f64::max);
    let ymin = series
        .iter()
        .flat_map(|(_, p)| p.iter().map(|q| q.1))
        .fold(f64::INFINITY, f64::min);
    // Shares fill 0..1, or from just below the least where all are near 1 (ratios to an
    // optimum: 0.95 and 0.999 would sit on one line from 0); anything else (microseconds,
    // milliseconds) its own range.
    // Logs (ln P, all <= 0) their own range with a margin.
    let share = ymax <= 1.0 && ymin >= 0.0;
    let logs = ymin < 0.0;
    let span = (ymax - ymin).max(1e-3);
    let top = if logs {
        ymax + 0.05 * span
    } else if share {
        1.002
    } else {
        ymax * 1.1
    };
    let bottom = if logs {
        ymin - 0.05 * span
    } else if share && ymin >= 0.8 {
        ((ymin - 0.01) * 100.0).floor() / 100.0
    } else {
        0.0
    };
    let mut builder = ChartBuilder::on(root);
    builder
        .caption(title, (FONT, 26))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(80);
    // Sizes that span a decade or more (15, 100, 1000 robots) on a log axis.
    if xmin > 0.0 && xmax / xmin >= 10.0 {
        let chart = builder
            // From below the decade under the smallest size, so that its tick shows.
            .build_cartesian_2d((xmin * 0.6..xmax * 1.25).log_scale(), bottom..top)
            .map_err(fail)?;
        draw_lines(chart, (x_label, y_label), series, share, true)
    } else {
        let chart = builder
            .build_cartesian_2d(0f64..xmax * 1.05, bottom..top)
            .map_err(fail)?;
        draw_lines(chart, (x_label, y_label), series, share, false)
    }
}

/// Lines on log axes both ways, each from below its least value's decade (y linear where
/// every value is within a decade).
fn log_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<(), String> {
    let points = || series.iter().flat_map(|(_, p)| p.iter().copied());
    let range = |f: fn((f64, f64)) -> f64| {
        let v = || points().map(f).filter(|v| *v > 0.0);
        (
            v().fold(f64::INFINITY, f64::min),
            v().fold(0.0f64, f64::max),
        )
    };
    let ((x0, x1), (y0, y1)) = (range(|p| p.0), range(|p| p.1));
    let mut builder = ChartBuilder::on(root);
    builder
        .caption(title, (FONT, 26))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(90);
    let x = (x0 * 0.6..x1 * 1.25).log_scale();
    // Values within a decade read better on a linear axis from 0 (a log one labels only
    // its decades).
    if y1 / y0 < 10.0 {
        let chart = builder
            .build_cartesian_2d(x, 0.0..y1 * 1.15)
            .map_err(fail)?;
        return draw_lines(chart, (x_label, y_label), series, false, true);
    }
    let y = (y0 * 0.5..y1 * 2.0).log_scale();
    let chart = builder.build_cartesian_2d(x, y).map_err(fail)?;
    draw_lines(chart, (x_label, y_label), series, false, true)
}

/// The least shortfall a log axis shows: ratios closer to 1 sit on it.
const SHORTFALL_FLOOR: f64 = 1e-5;

/// What a ratio misses of its reference, as the shortfall axis draws it.
fn miss(ratio: f64) -> f64 {
    (1.0 - ratio).clamp(SHORTFALL_FLOOR, 1.0)
}

/// Ratios to a reference as 1 - ratio on a log axis from `SHORTFALL_FLOOR` to 1, a line per
/// series, with the 0.99 line (a shortfall of 0.01) dashed.
fn shortfall<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<(), String> {
    let (left, right) = x_span(series);
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 26))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(90)
        // Up to 30, unlabelled above 1 (nothing misses more): room for the legend.
        .build_cartesian_2d(left..right, (SHORTFALL_FLOOR..30.0).log_scale())
        .map_err(fail)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc("1 - ratio to the reference (log)")
        .x_label_formatter(&|x: &f64| format!("{x:.0}"))
        .y_label_formatter(&shortfall_tick)
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(fail)?;
    let target = DashedLineSeries::new(vec![(left, 0.01), (right, 0.01)], 8, 6, BLACK.into());
    chart
        .draw_series(target)
        .map_err(fail)?
        .label("0.99 of the reference")
        .legend(|(x, y)| {
            // Dashed in the legend too: two strokes.
            EmptyElement::at((x, y))
                + PathElement::new(vec![(0, 0), (9, 0)], BLACK)
                + PathElement::new(vec![(15, 0), (24, 0)], BLACK)
        });
    // Each line narrower than the one before, so that lines on top of each other (one
    // search already at the optimum: its restarts change nothing) both show.
    let n = series.len() as u32;
    for (i, (name, pts)) in series.iter().enumerate() {
        let (c, width) = (color(i), 2 * (n - 1 - i as u32) + 3);
        let pts: Vec<(f64, f64)> = pts.iter().map(|&(x, r)| (x, miss(r))).collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(width)))
            .map_err(fail)?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
        let dot = |p| Circle::new(p, width + 2, c.filled());
        chart
            .draw_series(pts.iter().map(|&p| dot(p)))
            .map_err(fail)?;
    }
    legend(&mut chart, shortfall_legend_corner(series))
}

/// A linear x axis's ends around every series' points, with a margin each side.
fn x_span(series: &[(String, Vec<(f64, f64)>)]) -> (f64, f64) {
    let xs = || series.iter().flat_map(|(_, p)| p.iter().map(|q| q.0));
    let xmax = xs().fold(0.0f64, f64::max).max(1e-3);
    let xmin = xs().fold(xmax, f64::min);
    (
        xmin - 0.1 * (xmax - xmin),
        xmax + 0.05 * (xmax - xmin).max(1.0),
    )
}

/// Where a shortfall chart's legend goes: lines that all miss by 1e-3 or more leave the
/// bottom of the axis free; others may sit on its floor, and the room above 1 is the
/// legend's.
fn shortfall_legend_corner(series: &[(String, Vec<(f64, f64)>)]) -> SeriesLabelPosition {
    let high = series
        .iter()
        .all(|(_, p)| p.iter().all(|&(_, r)| miss(r) >= 1e-3));
    if high {
        SeriesLabelPosition::LowerRight
    } else {
        SeriesLabelPosition::UpperRight
    }
}

/// A shortfall axis's tick: none above 1 (the legend's room), the floor as "at most".
fn shortfall_tick(y: &f64) -> String {
    match *y {
        y if y > 1.001 => String::new(),
        y if y > 0.999 => "1".to_string(),
        y if y <= SHORTFALL_FLOOR * 1.001 => "≤ 1e-5".to_string(),
        y => format!("{y:.0e}"),
    }
}

/// Tick labels of a line chart: whole numbers where every x is one (robot counts), else
/// as a person writes them (0.25, not 0.25000000000000006); shares with two decimals (three
/// on an axis zoomed to less than 0.2, where two would repeat labels), microseconds and
/// milliseconds whole.
fn tick_formats(
    series: &[(String, Vec<(f64, f64)>)],
    y_range: std::ops::Range<f64>,
    (share, log_x): (bool, bool),
) -> (impl Fn(&f64) -> String, impl Fn(&f64) -> String) {
    let whole = series
        .iter()
        .all(|(_, p)| p.iter().all(|q| q.0.fract() == 0.0));
    // On a log axis every 1, 2, ..., 9 of a decade is a tick: 900 and 1000 would overlap,
    // so only 1, 2 and 5 of each decade are labelled.
    let unlabelled = move |x: f64| {
        let lead = x / 10f64.powf(x.log10().floor());
        log_x && x > 0.0 && ![1.0, 2.0, 5.0].iter().any(|d| (lead - d).abs() < 1e-6)
    };
    let x_format = move |x: &f64| {
        if unlabelled(*x) || (whole && x.fract().abs() > 1e-9) {
            // Only whole ticks are labelled (an axis of events 0 to 5 would say 0, 0, 1...).
            String::new()
        } else if whole {
            format!("{x:.0}")
        } else {
            let t = format!("{x:.3}");
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        }
    };
    let fine = y_range.end - y_range.start < 0.2;
    let y_format = move |y: &f64| {
        if share && fine {
            format!("{y:.3}")
        } else if share {
            format!("{y:.2}")
        } else if y_range.end - y_range.start < 10.0 {
            format!("{y:.1}")
        } else {
            format!("{y:.0}")
        }
    };
    (x_format, y_format)
}

/// The mesh, the lines and the legend of `lines`, on either x axis.
fn draw_lines<'a, DB, X, Y>(
    mut chart: ChartContext<'a, DB, Cartesian2d<X, Y>>,
    (x_label, y_label): (&str, &str),
    series: &[(String, Vec<(f64, f64)>)],
    share: bool,
    log_x: bool,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let (x_format, y_format) = tick_formats(series, chart.y_range(), (share, log_x));
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&x_format)
        .y_label_formatter(&y_format)
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(fail)?;
    for (i, (name, pts)) in series.iter().enumerate() {
        let c = color(i);
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(3)))
            .map_err(fail)?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 5, c.filled())))
            .map_err(fail)?;
    }
    // Shares sit near the top (truth), costs rise to the right: the legend goes where
    // the lines are not.
    // Logs of success fall as a mission goes on: its lower left is free.
    let logs = chart.y_range().start < 0.0;
    // Lines that all fall from left to right (success as robots are lost) leave the
    // upper right free; lines that all rise, the upper left.
    let falls = |(_, p): &(String, Vec<(f64, f64)>)| {
        p.len() >= 2 && p.last().map(|l| l.1) <= p.first().map(|f| f.1)
    };
    let rises = |(_, p): &(String, Vec<(f64, f64)>)| {
        p.len() >= 2 && p.last().map(|l| l.1) > p.first().map(|f| f.1)
    };
    let corner = if series.iter().all(falls) {
        SeriesLabelPosition::UpperRight
    } else if series.iter().all(rises) {
        SeriesLabelPosition::UpperLeft
    } else if share || logs {
        SeriesLabelPosition::LowerLeft
    } else {
        SeriesLabelPosition::UpperLeft
    };
    legend(&mut chart, corner)
}

type Plane =
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>;

/// A chart with one category per integer on x (labelled), 0..top on y.
fn category_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    categories: &[String],
    top: f64,
) -> Result<ChartContext<'a, DB, Plane>, String> {
    let n = categories.len();
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 26))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d(-0.5f64..n as f64 - 0.5, 0f64..top)
        .map_err(fail)?;
    let label = category_label(categories);
    // Shares with two decimals; microseconds and counts whole.
    let y_format = |y: &f64| {
        if top > 10.0 {
            format!("{y:.0}")
        } else {
            format!("{y:.2}")
        }
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&label)
        .y_label_formatter(&y_format)
        .x_label_style((FONT, if n > 8 { 13 } else { 16 }))
        .y_label_style((FONT, 16))
        .y_desc(y_label)
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(fail)?;
    Ok(chart)
}

fn bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    categories: &[String],
    series: &[(String, Vec<f64>)],
) -> Result<(), String> {
    let k = series.len().max(1) as f64;
    let mut chart = category_chart(root, title, y_label, categories, 1.35)?;
    let width = 0.8 / k;
    let paired = series.iter().any(|(g, _)| g.starts_with("paper "));
    for (j, (name, values)) in series.iter().enumerate() {
        let c = if paired { color(j / 2) } else { color(j) };
        let c = if paired && j % 2 == 1 {
            c.mix(0.45).to_rgba()
        } else {
            c.to_rgba()
        };
        let x0 = -0.4 + j as f64 * width;
        chart
            .draw_series(values.iter().enumerate().map(|(i, &v)| {
                let x = i as f64 + x0;
                Rectangle::new([(x, 0.0), (x + width * 0.92, v)], c.filled())
            }))
            .map_err(fail)?
            .label(name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 18, y + 6)], c.filled()));
        chart
            .draw_series(values.iter().enumerate().map(|(i, &v)| {
                let x = i as f64 + x0 + width * 0.46;
                Text::new(format!("{v:.2}"), (x - width * 0.3, v + 0.04), (FONT, 13))
            }))
            .map_err(fail)?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

fn stacked<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    y_label: &str,
    categories: &[String],
    series: &[(String, Vec<f64>)],
) -> Result<(), String> {
    let n = categories.len();
    let top = (0..n)
        .map(|i| series.iter().map(|(_, v)| v[i]).sum::<f64>())
        .fold(1.0f64, f64::max);
    let mut chart = category_chart(root, title, y_label, categories, top * 1.25)?;
    let mut base = vec![0.0; n];
    for (j, (name, values)) in series.iter().enumerate() {
        let c = color(j);
        let bars: Vec<_> = values
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                Rectangle::new(
                    [(i as f64 - 0.35, base[i]), (i as f64 + 0.35, base[i] + v)],
                    c.filled(),
                )
            })
            .collect();
        chart
            .draw_series(bars)
            .map_err(fail)?
            .label(name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 18, y + 6)], c.filled()));
        values.iter().enumerate().for_each(|(i, v)| base[i] += v);
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(points: &[(f64, f64)]) -> Vec<(String, Vec<(f64, f64)>)> {
        vec![("a".into(), points.to_vec())]
    }

    #[test]
    fn a_log_axis_of_robots_labels_1_2_and_5_of_each_decade() {
        let s = series(&[(100.0, 1.0), (2000.0, 2.0)]);
        let (x, _) = tick_formats(&s, 0.0..3.0, (false, true));
        let labels: Vec<String> = [100.0, 200.0, 300.0, 500.0, 900.0, 1000.0, 2000.0]
            .iter()
            .map(&x)
            .collect();
        assert_eq!(labels, ["100", "200", "", "500", "", "1000", "2000"]);
        // A linear axis keeps every tick.
        let (x, _) = tick_formats(&s, 0.0..3.0, (false, false));
        assert_eq!(x(&900.0), "900");
    }

    #[test]
    fn a_shortfall_legend_goes_where_the_lines_are_not() {
        let high = series(&[(500.0, 0.5), (1000.0, 0.998)]);
        let low = series(&[(500.0, 0.5), (1000.0, 0.99999)]);
        assert!(matches!(
            shortfall_legend_corner(&high),
            SeriesLabelPosition::LowerRight
        ));
        assert!(matches!(
            shortfall_legend_corner(&low),
            SeriesLabelPosition::UpperRight
        ));
        assert_eq!(miss(1.0), SHORTFALL_FLOOR);
        assert_eq!(miss(-3.0), 1.0);
    }
}
