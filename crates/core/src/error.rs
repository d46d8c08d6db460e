use thiserror::Error as ThisError;

/// What was wrong with a value handed to a constructor of this crate.
///
/// Each variant names the field and the offending value, so a CLI can print it as one line.
#[derive(Debug, Clone, PartialEq, ThisError)]
pub enum Error {
    /// A threshold was NaN or infinite.
    #[error("threshold {value} is not a finite number")]
    NonFiniteIso {
        /// The offending threshold.
        value: f32,
    },
    /// No thresholds were given.
    #[error("at least one iso threshold is needed")]
    NoIso,
    /// Two thresholds were equal.
    #[error("threshold {value} is given twice")]
    DuplicateIso {
        /// The repeated threshold.
        value: f32,
    },
    /// More thresholds than classes can be numbered.
    #[error("{count} thresholds given; at most {max} are supported")]
    TooManyIso {
        /// How many were given.
        count: usize,
        /// The limit.
        max: usize,
    },
    /// A camera parameter was unusable.
    #[error("camera {field} {value}")]
    Camera {
        /// Which parameter (`eye`, `look-at`, `up`, `fov`, `size`).
        field: &'static str,
        /// What was wrong, with the value.
        value: String,
    },
    /// A volume's dimensions, data length or affine were inconsistent.
    #[error("volume {field} {value}")]
    Volume {
        /// Which part (`dims`, `data`, `affine`).
        field: &'static str,
        /// What was wrong, with the value.
        value: String,
    },
}
