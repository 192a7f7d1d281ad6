//! Figures for reports, drawn with plotters to SVG (always) and PNG (same drawing code).
//!
//! Text needs a font for layout even in SVG; we register DejaVu Sans (Debian's
//! `fonts-dejavu-core`, installed by `make setup`) with plotters' pure-Rust glyph backend.

use std::path::Path;
use std::sync::OnceLock;

use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

/// Size of every figure: readable in a two-column paper at full column width.
pub const FIGURE_SIZE: (u32, u32) = (720, 450);

const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

fn ensure_font() -> Result<()> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let path = std::env::var("S2V_FONT")
            .ok()
            .or_else(|| FONT_PATHS.iter().find(|p| Path::new(p).is_file()).map(|p| p.to_string()))
            .ok_or("no DejaVu Sans font found: install fonts-dejavu-core (make setup does) or set S2V_FONT")?;
        let bytes = std::fs::read(&path).map_err(|e| format!("reading font {path}: {e}"))?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        for style in [FontStyle::Normal, FontStyle::Bold] {
            register_font("sans-serif", style, bytes).map_err(|_| format!("{path} is not a usable font"))?;
        }
        Ok(())
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

/// Colours per series, distinguishable in greyscale print too.
pub const PALETTE: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(90, 90, 90),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// One line of a learning-curve chart: mean and optional band (lo, hi).
pub struct Series {
    pub name: String,
    pub color: RGBColor,
    pub dashed: bool,
    pub points: Vec<(f64, f64)>,
    pub band: Vec<(f64, f64, f64)>,
}

pub struct LineChart<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: &'a [Series],
}

/// A figure, drawn identically to SVG and PNG.
pub enum Figure<'a> {
    Lines(LineChart<'a>),
    Bars(BarChart<'a>),
    Stacked {
        title: &'a str,
        phases: &'a [String],
        rows: &'a [(String, Vec<f64>)],
    },
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, figure: &Figure) -> Result<()> {
    root.fill(&WHITE).map_err(|e| anyhow!("drawing: {e:?}"))?;
    match figure {
        Figure::Lines(c) => draw_lines(root, c),
        Figure::Bars(c) => draw_bars(root, c),
        Figure::Stacked {
            title,
            phases,
            rows,
        } => draw_stacked(root, title, phases, rows),
    }
}

/// Writes `name.svg` and `name.png` into `dir`.
pub fn save(dir: &Path, name: &str, figure: &Figure) -> Result<()> {
    ensure_font()?;
    let svg = dir.join(format!("{name}.svg"));
    let png = dir.join(format!("{name}.png"));
    {
        let root = SVGBackend::new(&svg, FIGURE_SIZE).into_drawing_area();
        draw(&root, figure)?;
        root.present()
            .map_err(|e| anyhow!("writing {}: {e:?}", svg.display()))?;
    }
    {
        let root = BitMapBackend::new(&png, FIGURE_SIZE).into_drawing_area();
        draw(&root, figure)?;
        root.present()
            .map_err(|e| anyhow!("writing {}: {e:?}", png.display()))?;
    }
    Ok(())
}

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if hi.is_nan() || lo.is_nan() || hi <= lo {
        return (lo - 1.0, hi + 1.0);
    }
    let pad = (hi - lo) * 0.05;
    (lo - pad, hi + pad)
}

pub fn draw_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &LineChart,
) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing: {e:?}");
    let xs = chart
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0));
    let (x_min, x_max) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let ys = chart.series.iter().flat_map(|s| {
        s.points
            .iter()
            .map(|p| p.1)
            .chain(s.band.iter().flat_map(|b| [b.1, b.2]))
    });
    let (y_min, y_max) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    let (x_min, x_max) = if x_min.is_finite() {
        (x_min.min(0.0), x_max)
    } else {
        (0.0, 1.0)
    };
    let (y_lo, y_hi) = if y_min.is_finite() {
        padded(y_min.min(0.0), y_max)
    } else {
        (0.0, 1.0)
    };
    let mut ctx = ChartBuilder::on(root)
        .caption(chart.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(x_min..x_max.max(x_min + 1e-9), y_lo..y_hi)
        .map_err(err)?;
    ctx.configure_mesh()
        .x_desc(chart.x_label)
        .y_desc(chart.y_label)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .x_label_formatter(&|x| short_number(*x))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    for s in chart.series {
        if !s.band.is_empty() {
            let mut polygon: Vec<(f64, f64)> = s.band.iter().map(|b| (b.0, b.2)).collect();
            polygon.extend(s.band.iter().rev().map(|b| (b.0, b.1)));
            ctx.draw_series(std::iter::once(Polygon::new(polygon, s.color.mix(0.18))))
                .map_err(err)?;
        }
        let style = ShapeStyle::from(&s.color).stroke_width(2);
        let legend_color = s.color;
        if s.dashed {
            ctx.draw_series(DashedLineSeries::new(s.points.clone(), 8, 5, style))
                .map_err(err)?
                .label(s.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], legend_color.stroke_width(2))
                });
        } else {
            ctx.draw_series(LineSeries::new(s.points.clone(), style))
                .map_err(err)?
                .label(s.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], legend_color.stroke_width(2))
                });
        }
    }
    ctx.configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(err)?;
    Ok(())
}

