//! Length units and up axes of motion files: what a joint map may set and what the body frame
//! (`body`) resolves.

use glam::DVec3;

/// A length unit of a motion file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Unit {
    /// Metres.
    M,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
    /// Inches (never detected automatically: inch and centimetre heights overlap).
    Inch,
}

impl Unit {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            Unit::M => 1.0,
            Unit::Cm => 0.01,
            Unit::Mm => 0.001,
            Unit::Inch => 0.0254,
        }
    }

    /// Detects the unit from a standing skeleton's height in file units.
    ///
    /// # Errors
    /// [`UnitError::Undetectable`] outside the human ranges 0.3–3 m, 30–300 cm, 300–3000 mm.
    pub fn detect(height: f64) -> Result<Unit, UnitError> {
        match height {
            h if (0.3..=3.0).contains(&h) => Ok(Unit::M),
            h if (30.0..=300.0).contains(&h) => Ok(Unit::Cm),
            h if (300.0..=3000.0).contains(&h) => Ok(Unit::Mm),
            h => Err(UnitError::Undetectable { height: h }),
        }
    }
}

/// The axis that points up in a motion file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum UpAxis {
    /// +X up.
    X,
    /// +Y up (the BVH convention and the default).
    Y,
    /// +Z up.
    Z,
}

impl UpAxis {
    /// The axis index.
    pub fn index(self) -> usize {
        match self {
            UpAxis::X => 0,
            UpAxis::Y => 1,
            UpAxis::Z => 2,
        }
    }

    /// A proper rotation taking this axis to +Y.
    pub fn to_y_up(self, p: DVec3) -> DVec3 {
        match self {
            UpAxis::X => DVec3::new(-p.y, p.x, p.z),
            UpAxis::Y => p,
            UpAxis::Z => DVec3::new(p.x, p.z, -p.y),
        }
    }
}

/// The unit could not be resolved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UnitError {
    /// The height fits no known unit.
    #[error(
        "cannot tell the length unit from a skeleton height of {height} (expected 0.3–3 for \
         metres, 30–300 for centimetres or 300–3000 for millimetres); set \"unit\" in a joint map"
    )]
    Undetectable {
        /// Height along the up axis, in file units.
        height: f64,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn human_heights_map_to_their_units() {
        assert_eq!(Unit::detect(1.7).unwrap(), Unit::M);
        assert_eq!(Unit::detect(165.0).unwrap(), Unit::Cm);
        assert_eq!(Unit::detect(1750.0).unwrap(), Unit::Mm);
        let e = Unit::detect(12.0).unwrap_err();
        assert!(e.to_string().contains("12"), "{e}");
    }

    #[test]
    fn z_up_becomes_y_up_by_a_proper_rotation() {
        assert_eq!(UpAxis::Z.to_y_up(DVec3::Z), DVec3::Y);
        assert_eq!(UpAxis::Z.to_y_up(DVec3::X), DVec3::X);
        assert_eq!(UpAxis::X.to_y_up(DVec3::X), DVec3::Y);
    }
}
