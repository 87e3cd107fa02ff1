//! The figure of utilization against decision time (ms, log scale): each method a point, each
//! search's time sweep a line; and plain curves on linear axes (`packline ab-sim`'s shares of
//! shifts by bins read). Plain SVG, readable by any browser, with no plotting crate (the
//! well-kept ones, e.g. `plotters`, pull in font and image stacks for one scatter plot).

/// One method's point: its median ms a decision and its mean utilization.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub name: String,
    pub ms: f64,
    pub utilization: f64,
}

/// A search's (ms, utilization) at each budget, drawn as a line through them.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

fn colour(name: &str) -> &'static str {
    match name {
        "mpc" => "#c0392b",
        "policy" => "#2471a3",
        "policy-reorder" => "#239b56",
        "bfs" => "#8e44ad",
        "mpc-gopt" => "#d35400",
        _ => "#7f8c8d",
    }
}

/// The SVG of `points` and `series` under `title`.
pub fn pareto_svg(title: &str, points: &[Point], series: &[Series]) -> String {
    let floor = |ms: f64| ms.max(1e-4);
    let xs: Vec<f64> = points
        .iter()
        .map(|p| floor(p.ms).log10())
        .chain(
            series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| floor(p.0).log10())),
        )
        .collect();
    let ys: Vec<f64> = points
        .iter()
        .map(|p| p.utilization)
        .chain(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)))
        .collect();
    let (w, h, pad) = (720.0, 440.0, 60.0);
    let (mut x0, mut x1) = (
        xs.iter().cloned().fold(f64::INFINITY, f64::min).floor(),
        xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max).ceil(),
    );
    let (mut y0, mut y1) = (
        ys.iter().cloned().fold(f64::INFINITY, f64::min) - 0.02,
        ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max) + 0.02,
    );
    if !(x0.is_finite() && x1.is_finite()) {
        (x0, x1) = (0.0, 1.0);
    }
    if !(y0.is_finite() && y1.is_finite()) {
        (y0, y1) = (0.0, 1.0);
    }
    let (x1, y1) = (
        if x1 <= x0 { x0 + 1.0 } else { x1 },
        if y1 <= y0 { y0 + 0.1 } else { y1 },
    );
    let px = |ms: f64| pad + (floor(ms).log10() - x0) / (x1 - x0) * (w - 2.0 * pad);
    let py = |u: f64| h - pad - (u - y0) / (y1 - y0) * (h - 2.0 * pad);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"{pad}\" y=\"24\" font-size=\"14\">{}</text>\n",
        escape(title)
    );
    s.push_str(&format!(
        "<line x1=\"{pad}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"black\"/>\n<line x1=\"{pad}\" y1=\"{pad}\" x2=\"{pad}\" y2=\"{}\" stroke=\"black\"/>\n",
        h - pad,
        w - pad,
        h - pad,
        h - pad
    ));
    let mut e = x0;
    while e <= x1 + 1e-9 {
        let x = px(10f64.powf(e));
        s.push_str(&format!(
            "<line x1=\"{x:.1}\" y1=\"{}\" x2=\"{x:.1}\" y2=\"{}\" stroke=\"black\"/><text x=\"{x:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n",
            h - pad,
            h - pad + 5.0,
            h - pad + 20.0,
            10f64.powf(e)
        ));
        e += 1.0;
    }
    for k in 0..=4 {
        let u = y0 + (y1 - y0) * k as f64 / 4.0;
        s.push_str(&format!(
            "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{u:.3}</text>\n",
            pad - 6.0,
            py(u) + 4.0
        ));
    }
    s.push_str(&format!(
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">ms a decision (median, log scale)</text>\n<text x=\"16\" y=\"{}\" transform=\"rotate(-90 16 {})\" text-anchor=\"middle\">utilization</text>\n",
        w / 2.0,
        h - 16.0,
        h / 2.0,
        h / 2.0
    ));
    for line in series {
        let mut pts = line.points.clone();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let c = colour(&line.name);
        if pts.len() > 1 {
            let path: Vec<String> = pts
                .iter()
                .map(|(m, u)| format!("{:.1},{:.1}", px(*m), py(*u)))
                .collect();
            s.push_str(&format!(
                "<polyline points=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"2\"/>\n",
                path.join(" ")
            ));
        }
        for (m, u) in &pts {
            s.push_str(&format!(
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"{c}\"/>\n",
                px(*m),
                py(*u)
            ));
        }
        if let Some((m, u)) = pts.last() {
            s.push_str(&format!(
                "<text x=\"{:.1}\" y=\"{:.1}\" fill=\"{c}\">{}</text>\n",
                px(*m) + 6.0,
                py(*u) + 14.0,
                escape(&line.name)
            ));
        }
    }
    for p in points {
        let c = colour(&p.name);
        s.push_str(&format!(
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"{c}\"/><text x=\"{:.1}\" y=\"{:.1}\">{}</text>\n",
            px(p.ms),
            py(p.utilization),
            px(p.ms) + 6.0,
            py(p.utilization) - 6.0,
            escape(&p.name)
        ));
    }
    s.push_str("</svg>\n");
    s
}

