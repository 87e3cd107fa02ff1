//! The topics of a packline log, one type for the writer, the reader, the replay and resume:
//! `/line/K/{scan,decision,heightmap,scene,bin,mode,alarm}`, `/tf` and `/log`, each with its
//! schema named (the writer registers [`super::SCHEMAS`] by name, never by position).

/// A topic of a log.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Topic {
    Scan,
    Decision,
    Heightmap,
    Scene,
    Bin,
    Mode,
    Alarm,
    /// `/tf`: where each line's cage stands.
    Transform,
    /// `/log`: what the service or run said (foxglove.Log).
    Log,
}

impl Topic {
    /// Every topic.
    pub const ALL: [Topic; 9] = [
        Topic::Scan,
        Topic::Decision,
        Topic::Heightmap,
        Topic::Scene,
        Topic::Bin,
        Topic::Mode,
        Topic::Alarm,
        Topic::Transform,
        Topic::Log,
    ];

    /// The last part of its name: `decision`, `tf`, `log`, ….
    pub fn name(self) -> &'static str {
        match self {
            Topic::Scan => "scan",
            Topic::Decision => "decision",
            Topic::Heightmap => "heightmap",
            Topic::Scene => "scene",
            Topic::Bin => "bin",
            Topic::Mode => "mode",
            Topic::Alarm => "alarm",
            Topic::Transform => "tf",
            Topic::Log => "log",
        }
    }

    /// Whether it is one line's (`/line/K/…`).
    pub fn per_line(self) -> bool {
        !matches!(self, Topic::Transform | Topic::Log)
    }

    /// Its name in a log: `/line/K/decision` for line K, `/tf`, `/log`.
    pub fn path(self, line: u32) -> String {
        if self.per_line() {
            format!("/line/{line}/{}", self.name())
        } else {
            format!("/{}", self.name())
        }
    }

    /// Its schema's name (one of [`super::SCHEMAS`]).
    pub fn schema(self) -> &'static str {
        match self {
            Topic::Scan => "packline.Scan",
            Topic::Decision => "packline.Decision",
            Topic::Heightmap => "foxglove.Grid",
            Topic::Scene => "foxglove.SceneUpdate",
            Topic::Bin => "packline.BinSummary",
            Topic::Mode => "packline.ModeChange",
            Topic::Alarm => "packline.ShiftAlarm",
            Topic::Transform => "foxglove.FrameTransform",
            Topic::Log => "foxglove.Log",
        }
    }

    /// The topic a log's topic name is, if one of packline's.
    pub fn of(path: &str) -> Option<Topic> {
        let last = match path.strip_prefix("/line/") {
            Some(rest) => {
                let (k, last) = rest.split_once('/')?;
                k.parse::<u32>().ok()?;
                last
            }
            None => path.strip_prefix('/')?,
        };
        Topic::ALL
            .into_iter()
            .find(|t| t.name() == last && t.per_line() == path.starts_with("/line/"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_reads_back_as_written_and_has_its_schema() {
        for t in Topic::ALL {
            assert_eq!(Topic::of(&t.path(7)), Some(t), "{t:?}");
            assert!(
                super::super::SCHEMAS.iter().any(|(n, _)| *n == t.schema()),
                "{t:?}"
            );
        }
        assert_eq!(Topic::of("/line/2/scan"), Some(Topic::Scan));
        assert_eq!(Topic::of("/line/x/scan"), None);
        assert_eq!(Topic::of("/line/2/tf"), None);
        assert_eq!(Topic::of("/scan"), None);
        assert_eq!(Topic::of("/other"), None);
    }
}
