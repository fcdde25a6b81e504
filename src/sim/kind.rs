//! The paper's object types (Tables 1 and 2) and which hand each was picked with.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::Error;

/// The hand a grasp is planned for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Hand {
    /// A parallel two-fingered gripper (paper section 3).
    TwoFinger,
    /// A single suction cup (paper section 4).
    Suction,
}

impl Hand {
    /// The CLI / JSON name: `two-finger` or `suction`.
    pub fn name(self) -> &'static str {
        match self {
            Hand::TwoFinger => "two-finger",
            Hand::Suction => "suction",
        }
    }
}

impl fmt::Display for Hand {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Hand {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        match s {
            "two-finger" | "two_finger" => Ok(Hand::TwoFinger),
            "suction" => Ok(Hand::Suction),
            _ => Err(Error::param("hand", format!("unknown hand `{s}`; expected two-finger or suction"))),
        }
    }
}

/// The nine object types of the paper's experiments.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectKind {
    /// Deep-fried chicken nugget: irregular lump, ~4-6 cm.
    Nugget,
    /// Potato: lumpy ellipsoid, 6-10 cm.
    Potato,
    /// Banana: curved, ~18 cm long.
    Banana,
    /// Power supply cable: long thin flexible tube, ~8 mm thick.
    Cable,
    /// Flat cable: thin ribbon.
    FlatCable,
    /// Hand-soap bottle: large, flat faces.
    SoapBottle,
    /// Mayonnaise packet: thin soft pouch with low edges.
    MayoPacket,
    /// Plastic part with shallow surface grooves.
    PlasticPart,
    /// Hinge: two flat leaves and a knuckle.
    Hinge,
}

impl ObjectKind {
    /// All nine, two-finger types first, in the paper's table order.
    pub const ALL: [ObjectKind; 9] = [
        ObjectKind::Nugget,
        ObjectKind::Potato,
        ObjectKind::Banana,
        ObjectKind::Cable,
        ObjectKind::FlatCable,
        ObjectKind::SoapBottle,
        ObjectKind::MayoPacket,
        ObjectKind::PlasticPart,
        ObjectKind::Hinge,
    ];

    /// The CLI name (`nugget`, `flat_cable`, ...).
    pub fn name(self) -> &'static str {
        match self {
            ObjectKind::Nugget => "nugget",
            ObjectKind::Potato => "potato",
            ObjectKind::Banana => "banana",
            ObjectKind::Cable => "cable",
            ObjectKind::FlatCable => "flat_cable",
            ObjectKind::SoapBottle => "soap_bottle",
            ObjectKind::MayoPacket => "mayo_packet",
            ObjectKind::PlasticPart => "plastic_part",
            ObjectKind::Hinge => "hinge",
        }
    }

    /// Whether the object bends under its own weight when held at one point (the cables). The
    /// simulator models it as a rigid chain so that it rests and renders right, but a judge must
    /// not charge it rigid-body torques: a cable held anywhere hangs from the grip instead of
    /// levering out of it, and a neighbour lying across it far from the grip bends it there.
    pub fn is_flexible(self) -> bool {
        matches!(self, ObjectKind::Cable | ObjectKind::FlatCable)
    }

    /// Radius (m) of the suction cup a cell picking this type carries: like a real cell, the
    /// simulated one sizes its cup for the product. A 20 mm cup at 60 kPa holds 0.094 N m, so a
    /// 250-450 g soap bottle would have to be taken within 12-26 mm of the point above its centre
    /// of mass: soap bottles get a 30 mm cup (3.4 times the moment). Hinge leaves and flat cables are
    /// 20-30 mm wide, too narrow for a 20 mm rim to stay on them: they get a 15 mm cup. Pouches and
    /// plastic parts keep 20 mm. The suction estimator's `cup_radius` default and the judge's cup for
    /// the type's scenes (`grasptune eval / tune / judge --object`, datasets of the type) are this;
    /// the two-finger types report the generic 20 mm cup.
    pub fn suction_cup_radius(self) -> f64 {
        match self {
            ObjectKind::SoapBottle => 0.015,
            ObjectKind::FlatCable | ObjectKind::Hinge => 0.0075,
            _ => 0.010,
        }
    }

    /// The hand the paper picked this type with.
    pub fn hand(self) -> Hand {
        match self {
            ObjectKind::Nugget | ObjectKind::Potato | ObjectKind::Banana | ObjectKind::Cable => Hand::TwoFinger,
            _ => Hand::Suction,
        }
    }
}

impl fmt::Display for ObjectKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ObjectKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self, Error> {
        let norm = s.replace('-', "_");
        ObjectKind::ALL.iter().copied().find(|k| k.name() == norm).ok_or_else(|| {
            let names: Vec<&str> = ObjectKind::ALL.iter().map(|k| k.name()).collect();
            Error::param("object", format!("unknown object type `{s}`; expected one of {}", names.join(", ")))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_list_the_valid_ones() {
        for k in ObjectKind::ALL {
            assert_eq!(k.name().parse::<ObjectKind>().unwrap(), k);
        }
        let err = "brick".parse::<ObjectKind>().unwrap_err().to_string();
        assert!(err.contains("brick") && err.contains("mayo_packet"), "{err}");
        assert_eq!("suction".parse::<Hand>().unwrap(), Hand::Suction);
    }
}