/// The SVG of curves on linear axes, x from 0 and y from 0 to `y_max`: each series a polyline
/// (e.g. the share of simulated shifts that have read a verdict, by bins read), with a dashed
/// horizontal line at `mark` where given.
pub fn curves_svg(
    title: &str,
    x_label: &str,
    y_label: &str,
    y_max: f64,
    mark: Option<f64>,
    series: &[Series],
) -> String {
    let (w, h, pad) = (720.0, 440.0, 60.0);
    let x1 = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .fold(0.0f64, f64::max)
        .max(1.0);
    let y1 = if y_max > 0.0 { y_max } else { 1.0 };
    let px = |x: f64| pad + x / x1 * (w - 2.0 * pad);
    let py = |y: f64| h - pad - y.clamp(0.0, y1) / y1 * (h - 2.0 * pad);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"{pad}\" y=\"24\" font-size=\"14\">{}</text>\n",
        escape(title)
    );
    s.push_str(&format!(
        "<line x1=\"{pad}\" y1=\"{b}\" x2=\"{r}\" y2=\"{b}\" stroke=\"black\"/>\n<line x1=\"{pad}\" y1=\"{pad}\" x2=\"{pad}\" y2=\"{b}\" stroke=\"black\"/>\n",
        b = h - pad,
        r = w - pad
    ));
    for k in 0..=4 {
        let (x, y) = (x1 * k as f64 / 4.0, y1 * k as f64 / 4.0);
        s.push_str(&format!(
            "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{x:.0}</text>\n<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{y:.2}</text>\n",
            px(x),
            h - pad + 20.0,
            pad - 6.0,
            py(y) + 4.0
        ));
    }
    s.push_str(&format!(
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n<text x=\"16\" y=\"{}\" transform=\"rotate(-90 16 {})\" text-anchor=\"middle\">{}</text>\n",
        w / 2.0,
        h - 16.0,
        escape(x_label),
        h / 2.0,
        h / 2.0,
        escape(y_label)
    ));
    if let Some(m) = mark {
        s.push_str(&format!(
            "<line x1=\"{pad}\" y1=\"{y:.1}\" x2=\"{}\" y2=\"{y:.1}\" stroke=\"grey\" stroke-dasharray=\"6 4\"/><text x=\"{}\" y=\"{:.1}\" fill=\"grey\" text-anchor=\"end\">{m}</text>\n",
            w - pad,
            w - pad,
            py(m) - 4.0,
            y = py(m)
        ));
    }
    for (i, line) in series.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        let path: Vec<String> = line
            .points
            .iter()
            .map(|(x, y)| format!("{:.1},{:.1}", px(*x), py(*y)))
            .collect();
        s.push_str(&format!(
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"2\"/>\n<text x=\"{}\" y=\"{}\" fill=\"{c}\">{}</text>\n",
            path.join(" "),
            pad + 10.0,
            pad + 16.0 * (i as f64 + 1.0),
            escape(&line.name)
        ));
    }
    s.push_str("</svg>\n");
    s
}

/// Colours of [`curves_svg`]'s series, in order.
const PALETTE: [&str; 4] = ["#c0392b", "#2471a3", "#239b56", "#8e44ad"];

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_point_and_series_is_drawn_and_names_are_escaped() {
        let svg = pareto_svg(
            "a <title>",
            &[Point {
                name: "policy".into(),
                ms: 0.05,
                utilization: 0.61,
            }],
            &[Series {
                name: "mpc".into(),
                points: vec![(3.0, 0.63), (30.0, 0.66), (100.0, 0.67)],
            }],
        );
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
        assert!(svg.contains("a &lt;title&gt;"));
        assert_eq!(svg.matches("<circle").count(), 4);
        assert_eq!(svg.matches("<polyline").count(), 1);
        // Nothing to draw is still a figure, not NaN coordinates.
        let empty = pareto_svg("none", &[], &[]);
        assert!(!empty.contains("NaN"));
        let c = curves_svg(
            "shifts <read>",
            "bins",
            "share",
            0.5,
            Some(0.05),
            &[Series {
                name: "anytime".into(),
                points: vec![(0.0, 0.0), (300.0, 0.03)],
            }],
        );
        assert!(c.contains("shifts &lt;read&gt;") && c.contains("stroke-dasharray"));
        assert_eq!(c.matches("<polyline").count(), 1);
        assert!(!curves_svg("none", "x", "y", 0.0, None, &[]).contains("NaN"));
    }
}