/// A bar's height and optional (lo, hi) error bar.
pub type Bar = (f64, Option<(f64, f64)>);

/// One group of bars (e.g. a task or a benchmark) with a bar per method.
pub struct BarGroup {
    pub label: String,
    /// Per method, in the order of `BarChart::methods`; `None` = no such runs.
    pub bars: Vec<Option<Bar>>,
}

pub struct BarChart<'a> {
    pub title: &'a str,
    pub y_label: &'a str,
    pub methods: &'a [String],
    pub groups: &'a [BarGroup],
}

/// Grouped bars with 95% CI error bars.
pub fn draw_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &BarChart,
) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing: {e:?}");
    let n_groups = chart.groups.len().max(1);
    let n_methods = chart.methods.len().max(1);
    let y_max = chart
        .groups
        .iter()
        .flat_map(|g| {
            g.bars
                .iter()
                .flatten()
                .map(|(m, ci)| ci.map_or(*m, |c| c.1.max(*m)))
        })
        .fold(0.0f64, f64::max);
    let y_min = chart
        .groups
        .iter()
        .flat_map(|g| {
            g.bars
                .iter()
                .flatten()
                .map(|(m, ci)| ci.map_or(*m, |c| c.0.min(*m)))
        })
        .fold(0.0f64, f64::min);
    // Head room above the tallest bar for the legend.
    let (y_lo, y_hi) = padded(y_min, y_max.max(1e-9) * 1.3);
    let labels: Vec<String> = chart.groups.iter().map(|g| g.label.clone()).collect();
    let mut ctx = ChartBuilder::on(root)
        .caption(chart.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(0f64..n_groups as f64, y_lo..y_hi)
        .map_err(err)?;
    ctx.configure_mesh()
        .disable_x_mesh()
        .x_labels(n_groups * 2 + 1)
        .x_label_formatter(&|x| {
            let i = x.floor() as usize;
            if (x - i as f64 - 0.5).abs() < 0.26 {
                labels.get(i).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc(chart.y_label)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()
        .map_err(err)?;
    let width = 0.8 / n_methods as f64;
    for (m, name) in chart.methods.iter().enumerate() {
        let color = PALETTE[m % PALETTE.len()];
        let mut rects = Vec::new();
        let mut bars = Vec::new();
        for (g, group) in chart.groups.iter().enumerate() {
            if let Some(Some((mean, ci))) = group.bars.get(m) {
                let x0 = g as f64 + 0.1 + m as f64 * width;
                rects.push(Rectangle::new(
                    [(x0, 0.0), (x0 + width * 0.9, *mean)],
                    color.filled(),
                ));
                if let Some((lo, hi)) = ci {
                    let xc = x0 + width * 0.45;
                    bars.push(ErrorBar::new_vertical(
                        xc,
                        *lo,
                        *mean,
                        *hi,
                        BLACK.stroke_width(2),
                        10,
                    ));
                }
            }
        }
        ctx.draw_series(rects)
            .map_err(err)?
            .label(name.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], color.filled()));
        ctx.draw_series(bars).map_err(err)?;
    }
    ctx.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(err)?;
    Ok(())
}

/// Horizontal stacked bars: seconds per phase for each labelled run group.
pub fn draw_stacked<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    phases: &[String],
    rows: &[(String, Vec<f64>)],
) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing: {e:?}");
    let total = rows
        .iter()
        .map(|r| r.1.iter().sum::<f64>())
        .fold(0.0, f64::max)
        .max(1e-9);
    let labels: Vec<String> = rows.iter().map(|r| r.0.clone()).collect();
    let mut ctx = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(230)
        .build_cartesian_2d(0f64..total * 1.05, 0f64..rows.len().max(1) as f64)
        .map_err(err)?;
    ctx.configure_mesh()
        .disable_y_mesh()
        .y_labels(rows.len() * 2 + 1)
        .y_label_formatter(&|y| {
            let i = y.floor() as usize;
            if (y - i as f64 - 0.5).abs() < 0.26 {
                labels.get(i).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .x_desc("wall-clock (s)")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 17))
        .draw()
        .map_err(err)?;
    for (p, phase) in phases.iter().enumerate() {
        let color = PALETTE[p % PALETTE.len()];
        let rects: Vec<_> = rows
            .iter()
            .enumerate()
            .map(|(r, (_, secs))| {
                let start: f64 = secs[..p].iter().sum();
                Rectangle::new(
                    [(start, r as f64 + 0.15), (start + secs[p], r as f64 + 0.85)],
                    color.filled(),
                )
            })
            .collect();
        ctx.draw_series(rects)
            .map_err(err)?
            .label(phase.clone())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], color.filled()));
    }
    ctx.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    Ok(())
}

/// 1200 → "1.2k", 3000000 → "3M".
pub fn short_number(x: f64) -> String {
    let a = x.abs();
    if a >= 1e6 {
        format!("{}M", trim(x / 1e6))
    } else if a >= 1e3 {
        format!("{}k", trim(x / 1e3))
    } else {
        trim(x)
    }
}

fn trim(x: f64) -> String {
    let s = format!("{x:.1}");
    s.strip_suffix(".0").map(str::to_string).unwrap_or(s)
}
