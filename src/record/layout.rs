//! The Foxglove layout for a log of K lines (`packline layout --lines K`; the shipped
//! `docs/foxglove-layout.json` is its output for 4): a 3D panel with every line's scene and
//! height map, the height map coloured by height over the cage's own range, a plot of each
//! line's closed-bin utilization and the log panel.

use serde_json::{Value, json};

use super::Topic;
use crate::packing::BinSpec;

/// The layout for `lines` lines of cages `bin` whose grid cells are `cell_m` metres, laid side
/// by side along x as the log's `/tf` lays them (a cage and a quarter apart).
pub fn foxglove_layout(lines: u32, bin: BinSpec, cell_m: f64) -> Value {
    let pitch = (bin.l as f64 * 1.25).ceil() * cell_m;
    let (len, width, height) = (
        bin.l as f64 * cell_m,
        bin.w as f64 * cell_m,
        bin.h as f64 * cell_m,
    );
    let span = pitch * lines.saturating_sub(1) as f64 + len;
    let round = |x: f64| (x * 1000.0).round() / 1000.0;
    let mut topics = serde_json::Map::new();
    for k in 1..=lines {
        topics.insert(Topic::Scene.path(k), json!({"visible": true}));
        topics.insert(
            Topic::Heightmap.path(k),
            json!({
                "visible": true,
                "colorMode": "colormap",
                "colorMap": "turbo",
                "colorField": "height",
                "minValue": 0,
                "maxValue": round(height),
                "explicitAlpha": 0.6
            }),
        );
    }
    let paths: Vec<Value> = (1..=lines)
        .map(|k| {
            json!({
                "value": format!("{}.utilization", Topic::Bin.path(k)),
                "enabled": true,
                "timestampMethod": "receiveTime",
                "label": format!("line {k}")
            })
        })
        .collect();
    json!({
        "configById": {
            "3D!packline": {
                "followTf": "world",
                "followMode": "follow-none",
                "topics": topics,
                "layers": {
                    "grid": {
                        "layerId": "foxglove.Grid",
                        "visible": true,
                        "frameId": "world",
                        "size": round((span * 1.2).max(2.0)),
                        "divisions": 30,
                        "position": [round(span / 2.0), round(width / 2.0), 0],
                        "rotation": [0, 0, 0]
                    }
                },
                "cameraState": {
                    "distance": round((span * 1.1).max(2.0)),
                    "phi": 55,
                    "thetaOffset": 30,
                    "target": [round(span / 2.0), round(width / 2.0), round(height / 3.0)],
                    "targetOffset": [0, 0, 0],
                    "targetOrientation": [0, 0, 0, 1],
                    "perspective": true,
                    "fovy": 45,
                    "near": 0.01,
                    "far": 1000
                }
            },
            "Plot!utilization": {
                "title": "Utilization of each closed bin",
                "paths": paths,
                "showLegend": true,
                "xAxisVal": "timestamp"
            },
            "RosOut!log": {"searchTerms": [], "minLogLevel": 1}
        },
        "globalVariables": {},
        "userNodes": {},
        "layout": {
            "first": "3D!packline",
            "second": {
                "first": "Plot!utilization",
                "second": "RosOut!log",
                "direction": "column",
                "splitPercentage": 60
            },
            "direction": "row",
            "splitPercentage": 65
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped layout is this generator's output for the demo's 4 lines on the cage.
    #[test]
    fn the_shipped_layout_is_the_generators_for_four_lines() {
        let shipped: Value = serde_json::from_str(include_str!("../../docs/foxglove-layout.json"))
            .expect("the shipped layout is JSON");
        assert_eq!(shipped, foxglove_layout(4, BinSpec::JD_CAGE, 0.01));
        let eight = foxglove_layout(8, BinSpec::JD_CAGE, 0.01);
        let topics = eight["configById"]["3D!packline"]["topics"]
            .as_object()
            .unwrap();
        assert_eq!(topics.len(), 16);
        let hm = &topics["/line/8/heightmap"];
        assert_eq!(hm["visible"], true);
        assert_eq!(hm["maxValue"], 1.6, "the colour range is the cage's height");
        assert_eq!(
            eight["configById"]["Plot!utilization"]["paths"]
                .as_array()
                .unwrap()
                .len(),
            8
        );
    }
}
