//! SVG charts of the scenarios (plotters, SVG backend: text is SVG `<text>`, so no font files
//! are read).
//!
//! Owns: two chart kinds, lines over a shared x axis ([`lines`]) and grouped bars over
//! categories ([`bars`]). Must not: compute metrics; it draws what it is given.

use plotters::prelude::*;
use pmsmc::error::{Diagnostic, Result};
use pmsmc_sim::scenario::figure::{Bars, Figure, Lines, Pen};

/// Series colours (the tab10 palette), by the index a [`Pen`] names: proposed (fixed point),
/// proposed (f64), baseline, bound, extra, commands, then limits and further series.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(127, 127, 127),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The chart, and the legend to its right (outside the data, so it never hides a line or
/// stretches an axis).
const SIZE: (u32, u32) = (1180, 540);
const LEGEND_WIDTH: u32 = 250;

fn err(e: impl std::fmt::Debug) -> Diagnostic {
    Diagnostic::internal(format!("cannot draw a chart: {e:?}"))
}

/// The range of the finite values of `v` with 5 % margins (never empty).
fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 * (1.0 + hi.abs()) {
        let d = 0.5 * (1.0 + hi.abs() * 0.1);
        return (lo - d, hi + d);
    }
    let m = 0.05 * (hi - lo);
    (lo - m, hi + m)
}

/// Draw a chart as an SVG document.
pub fn svg(f: &Figure) -> Result<String> {
    match f {
        Figure::Lines(l) => lines(l),
        Figure::Bars(b) => bars(b),
    }
}

/// Draw a line chart as an SVG document.
pub fn lines(c: &Lines) -> Result<String> {
    let mut svg = String::new();
    {
        let whole = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        whole.fill(&WHITE).map_err(err)?;
        let (root, side) = whole.split_horizontally(SIZE.0 - LEGEND_WIDTH);
        let xs = || {
            c.lines
                .iter()
                .flat_map(|l| l.x.iter().cloned())
                .filter(|x| x.is_finite())
        };
        let x0 = xs().fold(f64::INFINITY, f64::min);
        let x1 = xs().fold(f64::NEG_INFINITY, f64::max);
        let xr = if x0 < x1 {
            (x0, x1)
        } else if x0.is_finite() {
            (x0 - 1.0, x0 + 1.0)
        } else {
            (0.0, 1.0)
        };
        let yr = span(c.lines.iter().flat_map(|l| l.y.iter().cloned()));
        let mut ch = ChartBuilder::on(&root)
            .caption(&c.title, ("sans-serif", 22))
            .margin(14)
            .margin_right(20)
            .x_label_area_size(46)
            .y_label_area_size(70)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(err)?;
        ch.configure_mesh()
            .x_desc(c.x_label.as_str())
            .y_desc(c.y_label.as_str())
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        for l in &c.lines {
            // a non-finite value breaks the line: each run of finite points is a segment
            let mut segments: Vec<Vec<(f64, f64)>> = vec![vec![]];
            for (&x, &y) in l.x.iter().zip(&l.y) {
                if x.is_finite() && y.is_finite() {
                    segments.last_mut().expect("one segment").push((x, y));
                } else if !segments.last().expect("one segment").is_empty() {
                    segments.push(vec![]);
                }
            }
            let (col, dashed) = match l.pen {
                Pen::Solid(k) => (PALETTE[k % PALETTE.len()], false),
                Pen::Dashed(k) => (PALETTE[k % PALETTE.len()], true),
            };
            let style = col.stroke_width(2);
            for (j, pts) in segments.into_iter().enumerate() {
                let anno = if dashed {
                    ch.draw_series(DashedLineSeries::new(pts, 8, 5, style))
                        .map_err(err)?
                } else {
                    ch.draw_series(LineSeries::new(pts, style)).map_err(err)?
                };
                if j == 0 {
                    anno.label(l.name.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 22, y)], col.stroke_width(2))
                    });
                }
            }
        }
        let keys: Vec<(String, Pen)> = c.lines.iter().map(|l| (l.name.clone(), l.pen)).collect();
        legend(&side, &keys)?;
        whole.present().map_err(err)?;
    }
    Ok(svg)
}

/// The legend, one row a series: its pen (a solid or dashed stroke) and its name.
fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    keys: &[(String, Pen)],
) -> Result<()> {
    for (k, (name, pen)) in keys.iter().enumerate() {
        let y = 56 + 22 * k as i32;
        let (col, dashed) = match *pen {
            Pen::Solid(i) => (PALETTE[i % PALETTE.len()], false),
            Pen::Dashed(i) => (PALETTE[i % PALETTE.len()], true),
        };
        let style = col.stroke_width(2);
        if dashed {
            for x in [4, 16] {
                area.draw(&PathElement::new(vec![(x, y), (x + 8, y)], style))
                    .map_err(err)?;
            }
        } else {
            area.draw(&PathElement::new(vec![(4, y), (28, y)], style))
                .map_err(err)?;
        }
        area.draw(&Text::new(name.clone(), (36, y - 8), ("sans-serif", 14)))
            .map_err(err)?;
    }
    Ok(())
}

/// Draw a grouped bar chart as an SVG document.
pub fn bars(b: &Bars) -> Result<String> {
    let mut svg = String::new();
    {
        let whole = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        whole.fill(&WHITE).map_err(err)?;
        let (root, side) = whole.split_horizontally(SIZE.0 - LEGEND_WIDTH);
        let n = b.categories.len().max(1);
        let top = b
            .groups
            .iter()
            .flat_map(|g| g.1.iter().cloned())
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let top = if top > 0.0 { top * 1.08 } else { 1.0 };
        let cats = b.categories.clone();
        let mut ch = ChartBuilder::on(&root)
            .caption(&b.title, ("sans-serif", 22))
            .margin(14)
            .margin_right(20)
            .x_label_area_size(46)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), 0.0f64..top)
            .map_err(err)?;
        let fmt = move |x: &f64| {
            let k = x.round();
            if (x - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < cats.len() {
                cats[k as usize].clone()
            } else {
                String::new()
            }
        };
        ch.configure_mesh()
            .disable_x_mesh()
            .x_labels(2 * n + 1)
            .x_label_formatter(&fmt)
            .x_desc(b.x_label.as_str())
            .y_desc(b.y_label.as_str())
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(err)?;
        let g = b.groups.len().max(1) as f64;
        let w = 0.8 / g;
        for (j, (name, vals)) in b.groups.iter().enumerate() {
            let col = PALETTE[j % PALETTE.len()];
            let rects: Vec<Rectangle<(f64, f64)>> = vals
                .iter()
                .enumerate()
                .filter(|(_, v)| v.is_finite())
                .map(|(k, &v)| {
                    let x0 = k as f64 - 0.4 + j as f64 * w;
                    Rectangle::new([(x0, 0.0), (x0 + w * 0.92, v.min(top))], col.filled())
                })
                .collect();
            ch.draw_series(rects)
                .map_err(err)?
                .label(name.as_str())
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], col.filled()));
        }
        let keys: Vec<(String, Pen)> = b
            .groups
            .iter()
            .enumerate()
            .map(|(j, g)| (g.0.clone(), Pen::Solid(j)))
            .collect();
        legend(&side, &keys)?;
        whole.present().map_err(err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pmsmc_sim::scenario::figure::Line;

    #[test]
    fn charts_are_svg_with_their_text() {
        let s = lines(&Lines {
            title: "torque at 1000 rpm".into(),
            x_label: "t (ms)".into(),
            y_label: "T (Nm)".into(),
            lines: vec![
                Line::new(
                    "proposed",
                    vec![0.0, 1.0, 2.0],
                    vec![1.0, 2.0, 1.5],
                    Pen::Solid(0),
                ),
                Line::new("limit", vec![0.0, 2.0], vec![2.5, 2.5], Pen::Dashed(3)),
            ],
        })
        .unwrap();
        assert!(
            s.starts_with("<svg") && s.contains("torque at 1000 rpm") && s.contains("proposed")
        );
        let b = bars(&Bars {
            title: "harmonics".into(),
            x_label: "order".into(),
            y_label: "A".into(),
            categories: vec!["5".into(), "7".into()],
            groups: vec![
                ("a".into(), vec![1.0, 0.5]),
                ("b".into(), vec![0.2, f64::NAN]),
            ],
        })
        .unwrap();
        assert!(b.contains("<rect") && b.contains("harmonics"));
    }
}
